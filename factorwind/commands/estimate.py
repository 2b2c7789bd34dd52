"""``factorwind estimate``: wind with covariance from a flight log."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from factorwind.errors import FactorwindError, VehicleError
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
    p.add_argument("--vehicle", help="vehicle file or bundled vehicle name, in place of the flight's attachment "
                                        "(default: the attachment)")
    p.add_argument("--calibration", help="calibration file from 'factorwind calibrate' (coefficients and noise floors)")
    p.add_argument("--method", default="online",
                   help="online, fixed-lag or smooth, or a baseline (drag-linear, drag-rbf, "
                        "power-nls, combined, combined-rbf, px4-ekf), or several separated by "
                        "commas (default: online)")
    p.add_argument("--sources", default=None,
                   help="power, drag or power,drag (default: drag, plus power where the /esc current is measured "
                        "and plausible for the vehicle); the run prints what it used")
    p.add_argument("--force-source", choices=["esc", "collective_thrust", "external_wrench"], default=None,
                   help="where the drag's external force comes from: mass x /imu - thrust with the thrust from /esc "
                        "rotor speeds or /collective_thrust, or /external_wrench (default: /external_wrench when "
                        "present, else the thrust from /esc, else /collective_thrust)")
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
                        "repeatable, by group.name: numbers, true/false, none, or comma-separated numbers for a "
                        "tuple; e.g. --set calibration.power_gain_sigma=0.2 for a figure of merit nobody measured "
                        "(every setting with its unit and range: docs/estimator.md)")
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
        changes["solver.lag"] = args.lag
    if args.drag_model is not None:
        changes["drag.model"] = args.drag_model
    if args.wind_walk is not None:
        parts = args.wind_walk.split(",")
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if len(values) not in (1, 2) or len(parts) != len(values):
            raise FactorwindError(f"--wind-walk: expected QH or QH,QV in m/s per sqrt(s), got {args.wind_walk!r}")
        changes["wind.q_horizontal"] = values[0]
        if len(values) == 2:
            changes["wind.q_vertical"] = values[1]
    if args.no_huber:
        changes["power.huber_k"] = None
        changes["wind.huber_k"] = None
    if args.self_calibration is not None:
        from factorwind.estimation.config import SELF_CALIBRATION

        value = args.self_calibration.strip()
        states = () if value == "none" else tuple(s.strip() for s in value.split(",") if s.strip())
        bad = [s for s in states if s not in SELF_CALIBRATION]
        if bad:
            raise FactorwindError(f"--self-calibration: expected some of {', '.join(SELF_CALIBRATION)} or none, "
                                  f"got {', '.join(bad)}")
        changes["calibration.states"] = states
    for item in args.settings:
        name, value = parse_setting(item)
        changes[name] = value
    return EstimatorConfig().with_settings(changes)


# settings with their own option (or none that a number can give)
_OWN_OPTION = {"sources": "--sources", "calibration.states": "--self-calibration", "drag.model": "--drag-model",
               "noise": "(the flight's sensor_noise metadata)"}


def _setting_field(name: str):
    """The dataclass field of a dotted setting name, or None."""
    from dataclasses import fields

    from factorwind.estimation.config import GROUPS, EstimatorConfig

    group, dot, field_name = name.partition(".")
    owner = GROUPS.get(group) if dot else EstimatorConfig
    if owner is None:
        return None
    return next((f for f in fields(owner) if f.name == (field_name if dot else name) and "check" in f.metadata),
                None)


def parse_setting(item: str):
    """``NAME=VALUE`` → (dotted name, value) typed like the setting's default; one-line errors."""
    from factorwind.estimation.config import FORMER_NAMES

    name, sep, text = item.partition("=")
    name, text = name.strip(), text.strip()
    if name in FORMER_NAMES:
        raise FactorwindError(f"--set {name}: the settings are grouped now; use --set {FORMER_NAMES[name]}=...")
    f = _setting_field(name) if sep else None
    if f is None:
        raise FactorwindError(f"--set {item!r}: expected NAME=VALUE with NAME a setting such as power.esc_cutoff or "
                              "calibration.power_gain_sigma (the table in docs/estimator.md)")
    if name in _OWN_OPTION:
        raise FactorwindError(f"--set {name}: use {_OWN_OPTION[name]}")
    default = f.default
    optional = f.metadata["check"].optional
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
    if args.vehicle:  # replaces the attachment (an invalid one is then a warning)
        flight.use_vehicle(resolve_vehicle(args.vehicle))
    vehicle = flight.vehicle
    if vehicle is None:
        raise FactorwindError(f"{args.flight}: no vehicle.toml attachment; pass --vehicle FILE")
    return flight, vehicle


_POWER_BASELINES = ("power-nls", "combined", "combined-rbf")


def require_vehicle(vehicle, calibration, config, methods, sources_given=True) -> None:
    """One error naming every vehicle field the chosen methods and sources need and the file lacks."""
    from factorwind.estimation import METHODS

    uses = set()
    if any(m in METHODS for m in methods):
        uses.update(s for s in config.sources if s == "power")
        if "drag" in config.sources and config.drag.model == "linear":
            uses.add("drag")
    if any(m in _POWER_BASELINES for m in methods):
        uses.add("power")
    try:
        (calibration.apply(vehicle) if calibration is not None else vehicle).require(sorted(uses))
    except VehicleError as exc:
        if "power" in uses and not sources_given and vehicle.missing(("power",)):
            raise VehicleError(f"{exc}; power is a default source here: pass --sources drag to leave it out") from None
        raise


def run(args):
    from factorwind.progress import StepBar

    # from the first second: imports and reading take a while before the estimator's own bar
    try:
        size = os.path.getsize(args.flight) / 1e6
    except OSError:
        size = 0.0
    bar = StepBar({"start": 3.0, "read the flight": 0.5 + size / 5}, not args.quiet and sys.stderr.isatty(),
                  log=lambda line: print(line, file=sys.stderr), name="estimate")
    bar.step("start")
    try:
        return _run(args, bar)
    finally:
        bar.close()


def _baselines(methods) -> tuple[str, ...]:
    """The baseline names, imported only when a method is not the graph's (the baselines pull in scipy)."""
    from factorwind.estimation import METHODS

    if methods and all(m in METHODS for m in methods):
        return ()
    from factorwind.baselines.flight import BASELINES

    return tuple(BASELINES)


def _run(args, bar):
    from factorwind.estimation import METHODS
    from factorwind.estimation.summary import report_lines

    methods = [m.strip() for m in args.method.split(",") if m.strip()]
    baseline_names = list(_baselines(methods))
    bad = [m for m in methods if m not in list(METHODS) + baseline_names]
    if bad or not methods:
        raise FactorwindError(
            f"--method: expected some of {list(METHODS) + baseline_names}, got {args.method!r}")
    for option, path in (("-o", args.output), ("--csv", args.csv)):
        if path and Path(path).resolve() == Path(args.flight).resolve():
            raise FactorwindError(f"{path} ({option}): the output would overwrite the input flight")
    with OutputSet() as outs:  # checked now, before the estimation; renamed together at the end
        mcap = outs.add(args.output, "-o")
        csv = outs.add(args.csv, "--csv") if args.csv else None
        write = _stream_online_and_write if methods == ["online"] and _streamable(args) else _estimate_and_write
        series = write(args, methods, mcap, csv, bar)
    if not args.quiet:
        for s in series:
            for line in report_lines(s.summary):
                print(line, file=sys.stderr)
        print(f"wrote {args.output}" + (f" and {args.csv}" if args.csv else ""), file=sys.stderr)
    return 0


def _estimate_and_write(args, methods, mcap, csv, bar) -> list:
    """Run every method and write the estimates to the temporaries ``mcap`` and ``csv`` (or None)."""
    from factorwind.estimation import METHODS, estimate
    from factorwind.estimation.output import write_csv, write_estimates
    from factorwind.flightlog import TOPICS
    from factorwind.sources import check_samples_used, parse_sources, select_sources

    sources_given = args.sources is not None
    bar.step("read the flight")
    flight, vehicle = load(args, ("/pose",))
    flight, choice = select_sources(flight, vehicle, sources=parse_sources(args.sources),
                                    force_source=args.force_source, where=args.flight)
    args.sources = ",".join(choice.sources)
    calibration, config = _calibration_and_config(args, flight, vehicle, methods, sources_given)
    baselines = [m for m in methods if m not in METHODS]
    if baselines:
        from factorwind.baselines.flight import TOPIC_PREFIX, check_baseline
    for m in baselines:
        check_baseline(flight, m, vehicle=vehicle, calibration=calibration)
    unwritable = [TOPIC_PREFIX + m for m in baselines if TOPIC_PREFIX + m not in TOPICS]
    if unwritable:
        raise FactorwindError(f"--method {','.join(baselines)}: flight-log format v1 has no topic "
                              f"{', '.join(unwritable)} to write the baseline to")
    if not args.quiet:  # after every option is checked, so that a bad option stays a one-line error
        for line in choice.lines():
            bar.say(line)  # above the bar, or to stderr without one
    progress = not args.quiet and sys.stderr.isatty()
    bar.close()  # the estimator's bar takes over
    series = [
        _run_baseline(flight, m, vehicle, calibration) if m not in METHODS
        else estimate(flight, method=m, config=config, vehicle=vehicle, calibration=calibration,
                      progress=progress)
        for m in methods]
    for s in series:
        if s.method in METHODS:  # an estimate that used none of a source it was asked for is not a result
            check_samples_used(s, choice, flight, args.flight)
    write_estimates(mcap, series, flight, config)
    if csv is not None:
        write_csv(csv, series)
    return series


def _run_baseline(flight, method, vehicle, calibration):
    from factorwind.baselines.flight import run_baseline

    return run_baseline(flight, method, vehicle=vehicle, calibration=calibration)


# the flight's series a source choice looks at only for being there (select_sources)
_PRESENCE = {"imu": "/imu", "external_wrench": "/external_wrench", "collective_thrust": "/collective_thrust"}
_STREAM_SECONDS = 10.0  # s per read window; the estimator's blocks of intervals are 60 s (chunked.py)


def _calibration_and_config(args, flight, vehicle, methods, sources_given):
    """The calibration file (or None) and the estimator settings of this run, checked against the vehicle."""
    calibration = None
    if args.calibration:
        from factorwind.calibration import load_calibration

        calibration = load_calibration(args.calibration)
    config = config_from_args(args, flight, calibration)
    require_vehicle(vehicle, calibration, config, methods, sources_given)
    return calibration, config


def _streamable(args) -> bool:
    """Whether the windowed online path does all that this run asks: it has no whole-flight passes (the
    learned wind walk, the refit when estimated drag parameters are out of bounds).  The consistency tests
    judge there too; a flight whose verdict asks for re-solves (a fault, a contact) is then solved whole."""
    states = (args.self_calibration or "").split(",")
    whole_flight = [f"wind.learn_intensity={v}" for v in ("true", "1", "yes")]
    settings = [item.replace(" ", "").lower() for item in args.settings]
    passes = any(item in whole_flight for item in settings)
    return "drag" not in [s.strip() for s in states] and not passes


def _probe(path, present: set[str]):
    """(Flight with the metadata, vehicle and /esc whole, the range (deg) of /pose's heading or None) in one
    read of the file: the source check judges /esc over the flight, the force-bias gate the heading's range."""
    from types import SimpleNamespace

    from factorwind.estimation.chunked import heading_range_chunks
    from factorwind.estimation.sample_window import SampleWindow
    from factorwind.flightlog import Flight, iter_chunks, read_flight
    from factorwind.flightlog.reader import topic_gaps

    topics = tuple(t for t in ("/pose", "/esc") if t in present)
    if "/pose" not in topics:  # the estimate's read names what is missing
        return read_flight(path, required=(), topics=topics), None
    esc = SampleWindow()
    first: list[Flight] = []  # the first window: the flight's metadata, vehicle and t0

    def kept(chunks):
        for chunk in chunks:
            if not first:
                first.append(chunk)
            esc.add(SimpleNamespace(esc=chunk.esc))
            yield chunk

    spread = heading_range_chunks(kept(iter_chunks(path, seconds=60.0, required=(), topics=topics)))
    base = first[0]
    probe = Flight(path=base.path, t0_ns=base.t0_ns, metadata=base.metadata, vehicle_toml=base.vehicle_toml)
    probe.esc = esc.series.get("esc")  # type: ignore[assignment]
    if probe.esc is not None:
        probe.gaps["/esc"] = topic_gaps(path, "/esc", probe.esc.t)
    return probe, spread


def _stream_online_and_write(args, methods, mcap, csv, bar) -> list:
    """``--method online`` alone: the flight read in windows (memory bounded by a window, not the flight).

    The source choice reads /esc whole (rotor speed and current: its plausibility is judged over the
    flight); the estimate equals the whole-flight online run's (factorwind.estimation.chunked)."""
    from types import SimpleNamespace

    import numpy as np

    from factorwind.estimation.chunked import estimate_online_file
    from factorwind.estimation.output import write_csv, write_estimates
    from factorwind.flightlog import read_flight
    from factorwind.flightlog.reader import topic_summary
    from factorwind.sources import check_samples_used, parse_sources, select_sources
    from factorwind.vehicle import resolve_vehicle

    sources_given = args.sources is not None
    bar.step("read the flight")
    present = {t for t, (n, _) in topic_summary(args.flight).items() if n}
    probe, heading_range = _probe(args.flight, present)
    if args.vehicle:  # replaces the attachment (an invalid one is then a warning)
        probe.use_vehicle(resolve_vehicle(args.vehicle))
    vehicle = probe.vehicle
    if vehicle is None:
        raise FactorwindError(f"{args.flight}: no vehicle.toml attachment; pass --vehicle FILE")
    for name, topic in _PRESENCE.items():
        if topic in present:
            setattr(probe, name, SimpleNamespace(t=np.zeros(0)))  # there; read later, in windows
    used, choice = select_sources(probe, vehicle, sources=parse_sources(args.sources),
                                  force_source=args.force_source, where=args.flight)
    args.sources = ",".join(choice.sources)
    calibration, config = _calibration_and_config(args, probe, vehicle, methods, sources_given)
    if not args.quiet:
        for line in choice.lines():
            bar.say(line)
    bar.close()
    topics = ("/pose",) + tuple(t for name, t in (("esc", "/esc"), *_PRESENCE.items())
                                if getattr(used, name, None) is not None)
    probe.esc = used.esc = None  # the source check's copy of /esc is not needed any more
    progress = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        progress = tqdm(desc="estimate (online)", unit=" states", leave=False, dynamic_ncols=True)
    try:
        series = estimate_online_file(args.flight, vehicle, config, calibration, seconds=_STREAM_SECONDS,
                                      topics=topics, progress=progress, heading_range=heading_range)
    finally:
        if progress is not None:
            progress.close()
    try:
        check_samples_used(series, choice, used, args.flight)
    except (FactorwindError, AttributeError):  # why, from the whole flight (an error path: memory matters less)
        whole, _ = select_sources(read_flight(args.flight, required=("/pose",)), vehicle,
                                  sources=choice.sources, force_source=args.force_source, where=args.flight)
        check_samples_used(series, choice, whole, args.flight)
        raise
    write_estimates(mcap, [series], probe, config)
    if csv is not None:
        write_csv(csv, [series])
    return [series]
