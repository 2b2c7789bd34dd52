"""The factor graph against the paper's baselines on simulated flights, as a markdown table.

    python scripts/compare_methods.py --train-seed 7 --val-seeds 2,3,4
    python scripts/compare_methods.py --train-seed 7 --val-seeds 2 --train-duration 120 \\
        --val-duration 40 --extra none --out /tmp/quick.md          # a quick run

Simulates the 18-minute paper-training flight (``--train-duration``, default 1080 s) and
calibrates on it (``factorwind.calibration.calibrate`` with its true wind), simulates
paper-validation flights with the other seeds (and, with ``--extra``, the gusts and
hover-no-yaw scenarios with the first validation seed), and runs every method with that
calibration: the factor graph (online, fixed-lag, smooth) with power + drag, drag only and power
only, and every baseline of ``factorwind.baselines.flight``.  Per method and flight: RMSE N/E/D,
horizontal RMSE, NEES and 2σ coverage per axis where the method gives a covariance, and the
real-time factor.  Prints the tables and writes them, with the command, into ``--out``
between its ``BEGIN`` / ``END`` markers (the text around them is kept).
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from factorwind.baselines.flight import BASELINES, run_baseline
from factorwind.calibration import calibrate
from factorwind.estimation import METHODS, EstimatorConfig, SensorNoise, estimate
from factorwind.evaluation import metrics
from factorwind.sim import SCENARIOS, simulate

GRAPH_SOURCES = (("power", "drag"), ("drag",), ("power",))
EXTRA_SCENARIOS = ("gusts", "hover-no-yaw")


@dataclass
class Row:
    """One method on one flight: the metrics (m/s), what it estimates, its real-time factor."""

    label: str
    graph: bool
    horizontal_only: bool
    metrics: dict
    real_time_factor: float

    @property
    def vertical(self) -> float | None:
        return None if self.horizontal_only else self.metrics["rmse"][2]

    @property
    def horizontal(self) -> float:
        return self.metrics["rmse_horizontal"]


def graph_label(method: str, sources: tuple[str, ...]) -> str:
    return f"graph {method} ({' + '.join(sources)})"


def run_methods(flight, calibration, skip: float, log=print) -> list[Row]:
    """Every method on ``flight`` (with ``/wind/truth``), scored against the truth."""
    truth = flight.wind_truth
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    rows = []
    for sources in GRAPH_SOURCES:
        config = EstimatorConfig(sources=sources, noise=noise).with_settings(calibration.config_changes())
        for method in METHODS:
            s = estimate(flight, method=method, config=config, calibration=calibration)
            m = metrics(s.t, s.wind, s.covariance, truth.t, truth.wind, skip=skip)
            rows.append(Row(graph_label(method, sources), True, False, m, s.summary.real_time_factor))
            log(f"  {rows[-1].label}: {_brief(rows[-1])}")
    for method in BASELINES:
        s = run_baseline(flight, method, calibration=calibration)
        horizontal_only = s.summary.horizontal_only
        wind = s.wind.copy()
        if horizontal_only:
            wind[:, 2] = 0.0  # not estimated: scored on N, E only (metrics needs finite rows)
        m = metrics(s.t, wind, s.covariance, truth.t, truth.wind, skip=skip)
        rows.append(Row(method, False, horizontal_only, m, s.summary.real_time_factor))
        log(f"  {method}: {_brief(rows[-1])}")
    return rows


def _brief(row: Row) -> str:
    vertical = "—" if row.vertical is None else f"{row.vertical:.3f}"
    return f"horizontal {row.horizontal:.3f} m/s, vertical {vertical} m/s"


def mean_rows(per_flight: list[list[Row]]) -> list[Row]:
    """Per method, the mean of each metric over flights (RMSE, NEES, coverage, speed)."""
    out = []
    for rows in zip(*per_flight, strict=True):
        first = rows[0]
        m = {
            "rmse": np.mean([r.metrics["rmse"] for r in rows], axis=0).tolist(),
            "rmse_horizontal": float(np.mean([r.horizontal for r in rows])),
        }
        for key in ("nees", "nees_horizontal", "coverage_2sigma"):
            if all(key in r.metrics for r in rows):
                m[key] = np.mean([r.metrics[key] for r in rows], axis=0).tolist()
        rtf = float(np.mean([r.real_time_factor for r in rows]))
        out.append(Row(first.label, first.graph, first.horizontal_only, m, rtf))
    return out


HEAD = (
    "| method | RMSE N | RMSE E | RMSE D | horiz. RMSE | NEES | 2σ coverage N/E/D | "
    "real-time factor |\n|---|---|---|---|---|---|---|---|"
)


def table(rows: list[Row]) -> str:
    """Markdown table; a dash where the method gives no vertical or no covariance."""
    lines = [HEAD]
    for r in rows:
        m = r.metrics
        rmse = [f"{x:.3f}" for x in m["rmse"]]
        cover = m.get("coverage_2sigma")
        if r.horizontal_only:
            rmse[2] = "—"
            nees = f"{m['nees_horizontal']:.2f} (N/E)" if "nees_horizontal" in m else "—"
            cover_s = "/".join(f"{c:.2f}" for c in cover[:2]) + "/—" if cover else "—"
        else:
            nees = f"{m['nees']:.2f}" if "nees" in m else "—"
            cover_s = "/".join(f"{c:.2f}" for c in cover) if cover else "—"
        name = f"**{r.label}**" if r.graph and r.label.endswith("(power + drag)") else r.label
        lines.append(
            f"| {name} | {' | '.join(rmse)} | {r.horizontal:.3f} | {nees} | {cover_s} | {r.real_time_factor:.0f} |"
        )
    return "\n".join(lines)


def shortfalls(rows: list[Row]) -> list[str]:
    """Per full factor graph (power + drag): the baselines whose RMSE it does not beat."""
    out = []
    baselines = [r for r in rows if not r.graph]
    for g in (r for r in rows if r.graph and r.label.endswith("(power + drag)")):
        worse = []
        for axis in ("horizontal", "vertical"):
            mine = getattr(g, axis)
            beaten = [
                f"{b.label} {getattr(b, axis):.3f}"
                for b in baselines
                if getattr(b, axis) is not None and mine >= getattr(b, axis)
            ]
            if beaten:
                worse.append(f"{axis} {mine:.3f} m/s against {', '.join(beaten)}")
        if worse:
            out.append(f"{g.label}: " + "; ".join(worse))
    return out


METHOD_NOTES = """\
How each row is made:

* **graph online / fixed-lag / smooth**: `factorwind.estimation.estimate` with the calibration
  (`config_changes()` noise floors, `apply()` coefficients), the sensor noise of the flight's
  metadata and the sources named; everything else at its defaults (5 Hz wind states, 2 s lag,
  force-bias and power-gain self-calibration).
* **baselines**: `factorwind.baselines.flight.run_baseline` with the same calibration, 1 s
  windows every 0.2 s.  `drag-linear` and `px4-ekf` estimate the horizontal only: their RMSE D
  is a dash and their NEES and coverage are over N and E.  Only `px4-ekf` (and the graph) has a
  covariance; the other baselines have none, hence the dashes.
* The windowed baselines (all but `px4-ekf`) are centred windows: each estimate uses 0.5 s of
  data after its time, so they compare with the graph's fixed-lag and smooth rows; the graph's
  online rows and `px4-ekf` are causal (the online estimate is stamped at the time its state
  stands for and exists 0.21 s later: half a 0.2 s interval and the ESC filter's delay).
* Scores: `factorwind.evaluation.metrics` against `/wind/truth`, leaving out the first
  {skip:g} s; windows a baseline could not solve are left out of its score.
"""


def source_version() -> str:
    """The git commit of the code that ran, and whether factorwind/ or factors/ had local edits."""
    root = Path(__file__).resolve().parents[1]

    def git(*cmd):
        return subprocess.run(["git", "-C", str(root), *cmd], capture_output=True, text=True)

    head = git("rev-parse", "--short", "HEAD")
    if head.returncode != 0:
        return "not a git checkout"
    dirty = git("status", "--porcelain", "--", "factorwind", "factors").stdout.strip()
    edits = ", with uncommitted changes in factorwind/ or factors/" if dirty else ""
    return f"commit {head.stdout.strip()}{edits}"


BEGIN = "<!-- made by scripts/compare_methods.py: begin -->"
END = "<!-- made by scripts/compare_methods.py: end -->"


def document(command, args, cal_line, sections, notes) -> str:
    """The generated part: the command, how the rows are made, the tables, the shortfalls."""
    parts = [
        "The numbers below are this command's output:",
        "",
        f"    {command}",
        "",
        f"Code: {source_version()}.  {cal_line}",
        "",
        METHOD_NOTES.format(skip=args.skip),
    ]
    for title, rows in sections:
        parts += [f"### {title}", "", table(rows), ""]
    parts += ["### Where the factor graph does not beat a baseline", ""]
    parts += (
        [f"* {n}" for n in notes]
        if notes
        else [
            "Nowhere: the factor graph with power + drag (online, fixed-lag and smooth) has a "
            "lower horizontal and a lower vertical RMSE than every baseline on every flight above."
        ]
    )
    return "\n".join(parts) + "\n"


def write_document(path: Path, generated: str) -> None:
    """Put ``generated`` between the BEGIN / END markers of ``path``, keeping the text around
    them; a file without the markers (or no file) gets a title and the generated part."""
    block = f"{BEGIN}\n{generated}{END}\n"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1].lstrip("\n")
    else:
        text = "# The factor graph against the paper's baselines\n\n" + block
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train-seed", type=int, required=True, help="paper-training seed")
    ap.add_argument("--val-seeds", required=True, help="paper-validation seeds, comma-separated")
    ap.add_argument(
        "--train-duration",
        type=float,
        default=SCENARIOS["paper-training"].duration,
        help="training flight length, s (default 1080: 18 min)",
    )
    ap.add_argument(
        "--val-duration",
        type=float,
        default=SCENARIOS["paper-validation"].duration,
        help="validation flight length, s (default 160)",
    )
    ap.add_argument(
        "--extra",
        default=",".join(EXTRA_SCENARIOS),
        help="other scenarios flown with the first validation seed, comma-separated, "
        "or 'none' (default gusts,hover-no-yaw)",
    )
    ap.add_argument(
        "--extra-duration",
        type=float,
        default=120.0,
        help="length of the other scenarios' flights, s (default 120)",
    )
    ap.add_argument("--skip", type=float, default=5.0, help="seconds not scored at the start (5)")
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("docs/paper-comparison.md"),
        help="markdown file to write (default docs/paper-comparison.md)",
    )
    args = ap.parse_args(argv)
    val_seeds = [int(s) for s in args.val_seeds.split(",") if s.strip()]
    if args.train_seed in val_seeds:
        ap.error("--val-seeds must not contain the training seed")
    extra = [] if args.extra == "none" else [s.strip() for s in args.extra.split(",") if s.strip()]
    unknown = [s for s in extra if s not in SCENARIOS]
    if unknown:
        ap.error(f"--extra: unknown scenarios {unknown} (known: {', '.join(SCENARIOS)})")
    given = sys.argv[1:] if argv is None else argv
    command = "python scripts/compare_methods.py " + shlex.join(given)

    def log(message):
        print(message, file=sys.stderr, flush=True)

    tic = time.perf_counter()
    training = simulate("paper-training", seed=args.train_seed, duration=args.train_duration)
    calibration, _ = calibrate([training.flight()])
    cal_line = (
        f"Calibration: `calibrate` on paper-training seed {args.train_seed}, "
        f"{args.train_duration:g} s, with its true wind."
    )
    log(f"{cal_line} ({time.perf_counter() - tic:.0f} s)")

    flights = [
        (
            f"paper-validation, seed {s}, {args.val_duration:g} s",
            "paper-validation",
            s,
            args.val_duration,
        )
        for s in val_seeds
    ]
    flights += [
        (
            f"{name}, seed {val_seeds[0]}, {args.extra_duration:g} s",
            name,
            val_seeds[0],
            args.extra_duration,
        )
        for name in extra
    ]
    sections, validation, notes = [], [], []
    for title, scenario, seed, duration in flights:
        log(f"{title}:")
        flight = simulate(scenario, seed=seed, duration=duration).flight()
        rows = run_methods(flight, calibration, args.skip, log)
        sections.append((title, rows))
        notes += [f"{title}: {n}" for n in shortfalls(rows)]
        if scenario == "paper-validation":
            validation.append(rows)
    if len(validation) > 1:
        seeds = ", ".join(map(str, val_seeds))
        mean = mean_rows(validation)
        sections.insert(0, (f"Mean over the paper-validation seeds {seeds}", mean))
        notes = [f"mean over seeds {seeds}: {n}" for n in shortfalls(mean)] + notes
    text = document(command, args, cal_line, sections, notes)
    print(text)
    write_document(args.out, text)
    log(f"wrote {args.out} ({time.perf_counter() - tic:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
