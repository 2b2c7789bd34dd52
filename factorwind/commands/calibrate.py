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
    "coaxial pairs), with the residual sigma the estimator should use. Prints a fit report naming "
    "what the data could not determine; writes a calibration file for 'estimate --calibration'."
)


def add_arguments(p):
    p.add_argument("flights", nargs="+", help="flight logs (MCAP, flight-log format v1)")
    p.add_argument("-o", "--output", required=True, help="calibration file to write (TOML)")
    p.add_argument("--vehicle", help="vehicle file or bundled name (default: the first flight's attachment)")
    p.add_argument("--still-air", action="store_true", help="the air was still: wind = 0, airspeed = -ground velocity")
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
            cal, report = _fit(args, bar)
        finally:
            bar.close()
        cal.write(toml)
    if not args.quiet:
        print(report.format())
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _fit(args, bar):
    from factorwind.calibration import calibrate
    from factorwind.flightlog import read_flight
    from factorwind.vehicle import resolve_vehicle

    required = ("/imu", "/pose") if args.still_air else ("/imu", "/pose", "/wind/truth")
    flights = []
    for k, f in enumerate(args.flights):
        bar.step(_reading(k, args.flights))
        flights.append(read_flight(f, required=required))
    vehicle = resolve_vehicle(args.vehicle) if args.vehicle else None
    bar.step("fit")
    return calibrate(flights, vehicle, still_air=args.still_air, rbf_centres=args.rbf_centres,
                     fit_thrust=args.fit_thrust)
