"""The learned wind walk (``wind.learn_intensity``) against the set one, online, without a calibration.

    python scripts/bench_learned_walk.py                                   # seed 41, three scenarios
    python scripts/bench_learned_walk.py --seed 42 --scenarios steps
    python scripts/bench_learned_walk.py --calibrated --scenarios tunnel-sine paper-validation

Simulates each scenario (160 s paper-validation, tunnel-sine, steps at their default lengths),
estimates it online with the default walk and with the walk learned from the flight, and prints
the horizontal RMSE (m/s), the per-axis 2σ coverage, the horizontal NEES and the learned density.
``--calibrated``: calibrated as ``factorwind demo`` does (a 180 s ``paper-training`` flight, seed 7).
"""

from __future__ import annotations

import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=41, help="simulator seed (default 41)")
    ap.add_argument("--scenarios", nargs="+", default=["paper-validation", "tunnel-sine", "steps"],
                    help="simulator scenarios (default paper-validation tunnel-sine steps)")
    ap.add_argument("--calibrated", action="store_true",
                    help="calibrate on a 180 s paper-training flight (seed 7), as factorwind demo does")
    args = ap.parse_args()

    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import metrics
    from factorwind.sim import simulate

    cal = None
    if args.calibrated:
        from factorwind.calibration import calibrate

        cal, _ = calibrate([simulate("paper-training", seed=7, duration=180.0).flight()])

    print(f"{'scenario':<18}{'walk':<7}{'horiz':>7}  {'2σ cover N/E/D':>16} {'NEES h':>7}  learned")
    for scenario in args.scenarios:
        flight = simulate(scenario, seed=args.seed).flight()
        base = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
        if cal is not None:
            base = base.with_settings(cal.config_changes())
        for learn in (False, True):
            s = estimate(flight, method="online", config=base.with_settings({"wind.learn_intensity": learn}),
                         calibration=cal)
            m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5.0)
            cov = "/".join(f"{c:.2f}" for c in m["coverage_2sigma"])
            lw = s.summary.learned_walk
            print(f"{scenario:<18}{'learn' if learn else 'set':<7}{m['rmse_horizontal']:>7.3f}  {cov:>16} "
                  f"{m['nees_horizontal']:>7.2f}  {lw.describe() if lw else ''}", flush=True)


if __name__ == "__main__":
    main()
