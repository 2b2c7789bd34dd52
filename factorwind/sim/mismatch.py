"""Deliberate differences between the simulated truth and the models the estimators use.

Each knob of :class:`Mismatch` makes the simulated vehicle depart from its
vehicle file in one documented way (``docs/simulator.md`` lists them):

``fm_drift``, ``fm_drift_time``
    The figure of merit of every rotor wanders around its nominal value as
    ``FM_k(t) = FM_k (1 + δ_k(t))``, with δ_k independent stationary
    Ornstein–Uhlenbeck processes of standard deviation ``fm_drift`` and
    correlation time ``fm_drift_time`` s (a slow change of efficiency with
    temperature, battery and blade state), clipped so that FM ≤ 1.
``coaxial_wake``
    The coupling k of the lower rotor of a coaxial pair to the upper rotor's
    wake (formula in :mod:`factorwind.sim.rotors`).  Default 0: the vehicle
    file's lower-rotor figure of merit (0.55 against 0.6 for the upper) already
    stands for the average wake loss in hover, and an estimator with the
    nominal model should be able to match the default simulation; turn it on
    (k ≈ 0.5–1) to stress the estimators with a flow-dependent coupling.
``drag_area``
    Per-axis quadratic drag areas C_D S (m², body x, y, z) of the airframe
    added to the linear model of eq. (15):
    ``f_e = D_l v_r,B Σϖ − ½ ρ C_D S ⊙ v_r,B ‖v_r,B‖``, so that drag is
    not exactly linear in the airspeed.
``linear_drag_scale``
    Factor on the vehicle file's linear drag ``D_l`` in the truth (default 1).
    With 0 and ``rotor_drag`` on, the airframe's linear drag is replaced by the
    rotors' H-force, as in RotorPy.

Rotor aerodynamics the estimators do not model (all off by default; the
formulas are in :mod:`factorwind.sim.rotors`):

``rotor_drag``
    k_d, N/(rad/s · m/s): the blade-flapping (H-force) drag of every rotor,
    ``f_k = −k_d ϖ_k v_∥,k`` with v_∥,k the in-plane part of the rotor's
    airspeed (body frame), acting at the hub (so also a torque r_k × f_k);
    RotorPy's rotor drag.
``translational_lift``
    k_h, N/(m/s)²: thrust gain with in-plane airspeed, ``T_k += k_h V_xy,k²``
    (RotorPy's translational lift).
``inflow_thrust``
    s, dimensionless: blade-element thrust of a fixed-pitch rotor at its
    rotor speed, ``T_k / T_h,k = 1 − s (λ_k − λ_h,k) / λ_h,k`` with the
    momentum-theory inflow ratio λ = (v_i + V_c) / (ϖR) (λ_h at hover), so
    thrust falls in a climb and rises when the inflow drops (s ≈ 1 for
    typical blades: s = σ a λ_h / (4 C_T)).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import lfilter


@dataclass(frozen=True)
class Mismatch:
    """Model-mismatch knobs; defaults are mild but non-zero (coaxial wake and rotor aerodynamics off)."""

    fm_drift: float = 0.03  # relative standard deviation of the figure of merit
    fm_drift_time: float = 60.0  # s, correlation time of the figure-of-merit drift
    coaxial_wake: float = 0.0  # k, lower-rotor extra inflow per upper-rotor v_i
    drag_area: tuple[float, float, float] = (0.02, 0.02, 0.04)  # m², C_D S per body axis
    linear_drag_scale: float = 1.0  # factor on the vehicle file's D_l
    rotor_drag: float = 0.0  # k_d, N/(rad/s m/s): H-force per rotor
    translational_lift: float = 0.0  # k_h, N/(m/s)²: thrust gain per rotor
    inflow_thrust: float = 0.0  # s: thrust slope in the inflow ratio

    def __post_init__(self):
        if self.fm_drift < 0 or self.fm_drift_time <= 0 or self.coaxial_wake < 0:
            raise ValueError("Mismatch needs fm_drift >= 0, fm_drift_time > 0, coaxial_wake >= 0")
        if len(self.drag_area) != 3 or min(self.drag_area) < 0:
            raise ValueError("Mismatch.drag_area needs three non-negative areas in m^2")
        for name in ("linear_drag_scale", "rotor_drag", "translational_lift", "inflow_thrust"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Mismatch.{name} must be a finite number >= 0, got {value!r}")

    @property
    def thrust_law(self) -> bool:
        """Whether the rotors' thrust departs from the static T_h (a thrust knob is on)."""
        return self.inflow_thrust > 0 or self.translational_lift > 0

    @classmethod
    def none(cls) -> Mismatch:
        """No mismatch: the simulation follows the vehicle file's models exactly."""
        return cls(fm_drift=0.0, coaxial_wake=0.0, drag_area=(0.0, 0.0, 0.0))

    def to_json(self) -> dict:
        """The knobs with their units, as written into the flight log's metadata."""
        return {
            **asdict(self),
            "drag_area": list(self.drag_area),
            "units": {
                "fm_drift": "1",
                "fm_drift_time": "s",
                "coaxial_wake": "1",
                "drag_area": "m^2",
                "linear_drag_scale": "1",
                "rotor_drag": "N/(rad/s m/s)",
                "translational_lift": "N/(m/s)^2",
                "inflow_thrust": "1",
            },
        }

    def figure_of_merit(self, nominal, t, rng):
        """True figure of merit (N, n) at the uniform times ``t`` (N,) s; ``nominal`` (n,).

        The Ornstein–Uhlenbeck process is discretised exactly (an AR(1) with
        φ = e^{−Δt/T}) and starts from its stationary distribution.
        """
        nominal = np.asarray(nominal, dtype=float)
        t = np.asarray(t, dtype=float)
        if self.fm_drift == 0 or len(t) == 0:
            return np.tile(nominal, (len(t), 1))
        dt = t[1] - t[0] if len(t) > 1 else 1.0
        phi = math.exp(-dt / self.fm_drift_time)
        noise = rng.standard_normal((len(t), len(nominal)))
        noise[1:] *= math.sqrt(1.0 - phi * phi)
        # δ_0 = e_0 (stationary), δ_j = φ δ_{j-1} + sqrt(1 − φ²) e_j
        delta = lfilter([1.0], [1.0, -phi], noise, axis=0)
        return np.minimum(nominal * (1.0 + self.fm_drift * delta), 1.0)
