"""The rotors of one vehicle: thrust, ESC speed loop, aerodynamics, motor torque and current.

Everything is vectorised over the n rotors (and, for the aerodynamics, over
samples).  Frames and models follow ``physics.md``:

* thrust is the static ``T_k = ρ D⁴ C_T ϖ_k²`` along the rotor axis a_k;
* the rotor's aerodynamic power is momentum theory's ``P_a`` at the rotor's
  true velocity relative to the air (:func:`factors.kinematics.rotor_air_velocity`,
  :func:`factors.momentum.induced_velocity`, :func:`factors.momentum.aero_power`),
  its shaft drag torque ``D_r = P_a / (FM ϖ)``;
* the ESC holds the rotor speed on its command through a first-order speed
  loop, ``ϖ̇ = (ϖ_cmd − ϖ) / τ_esc`` (exact for a command held over a step);
* the motor delivers ``τ_m = I_r ϖ̇ + D_r`` (eq. 11) and draws the current of
  :func:`factors.motor.current_for_torque` (eq. 10 with K_q1);
* the body feels the thrust and the reaction −spin_k τ_m,k a_k of every rotor.

Coaxial wake coupling (a :class:`~factorwind.sim.mismatch.Mismatch` knob):
the lower rotor of a coaxial pair works in the upper rotor's wake, which adds
an axial inflow ``k v_i,u s`` to its climb rate, ``V_c,l ← V_c,l + k v_i,u s``,
where the sweep factor ``s = exp(−(d / R)²)`` with ``d = Δz V_xy,u / (v_i,u + V_c,u)``
is how far the in-plane flow carries the upper wake sideways (relative to the
rotor radius R) while it travels the axial separation Δz between the disks.

Rotor aerodynamics beyond the estimators' models (Mismatch knobs, off by default):

* **H-force** (blade flapping, RotorPy's rotor drag): each rotor feels
  ``f_k = −k_d ϖ_k v_∥,k`` at its hub, with ``v_k = v_r,B + ω × r_k`` its
  airspeed (body) and ``v_∥,k = v_k − (v_k · a_k) a_k`` the in-plane part;
  the body also gets the torque ``r_k × f_k``.  Not charged to the shaft power.
* **Thrust law**: the thrust at rotor speed ϖ is ``T = τ T_h`` with the ratio τ
  solving, together with momentum theory at that thrust
  (``T = 2 ρ A v_i U``, U = sqrt(V_xy² + (v_i + V_c)²)),

      τ = 1 + s − s (v_i + V_c) / v_h + k_h V_xy² / T_h

  — the blade-element thrust of a fixed-pitch rotor, linear in the inflow
  ratio λ = (v_i + V_c) / (ϖR) about its hover value λ_h = v_h / (ϖR)
  (``inflow_thrust`` s), plus RotorPy's translational lift (k_h).  In x = v_i / v_h
  the solve is one monotone equation (for v_i + V_c ≥ 0): ``x U/v_h = τ(x)``;
  in pure axial flow it has the closed form
  ``u = (−(s v_h − V_c) + sqrt((s v_h − V_c)² + 4 (1 + s) v_h²)) / 2``, u = v_i + V_c.
  The recorded v_i and P_a are then momentum theory at the thrust τ T_h, i.e.
  with v_h replaced by v_h √τ.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import float64, vectorize

from factors import kinematics, momentum, motor
from factorwind.errors import FactorwindError

ESC_TIME_CONSTANT = 0.025  # s, first-order speed loop of a typical BLDC ESC under load
_MAX_ITER = 80
_RTOL = 1e-14


@vectorize([float64(float64, float64, float64, float64, float64)], cache=True)
def _thrust_ratio_ufunc(v_h, v_xy, v_c, slope, lift):
    """τ = T / T_h of the thrust law (module docstring); ``lift`` is k_h V_xy² / T_h."""
    if not v_h > 0.0:
        return 1.0
    a2 = (v_xy / v_h) ** 2
    c = v_c / v_h
    base = 1.0 + slope + lift - slope * c  # τ at x = 0
    if not base > 0.0:
        return 0.0  # the law leaves no thrust (a climb far beyond the hover inflow)
    lo, hi = 0.0, max(0.0, -c) + 1.0
    for _ in range(_MAX_ITER):  # grow the top until h(hi) >= 0
        if hi * math.sqrt(a2 + (hi + c) ** 2) - base + slope * hi >= 0.0:
            break
        hi *= 2.0
    x = min(1.0, hi)
    for _ in range(_MAX_ITER):
        u = math.sqrt(a2 + (x + c) ** 2)
        h = x * u - base + slope * x
        if h < 0.0:
            lo = x
        else:
            hi = x
        dh = u + (x * (x + c) / u if u > 0.0 else 0.0) + slope
        if dh > 0.0:
            step = h / dh
            x_new = x - step
            if lo <= x_new <= hi:
                x = x_new
                if abs(step) <= _RTOL * max(x, 1e-300):
                    break
                continue
        x = 0.5 * (lo + hi)
    return x * math.sqrt(a2 + (x + c) ** 2)


class RotorAero(NamedTuple):
    """Rotor aerodynamics over samples, each (N, n): v_i, V_xy, V_c (effective, m/s) and P_a (W)."""

    induced_velocity: np.ndarray
    inplane_speed: np.ndarray
    climb_rate: np.ndarray
    power: np.ndarray


class RotorSet:
    """Precomputed rotor geometry and coefficients of a :class:`~factorwind.vehicle.Vehicle`.

    Wrench matrices (body FRD, 3 × n): ``force_matrix`` maps thrusts T (n,) N
    to the control force f = Σ T_k a_k; ``thrust_torque_matrix`` maps them to
    Σ r_k × T_k a_k (N m); ``reaction_matrix`` maps motor torques τ_m (n,) N m
    to the reaction −Σ spin_k τ_m,k a_k.
    """

    def __init__(self, vehicle, esc_time_constant=ESC_TIME_CONSTANT):
        v = vehicle
        self.n = v.n_rotors
        self.rho = v.air_density
        self.diameters, self.areas, self.c_t = v.diameters, v.areas, v.c_t
        self.k_q0, self.k_q1, self.inertia = v.k_q0, v.k_q1, v.rotor_inertia
        self.figure_of_merit = v.figure_of_merit
        self.positions, self.axes, self.body_to_rotor = (
            v.rotor_positions,
            v.rotor_axes,
            v.body_to_rotor,
        )
        self.thrust_coeff = (
            self.rho * self.diameters**4 * self.c_t
        )  # T = thrust_coeff ϖ², N/(rad/s)²
        self.force_matrix = self.axes.T.copy()
        self.thrust_torque_matrix = np.cross(self.positions, self.axes).T.copy()
        self.reaction_matrix = -(v.spins[:, None] * self.axes).T.copy()
        self.esc_time_constant = float(esc_time_constant)
        self.max_torque = np.where(
            self.k_q1 > 0, self.k_q0**2 / (4.0 * np.maximum(self.k_q1, 1e-300)), np.inf
        )
        self.upper, self.lower, self.separation = _coaxial_pairs(v)
        self._h_wrench = _h_wrench_matrices(self.positions, self.axes)

    def esc_alpha(self, dt):
        """Per-step decay e^{−dt/τ_esc} of the speed error: ϖ ← ϖ_cmd + (ϖ − ϖ_cmd) α."""
        return float(np.exp(-dt / self.esc_time_constant))

    def aerodynamics(
        self,
        R_bn,
        velocity_ned,
        wind_ned,
        omega_body,
        rotor_speed,
        *,
        coaxial_wake=0.0,
        initial=None,
        thrust_ratio=None,
    ):
        """Momentum theory at the rotors' true airspeed, vectorised over N samples.

        R_bn (N, 3, 3) body → NED; velocity_ned, wind_ned (N, 3) m/s;
        omega_body (N, 3) rad/s; rotor_speed (N, n) rad/s; ``coaxial_wake`` the
        coupling k (see the module docstring); ``initial`` a v_i guess
        broadcastable to (N, n); ``thrust_ratio`` (N, n) τ = T / T_h of the
        thrust law (None: T = T_h).  Returns :class:`RotorAero`.
        """
        v_rotor = kinematics.rotor_air_velocity(
            R_bn, velocity_ned, wind_ned, omega_body, self.positions, self.body_to_rotor
        )
        v_xy, _, v_c = kinematics.split_axial(v_rotor)
        v_h = momentum.hover_induced_velocity(self.diameters, self.c_t, rotor_speed)
        if thrust_ratio is not None:
            v_h = v_h * np.sqrt(thrust_ratio)  # momentum theory at the thrust τ T_h
        v_i = momentum.induced_velocity(v_h, v_xy, v_c, initial=initial)
        if coaxial_wake and self.lower.size:
            u, l = self.upper, self.lower
            through = np.maximum(v_i[:, u] + v_c[:, u], 1e-3)  # axial speed of the upper wake
            d = self.separation * v_xy[:, u] / through
            sweep = np.exp(-((d / (0.5 * self.diameters[u])) ** 2))
            v_c = v_c.copy()
            v_c[:, l] += coaxial_wake * v_i[:, u] * sweep
            v_i[:, l] = momentum.induced_velocity(
                v_h[:, l], v_xy[:, l], v_c[:, l], initial=v_i[:, l]
            )
        power = momentum.aero_power(self.rho, self.areas, v_h, v_xy, v_c, v_i)
        return RotorAero(v_i, v_xy, v_c, power)

    def thrust_ratio(
        self,
        R_bn,
        velocity_ned,
        wind_ned,
        omega_body,
        rotor_speed,
        *,
        inflow_thrust=0.0,
        translational_lift=0.0,
    ):
        """τ = T / T_h (N, n) of the thrust law at the rotors' true airspeed (module docstring).

        Arguments as :meth:`aerodynamics`; ``inflow_thrust`` the slope s,
        ``translational_lift`` k_h in N/(m/s)².  The coaxial wake does not enter it.
        """
        v_rotor = kinematics.rotor_air_velocity(
            R_bn, velocity_ned, wind_ned, omega_body, self.positions, self.body_to_rotor
        )
        v_xy, _, v_c = kinematics.split_axial(v_rotor)
        v_h = momentum.hover_induced_velocity(self.diameters, self.c_t, rotor_speed)
        t_h = self.thrust_coeff * np.square(rotor_speed)
        lift = translational_lift * np.square(v_xy) / np.maximum(t_h, 1e-300)
        return _thrust_ratio_ufunc(v_h, v_xy, v_c, float(inflow_thrust), lift)

    def h_force(self, airspeed_body, omega_body, rotor_speed, rotor_drag):
        """H-force of the rotors: (force (N, 3) N, torque (N, 3) N m), body FRD, summed over rotors.

        ``airspeed_body`` v_r,B (N, 3) m/s, ``omega_body`` (N, 3) rad/s,
        ``rotor_speed`` (N, n) rad/s, ``rotor_drag`` k_d in N/(rad/s · m/s):
        ``f_k = −k_d ϖ_k v_∥,k`` at the hub r_k, torque ``Σ r_k × f_k``.
        """
        v = np.asarray(airspeed_body, dtype=float)[:, None, :] + np.cross(
            np.asarray(omega_body, dtype=float)[:, None, :], self.positions
        )
        inplane = v - np.einsum("nkj,kj->nk", v, self.axes)[..., None] * self.axes
        f = (-rotor_drag * np.asarray(rotor_speed, dtype=float))[..., None] * inplane
        return f.sum(axis=1), np.cross(self.positions, f).sum(axis=1)

    def h_wrench_step(self, state, rotor_speed, rotor_drag):
        """H-force wrench (6,) [force N, torque N m] body of one step; ``state`` (6,) [v_r,B m/s, ω rad/s].

        The same as :meth:`h_force` for one sample, as one product with
        per-rotor matrices precomputed: it runs at every step.
        """
        return (-rotor_drag * (rotor_speed @ self._h_wrench)).reshape(6, 6) @ state

    def motor_torque(self, rotor_speed, rotor_acceleration, power, figure_of_merit):
        """τ_m = I_r ϖ̇ + P_a / (FM ϖ) (eqs. 11, 14), N m; arrays (N, n)."""
        return self.inertia * rotor_acceleration + power / (figure_of_merit * rotor_speed)

    def current(self, torque, t=None):
        """Motor current (A) for the motor torque (N m) through eq. (10); (N, n).

        Raises FactorwindError (naming the first time in ``t``, if given)
        where the torque demand exceeds the motor model's maximum K_q0²/(4 K_q1).
        """
        over = torque > self.max_torque
        if np.any(over):
            i, k = np.argwhere(over)[0]
            when = f" at t = {t[i]:.3f} s" if t is not None else ""
            raise FactorwindError(
                f"simulation: rotor {k} needs {torque[i, k]:.3f} N m{when}, above its motor "
                f"model's maximum {self.max_torque[k]:.3f} N m (K_q0^2 / 4 K_q1)"
            )
        return motor.current_for_torque(torque, self.k_q0, self.k_q1)


def _h_wrench_matrices(positions, axes):
    """K (n, 36): per rotor the 6 × 6 map of [v_r,B, ω] to the wrench [f, r × f] of f = P (v + ω × r).

    P = I − a aᵀ keeps the in-plane part; ω × r = −[r]× ω.  So the H-force wrench
    of a step is −k_d (ϖ @ K) [v; ω].
    """
    out = []
    for r, a in zip(positions, axes, strict=True):
        P = np.eye(3) - np.outer(a, a)
        rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        K = np.block([[P, -P @ rx], [rx @ P, -rx @ P @ rx]])
        out.append(K.reshape(36))
    return np.array(out)


def _coaxial_pairs(vehicle):
    """Indices (upper (m,), lower (m,)) of coaxial pairs and their axial separation Δz (m,), m.

    The upper rotor of a pair is the one further along the common thrust axis.
    """
    names = [r.name for r in vehicle.rotors]
    upper, lower, sep = [], [], []
    pos, axes = vehicle.rotor_positions, vehicle.rotor_axes
    for k, r in enumerate(vehicle.rotors):
        if r.coaxial_partner is None:
            continue
        j = names.index(r.coaxial_partner)
        ahead = (pos[k] - pos[j]) @ axes[k]
        if ahead > 0:
            upper.append(k)
            lower.append(j)
            sep.append(ahead)
    return np.array(upper, dtype=int), np.array(lower, dtype=int), np.array(sep, dtype=float)
