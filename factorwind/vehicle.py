"""Vehicle descriptions: a validated, vectorised view of a TOML file.

A vehicle file (format ``factorwind.vehicle/1``) is human-editable TOML with
SI units throughout.  Frames follow ``physics.md``: body FRD with its origin
at the centre of gravity; each rotor's ``axis`` is its thrust direction in
the body frame (``[0, 0, -1]`` for an upright rotor).  Rotor ``position`` and
``center_of_gravity`` are both given relative to the same body reference
point (for example the geometric centre), and :attr:`Vehicle.rotor_positions`
holds them relative to the centre of gravity, as eq. (5) uses them.

``spin`` is the sense of rotation about the thrust axis: ``"ccw"`` means the
rotor turns right-handed about its thrust axis (counter-clockwise seen from
above for an upright rotor); its reaction torque on the body is then along
``-axis``.

Every field is checked when the file is loaded; the first bad field raises
:class:`~factorwind.errors.VehicleError` naming the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from factorwind.errors import VehicleError

FORMAT = "factorwind.vehicle/1"
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class Rotor:
    """One rotor.  Units: m, rad/s-based coefficients, N m/A, kg m²."""

    name: str
    position: np.ndarray  # (3,) m, body FRD, relative to the reference point
    axis: np.ndarray  # (3,) unit thrust direction, body FRD
    spin: int  # +1 right-handed about the thrust axis ("ccw"), -1 ("cw")
    diameter: float  # m
    c_t: float  # T_h = rho D^4 c_t w^2, w in rad/s
    c_q: float  # Q_h = rho D^5 c_q w^2 (static drag torque)
    k_q0: float  # N m / A
    k_q1: float  # N m / A^2
    inertia: float  # kg m^2, rotor + motor bell about the spin axis
    figure_of_merit: float  # 0 < FM <= 1
    coaxial_partner: str | None = None
    group: str = "rotor"


@dataclass(frozen=True)
class Drag:
    """Nominal drag coefficients (a calibration file may replace them).

    ``linear``: D_l of eq. (15), f_e = D_l v_r,B Σϖ, in N / (m/s · rad/s).
    ``px4_bcoef``: PX4 EKF2 ballistic coefficients EKF2_BCOEF_X/Y, kg/m².
    ``px4_mcoef``: PX4 EKF2 rotor momentum drag coefficient EKF2_MCOEF, 1/s.
    ``quadratic_area``: airframe drag areas C_D S per body axis, m²; the drag
    model is then f_e = D_l v_r,B Σϖ − ½ ρ C_D S ⊙ v_r,B ‖v_r,B‖ (0: linear only).
    """

    linear: np.ndarray
    px4_bcoef: np.ndarray
    px4_mcoef: float
    quadratic_area: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Vehicle:
    """A multicopter: rigid body plus rotors, with vectorised rotor arrays."""

    name: str
    mass: float  # kg
    inertia: np.ndarray  # (3, 3) kg m², body, about the centre of gravity
    center_of_gravity: np.ndarray  # (3,) m, body, relative to the reference point
    air_density: float  # kg/m³
    gravity: float  # m/s²
    rotors: tuple[Rotor, ...]
    drag: Drag
    source: str = "<memory>"
    text: str = field(default="", repr=False, compare=False)

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def quadratic_drag_coefficient(self) -> np.ndarray:
        """(3,) airframe drag coefficient c = ½ ρ C_D S per body axis, N s²/m² (drag −c ⊙ v‖v‖)."""
        return 0.5 * self.air_density * np.asarray(self.drag.quadratic_area, dtype=float)

    @property
    def rotor_positions(self) -> np.ndarray:
        """(n, 3) rotor hub positions relative to the centre of gravity, body FRD, m."""
        return np.array([r.position for r in self.rotors]) - self.center_of_gravity

    @property
    def rotor_axes(self) -> np.ndarray:
        """(n, 3) unit thrust directions, body FRD."""
        return np.array([r.axis for r in self.rotors])

    @property
    def body_to_rotor(self) -> np.ndarray:
        """(n, 3, 3) rotations R_pb,k body → rotor frame k (rotor +z = thrust axis)."""
        return np.array([_body_to_rotor(r.axis) for r in self.rotors])

    def _column(self, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.rotors], dtype=float)

    @property
    def diameters(self) -> np.ndarray:
        return self._column("diameter")

    @property
    def areas(self) -> np.ndarray:
        """(n,) rotor disk areas A = π D² / 4, m²."""
        return math.pi * self.diameters**2 / 4.0

    @property
    def c_t(self) -> np.ndarray:
        return self._column("c_t")

    @property
    def c_q(self) -> np.ndarray:
        return self._column("c_q")

    @property
    def k_q0(self) -> np.ndarray:
        return self._column("k_q0")

    @property
    def k_q1(self) -> np.ndarray:
        return self._column("k_q1")

    @property
    def rotor_inertia(self) -> np.ndarray:
        return self._column("inertia")

    @property
    def figure_of_merit(self) -> np.ndarray:
        return self._column("figure_of_merit")

    @property
    def spins(self) -> np.ndarray:
        return self._column("spin")

    @property
    def groups(self) -> tuple[str, ...]:
        return tuple(r.group for r in self.rotors)

    @property
    def weight(self) -> float:
        return self.mass * self.gravity


def _body_to_rotor(axis: np.ndarray) -> np.ndarray:
    """Rotation body → rotor frame whose +z is ``axis`` and +x is as close to body +x as it can be."""
    z = axis / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0])
    if abs(z @ ref) > 0.95:
        ref = np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.vstack([x, y, z])


class _Fields:
    """Typed field access that names the file and field in every error."""

    def __init__(self, source: str, table: dict, prefix: str = ""):
        self.source, self.table, self.prefix = source, table, prefix

    def fail(self, key: str, expected: str, got: object = None) -> VehicleError:
        where = f"{self.prefix}{key}"
        tail = "" if got is None else f", got {got!r}"
        return VehicleError(f"{self.source}: field '{where}': expected {expected}{tail}")

    def get(self, key: str, default: object = ...) -> object:
        if key not in self.table:
            if default is ...:
                raise self.fail(key, "a value (the field is required)")
            return default
        return self.table[key]

    def number(self, key, unit, *, lo=None, hi=None, lo_open=False, default=...) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, f"a finite number in {unit}", value)
        value = float(value)
        low_bad = lo is not None and (value <= lo if lo_open else value < lo)
        if low_bad or (hi is not None and value > hi):
            bound = f"{'>' if lo_open else '>='} {lo}" if lo is not None else ""
            if hi is not None:
                bound = f"{bound} and <= {hi}" if bound else f"<= {hi}"
            raise self.fail(key, f"a number {bound} in {unit}", value)
        return value

    def array(self, key, shape, unit, default=...) -> np.ndarray:
        value = self.get(key, default)
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, f"an array of shape {shape} in {unit}", value) from None
        if shape == (3, 3) and arr.shape == (3,):
            arr = np.diag(arr)
        if arr.shape != shape or not np.all(np.isfinite(arr)):
            raise self.fail(key, f"a finite array of shape {shape} in {unit}", value)
        return arr

    def string(self, key, default=...) -> str:
        value = self.get(key, default)
        if not isinstance(value, str) or not value:
            raise self.fail(key, "a non-empty string", value)
        return value


def vehicle_from_toml(text: str, source: str = "<vehicle>") -> Vehicle:
    """Parse and validate a vehicle description given as TOML text."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleError(f"{source}: not valid TOML: {exc}") from None
    top = _Fields(source, doc)
    fmt = top.get("format", FORMAT)
    if fmt != FORMAT:
        raise top.fail("format", f"'{FORMAT}'", fmt)
    name = top.string("name")
    mass = top.number("mass", "kg", lo=0.0, lo_open=True, hi=1000.0)
    inertia = top.array("inertia", (3, 3), "kg m² (3 diagonal values or a 3x3 matrix)")
    if not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise top.fail("inertia", "a symmetric positive definite matrix in kg m²")
    cog = top.array("center_of_gravity", (3,), "m", default=[0.0, 0.0, 0.0])
    rho = top.number("air_density", "kg/m³", lo=0.3, hi=1.6, default=1.225)
    gravity = top.number("gravity", "m/s²", lo=9.7, hi=9.9, default=STANDARD_GRAVITY)

    rotor_tables = top.get("rotor")
    if not isinstance(rotor_tables, list) or not rotor_tables:
        raise top.fail("rotor", "one [[rotor]] table per rotor (at least one)")
    rotors = []
    for k, table in enumerate(rotor_tables):
        f = _Fields(source, table, f"rotor[{k}].")
        axis = f.array("axis", (3,), "a direction (body FRD)", default=[0.0, 0.0, -1.0])
        norm = np.linalg.norm(axis)
        if abs(norm - 1.0) > 1e-3:
            raise f.fail("axis", "a unit vector (body FRD)", table.get("axis"))
        spin = f.get("spin")
        if spin not in ("ccw", "cw"):
            raise f.fail("spin", "'ccw' or 'cw'", spin)
        partner = f.get("coaxial_partner", None)
        if partner is not None and not isinstance(partner, str):
            raise f.fail("coaxial_partner", "a rotor name", partner)
        rotors.append(
            Rotor(
                name=f.string("name", default=str(k)),
                position=f.array("position", (3,), "m (body FRD)"),
                axis=axis / norm,
                spin=1 if spin == "ccw" else -1,
                diameter=f.number("diameter", "m", lo=0.01, hi=5.0),
                c_t=f.number("c_t", "(T = rho D^4 c_t w^2, w in rad/s)", lo=0.0, lo_open=True, hi=0.1),
                c_q=f.number("c_q", "(Q = rho D^5 c_q w^2, w in rad/s)", lo=0.0, lo_open=True, hi=0.01),
                k_q0=f.number("k_q0", "N m/A", lo=0.0, lo_open=True, hi=10.0),
                k_q1=f.number("k_q1", "N m/A²", lo=0.0, hi=1.0, default=0.0),
                inertia=f.number("inertia", "kg m²", lo=0.0, hi=1.0),
                figure_of_merit=f.number("figure_of_merit", "(dimensionless)", lo=0.0, lo_open=True, hi=1.0),
                coaxial_partner=partner,
                group=f.string("group", default="rotor"),
            )
        )
    names = [r.name for r in rotors]
    for k, r in enumerate(rotors):
        if names.count(r.name) > 1:
            raise VehicleError(f"{source}: field 'rotor[{k}].name': expected a unique name, got {r.name!r} twice")
        if r.coaxial_partner is not None:
            if r.coaxial_partner not in names or r.coaxial_partner == r.name:
                raise VehicleError(
                    f"{source}: field 'rotor[{k}].coaxial_partner': expected the name of another rotor "
                    f"(one of {names}), got {r.coaxial_partner!r}"
                )
            other = rotors[names.index(r.coaxial_partner)]
            if other.coaxial_partner not in (None, r.name):
                raise VehicleError(
                    f"{source}: field 'rotor[{k}].coaxial_partner': rotor {other.name!r} names "
                    f"{other.coaxial_partner!r} as its partner, not {r.name!r}"
                )

    drag_table = top.get("drag", {})
    if not isinstance(drag_table, dict):
        raise top.fail("drag", "a [drag] table")
    d = _Fields(source, drag_table, "drag.")
    drag = Drag(
        linear=d.array("linear", (3, 3), "N/(m/s·rad/s) (3 diagonal values or a 3x3 matrix)", default=[0.0, 0.0, 0.0]),
        px4_bcoef=d.array("px4_bcoef", (2,), "kg/m²", default=[100.0, 100.0]),
        px4_mcoef=d.number("px4_mcoef", "1/s", lo=0.0, hi=10.0, default=0.0),
        quadratic_area=d.array("quadratic_area", (3,), "m² (C_D S per body axis)", default=[0.0, 0.0, 0.0]),
    )
    if np.any(drag.quadratic_area < 0) or np.any(drag.quadratic_area > 10):
        raise d.fail("quadratic_area", "three numbers in [0, 10] m²", drag_table.get("quadratic_area"))
    if np.any(drag.px4_bcoef <= 0):
        raise d.fail("px4_bcoef", "two positive numbers in kg/m²", drag_table.get("px4_bcoef"))
    return Vehicle(
        name=name,
        mass=mass,
        inertia=inertia,
        center_of_gravity=cog,
        air_density=rho,
        gravity=gravity,
        rotors=tuple(rotors),
        drag=drag,
        source=source,
        text=text,
    )


def load_vehicle(path: str | Path) -> Vehicle:
    """Load and validate a vehicle file; a bad file raises :class:`VehicleError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VehicleError(f"{path}: vehicle file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise VehicleError(f"{path}: cannot read vehicle file: {exc}") from None
    return vehicle_from_toml(text, str(path))


# The vehicle files live in the repository's datasets/vehicles (data, not a
# package); an installed wheel carries the same files as package data.
_VEHICLE_DIRS = (
    Path(__file__).resolve().parent / "vehicles",
    Path(__file__).resolve().parent.parent / "datasets" / "vehicles",
)


def bundled_vehicle_path(name: str) -> Path:
    """Path of a bundled vehicle file by name (``tomic2016-hexa``, ``generic-quad-x``)."""
    for folder in _VEHICLE_DIRS:
        path = folder / f"{name}.toml"
        if path.exists():
            return path
    known = sorted({p.stem for folder in _VEHICLE_DIRS for p in folder.glob("*.toml")})
    raise VehicleError(f"unknown vehicle {name!r}: not a file and not a bundled vehicle (one of {known})")


def bundled_vehicle(name: str) -> Vehicle:
    """Load one of the vehicle files shipped with factorwind."""
    return load_vehicle(bundled_vehicle_path(name))


def resolve_vehicle(spec: str | Path) -> Vehicle:
    """A vehicle from a file path, or the name of a bundled vehicle."""
    p = Path(spec)
    if p.suffix == ".toml" or p.exists():
        return load_vehicle(p)
    return bundled_vehicle(str(spec))
