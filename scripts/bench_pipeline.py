"""Whole-process time and peak memory of factorwind's verbs on flights of several lengths.

For each duration, simulates ``paper-training`` (seed 808 unless told) with
``factorwind simulate --duration`` (kept in ``--workdir`` and reused), then
runs each verb as its own process and reports its wall time, CPU time (user +
system, which a busy machine inflates less than wall time) and peak RSS (the
child's ``ru_maxrss``):

* ``read``: a process that only imports factorwind and reads the flight with
  ``read_flight`` (the time of the read itself is printed beside the process's);
* ``online`` / ``smooth``: ``factorwind estimate FLIGHT --method online|smooth``;
* ``calibrate``: ``factorwind calibrate FLIGHT`` (the flight has /wind/truth);
* ``map``: ``factorwind map`` of the smooth estimate (positions from the flight).

    python scripts/bench_pipeline.py --durations 1 5 --encoding compact
    python scripts/bench_pipeline.py --durations 18 --steps read --encoding json compact

Durations are minutes.  Prints one markdown table row per (duration,
encoding, step) as it goes; with ``--repeat N`` each step runs N times and
the row is the run with the least wall time (the first run after an install
also compiles and caches numba kernels; the others show the steady state).

``--against DIR`` runs every step also on another source tree of factorwind
(e.g. ``git archive REV | tar -x -C DIR``), the two trees' runs alternating,
so that a busy machine slows both alike; each step then prints a row per tree
and the ratio of their CPU times (this tree's over DIR's):

    python scripts/bench_pipeline.py --durations 5 18 --steps read online smooth --against /tmp/base --repeat 2
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STEPS = ("read", "online", "smooth", "calibrate", "map")
_READ = (
    "import sys, time; t = time.perf_counter(); from factorwind.flightlog import read_flight; "
    "f = read_flight(sys.argv[1], required=('/imu', '/pose', '/esc')); "
    "print(f'read {time.perf_counter() - t:.3f} s', file=sys.stderr)"
)


def run_measured(argv: list[str], env: dict[str, str], cwd: Path = ROOT) -> tuple[float, float, float, str]:
    """Run ``argv`` in ``cwd`` to the end: (wall s, CPU s, peak RSS MB, stderr); raises on a non-zero exit."""
    start = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - start
        err.seek(0)
        text = err.read().decode(errors="replace")
    if process.returncode:
        raise SystemExit(f"{' '.join(argv)} failed ({process.returncode}):\n{text}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, text


def _factorwind(*args: str) -> list[str]:
    return [sys.executable, "-m", "factorwind", *args]


def flight_file(workdir: Path, minutes: float, seed: int, encoding: str, env: dict[str, str]) -> Path:
    """The simulated flight of ``minutes`` (made once, then reused from ``workdir``)."""
    path = workdir / f"paper-training-{seed}-{minutes:g}min-{encoding}.mcap"
    if not path.exists():
        argv = _factorwind(
            "simulate", "paper-training", "--seed", str(seed), "--duration", f"{minutes * 60:g}",
            "--encoding", encoding, "--quiet", "-o", str(path),
        )
        print(f"# {' '.join(argv[2:])}", flush=True)
        run_measured(argv, env)
    return path


def step_argv(step: str, flight: Path, out: Path) -> list[str]:
    """The command line of one step on ``flight`` (outputs go under ``out``)."""
    if step == "read":
        return [sys.executable, "-c", _READ, str(flight)]
    if step in ("online", "smooth"):
        return _factorwind("estimate", str(flight), "--method", step, "--quiet", "-o", str(out / f"{step}.mcap"))
    if step == "calibrate":
        return _factorwind("calibrate", str(flight), "--quiet", "-o", str(out / "cal.toml"))
    if step == "map":
        estimate = out / "smooth.mcap"
        if not estimate.exists():
            raise SystemExit("step map maps the smooth estimate: run step smooth before it")
        return _factorwind("map", str(estimate), "--flight", f"{estimate}={flight}", "--quiet", "-o", str(out / "map"))
    raise ValueError(step)


def _tree_env(tree: Path) -> dict[str, str]:
    """The environment that imports factorwind from ``tree`` (run with ``cwd=tree``: ``-m`` puts it first)."""
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(tree), os.environ.get("PYTHONPATH")])))


def _row(minutes: float, encoding: str, flight: Path, step: str, run: tuple, note: str) -> str:
    wall, cpu, rss, err = run
    read = next((line for line in err.splitlines() if line.startswith("read ")), "")
    return (f"| {minutes:g} | {encoding} | {flight.stat().st_size / 1e6:.1f} | {step} | {wall:.2f} | {cpu:.2f} | "
            f"{minutes * 60 / wall:.0f} | {rss:.0f} | {'; '.join(filter(None, [read, note]))} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[1, 5, 18, 60], metavar="MIN",
                        help="flight lengths in minutes (default 1 5 18 60)")
    parser.add_argument("--steps", nargs="+", choices=STEPS, default=list(STEPS), help="what to run (default all)")
    parser.add_argument("--encoding", nargs="+", choices=("compact", "json"), default=["compact"],
                        help="flight-log encodings of the simulated flights (default compact)")
    parser.add_argument("--seed", type=int, default=808, help="simulation seed (default 808)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per step; the fastest is reported (default 1)")
    parser.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "factorwind-bench-pipeline",
                        help="where the flights and outputs go (flights are reused)")
    parser.add_argument("--against", type=Path, default=None, metavar="DIR",
                        help="another factorwind source tree to run every step on as well, alternating")
    args = parser.parse_args(argv)
    args.workdir.mkdir(parents=True, exist_ok=True)
    trees = [("this", ROOT)] + ([("against", args.against.resolve())] if args.against else [])
    print("| flight [min] | encoding | MCAP [MB] | step | wall [s] | CPU [s] | real-time factor | peak RSS [MB] "
          "| note |")
    print("|---|---|---|---|---|---|---|---|---|")
    for minutes in args.durations:
        for encoding in args.encoding:
            flight = flight_file(args.workdir, minutes, args.seed, encoding, _tree_env(ROOT))
            for step in args.steps:
                runs: dict[str, list] = {name: [] for name, _ in trees}
                for _ in range(max(1, args.repeat)):
                    for name, tree in trees:
                        out = args.workdir / f"{flight.stem}-out-{name}"
                        out.mkdir(exist_ok=True)
                        runs[name].append(run_measured(step_argv(step, flight, out), _tree_env(tree), cwd=tree))
                best = {name: min(r) for name, r in runs.items()}
                for name, tree in trees:
                    note = "" if not args.against else f"{name}: {tree}"
                    if name == "this" and args.against:
                        note += f"; CPU {best['this'][1] / best['against'][1]:.2f}x against's"
                    print(_row(minutes, encoding, flight, step, best[name], note), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
