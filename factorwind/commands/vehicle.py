"""``factorwind vehicle``: check a vehicle file, or write a new one from a template or PX4 parameters."""

from __future__ import annotations

import os
import secrets
import sys
from pathlib import Path

from factorwind.errors import FactorwindError

NAME = "vehicle"
HELP = "check a vehicle file (and what follows from it), or write a new one"
DESCRIPTION = (
    "'vehicle check FILE' reads a vehicle file (or a bundled vehicle's name, or a flight log's attached "
    "vehicle.toml), lists every problem at once, and prints the parsed vehicle with its hover point (rotor "
    "speed, induced velocity, power, current), thrust-to-weight and the runs it is complete for. "
    "'vehicle new' writes a complete commented vehicle file from a template (quad-x, hexa, coaxial) or from "
    "a PX4 parameter file (QGroundControl .params). The format: docs/vehicle.md."
)


def add_arguments(p):
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="check a vehicle file and print what follows from it",
                           description="Check a vehicle file (TOML), a bundled vehicle's name, or the vehicle.toml "
                                       "attached to a flight log (.mcap); print the parsed vehicle, its hover "
                                       "point, thrust-to-weight and the runs it is complete for.")
    check.add_argument("file", help="vehicle file, bundled vehicle name, or flight log (.mcap)")
    check.add_argument("--for", dest="uses", metavar="USES",
                       help="exit 2 unless the file has every field these uses need: comma-separated "
                            "drag, power, simulate")
    new = sub.add_parser("new", help="write a complete commented vehicle file from a template or PX4 parameters",
                         description="Write a complete, commented vehicle file that loads as it is: from a "
                                     "template, or from a PX4 parameter file (the rest from a template, marked "
                                     "field by field).")
    src = new.add_mutually_exclusive_group(required=True)
    src.add_argument("--template", help="quad-x, hexa or coaxial")
    src.add_argument("--px4-params", metavar="FILE",
                     help="QGroundControl .params file; the template for what PX4 does not hold is chosen by the "
                          "rotor count (4 quad-x, 6 hexa, 8 coaxial) unless --base-template is given")
    new.add_argument("--base-template", help="with --px4-params: the template for the fields PX4 does not hold")
    new.add_argument("-o", "--output", required=True, help="vehicle file to write (TOML)")
    new.add_argument("--name", help="the vehicle's name (default: the output file's name)")
    new.add_argument("--force", action="store_true", help="replace OUTPUT if it exists")


def run(args) -> int:
    return _check(args) if args.action == "check" else _new(args)


def _check(args) -> int:
    from factorwind.vehicle import USES
    from factorwind.vehicle.report import format_vehicle

    vehicle = _load(args.file)
    print(format_vehicle(vehicle))
    if args.uses:
        uses = tuple(u.strip() for u in args.uses.split(",") if u.strip())
        bad = [u for u in uses if u not in USES]
        if bad or not uses:
            raise FactorwindError(f"--for: expected some of {', '.join(USES)}, got {args.uses!r}")
        vehicle.require(uses)
    return 0


def _load(spec: str):
    from factorwind.vehicle import resolve_vehicle, vehicle_from_toml

    if Path(spec).suffix == ".mcap":
        from factorwind.flightlog import read_flight
        from factorwind.flightlog.schema import VEHICLE_ATTACHMENT

        flight = read_flight(spec, required=())
        if flight.vehicle_toml is None:
            raise FactorwindError(f"{spec}: no {VEHICLE_ATTACHMENT} attachment")
        return vehicle_from_toml(flight.vehicle_toml, f"{spec}:{VEHICLE_ATTACHMENT}")
    return resolve_vehicle(spec)


def _new(args) -> int:
    import dataclasses

    from factorwind.vehicle import load_vehicle, template_path, vehicle_from_toml
    from factorwind.vehicle.render import header_of, render_vehicle

    out = Path(args.output)
    if out.suffix != ".toml":
        raise FactorwindError(f"{out}: expected a .toml file name for the vehicle file")
    if out.exists() and not args.force:
        raise FactorwindError(f"{out}: exists; pass --force to replace it")
    if not out.parent.is_dir():
        raise FactorwindError(f"{out}: cannot write: folder {out.parent} does not exist")
    name = args.name or out.stem
    if args.template:
        if args.base_template:
            raise FactorwindError("--base-template: only with --px4-params (--template is the template)")
        path = template_path(args.template)
        vehicle = dataclasses.replace(load_vehicle(path), name=name)
        text = render_vehicle(vehicle, [f"Made by 'factorwind vehicle new --template {args.template}'."]
                              + header_of(path.read_text(encoding="utf-8")))
        what = f"template {args.template}"
    else:
        from factorwind.vehicle.px4 import vehicle_from_px4_params

        vehicle, header, notes = vehicle_from_px4_params(args.px4_params, args.base_template, name)
        text = render_vehicle(vehicle, header, notes)
        what = f"PX4 parameters {args.px4_params}"
    vehicle_from_toml(text, str(out))  # what is written loads back: a failure here is a bug, not the user's
    _write(out, text)
    print(f"wrote {out}: {vehicle.name}, {vehicle.n_rotors} rotors from {what}; check it with "
          f"'factorwind vehicle check {out}'", file=sys.stderr)
    return 0


def _write(path: Path, text: str) -> None:
    """All or nothing: a temporary beside ``path``, renamed over it at the end."""
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "x", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise FactorwindError(f"{path}: cannot write: {exc.strerror}") from None
