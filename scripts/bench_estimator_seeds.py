"""Issue 4's accuracy targets over many validation seeds, with and without the figure-of-merit drift.

    python scripts/bench_estimator_seeds.py                       # seeds 2-22, the simulator's defaults
    python scripts/bench_estimator_seeds.py --fm-drift 0          # the same flights with a constant FM
    python scripts/bench_estimator_seeds.py --seeds 2-4 --workers 1

Calibrates on a 600 s ``paper-training`` flight (seed 7), then estimates
160 s ``paper-validation`` flights (power + drag, default settings) online
and smoothed.  Prints per seed the horizontal and vertical RMSE (m/s) and the
2σ coverage per axis, and at the end how many seeds meet each target of
issue 4 and the coverage pooled over all seeds.  ``--fm-drift`` sets the
simulator's figure-of-merit drift (default 0.03: σ per rotor, 60 s
correlation) for the training and the validation flights; every other
mismatch (quadratic airframe drag, IMU biases) stays.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
from pathlib import Path

import numpy as np

TARGET_H, TARGET_V, COVER = 0.25, 0.15, (0.90, 0.98)


def seed_list(text: str) -> list[int]:
    """argparse type for --seeds: '2-22', '2,3,4' or a mix; shared with bench_self_calibration.py."""
    out = []
    try:
        for part in text.split(","):
            a, _, b = part.partition("-")
            out += list(range(int(a), int(b or a) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 2-22 or 2,3,4, got {text!r}") from None
    if not out:
        raise argparse.ArgumentTypeError(f"expected at least one seed, got {text!r}")
    return out


def _run(job):
    seed, cal_path, fm_drift, settings = job
    from factorwind.calibration import load_calibration
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import metrics
    from factorwind.sim import Mismatch, simulate

    flight = simulate("paper-validation", seed=seed, mismatch=Mismatch(fm_drift=fm_drift)).flight()
    cal = load_calibration(cal_path)
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))).with_settings(
        cal.config_changes()).with_settings(settings)
    out = {"seed": seed}
    for method in ("online", "smooth"):
        s = estimate(flight, method=method, config=cfg, calibration=cal)
        m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5.0)
        inside = m["coverage_2sigma"]
        out[method] = dict(h=m["rmse_horizontal"], v=m["rmse"][2], cov=[float(c) for c in inside],
                           nees_h=m["nees_horizontal"], nees=m["nees"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seed_list, default="2-22",
                    help="validation seeds, e.g. 2-22 or 2,3,4 (default 2-22)")
    ap.add_argument("--fm-drift", type=float, default=0.03, help="simulator's figure-of-merit drift σ (default 0.03)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--train-seeds", type=seed_list, default="7",
                    help="paper-training seeds calibrated on, 600 s each (default 7; two or more also give the "
                         "calibration file's per-flight force-bias and vertical-force σ)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                    help="an estimator setting by dotted name, a number (repeatable), e.g. wind.learn_window=10")
    args = ap.parse_args()
    settings = {}
    for item in args.settings:
        name, eq, value = item.partition("=")
        try:
            settings[name] = float(value) if eq else None
        except ValueError:
            settings[name] = None
        if settings[name] is None:
            ap.error(f"--set: expected NAME=NUMBER, got {item!r}")
    if not args.fm_drift >= 0:
        ap.error(f"--fm-drift: expected a number >= 0, got {args.fm_drift}")

    from factorwind.calibration import calibrate
    from factorwind.sim import Mismatch, simulate

    tmp = Path(tempfile.mkdtemp(prefix="fw-seeds-"))
    sims = [simulate("paper-training", seed=s, duration=600.0, mismatch=Mismatch(fm_drift=args.fm_drift))
            for s in args.train_seeds]
    sim = sims[0]
    cal, _ = calibrate([s.flight() for s in sims])
    # what every validation flight inherits: the calibration flight's own drift sample and the fit's error
    nominal, flown = sim.vehicle.figure_of_merit, sim.figure_of_merit.mean(axis=0)
    off = 100 * np.mean(cal.figure_of_merit / nominal - 1)
    cal_note = (f"calibration's figure of merit, mean over rotors: {off:+.2f} % "
                f"from nominal (the training flight's own mean {100 * np.mean(flown / nominal - 1):+.2f} %, the fit "
                f"{100 * np.mean(cal.figure_of_merit / flown - 1):+.2f} % from that)")
    cal_path = tmp / "cal.toml"
    cal.write(cal_path)
    seeds = args.seeds
    jobs = [(s, str(cal_path), args.fm_drift, settings) for s in seeds]
    with mp.get_context("spawn").Pool(max(1, args.workers)) as pool:
        rows = sorted(pool.map(_run, jobs), key=lambda r: r["seed"])

    print(f"paper-validation, 160 s, figure-of-merit drift {args.fm_drift:g}; calibration: paper-training seed(s) "
          f"{','.join(map(str, args.train_seeds))}, 600 s each"
          + "".join(f"; {k} = {v:g}" for k, v in settings.items()))
    spread = ("" if cal.force_bias_sigma is None else f"; the file's per-flight σ: force bias "
              f"{cal.force_bias_sigma:.4g} m/s², vertical force {cal.thrust_sigma_rel:.4g} of the weight")
    print(cal_note + spread + "\n")
    print("| seed | online horiz. | online vert. | online 2σ N/E/D | online NEES h | smooth horiz. | smooth vert. | "
          "smooth 2σ N/E/D | smooth NEES h |\n|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        o, s = r["online"], r["smooth"]
        print(f"| {r['seed']} | {o['h']:.3f} | {o['v']:.3f} | {'/'.join(f'{c:.2f}' for c in o['cov'])} | "
              f"{o['nees_h']:.2f} | {s['h']:.3f} | {s['v']:.3f} | {'/'.join(f'{c:.2f}' for c in s['cov'])} | "
              f"{s['nees_h']:.2f} |")
    n = len(rows)

    def count(pred):
        return f"{sum(bool(pred(r)) for r in rows)}/{n}"

    def covered(c, axes):
        return all(COVER[0] <= c[i] <= COVER[1] for i in axes)

    print(f"\nseeds meeting each target of issue 4 (of {n}):\n")
    print(f"* online horizontal RMSE <= {TARGET_H}: {count(lambda r: r['online']['h'] <= TARGET_H)}")
    print(f"* online vertical RMSE <= {TARGET_V}: {count(lambda r: r['online']['v'] <= TARGET_V)}")
    print(f"* smoothed better than online, horizontal: {count(lambda r: r['smooth']['h'] < r['online']['h'])}; "
          f"vertical: {count(lambda r: r['smooth']['v'] < r['online']['v'])}")
    for method in ("online", "smooth"):
        print(f"* {method} 2σ coverage in [{COVER[0]}, {COVER[1]}]: horizontal (N and E) "
              f"{count(lambda r, m=method: covered(r[m]['cov'], (0, 1)))}, "
              f"vertical {count(lambda r, m=method: covered(r[m]['cov'], (2,)))}")
    for method in ("online", "smooth"):
        pooled = np.mean([r[method]["cov"] for r in rows], axis=0)
        rms_h = np.sqrt(np.mean([r[method]["h"] ** 2 for r in rows]))
        rms_v = np.sqrt(np.mean([r[method]["v"] ** 2 for r in rows]))
        print(f"* {method}: RMSE over all seeds horizontal {rms_h:.3f}, vertical {rms_v:.3f}; "
              f"2σ coverage pooled N/E/D {'/'.join(f'{c:.2f}' for c in pooled)}; NEES pooled horizontal "
              f"{np.mean([r[method]['nees_h'] for r in rows]):.2f} (2 ideal), 3-D "
              f"{np.mean([r[method]['nees'] for r in rows]):.2f} (3 ideal)")


if __name__ == "__main__":
    main()
