"""Writing a :class:`Vehicle` as a complete, commented vehicle file that loads back to the same vehicle.

Every field of :mod:`factorwind.vehicle.fields` is written, each with its
meaning, unit and when it is needed; a field the vehicle does not have is
written commented out, so a user sees what is left to fill in.  ``notes``
adds a remark to single fields (where a value came from).
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping

import numpy as np

from factorwind.vehicle.fields import DRAG, ROTOR, TOP, UNCERTAINTY, Spec
from factorwind.vehicle.model import FORMAT, Rotor, Vehicle

_NEEDED = {"always": "required", "power": "needed for power-based estimation and the simulator",
           "simulate": "needed by the simulator", "optional": "optional"}

PREAMBLE = (
    f"factorwind vehicle file ({FORMAT}); every field is described in docs/vehicle.md.",
    "SI units; body frame FRD (x forward, y right, z down); rotor speeds ω in rad/s.",
    "A field marked 'needed for ...' may be left out (commented) when the run does not use it:",
    "drag-only estimation needs no motor, rotor inertia, figure of merit, c_q, spin or body inertia.",
    "Check the file with: factorwind vehicle check FILE",
)


def _number(x: float) -> str:
    # repr is the shortest text that reads back as the same float (TOML accepts its exponent form)
    return repr(float(x))


def _value(spec: Spec, value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if spec.kind == "choice":  # spin is stored as +1 / -1
        return '"ccw"' if value > 0 else '"cw"'
    if isinstance(value, np.ndarray) and value.ndim == 2:
        if np.array_equal(value, np.diag(np.diag(value))):
            return "[" + ", ".join(_number(x) for x in np.diag(value)) + "]"
        return "[" + ", ".join("[" + ", ".join(_number(x) for x in row) + "]" for row in value) + "]"
    if isinstance(value, np.ndarray | list | tuple):
        return "[" + ", ".join(_number(x) for x in value) + "]"
    return _number(value)


def _placeholder(spec: Spec) -> str:
    return {"vector": "[" + ", ".join(["0.0"] * spec.shape[0]) + "]" if spec.shape else "[]",
            "matrix": "[0.0, 0.0, 0.0]", "string": '""', "choice": '"ccw"'}.get(spec.kind, "0.0")


def _describe(spec: Spec) -> str:
    unit = f"{spec.unit}; " if spec.unit else ""
    return f"{spec.meaning} ({unit}{_NEEDED[spec.needed_for]})"


def _field(spec: Spec, value, note: str | None, describe: bool) -> list[str]:
    text = f"{spec.key}: {_describe(spec)}"
    lines = textwrap.wrap(text, 110, initial_indent="# ", subsequent_indent="#   ") if describe else []
    tail = f"  # {note}" if note else ""
    if value is None:
        lines.append(f"# {spec.key} = {_placeholder(spec)}{tail or '  # not set'}")
    else:
        lines.append(f"{spec.key} = {_value(spec, value)}{tail}")
    return lines


def _rotor_value(rotor: Rotor, key: str):
    return rotor.spin if key == "spin" else getattr(rotor, key)


def render_vehicle(vehicle: Vehicle, header: tuple[str, ...] | list[str] = (),
                   notes: Mapping[str, str] | None = None) -> str:
    """The vehicle as commented TOML text.

    ``header``: comment lines (without ``#``) put first; ``notes``: field path
    (``mass``, ``drag.linear``, ``rotor[2].c_t``, or ``rotor.c_t`` for every
    rotor) → a remark written beside that field.
    """
    notes = dict(notes or {})
    out = []
    for line in header:
        indent = " " * (len(line) - len(line.lstrip()))
        wrapped = textwrap.wrap(line, 110, initial_indent="# ", subsequent_indent="# " + indent + "  ")
        out += wrapped or ["#"]
    if header:
        out.append("#")
    out += [f"# {line}" for line in PREAMBLE]
    top = {"format": FORMAT, "name": vehicle.name, "mass": vehicle.mass, "inertia": vehicle.body_inertia,
           "center_of_gravity": vehicle.center_of_gravity, "air_density": vehicle.air_density,
           "gravity": vehicle.gravity}
    for spec in TOP:
        out.append("")
        out += _field(spec, top[spec.key], notes.get(spec.key), describe=spec.key != "format")
    out += ["", "[drag]"]
    for spec in DRAG:
        out += _field(spec, getattr(vehicle.drag, spec.key), notes.get(f"drag.{spec.key}"), describe=True)
    out += ["", "[uncertainty]"]
    for spec in UNCERTAINTY:
        out += _field(spec, getattr(vehicle.uncertainty, spec.key), notes.get(f"uncertainty.{spec.key}"),
                      describe=True)
    for k, rotor in enumerate(vehicle.rotors):
        out += ["", "[[rotor]]"]
        for spec in ROTOR:
            note = notes.get(f"rotor[{k}].{spec.key}", notes.get(f"rotor.{spec.key}"))
            out += _field(spec, _rotor_value(rotor, spec.key), note, describe=k == 0)
    return "\n".join(out) + "\n"


def header_of(text: str) -> list[str]:
    """The leading comment block of a vehicle file without the standard preamble (to carry it over)."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[1:].removeprefix(" "))
    preamble = set(PREAMBLE)
    lines = [x for x in lines if x not in preamble]
    while lines and not lines[-1].strip():
        lines.pop()
    return lines
