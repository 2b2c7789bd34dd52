"""Self-calibration without wind truth against calibration with it (issue 6), on a mismatched hexacopter.

    python scripts/bench_self_calibration.py                  # seeds 21 22 23, 300 s flights
    python scripts/bench_self_calibration.py --seeds 21 --duration 120
    python scripts/bench_self_calibration.py --ideal          # no other mismatch (Mismatch.none())
    python scripts/bench_self_calibration.py --ideal --seeds 21-28 --workers 2

The simulated vehicle has 20 % more linear drag and a figure of merit of 0.7
where its file says 0.6, plus the simulator's default mismatch (airframe
quadratic drag, 3 % figure-of-merit drift), or with ``--ideal`` nothing else
(``Mismatch.none()``: only the coefficients differ, as in issue 6's text and
its first criterion's test).  Each seed flies the ``calibration-legs``
scenario; every row estimates that flight with ``method="smooth"``:

* ``true vehicle``: the simulated vehicle's own file (no quadratic drag in it);
* ``calibrated (truth)``: ``calibrate`` on a separate 300 s ``paper-training``
  flight of the same vehicle with its wind truth (seed 41), then the file + calibration;
* ``file``: the nominal file, nothing calibrated;
* ``self-cal drag``: the file, drag scale and quadratic drag estimated in the graph
  (horizontal wind from drag, power vertical only: the default split);
* ``self-cal joint``: also the per-rotor power gains (figure of merit), prior σ 0.2,
  power informing the horizontal too, solved jointly with everything at an ESC low-pass of 1 Hz;
* ``self-cal 2-pass``: the same states, the estimator's default for offline gains: the gains
  from a whole-flight pass at 1 Hz (``gain_pass_cutoff``), then held there while the wind and
  the rest are smoothed again at the default 2 Hz.

Both gain rows let the calibration states walk as the simulated coefficients do: as the figure
of merit drifts (the estimator's default walks) with the default mismatch, nearly constant
with ``--ideal``.  Prints per row horizontal and vertical RMSE (m/s), 2σ coverage N/E/D, the
estimated horizontal drag scales and mean power gain with σ (truth: 1.2 and 0.6 / 0.7 = 0.857),
each RMSE relative to ``calibrated (truth)``, and at the end per row the RMSE pooled over the
seeds relative to the pooled reference, with the worst seed's ratio.
"""

from __future__ import annotations

import argparse
import multiprocessing
import re
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from bench_estimator_seeds import seed_list  # scripts/ is on the path when run as a script

from factorwind.calibration import calibrate
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.evaluation import metrics
from factorwind.flightlog import read_flight
from factorwind.sim import Mismatch, simulate
from factorwind.vehicle import bundled_vehicle_path, vehicle_from_toml

# drag self-calibration keeps the default split (horizontal from drag): with an unknown figure of
# merit the power factors' horizontal information is biased and drags the drag scale along
SELF_CAL = {"drag.sigma_rel": 0.03}
# unknown gains: a wide prior, and power informs the horizontal too (the drag scale is free)
GAINS = {"calibration.power_gain_sigma": 0.2, "power.horizontal": True}
# the joint solve wants a narrow ESC low-pass for its free gains: their bias grows with the bandwidth the
# rotor-speed noise passes (true vehicle, ideal, 150 s legs: common gain -0.8 / -1.2 / -1.7 % at 1 / 2 / 4 Hz)
JOINT = {"calibration.hold_power_gains": False, "power.esc_cutoff": 1.0}
# the calibration states walk as the simulated coefficients do: the estimator's defaults (a 3 %, 60 s figure-of-
# merit drift per rotor: 6e-3/√s each, 2.5e-3/√s for their mean) with the default mismatch; with --ideal the
# coefficients are constant over the flight, and the walks are what keeps the chains well conditioned
DRIFT_WALKS = {"calibration.power_gain_walk": 6e-3, "calibration.power_gain_common_walk": 2.5e-3}
CONSTANT_WALKS = {"calibration.power_gain_walk": 2e-4, "calibration.power_gain_common_walk": 3e-5,
                  "calibration.drag_scale_walk": 1e-4, "calibration.drag_quadratic_walk": 1e-5}
ROWS = ("true vehicle", "calibrated (truth)", "file", "self-cal drag", "self-cal joint", "self-cal 2-pass")


def hexa(drag_scale: float, fm: float):
    text = bundled_vehicle_path("tomic2016-hexa").read_text()
    text = re.sub(r"figure_of_merit = [0-9.]+", f"figure_of_merit = {fm}", text)
    text = text.replace("linear = [-1.5e-4, -1.5e-4, -0.5e-4]",
                        f"linear = [{-1.5e-4 * drag_scale}, {-1.5e-4 * drag_scale}, {-0.5e-4 * drag_scale}]")
    return vehicle_from_toml(text, f"hexa drag x{drag_scale} FM {fm}")


def run_seed(seed: int, duration: float, ideal: bool, cal) -> list[tuple]:
    """Every row's (name, horizontal, vertical, coverage text, drag text, gain text) on one seed's flight."""
    mismatch = Mismatch.none() if ideal else None
    walks = CONSTANT_WALKS if ideal else DRIFT_WALKS
    truth, file = hexa(1.2, 0.7), hexa(1.0, 0.6)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"legs{seed}.mcap"
        simulate("calibration-legs", vehicle=truth, seed=seed, duration=duration, mismatch=mismatch).write(path)
        flight = read_flight(path)
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    gains = SELF_CAL | GAINS | walks | {"calibration.states": ("force_bias", "drag", "power_gain")}
    rows = {
        "true vehicle": dict(vehicle=truth, cfg={}),
        "calibrated (truth)": dict(vehicle=file, calibration=cal, cfg=cal.config_changes()),
        "file": dict(vehicle=file, cfg={}),
        "self-cal drag": dict(vehicle=file, cfg=SELF_CAL | {"calibration.states": ("force_bias", "drag")}),
        "self-cal joint": dict(vehicle=file, cfg=gains | JOINT),
        "self-cal 2-pass": dict(vehicle=file, cfg=gains),
    }
    for name, kw in rows.items():
        cfg = EstimatorConfig(noise=noise).with_settings(kw.pop("cfg"))
        s = estimate(flight, method="smooth", config=cfg, **kw)
        m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
        h, v = float(np.hypot(*m["rmse"][:2])), float(m["rmse"][2])
        c = s.summary.calibration
        drag = c.get("drag_scale")
        drag_s = ", ".join(f"{drag.value[i]:.3f}±{drag.sigma[i]:.3f}" for i in (0, 1)) if drag else "-"
        gain = c.get("power_gain")
        gain_s = f"{np.mean(gain.value):.4f} (σ {np.mean(gain.sigma):.3f})" if gain else "-"
        cov = "/".join(f"{x:.2f}" for x in m["coverage_2sigma"])
        out.append((name, h, v, cov, drag_s, gain_s))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=seed_list, default="21,22,23", help="comma-separated seeds or ranges (21-28)")
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--ideal", action="store_true", help="no model mismatch beyond the coefficients")
    ap.add_argument("--workers", type=int, default=1, help="seeds run in parallel (spawned processes)")
    args = ap.parse_args()
    seeds = args.seeds
    if args.workers < 1:
        raise SystemExit(f"--workers: expected a positive integer, got {args.workers}")
    truth, file = hexa(1.2, 0.7), hexa(1.0, 0.6)
    with tempfile.TemporaryDirectory() as tmp:
        train = Path(tmp) / "train.mcap"
        simulate("paper-training", vehicle=truth, seed=41, duration=300.0,
                 mismatch=Mismatch.none() if args.ideal else None).write(train)
        cal, _ = calibrate([read_flight(train)], vehicle=file)
    print(f"{'seed':>4} {'row':20} {'horiz':>6} {'vert':>6} {'2σ N/E/D':>15} {'drag scale x, y':>22} "
          f"{'mean gain (σ per rotor)':>23} {'horiz/ref':>9} {'vert/ref':>8}", flush=True)
    jobs = [(seed, args.duration, args.ideal, cal) for seed in seeds]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = pool.map(run_seed, *zip(*jobs, strict=True))
            results = list(_print_each(seeds, results))
    else:
        results = list(_print_each(seeds, (run_seed(*job) for job in jobs)))
    print(f"\npooled over seeds {','.join(map(str, seeds))} (RMSE of the per-seed RMSEs): row, "
          "horizontal / vertical RMSE, ratio to calibrated (truth), worst seed's ratio")
    table = {name: np.array([[r[1], r[2]] for res in results for r in res if r[0] == name]) for name in ROWS}
    ref = np.sqrt(np.mean(table["calibrated (truth)"] ** 2, axis=0))
    for name in ROWS:
        pooled = np.sqrt(np.mean(table[name] ** 2, axis=0))
        worst = np.max(table[name] / table["calibrated (truth)"], axis=0)
        print(f"  {name:20} {pooled[0]:6.3f} {pooled[1]:6.3f}   {pooled[0] / ref[0]:5.2f} {pooled[1] / ref[1]:5.2f}"
              f"   worst {worst[0]:5.2f} {worst[1]:5.2f}")


def _print_each(seeds, results):
    for seed, rows in zip(seeds, results, strict=True):
        ref = next(r for r in rows if r[0] == "calibrated (truth)")
        for name, h, v, cov, drag_s, gain_s in rows:
            rel = f"{h / ref[1]:9.2f} {v / ref[2]:8.2f}" if name not in ("true vehicle",) else f"{'':9} {'':8}"
            print(f"{seed:4d} {name:20} {h:6.3f} {v:6.3f} {cov:>15} {drag_s:>22} {gain_s:>23} {rel}", flush=True)
        yield rows


if __name__ == "__main__":
    main()
