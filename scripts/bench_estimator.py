"""Accuracy, consistency and speed of every estimator method on simulated flights.

    python scripts/bench_estimator.py [--quick] [--train-seed 7] [--val-seeds 2,3,4]

Simulates a paper-training flight and calibrates on it, then simulates
paper-validation flights with other seeds (never used for tuning) and runs
each method with the calibration.  Prints, per method and sources: RMSE per
axis, horizontal RMSE, NEES, 2σ coverage per axis, real-time factor, median
and p99 update time, and the peak resident memory of the process that ran it.
Then: the offline smoother on the 18-minute paper-training flight, and online
memory against flight length.  Each measurement runs in its own process so
that its peak memory is its own.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = [  # (label, method, sources)
    ("graph online", "online", ("power", "drag")),
    ("graph fixed-lag", "fixed-lag", ("power", "drag")),
    ("graph smooth", "smooth", ("power", "drag")),
    ("graph online, drag only", "online", ("drag",)),
    ("graph smooth, drag only", "smooth", ("drag",)),
    ("graph online, power only", "online", ("power",)),
    ("graph smooth, power only", "smooth", ("power",)),
    ("graph streaming (OnlineEstimator, 0.1 s chunks)", "stream", ("power", "drag")),
]


def _peak_rss_mb():
    """This process's peak resident memory (VmHWM, MB); ru_maxrss would include the parent's (it survives exec)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _run_case(path, cal_path, method, sources, queue):
    from factorwind.calibration import load_calibration
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import metrics
    from factorwind.flightlog import read_flight

    flight = read_flight(path, required=("/imu", "/pose", "/esc", "/wind/truth"))
    cal = load_calibration(cal_path) if cal_path else None
    cfg = EstimatorConfig(sources=sources, noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
    cfg = cfg.with_settings(cal.config_changes() if cal else {})
    base = _peak_rss_mb()
    if method == "stream":
        queue.put(_run_stream(flight, cfg, cal, base))
        return
    tic = time.perf_counter()
    s = estimate(flight, method=method, config=cfg, calibration=cal)
    wall = time.perf_counter() - tic
    m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5.0)
    up = s.update_seconds
    queue.put(dict(m, rtf=s.summary.real_time_factor, wall=wall, flight_seconds=s.summary.flight_seconds,
                   median_ms=float(np.median(up) * 1e3) if up is not None else None,
                   p99_ms=float(np.percentile(up, 99) * 1e3) if up is not None else None,
                   rss_mb=_peak_rss_mb(), base_mb=base))


def _run_stream(flight, cfg, cal, base):
    """Feed the flight to OnlineEstimator in 0.1 s chunks, as a live bus would; time every update() call."""
    from factorwind.estimation import OnlineEstimator
    from factorwind.evaluation import metrics

    est = OnlineEstimator(flight.vehicle, cfg, calibration=cal)
    imu, esc, pose = flight.imu, flight.esc, flight.pose
    out, times = [], []
    edges = np.arange(pose.t[0], pose.t[-1] + 0.1, 0.1)
    cuts = {name: np.searchsorted(s.t, edges) for name, s in (("imu", imu), ("esc", esc), ("pose", pose))}
    tic = time.perf_counter()
    for i in range(len(edges) - 1):
        a, b = cuts["imu"][i], cuts["imu"][i + 1]
        if b > a:
            est.add_imu(imu.t[a:b], imu.accel[a:b], imu.gyro[a:b])
        a, b = cuts["esc"][i], cuts["esc"][i + 1]
        if b > a:
            est.add_esc(esc.t[a:b], esc.rotor_speed[a:b], esc.current[a:b])
        a, b = cuts["pose"][i], cuts["pose"][i + 1]
        if b > a:
            av = None if pose.angular_velocity is None else pose.angular_velocity[a:b]
            est.add_pose(pose.t[a:b], pose.position[a:b], pose.velocity[a:b], pose.orientation[a:b], av)
        t_up = time.perf_counter()
        new = est.update()
        if new:
            times.append((time.perf_counter() - t_up) / len(new))
        out += new
    wall = time.perf_counter() - tic
    t = np.array([e.t for e in out])
    m = metrics(t, np.array([e.wind for e in out]), np.array([e.covariance for e in out]),
                flight.wind_truth.t, flight.wind_truth.wind, skip=5.0)
    span = float(pose.t[-1] - pose.t[0])
    return dict(m, rtf=span / wall, wall=wall, flight_seconds=span, median_ms=float(np.median(times) * 1e3),
                p99_ms=float(np.percentile(times, 99) * 1e3), rss_mb=_peak_rss_mb(), base_mb=base)


def run_case(path, cal_path, method, sources):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_run_case, args=(str(path), cal_path and str(cal_path), method, sources, q))
    p.start()
    out = q.get()
    p.join()
    return out


def _row(label, r):
    cov = r.get("coverage_2sigma")
    cov_s = "/".join(f"{c:.2f}" for c in cov) if cov else "-"
    nees = f"{r['nees']:.2f}" if "nees" in r else "-"
    med = f"{r['median_ms']:.2f}" if r.get("median_ms") is not None else "-"
    p99 = f"{r['p99_ms']:.2f}" if r.get("p99_ms") is not None else "-"
    rmse = "/".join(f"{x:.3f}" for x in r["rmse"])
    return (f"| {label} | {rmse} | {r['rmse_horizontal']:.3f} | {nees} | {cov_s} | {r['rtf']:.0f} | {med} | "
            f"{p99} | {r['rss_mb']:.0f} |")


HEAD = ("| method | RMSE N/E/D [m/s] | horiz. RMSE | NEES | 2σ coverage N/E/D | real-time factor | "
        "update median [ms] | update p99 [ms] | peak RSS [MB] |\n|---|---|---|---|---|---|---|---|---|")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short flights (a smoke run, not the reference table)")
    ap.add_argument("--train-seed", type=int, default=7)
    ap.add_argument("--train-duration", type=float, default=600.0)
    ap.add_argument("--val-seeds", default="2,3,4")
    ap.add_argument("--val-duration", type=float, default=160.0)
    ap.add_argument("--long-duration", type=float, default=1080.0, help="the long flight for the smoother")
    args = ap.parse_args()
    if args.quick:
        args.train_duration, args.val_duration, args.long_duration = 120.0, 40.0, 120.0
        args.val_seeds = args.val_seeds.split(",")[0]

    from factorwind.calibration import calibrate
    from factorwind.flightlog import read_flight
    from factorwind.sim import simulate

    tmp = Path(tempfile.mkdtemp(prefix="fw-bench-"))
    train = tmp / "train.mcap"
    simulate("paper-training", seed=args.train_seed, duration=args.train_duration).write(train)
    cal, _ = calibrate([read_flight(train, required=("/imu", "/pose", "/esc", "/wind/truth"))])
    cal_path = tmp / "cal.toml"
    cal.write(cal_path)
    print(f"calibrated on paper-training seed {args.train_seed}, {args.train_duration:.0f} s\n")

    for seed in [int(s) for s in args.val_seeds.split(",")]:
        val = tmp / f"val{seed}.mcap"
        simulate("paper-validation", seed=seed, duration=args.val_duration).write(val)
        print(f"### paper-validation, seed {seed}, {args.val_duration:.0f} s, with the calibration\n")
        print(HEAD)
        for label, method, sources in CASES:
            print(_row(label, run_case(val, cal_path, method, sources)), flush=True)
        print()

    hover = tmp / "hover.mcap"
    simulate("hover-no-yaw", seed=5, duration=min(args.val_duration, 60.0)).write(hover)
    print("### hover-no-yaw (seed 5): power only cannot see the horizontal direction\n")
    print(HEAD)
    for label, method, sources in (("graph smooth, power only", "smooth", ("power",)),
                                   ("graph smooth, power + drag", "smooth", ("power", "drag"))):
        r = run_case(hover, cal_path, method, sources)
        print(_row(label, r) + f" median σ N/E/D {'/'.join(f'{x:.2f}' for x in r['sigma_median'])}")
    print()

    long = tmp / "long.mcap"
    simulate("paper-training", seed=args.train_seed + 100, duration=args.long_duration).write(long)
    print(f"### paper-training, seed {args.train_seed + 100}, {args.long_duration:.0f} s: cost of long flights\n")
    print(HEAD)
    for label, method in (("graph smooth", "smooth"), ("graph online", "online")):
        r = run_case(long, cal_path, method, ("power", "drag"))
        print(_row(label, r) + f" wall {r['wall']:.1f} s")
    print()
    print("### online memory against flight length\n\n| flight [s] | peak RSS [MB] | peak RSS after loading the "
          "flight [MB] | real-time factor |\n|---|---|---|---|")
    for dur in sorted({min(60.0, args.long_duration), args.long_duration / 2, args.long_duration}):
        f = tmp / f"len{int(dur)}.mcap"
        simulate("paper-training", seed=21, duration=dur).write(f)
        r = run_case(f, cal_path, "online", ("power", "drag"))
        print(f"| {dur:.0f} | {r['rss_mb']:.0f} | {r['base_mb']:.0f} | {r['rtf']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
