"""``factorwind calibrate``: identify drag, thrust and power models from flights."""

from __future__ import annotations

import os
import sys

NAME = "calibrate"
HELP = "fit drag, thrust and power coefficients from flights with known wind (or still air)"
DESCRIPTION = (
    "Identify from flights with /wind/truth (or --still-air: wind zero) the full linear drag matrix "
    "D_l with quadratic airframe drag and force bias, PX4's BCOEF/MCOEF, the RBF inverse drag model, "
    "the thrust coefficient scale from hover, and per rotor the figure of merit (and P0 + beta P_m for "
    "coaxial pairs), with the residual sigma the estimator should use. The force is the one 'estimate' "
    "uses (/external_wrench when present, else mass x /imu - thrust; --force-source chooses). Prints a fit "
    "report naming what the data could not determine, what is unphysical and what the file then holds; "
    "writes a calibration file for 'estimate --calibration'."
)


def add_arguments(p):
    p.add_argument("flights", nargs="+", help="flight logs (MCAP, flight-log format v1)")
    p.add_argument("-o", "--output", required=True, help="calibration file to write (TOML)")
    p.add_argument("--vehicle", help="vehicle file or bundled name, in place of every flight's attachment "
                                        "(default: the first flight's attachment)")
    p.add_argument("--still-air", action="store_true", help="the air was still: wind = 0, airspeed = -ground velocity")
    p.add_argument("--sources", default=None,
                   help="drag (drag only: no motor model or figure of merit needed or fitted) or power,drag "
                        "(default: power,drag where the /esc current is measured and plausible, else drag)")
    p.add_argument("--force-source", choices=["esc", "collective_thrust", "external_wrench"], default=None,
                   help="where the external force comes from, as in 'estimate' (default: /external_wrench when "
                        "present, else mass x /imu - thrust from /esc, else from /collective_thrust)")
    p.add_argument("--fit-thrust", action="store_true",
                   help="apply the thrust-coefficient scale found from hover (it also absorbs any vertical "
                        "accelerometer bias of the training flight; see the report)")
    p.add_argument("--rbf-centres", type=int, default=64, help="centres of the RBF inverse drag model (default 64)")
    p.add_argument("--quiet", action="store_true", help="no fit report")


def _megabytes(path) -> float:
    try:
        return os.path.getsize(path) / 1e6
    except OSError:
        return 0.0


def _reading(k: int, flights: list[str]) -> str:
    """The step reading flight ``k`` (its number too, so that a flight given twice is two steps)."""
    return f"read {k + 1}/{len(flights)} {os.path.basename(flights[k])}"


def run(args):
    from factorwind.outputs import OutputSet
    from factorwind.progress import StepBar

    with OutputSet() as outs:  # checked before the fit, renamed into place after it
        toml = outs.add(args.output, "-o")
        # rough seconds per step: imports, then reading and fitting grow with the logs' size
        size = sum(_megabytes(f) for f in args.flights)
        steps = {"start": 3.0, **{_reading(k, args.flights): 0.3 + _megabytes(f) / 5 for k, f in
                                  enumerate(args.flights)}, "fit": 2.0 + size / 5}
        bar = StepBar(steps, not args.quiet and sys.stderr.isatty(), name="calibrate")
        try:
            bar.step("start")
            cal, report, lines = _fit(args, bar)
        finally:
            bar.close()
        cal.write(toml)
    if not args.quiet:
        for line in lines:
            print(line, file=sys.stderr)
        print(report.format())
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _fit(args, bar):
    from factorwind.calibration import calibrate
    from factorwind.errors import CalibrationError
    from factorwind.flightlog import read_flight
    from factorwind.sources import SourceError, parse_sources, select_sources
    from factorwind.vehicle import resolve_vehicle

    sources = parse_sources(args.sources)
    if sources is not None and "drag" not in sources:
        raise SourceError("--sources: calibrate always fits the drag: expected drag or power,drag, "
                          f"got {args.sources!r}")
    required = ("/pose",) if args.still_air else ("/pose", "/wind/truth")
    flights = []
    for k, f in enumerate(args.flights):
        bar.step(_reading(k, args.flights))
        flights.append(read_flight(f, required=required))
    vehicle = resolve_vehicle(args.vehicle) if args.vehicle else None
    for flight in flights if vehicle is not None else ():  # replaces every attachment (invalid ones: a warning)
        flight.use_vehicle(vehicle)
    vehicle = vehicle or flights[0].vehicle
    if vehicle is None:
        raise CalibrationError(f"{args.flights[0]}: no vehicle.toml attachment; pass --vehicle FILE")
    chosen, lines = [], []
    for name, flight in zip(args.flights, flights, strict=True):
        used, choice = select_sources(flight, vehicle, sources=sources, force_source=args.force_source, where=name)
        chosen.append((used, choice))
        lines += ([f"{name}:"] if len(flights) > 1 else []) + choice.lines()
    # every flight must feed the power fit for it to run: one without usable current makes it drag-only
    fit_sources = ("power", "drag") if all("power" in c.sources for _, c in chosen) else ("drag",)
    if fit_sources == ("drag",) and any("power" in c.sources for _, c in chosen):
        lines.append("  note: power model not fitted: not every flight has a usable /esc current")
    bar.step("fit")
    cal, report = calibrate([u for u, _ in chosen], vehicle, still_air=args.still_air, rbf_centres=args.rbf_centres,
                            fit_thrust=args.fit_thrust, sources=fit_sources)
    return cal, report, lines
