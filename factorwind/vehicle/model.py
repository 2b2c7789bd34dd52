"""The vehicle model: a rigid body with rotors, and vectorised rotor arrays.

Frames follow ``physics.md``: body FRD with its origin at the centre of
gravity; each rotor's ``axis`` is its thrust direction in the body frame
(``[0, 0, -1]`` for an upright rotor).  Rotor ``position`` and
``center_of_gravity`` are both given relative to the same body reference
point (for example the geometric centre), and :attr:`Vehicle.rotor_positions`
holds them relative to the centre of gravity, as eq. (5) uses them.

``spin`` is the sense of rotation about the thrust axis: +1 (``"ccw"`` in the
file) means the rotor turns right-handed about its thrust axis
(counter-clockwise seen from above for an upright rotor); its reaction torque
on the body is then along ``-axis``.

A field the file may leave out (see :mod:`factorwind.vehicle.fields`) is
``None`` here; reading its column (``vehicle.k_q0``, ``vehicle.inertia``...)
raises :class:`~factorwind.errors.VehicleError` naming the missing fields.
:meth:`Vehicle.require` checks everything a run needs at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import VehicleError
from factorwind.vehicle.fields import NEEDS, ROTOR, TOP, USES

if TYPE_CHECKING:
    from collections.abc import Iterable

FORMAT = "factorwind.vehicle/1"
STANDARD_GRAVITY = 9.80665

_USE_TEXT = {"drag": "drag-based estimation", "power": "power-based estimation", "simulate": "the simulator"}
_NEED_TEXT = {"power": "power-based estimation (and the simulator)", "simulate": "the simulator"}
_ROTOR_SPECS = {s.key: s for s in ROTOR}


@dataclass(frozen=True)
class Rotor:
    """One rotor.  Units: m, rad/s-based coefficients, N m/A, kg m²; None: not in the file."""

    name: str
    position: np.ndarray  # (3,) m, body FRD, relative to the reference point
    axis: np.ndarray  # (3,) unit thrust direction, body FRD
    spin: int | None  # +1 right-handed about the thrust axis ("ccw"), -1 ("cw")
    diameter: float  # m
    c_t: float  # T_h = rho D^4 c_t w^2, w in rad/s
    c_q: float | None  # Q_h = rho D^5 c_q w^2 (static drag torque)
    k_q0: float | None  # N m / A
    k_q1: float  # N m / A^2
    inertia: float | None  # kg m^2, rotor + motor bell about the spin axis
    figure_of_merit: float | None  # 0 < FM <= 1
    coaxial_partner: str | None = None
    group: str = "rotor"
    max_speed: float | None = None  # rad/s, highest rotor speed
    esc: int | None = None  # 0-based ESC index in MAVLink ESC messages (factorwind live)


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
class Uncertainty:
    """The file's own σ of its model figures (None: not stated, the estimator's default applies).

    ``drag_scale_sigma``: linear drag as a relative scale per body axis (1); ``drag_area_sigma``: airframe
    C_D S per body axis (m²); ``figure_of_merit_sigma``: relative, common to all rotors (1);
    ``force_bias_sigma``: horizontal force bias / mass per body axis (m/s²).
    """

    drag_scale_sigma: float | None = None
    drag_area_sigma: float | None = None
    figure_of_merit_sigma: float | None = None
    force_bias_sigma: float | None = None


@dataclass(frozen=True)
class Vehicle:
    """A multicopter: rigid body plus rotors, with vectorised rotor arrays.

    ``body_inertia`` (3, 3) kg m² about the centre of gravity, body FRD, or
    None when the file leaves it out (read it as :attr:`inertia`).
    """

    name: str
    mass: float  # kg
    body_inertia: np.ndarray | None
    center_of_gravity: np.ndarray  # (3,) m, body, relative to the reference point
    air_density: float  # kg/m³
    gravity: float  # m/s²
    rotors: tuple[Rotor, ...]
    drag: Drag
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    source: str = "<memory>"
    text: str = field(default="", repr=False, compare=False)

    # ------------------------------------------------------------ what a run needs

    def missing(self, uses: Iterable[str]) -> list[str]:
        """Field paths (``rotor[0].k_q0``, ``inertia``, ``drag.linear``) that ``uses`` need and the file lacks."""
        uses = tuple(uses)
        bad = [u for u in uses if u not in USES]
        if bad:
            raise ValueError(f"unknown vehicle use(s) {bad}; known: {USES}")
        classes = {c for u in uses for c in NEEDS[u]}
        out = [s.key for s in TOP if s.needed_for in classes and getattr(self, _TOP_ATTR.get(s.key, s.key)) is None]
        for k, r in enumerate(self.rotors):
            out += [f"rotor[{k}].{s.key}" for s in ROTOR if s.needed_for in classes and getattr(r, s.key) is None]
        if "drag" in uses and not np.any(self.drag.linear):
            out.append("drag.linear")
        return out

    def require(self, uses: Iterable[str]) -> Vehicle:
        """Raise one :class:`VehicleError` naming every field ``uses`` need that the file lacks; else self.

        ``uses``: some of ``"drag"`` (linear drag model: non-zero ``drag.linear``),
        ``"power"`` (motor and figure-of-merit fields), ``"simulate"`` (everything).
        Check the vehicle *after* a calibration file is applied: its coefficients count.
        """
        uses = tuple(uses)
        missing = self.missing(uses)
        if missing:
            short = [u for u in uses if self.missing((u,))]
            what = " and ".join(_USE_TEXT[u] for u in short) + (" need" if len(short) > 1 else " needs")
            hint = "; or fit it with 'factorwind calibrate' and pass --calibration" if "drag.linear" in missing else ""
            raise VehicleError(f"{self.source}: {what} {compact_paths(missing)}, missing from the vehicle file "
                               f"(see docs/vehicle.md{hint})")
        return self

    def _rotor_column(self, name: str) -> np.ndarray:
        values = [getattr(r, name) for r in self.rotors]
        if any(v is None for v in values):
            need = _ROTOR_SPECS[name].needed_for
            # name every field of that kind the file lacks, not only this column: one error, not one per run
            paths = (self.missing((need,)) if need in NEEDS else
                     [f"rotor[{k}].{name}" for k, v in enumerate(values) if v is None])
            what = _NEED_TEXT.get(need, "this run")
            raise VehicleError(f"{self.source}: {what} needs {compact_paths(paths)}, missing from the vehicle file "
                               "(see docs/vehicle.md)")
        return np.array(values, dtype=float)

    # ------------------------------------------------------------ body

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) body inertia about the centre of gravity, body FRD, kg m² (raises when not in the file)."""
        if self.body_inertia is None:
            raise VehicleError(f"{self.source}: the simulator needs 'inertia', missing from the vehicle file "
                               "(see docs/vehicle.md)")
        return self.body_inertia

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def weight(self) -> float:
        """M g, N."""
        return self.mass * self.gravity

    @property
    def quadratic_drag_coefficient(self) -> np.ndarray:
        """(3,) airframe drag coefficient c = ½ ρ C_D S per body axis, N s²/m² (drag −c ⊙ v‖v‖)."""
        return 0.5 * self.air_density * np.asarray(self.drag.quadratic_area, dtype=float)

    # ------------------------------------------------------------ rotor arrays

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

    @property
    def diameters(self) -> np.ndarray:
        """(n,) propeller diameters D, m."""
        return self._rotor_column("diameter")

    @property
    def areas(self) -> np.ndarray:
        """(n,) rotor disk areas A = π D² / 4, m²."""
        return math.pi * self.diameters**2 / 4.0

    @property
    def c_t(self) -> np.ndarray:
        """(n,) thrust coefficients, T = ρ D⁴ c_t ω² (ω in rad/s)."""
        return self._rotor_column("c_t")

    @property
    def c_q(self) -> np.ndarray:
        """(n,) torque coefficients, Q = ρ D⁵ c_q ω²."""
        return self._rotor_column("c_q")

    @property
    def k_q0(self) -> np.ndarray:
        """(n,) motor torque constants, N m/A."""
        return self._rotor_column("k_q0")

    @property
    def k_q1(self) -> np.ndarray:
        """(n,) motor torque saturation, N m/A²."""
        return self._rotor_column("k_q1")

    @property
    def rotor_inertia(self) -> np.ndarray:
        """(n,) rotor inertias about the spin axis, kg m²."""
        return self._rotor_column("inertia")

    @property
    def figure_of_merit(self) -> np.ndarray:
        """(n,) figures of merit (dimensionless)."""
        return self._rotor_column("figure_of_merit")

    @property
    def spins(self) -> np.ndarray:
        """(n,) +1 (ccw: right-handed about the thrust axis) or −1."""
        return self._rotor_column("spin")

    @property
    def max_speeds(self) -> np.ndarray | None:
        """(n,) highest rotor speeds, rad/s, or None unless every rotor has one."""
        values = [r.max_speed for r in self.rotors]
        return None if any(v is None for v in values) else np.array(values, dtype=float)

    @property
    def groups(self) -> tuple[str, ...]:
        return tuple(r.group for r in self.rotors)


_TOP_ATTR = {"inertia": "body_inertia"}


def compact_paths(paths: list[str]) -> str:
    """``rotor[0].k_q0, rotor[1].k_q0`` → ``rotor[0..1].k_q0``: one entry per field, quoted."""
    groups: dict[str, list[int]] = {}
    plain: list[str] = []
    for p in paths:
        if p.startswith("rotor["):
            k, key = p[6:].split("].", 1)
            groups.setdefault(key, []).append(int(k))
        else:
            plain.append(p)
    out = [f"'{p}'" for p in plain]
    for key, ks in groups.items():
        contiguous = ks == list(range(ks[0], ks[-1] + 1))
        idx = str(ks[0]) if len(ks) == 1 else f"{ks[0]}..{ks[-1]}" if contiguous else ",".join(map(str, ks))
        out.append(f"'rotor[{idx}].{key}'")
    return ", ".join(out)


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
