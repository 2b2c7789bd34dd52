"""``factorwind estimate``: wind with covariance from a flight log."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from factorwind.errors import FactorwindError
from factorwind.outputs import OutputSet

NAME = "estimate"
HELP = "estimate the wind (with covariance) from a flight log"
DESCRIPTION = (
    "Fuse rotor power (momentum theory) and drag (external force) in a GTSAM factor graph. "
    "Writes /wind/estimate (online) and/or /wind/smoothed (fixed-lag, smooth) to OUT.mcap in "
    "flight-log format v1 (NED, m/s; covariance (m/s)^2). Every estimate is stamped with the time its "
    "wind state stands for (the middle of its 0.2 s interval); online, it exists a constant latency later "
    "(half an interval plus the ESC filter's delay, printed in the summary). For samples arriving live, "
    "use factorwind.estimation.OnlineEstimator from Python."
)


def add_arguments(p):
    p.add_argument("flight", help="flight log (MCAP, flight-log format v1)")
    p.add_argument("-o", "--output", required=True, help="output MCAP with the estimate topics")
    p.add_argument("--vehicle", help="vehicle file or bundled vehicle name (default: the flight's attachment)")
    p.add_argument("--calibration", help="calibration file from 'factorwind calibrate' (coefficients and noise floors)")
    p.add_argument("--method", default="online",
                   help="online, fixed-lag or smooth, or a baseline (drag-linear, drag-rbf, "
                        "power-nls, combined, combined-rbf, px4-ekf), or several separated by "
                        "commas (default: online)")
    p.add_argument("--sources", default=None,
                   help="power, drag or power,drag (default: both when the flight has ESC current, else drag)")
    p.add_argument("--state-rate", type=float, default=None, help="wind states per second (default 5 Hz)")
    p.add_argument("--lag", type=float, default=None, help="fixed-lag window in s (default 2)")
    p.add_argument("--drag-model", choices=["linear", "px4", "rbf"], default=None,
                   help="drag model: linear (+ quadratic airframe drag when the vehicle or calibration has it), "
                        "px4 (EKF2 ballistic + momentum) or rbf (needs --calibration); default linear")
    p.add_argument("--self-calibration", default=None,
                   help="states estimated with the wind, comma-separated: force_bias, drag (linear-drag scale "
                        "and quadratic coefficients per body axis), power_gain (figure of merit per rotor), or "
                        "none (default force_bias); see docs/estimator.md, 'Self-calibration'")
    p.add_argument("--wind-walk", default=None, metavar="QH[,QV]",
                   help="random-walk density of the wind, m/s per sqrt(s), horizontal[,vertical] (default 0.2,0.4): "
                        "raise it for strong turbulence or fast flight, where the wind changes faster")
    p.add_argument("--no-huber", action="store_true",
                   help="plain least squares: Gaussian power, drag and wind-process factors (no Huber loss; "
                        "the process keeps its density, so steps are followed more slowly)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                   help="any other estimator setting (factorwind.estimation.EstimatorConfig, docs/estimator.md), "
                        "repeatable: numbers, true/false, none, or comma-separated numbers for a tuple; e.g. "
                        "--set power_gain_sigma=0.2 for a figure of merit nobody measured")
    p.add_argument("--csv", help="also write the estimates as CSV")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def config_from_args(args, flight, calibration=None):
    from factorwind.estimation import EstimatorConfig, SensorNoise

    changes = dict(calibration.config_changes()) if calibration is not None else {}
    changes |= {"sources": tuple(s.strip() for s in args.sources.split(",") if s.strip()),
                "noise": SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))}
    if args.state_rate is not None:
        changes["state_rate"] = args.state_rate
    if args.lag is not None:
        changes["lag"] = args.lag
    if args.drag_model is not None:
        changes["drag_model"] = args.drag_model
    if args.wind_walk is not None:
        parts = args.wind_walk.split(",")
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if len(values) not in (1, 2) or len(parts) != len(values):
            raise FactorwindError(f"--wind-walk: expected QH or QH,QV in m/s per sqrt(s), got {args.wind_walk!r}")
        changes["q_horizontal"] = values[0]
        if len(values) == 2:
            changes["q_vertical"] = values[1]
    if args.no_huber:
        changes["huber_k"] = None
        changes["process_huber_k"] = None
    if args.self_calibration is not None:
        value = args.self_calibration.strip()
        changes["self_calibration"] = () if value == "none" else tuple(
            s.strip() for s in value.split(",") if s.strip())
    for item in args.settings:
        name, value = parse_setting(item)
        changes[name] = value
    return EstimatorConfig(**changes)


# settings with their own option (or none that a number can give)
_OWN_OPTION = {"sources": "--sources", "self_calibration": "--self-calibration", "drag_model": "--drag-model",
               "noise": "(the flight's sensor_noise metadata)"}


def parse_setting(item: str):
    """``NAME=VALUE`` → (name, value) typed like EstimatorConfig's default for NAME; one-line errors."""
    from dataclasses import MISSING, fields

    from factorwind.estimation import EstimatorConfig

    name, sep, text = item.partition("=")
    name, text = name.strip(), text.strip()
    known = {f.name: f for f in fields(EstimatorConfig)}
    if not sep or name not in known:
        raise FactorwindError(f"--set {item!r}: expected NAME=VALUE with NAME one of the EstimatorConfig settings "
                              f"(e.g. power_gain_sigma, esc_cutoff; docs/estimator.md)")
    if name in _OWN_OPTION:
        raise FactorwindError(f"--set {name}: use {_OWN_OPTION[name]}")
    f = known[name]
    default = f.default if f.default is not MISSING else f.default_factory()
    optional = "None" in str(f.type)
    try:
        if optional and text.lower() == "none":
            return name, None
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return name, text.lower() in ("true", "1", "yes")
        if isinstance(default, tuple):
            value = tuple(float(x) for x in text.split(","))
            if len(value) != len(default):
                raise ValueError
            return name, value
        if isinstance(default, int):
            return name, int(text)
        return name, float(text)
    except ValueError:
        kind = ("true or false" if isinstance(default, bool) else
                f"{len(default)} comma-separated numbers" if isinstance(default, tuple) else
                "an integer" if isinstance(default, int) else "a number")
        raise FactorwindError(f"--set {name}: expected {kind}{' or none' if optional else ''}, got {text!r}") from None


def load(args, required):
    from factorwind.flightlog import read_flight
    from factorwind.vehicle import resolve_vehicle

    flight = read_flight(args.flight, required=required)
    vehicle = resolve_vehicle(args.vehicle) if args.vehicle else flight.vehicle
    if vehicle is None:
        raise FactorwindError(f"{args.flight}: no vehicle.toml attachment; pass --vehicle FILE")
    return flight, vehicle


def summary_lines(series) -> list[str]:
    s = series.summary
    lines = [f"{series.method}: {s['states']} wind states over {s['flight_seconds']:.1f} s, "
             f"compute {s['prepare_seconds'] + s['solve_seconds']:.2f} s "
             f"(real-time factor {s['real_time_factor']:.0f}x)"]
    if "latency_seconds" in s:
        lines.append(f"  stamps: the time each state stands for; an estimate exists {s['latency_seconds']:.2f} s "
                     "after its stamp (plus compute)")
    if "power_samples" in s:
        lines.append(f"  power: {s['power_used']} rotor samples used, {s['power_vortex_ring']} in the vortex ring "
                     f"state and {s['power_windmill']} windmilling (excluded), {s['power_invalid']} invalid")
    if "drag_samples" in s:
        lines.append(f"  drag: {s['drag_samples']} IMU samples in {s['drag_intervals']} intervals")
    if s.get("calibration"):
        lines.append("  self-calibration, last epoch (? = not determined by the data: σ above half its prior σ):")
    for name, c in s.get("calibration", {}).items():
        values = ", ".join(("pinned" if p == 0 else f"{v:.3g}±{e:.2g}" + ("" if d else "?")) for v, e, d, p in
                           zip(c["value"], c["sigma"], c["determined"], c["prior_sigma"], strict=True))
        lines.append(f"    {name}: {values}  ({c['unit']})")
    if "gain_pass" in s:
        cutoff = s["gain_pass"]["esc_cutoff"]
        lines.append(f"    (power gains from a whole-flight pass at an ESC low-pass of {cutoff:g} Hz, "
                     "held there in the final smoothing)")
    for note in s.get("notes", []):
        lines.append(f"  note: {note}")
    if s.get("factor_failures"):
        lines.append(f"  warning: {s['factor_failures']} factor evaluations failed and were zeroed")
    return lines


def run(args):
    from factorwind.progress import StepBar

    # from the first second: imports and reading take a while before the estimator's own bar
    try:
        size = os.path.getsize(args.flight) / 1e6
    except OSError:
        size = 0.0
    bar = StepBar({"start": 3.0, "read the flight": 0.5 + size / 5}, not args.quiet and sys.stderr.isatty(),
                  name="estimate")
    bar.step("start")
    try:
        return _run(args, bar)
    finally:
        bar.close()


def _run(args, bar):
    from factorwind.baselines.flight import BASELINES
    from factorwind.estimation import METHODS

    methods = [m.strip() for m in args.method.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS + BASELINES]
    if bad or not methods:
        raise FactorwindError(
            f"--method: expected some of {list(METHODS + BASELINES)}, got {args.method!r}")
    for option, path in (("-o", args.output), ("--csv", args.csv)):
        if path and Path(path).resolve() == Path(args.flight).resolve():
            raise FactorwindError(f"{path} ({option}): the output would overwrite the input flight")
    with OutputSet() as outs:  # checked now, before the estimation; renamed together at the end
        mcap = outs.add(args.output, "-o")
        csv = outs.add(args.csv, "--csv") if args.csv else None
        series = _estimate_and_write(args, methods, mcap, csv, bar)
    if not args.quiet:
        for s in series:
            for line in summary_lines(s):
                print(line, file=sys.stderr)
        print(f"wrote {args.output}" + (f" and {args.csv}" if args.csv else ""), file=sys.stderr)
    return 0


def _estimate_and_write(args, methods, mcap, csv, bar) -> list:
    """Run every method and write the estimates to the temporaries ``mcap`` and ``csv`` (or None)."""
    from factorwind.baselines.flight import BASELINES, TOPIC_PREFIX, check_baseline, run_baseline
    from factorwind.estimation import estimate
    from factorwind.estimation.output import write_csv, write_estimates
    from factorwind.flightlog import TOPICS

    if args.sources is None:
        from factorwind.flightlog import topic_summary

        has_esc = "/esc" in topic_summary(args.flight)
        args.sources = "power,drag" if has_esc else "drag"
        if not has_esc and not args.quiet:
            print(f"{args.flight}: no /esc topic: power-based estimation unavailable, drag only", file=sys.stderr)
    sources = [s.strip() for s in args.sources.split(",")]
    required = ["/pose"] + (["/esc"] if "power" in sources else []) + (["/imu"] if "drag" in sources else [])
    bar.step("read the flight")
    flight, vehicle = load(args, tuple(dict.fromkeys(required)))
    calibration = None
    if args.calibration:
        from factorwind.calibration import load_calibration

        calibration = load_calibration(args.calibration)
    config = config_from_args(args, flight, calibration)
    baselines = [m for m in methods if m in BASELINES]
    for m in baselines:
        check_baseline(flight, m, vehicle=vehicle, calibration=calibration)
    unwritable = [TOPIC_PREFIX + m for m in baselines if TOPIC_PREFIX + m not in TOPICS]
    if unwritable:
        raise FactorwindError(f"--method {','.join(baselines)}: flight-log format v1 has no topic "
                              f"{', '.join(unwritable)} to write the baseline to")
    progress = not args.quiet and sys.stderr.isatty()
    bar.close()  # the estimator's bar takes over
    series = [
        run_baseline(flight, m, vehicle=vehicle, calibration=calibration) if m in BASELINES
        else estimate(flight, method=m, config=config, vehicle=vehicle, calibration=calibration,
                      progress=progress)
        for m in methods]
    write_estimates(mcap, series, flight, config)
    if csv is not None:
        write_csv(csv, series)
    return series
