"""What two processes at once cost on this machine: the ceiling of any two-worker speed-up.

    python scripts/bench_cores.py
    python scripts/bench_cores.py --repeat 3 --tasks python,numpy,estimate

Each task is a fixed piece of work run in a fresh process, timed by its own
CPU clock (``time.process_time``): first alone (one process after another),
then two identical processes at once.  On a machine with two independent
cores the CPU time of a task does not change when a second one runs beside
it; where the two virtual CPUs share a physical core (hyper-threads of the
host), a cache or a memory bus, it grows, and two workers can then never
be twice as fast as one.  The printed ceiling is 2 / (CPU at once / CPU
alone).

Tasks:

* ``python``: an interpreter loop (integer arithmetic, no allocation) —
  what GTSAM's Python-side factor callbacks and the estimator's glue do;
* ``numpy``: single-threaded 400x400 matrix products (BLAS kernels);
* ``estimate``: ``factorwind estimate`` of the bundled sample flight with
  ``--method smooth`` in process, imports excluded from the timing — one
  campaign task.

Thread pools are limited to one thread per process (``OMP_NUM_THREADS`` and
friends) so that a task is one CPU's work.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                      "NUMBA_NUM_THREADS")}


def _task_python() -> None:
    total = 0
    for i in range(12_000_000):
        total += i * i % 7


def _task_numpy() -> None:
    import numpy as np

    a = np.random.default_rng(0).random((400, 400))
    for _ in range(300):
        a = a @ a
        a /= np.abs(a).max()


def _task_estimate() -> None:
    from factorwind.cli import main

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "sample.wind.mcap"
        sample = Path(__file__).resolve().parent.parent / "factorwind" / "data" / "sample-flight.mcap"
        if main(["estimate", str(sample), "--method", "smooth", "-o", str(out), "--quiet"]):
            raise SystemExit("estimate failed")


_TASKS = {"python": _task_python, "numpy": _task_numpy, "estimate": _task_estimate}


def _child(name: str) -> None:
    """Run one task in this process and print its CPU seconds (imports done before the clock starts)."""
    if name == "estimate":
        import factorwind.cli  # noqa: F401  (imports are not the task)
        import factorwind.estimation  # noqa: F401
    start = time.process_time()
    _TASKS[name]()
    print(f"{time.process_time() - start:.4f}")


def _spawn(name: str) -> subprocess.Popen:
    env = {**os.environ, **_ONE_THREAD}
    return subprocess.Popen([sys.executable, __file__, "--child", name], stdout=subprocess.PIPE, text=True, env=env)


def _cpu(procs: list[subprocess.Popen]) -> list[float]:
    out = []
    for proc in procs:
        text, _ = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"task process failed with exit code {proc.returncode}")
        out.append(float(text.strip().splitlines()[-1]))
    return out


def measure(name: str, repeat: int) -> tuple[float, float]:
    """(median CPU s alone, median CPU s with a twin at once) over ``repeat`` rounds."""
    if name == "estimate":
        _cpu([_spawn(name)])  # fills the compiled-kernel cache so no round pays for compiling
    alone, together = [], []
    for _ in range(repeat):
        alone += _cpu([_spawn(name)])
        together += _cpu([_spawn(name), _spawn(name)])
    return statistics.median(alone), statistics.median(together)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds per task (default 3)")
    parser.add_argument("--tasks", default="python,numpy,estimate", help="comma-separated, of: " + ", ".join(_TASKS))
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child)
        return 0
    names = [n.strip() for n in args.tasks.split(",") if n.strip()]
    unknown = [n for n in names if n not in _TASKS]
    if unknown:
        parser.error(f"--tasks: unknown task {unknown[0]!r}; expected some of {', '.join(_TASKS)}")
    print(f"python scripts/bench_cores.py --repeat {args.repeat} --tasks {','.join(names)}")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs")
    print("| task | CPU alone [s] | CPU with a twin at once [s] | ratio | two-worker ceiling |")
    print("|---|---|---|---|---|")
    for name in names:
        alone, together = measure(name, args.repeat)
        ratio = together / alone
        print(f"| {name} | {alone:.2f} | {together:.2f} | {ratio:.2f} | {2 / ratio:.2f}x |", flush=True)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
