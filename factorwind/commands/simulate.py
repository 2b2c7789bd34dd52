"""``factorwind simulate``: a synthetic flight log from a named scenario."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

from factorwind.commands.options import add_encoding
from factorwind.errors import FactorwindError
from factorwind.outputs import OutputSet

NAME = "simulate"
HELP = "simulate a flight (the paper's wind-tunnel flights, gusts, a survey) into a flight log"
DESCRIPTION = (
    "Fly a named, seeded scenario with the 6-DoF simulator (momentum-theory rotors, ESC and "
    "motor model, drag, position/yaw controller, wind fields, noisy sensors) and write /imu, "
    "/pose, /esc and /wind/truth to FLIGHT.mcap (flight-log format v1) with the vehicle file "
    "attached. Same seed, same file. `factorwind simulate --list` shows the scenarios."
)


def add_arguments(p):
    p.add_argument("scenario", nargs="?", metavar="SCENARIO", help="scenario name (see --list)")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.add_argument(
        "--vehicle",
        metavar="FILE",
        help="vehicle file or bundled vehicle name (default: the scenario's)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    p.add_argument(
        "--duration", type=float, metavar="S", help="flight length in s (default: the scenario's)"
    )
    p.add_argument(
        "--mismatch",
        action="append",
        default=[],
        metavar="KNOB=VALUE",
        help="set one model-mismatch knob of the scenario (repeatable), e.g. rotor_drag=1.5e-4, "
        "translational_lift=0.01, inflow_thrust=1, linear_drag_scale=0 (docs/simulator.md)",
    )
    p.add_argument(
        "--no-faults", action="store_true", help="fly the scenario without its faults (contacts, ESC faults)"
    )
    p.add_argument("-o", "--output", metavar="FLIGHT.mcap", help="output flight log")
    add_encoding(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")


def _listing() -> str:
    from factorwind.sim import SCENARIOS

    rows = [(s.name, s.vehicle, f"{s.duration:g} s", s.description) for s in SCENARIOS.values()]
    head = ("SCENARIO", "VEHICLE", "DURATION", "DESCRIPTION")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(3)]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths, strict=True)) + "  " + row[3]
        for row in [head, *rows]
    )


def _mismatch(base, settings):
    """``base`` (a Mismatch) with the ``KNOB=VALUE`` settings applied; one clear error per bad one."""
    scalars = {f.name for f in dataclasses.fields(base) if isinstance(getattr(base, f.name), float)}
    changes = {}
    for item in settings:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in scalars:
            raise FactorwindError(
                f"--mismatch {item!r}: expected KNOB=VALUE with KNOB one of {', '.join(sorted(scalars))}"
            )
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise FactorwindError(f"--mismatch {item!r}: the value must be a finite number")
        changes[name] = value
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as exc:
        raise FactorwindError(f"--mismatch: {exc}") from None


def run(args) -> int:
    if args.list:
        print(_listing())
        return 0
    from factorwind.flightlog import default_encoding
    from factorwind.sim import get_scenario, simulate
    from factorwind.vehicle import resolve_vehicle

    if not args.scenario:
        raise FactorwindError("give a SCENARIO to simulate (see `factorwind simulate --list`)")
    if not args.output:
        raise FactorwindError("give the output flight log with -o FLIGHT.mcap")
    scenario = get_scenario(args.scenario)
    vehicle = resolve_vehicle(args.vehicle).require(("simulate",)) if args.vehicle else None
    out = Path(args.output)
    mismatch = _mismatch(scenario.mismatch, args.mismatch) if args.mismatch else None
    with OutputSet() as outs:  # checked before the flight is flown
        tmp = outs.add(out, "-o")
        result = simulate(
            scenario,
            vehicle=vehicle,
            seed=args.seed,
            duration=args.duration,
            progress=not args.quiet and sys.stderr.isatty(),
            mismatch=mismatch,
            faults=() if args.no_faults else None,
        )
        with default_encoding(args.encoding):
            result.write(tmp)
    if not args.quiet:
        print(
            f"factorwind simulate: wrote {out}: {scenario.name}, {result.vehicle.name}, "
            f"{result.time[-1] + result.time[1]:.1f} s, seed {args.seed}",
            file=sys.stderr,
        )
    return 0
