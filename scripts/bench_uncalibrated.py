"""Issue 15's uncalibrated target: `paper-validation` with the nominal vehicle file and no calibration.

    python scripts/bench_uncalibrated.py --seeds 30-39            # the judged seeds
    python scripts/bench_uncalibrated.py --seeds 2,3 --workers 1  # a quick look

Simulates 160 s ``paper-validation`` flights (the simulator's default mismatch: quadratic
airframe drag, figure-of-merit drift, IMU biases), estimates each online and smoothed with the
default settings and no calibration file (so the vehicle file's model uncertainty is considered),
and prints per seed the horizontal RMSE (m/s), the per-axis 2σ coverage, the horizontal and 3-D
NEES, the median σ per axis, and at the end how many seeds reach coverage >= 0.90 on every axis.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_estimator_seeds import seed_list  # noqa: E402

TARGET = 0.90


def _run(seed: int) -> dict:
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import metrics
    from factorwind.sim import simulate

    flight = simulate("paper-validation", seed=seed).flight()
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
    out: dict = {"seed": seed}
    for method in ("online", "smooth"):
        s = estimate(flight, method=method, config=cfg)
        m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5.0)
        out[method] = dict(h=m["rmse_horizontal"], v=m["rmse"][2], cov=m["coverage_2sigma"],
                           nees_h=m["nees_horizontal"], nees=m["nees"], sig=m["sigma_median"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seed_list, default="30-39", help="validation seeds (default 30-39)")
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    args = ap.parse_args()
    if args.workers < 1:
        ap.error(f"--workers: expected an integer >= 1, got {args.workers}")
    if args.workers == 1:
        rows = [_run(s) for s in args.seeds]
    else:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            rows = pool.map(_run, args.seeds)
    print(f"{'seed':>4} {'method':<7} {'horiz':>6} {'vert':>6}  {'2σ cover N/E/D':>16} {'NEES h':>7} {'3-D':>6}  "
          f"{'median σ N/E/D':>16}")
    for r in rows:
        for method in ("online", "smooth"):
            m = r[method]
            cov = "/".join(f"{c:.2f}" for c in m["cov"])
            sig = "/".join(f"{x:.2f}" for x in m["sig"])
            print(f"{r['seed']:>4} {method:<7} {m['h']:>6.3f} {m['v']:>6.3f}  {cov:>16} {m['nees_h']:>7.2f} "
                  f"{m['nees']:>6.2f}  {sig:>16}")
    for method in ("online", "smooth"):
        ok = sum(min(r[method]["cov"]) >= TARGET for r in rows)
        worst = min(min(r[method]["cov"]) for r in rows)
        print(f"{method}: {ok} of {len(rows)} seeds with 2σ coverage >= {TARGET} on every axis (worst {worst:.2f})")


if __name__ == "__main__":
    main()
