"""Reading a vehicle file (TOML, format ``factorwind.vehicle/1``) into a :class:`Vehicle`.

Every problem in the file is collected and reported at once, in one
:class:`~factorwind.errors.VehicleError` whose lines each name a field path
(``rotor[2].c_t``); an unknown field or table is a problem too, with the
nearest valid name.  Fields a run may not need (motor, figure of merit,
body inertia, spin, c_q) may be left out: :meth:`Vehicle.require` names
what a given run needs.  The fields are listed in
:mod:`factorwind.vehicle.fields` and docs/vehicle.md.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path

import numpy as np

from factorwind.errors import VehicleError
from factorwind.vehicle.fields import DRAG, ROTOR, TABLES, TOP, UNCERTAINTY, Spec
from factorwind.vehicle.model import FORMAT, Drag, Rotor, Uncertainty, Vehicle

_BAD = object()  # a field that was present but wrong (already reported)

# names people write for a field, which difflib alone would not find
_ALIASES = {"thrust_axis": "axis", "direction": "axis", "ct": "c_t", "cq": "c_q", "kq0": "k_q0", "kq1": "k_q1",
            "km": "c_q", "fm": "figure_of_merit", "prop_diameter": "diameter", "cog": "center_of_gravity",
            "centre_of_gravity": "center_of_gravity", "rho": "air_density", "g": "gravity", "rotors": "rotor",
            "rotation": "spin", "direction_of_rotation": "spin", "j": "inertia", "moment_of_inertia": "inertia"}


class VehicleProblems(VehicleError):
    """A vehicle file with one or more problems; ``problems`` lists them, each naming its field."""

    def __init__(self, source: str, problems: list[str]):
        self.source, self.problems = source, list(problems)
        if len(problems) == 1:
            text = f"{source}: {problems[0]}"
        else:
            text = f"{source}: {len(problems)} problems:\n" + "\n".join(f"  {p}" for p in problems)
        super().__init__(text)

    def summary(self) -> str:
        """One line: the first problem and how many more."""
        more = f" (and {len(self.problems) - 1} more)" if len(self.problems) > 1 else ""
        return f"{self.source}: {self.problems[0]}{more}"


def suggestion(key: str, known: list[str]) -> str | None:
    """The valid name nearest to ``key`` (case-insensitive, with common aliases), or None."""
    low = key.lower()
    if low in _ALIASES and _ALIASES[low] in known:
        return _ALIASES[low]
    by_low = {k.lower(): k for k in known}
    if low in by_low:
        return by_low[low]
    close = difflib.get_close_matches(low, list(by_low), n=1, cutoff=0.6)
    if close:
        return by_low[close[0]]
    inside = [k for k in known if len(k) > 2 and k in low]
    return max(inside, key=len) if inside else None


class _Reader:
    """Collects the problems of one file while reading its tables."""

    def __init__(self, source: str):
        self.source = source
        self.problems: list[str] = []

    def problem(self, path: str, expected: str, got: object = _BAD) -> object:
        tail = "" if got is _BAD else f", got {got!r}"
        self.problems.append(f"field '{path}': expected {expected}{tail}")
        return _BAD

    def unknown(self, table: dict, where: str, specs: tuple[Spec, ...], tables: tuple[str, ...] = ()) -> None:
        """Report every key of ``table`` that is not a field (or sub-table) of it."""
        known = [s.key for s in specs] + list(tables)
        for key, value in table.items():
            if key in known:
                continue
            kind = "table" if isinstance(value, dict) or (
                isinstance(value, list) and value and all(isinstance(v, dict) for v in value)) else "field"
            near = suggestion(key, known)
            hint = f"; did you mean '{near}'?" if near else f"; known: {', '.join(known)}"
            self.problems.append(f"{where}'{key}': unknown {kind}{hint}")

    def read(self, spec: Spec, table: dict, prefix: str):
        """The value of ``spec`` in ``table``: parsed, its default, None (may be left out) or _BAD."""
        path = f"{prefix}{spec.key}"
        if spec.key not in table:
            if spec.needed_for == "always" and spec.default is None:
                return self.problem(path, "a value (the field is required)")
            return _copy(spec.default)
        value = table[spec.key]
        if spec.kind == "string":
            return value if isinstance(value, str) and value else self.problem(path, "a non-empty string", value)
        if spec.kind == "choice":
            if value not in spec.choices:
                return self.problem(path, " or ".join(f"'{c}'" for c in spec.choices), value)
            return value
        if spec.kind == "number":
            return self._number(spec, path, value)
        return self._array(spec, path, value)

    def _number(self, spec: Spec, path: str, value: object):
        unit = f" in {spec.unit}" if spec.unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            return self.problem(path, f"a finite number{unit}", value)
        x = float(value)
        low_bad = spec.lo is not None and (x <= spec.lo if spec.lo_open else x < spec.lo)
        if low_bad or (spec.hi is not None and x > spec.hi):
            return self.problem(path, f"a number {spec.bounds_text()}{unit}", value)
        return x

    def _array(self, spec: Spec, path: str, value: object):
        matrix = spec.kind == "matrix"
        shape = (3, 3) if matrix else spec.shape
        what = (f"3 diagonal values or a 3x3 matrix in {spec.unit}" if matrix else
                f"{shape[0]} numbers in {spec.unit}")
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            return self.problem(path, what, value)
        if matrix and arr.shape == (3,):
            arr = np.diag(arr)
        if arr.shape != shape or not np.all(np.isfinite(arr)):
            return self.problem(path, what, value)
        if (spec.lo is not None and np.any(arr <= spec.lo if spec.lo_open else arr < spec.lo)) or (
                spec.hi is not None and np.any(arr > spec.hi)):
            return self.problem(path, f"{shape[0]} numbers {spec.bounds_text()} in {spec.unit}", value)
        return arr


def _copy(default):
    return np.array(default, dtype=float) if isinstance(default, list) else default


def vehicle_from_toml(text: str, source: str = "<vehicle>") -> Vehicle:
    """Parse and validate a vehicle description given as TOML text; all problems at once."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleProblems(source, [f"not valid TOML: {exc}"]) from None
    r = _Reader(source)
    r.unknown(doc, "", TOP, tables=tuple(k for k in TABLES if k))
    top = {s.key: r.read(s, doc, "") for s in TOP}
    if top["format"] not in (FORMAT, _BAD):
        r.problem("format", f"'{FORMAT}'", top["format"])
    inertia = top["inertia"]
    if isinstance(inertia, np.ndarray) and (not np.allclose(inertia, inertia.T)
                                            or np.any(np.linalg.eigvalsh(inertia) <= 0)):
        r.problem("inertia", "a symmetric positive definite matrix in kg m²", doc.get("inertia"))

    rotors = _rotors(r, doc.get("rotor"))
    drag = _drag(r, doc.get("drag", {}))
    uncertainty = _uncertainty(r, doc.get("uncertainty", {}))
    if r.problems:
        raise VehicleProblems(source, r.problems)
    return Vehicle(
        name=top["name"],
        mass=top["mass"],
        body_inertia=inertia,
        center_of_gravity=top["center_of_gravity"],
        air_density=top["air_density"],
        gravity=top["gravity"],
        rotors=tuple(rotors),
        drag=drag,
        uncertainty=uncertainty,
        source=source,
        text=text,
    )


def _rotors(r: _Reader, tables: object) -> list[Rotor]:
    if tables is None:
        r.problem("rotor", "one [[rotor]] table per rotor (at least one); the file has none")
        return []
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        r.problem("rotor", "one [[rotor]] table per rotor (at least one; note the double brackets)")
        return []
    rotors = []
    for k, table in enumerate(tables):
        prefix = f"rotor[{k}]."
        r.unknown(table, f"rotor[{k}]: ", ROTOR)
        v = {s.key: r.read(s, table, prefix) for s in ROTOR}
        if isinstance(v["axis"], np.ndarray):
            norm = float(np.linalg.norm(v["axis"]))
            if abs(norm - 1.0) > 1e-3:
                v["axis"] = r.problem(f"{prefix}axis", "a unit vector (body FRD)", table.get("axis"))
            else:
                v["axis"] = v["axis"] / norm
        if any(x is _BAD for x in v.values()):
            continue
        rotors.append(Rotor(
            name=v["name"] if v["name"] is not None else str(k),
            position=v["position"], axis=v["axis"],
            spin=None if v["spin"] is None else (1 if v["spin"] == "ccw" else -1),
            diameter=v["diameter"], c_t=v["c_t"], c_q=v["c_q"], k_q0=v["k_q0"], k_q1=v["k_q1"],
            inertia=v["inertia"], figure_of_merit=v["figure_of_merit"], coaxial_partner=v["coaxial_partner"],
            group=v["group"], max_speed=v["max_speed"], esc=None if v["esc"] is None else int(v["esc"]),
        ))
    if len(rotors) == len(tables):
        _check_names(r, rotors)
    return rotors


def _check_names(r: _Reader, rotors: list[Rotor]) -> None:
    names = [x.name for x in rotors]
    for k, x in enumerate(rotors):
        if names.count(x.name) > 1:
            others = ", ".join(f"rotor[{j}]" for j, n in enumerate(names) if n == x.name and j != k)
            r.problems.append(f"field 'rotor[{k}].name': expected a unique name, got {x.name!r} (also {others})")
        if x.coaxial_partner is None:
            continue
        if x.coaxial_partner not in names or x.coaxial_partner == x.name:
            r.problem(f"rotor[{k}].coaxial_partner", f"the name of another rotor (one of {names})", x.coaxial_partner)
            continue
        other = rotors[names.index(x.coaxial_partner)]
        if other.coaxial_partner not in (None, x.name):
            r.problems.append(f"field 'rotor[{k}].coaxial_partner': rotor {other.name!r} names "
                              f"{other.coaxial_partner!r} as its partner, not {x.name!r}")


def _drag(r: _Reader, table: object) -> Drag | None:
    if not isinstance(table, dict):
        r.problem("drag", "a [drag] table", table)
        return None
    r.unknown(table, "drag: ", DRAG)
    v = {s.key: r.read(s, table, "drag.") for s in DRAG}
    if any(x is _BAD for x in v.values()):
        return None
    return Drag(linear=v["linear"], px4_bcoef=v["px4_bcoef"], px4_mcoef=v["px4_mcoef"],
                quadratic_area=v["quadratic_area"])


def _uncertainty(r: _Reader, table: object) -> Uncertainty:
    if not isinstance(table, dict):
        r.problem("uncertainty", "an [uncertainty] table", table)
        return Uncertainty()
    r.unknown(table, "uncertainty: ", UNCERTAINTY)
    v = {s.key: r.read(s, table, "uncertainty.") for s in UNCERTAINTY}
    return Uncertainty(**{k: None if x is _BAD else x for k, x in v.items()})


def load_vehicle(path: str | Path) -> Vehicle:
    """Load and validate a vehicle file; a bad file raises :class:`VehicleError` listing every problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VehicleError(f"{path}: vehicle file not found") from None
    except IsADirectoryError:
        raise VehicleError(f"{path}: is a folder, not a vehicle file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise VehicleError(f"{path}: cannot read vehicle file: {exc}") from None
    return vehicle_from_toml(text, str(path))
