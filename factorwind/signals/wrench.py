"""Control wrench from rotor speeds, and the external wrench observer (eq. 4).

Frames: body FRD.  Rotor thrust is the static T_h = ρ D⁴ C_T ϖ² along each
rotor's thrust axis (the model of ``physics.md``); the reaction torque of
rotor k is −spin_k ρ D⁵ C_Q ϖ² along its axis.
"""

from __future__ import annotations

import numpy as np

from factors.momentum import hover_thrust


def rotor_thrusts(vehicle, rotor_speed):
    """(N, n) rotor thrusts T_k in N from rotor speeds (N, n) in rad/s."""
    return hover_thrust(vehicle.air_density, vehicle.diameters, vehicle.c_t, rotor_speed)


def control_wrench(vehicle, rotor_speed, *, c_t_scale=1.0):
    """Control force f = Σ T_k a_k and torque m = Σ (r_k × T_k a_k − spin_k Q_k a_k), body FRD.

    ``rotor_speed`` (N, n) rad/s; returns force (N, 3) N and torque (N, 3) N m.
    ``c_t_scale`` multiplies every C_T (a calibration factor).
    """
    w2 = np.square(rotor_speed)
    thrust = c_t_scale * vehicle.air_density * vehicle.diameters**4 * vehicle.c_t * w2
    drag_torque = vehicle.air_density * vehicle.diameters**5 * vehicle.c_q * w2
    axes, r = vehicle.rotor_axes, vehicle.rotor_positions
    force = thrust @ axes
    torque = thrust @ np.cross(r, axes) - (drag_torque * vehicle.spins) @ axes
    return force, torque


def force_residual(vehicle, accel_body, control_force):
    """Instantaneous external force M a − f (N, 3) in N: what the observer filters."""
    return vehicle.mass * np.asarray(accel_body) - control_force


def external_force_observer(t, accel_body, control_force, mass, gain):
    """Force part of the momentum observer of eq. (4): f̂_e = ∫ K_I (M a − f − f̂_e) dt.

    ``t`` (N,) s, ``accel_body`` specific force (N, 3) m/s², ``control_force``
    (N, 3) N, ``gain`` K_I in 1/s.  The dynamics (s + K_I) f̂_e = K_I f_e are
    discretised exactly for piecewise-constant input (f̂ ← f̂ + (1 − e^{−K_I Δt})(u − f̂)),
    so the observer stays stable for any Δt.  Starts at the first input.
    """
    u = mass * np.asarray(accel_body) - np.asarray(control_force)
    t = np.asarray(t, dtype=float)
    dt = np.diff(t, prepend=t[0])
    if len(t) > 2 and np.ptp(dt[1:]) <= 1e-9 * max(dt[1], 1e-12):
        # uniform sampling: the same recursion as one IIR filter call
        from scipy.signal import lfilter  # here: the estimator imports this module, not the observer

        a = 1.0 - np.exp(-gain * dt[1])
        out, _ = lfilter([a], [1.0, a - 1.0], u, axis=0, zi=(1.0 - a) * u[:1])
        return out
    alpha = 1.0 - np.exp(-gain * dt)
    out = np.empty_like(u)
    f = u[0].copy()
    for k in range(len(u)):
        f += alpha[k] * (u[k] - f)
        out[k] = f
    return out


def external_torque_observer(t, omega_body, control_torque, inertia, gain):
    """Torque part of eq. (4): m̂_e = K_m (I ω − ∫ (m + (Iω)×ω + m̂_e) dt), body FRD, N m.

    ``omega_body`` (N, 3) rad/s, ``control_torque`` (N, 3) N m, ``inertia``
    (3, 3) kg m², ``gain`` K_m in 1/s.  Uses the paper's sign of the
    gyroscopic term ((Iω)×ω, eq. 2).
    """
    t = np.asarray(t, dtype=float)
    omega = np.asarray(omega_body, dtype=float)
    p = omega @ np.asarray(inertia).T  # angular momentum I ω
    gyro = np.cross(p, omega)
    out = np.zeros_like(omega)
    integral = p[0].copy()  # so that the estimate starts at zero
    for k in range(1, len(t)):
        dt = t[k] - t[k - 1]
        integral += (control_torque[k - 1] + gyro[k - 1] + out[k - 1]) * dt
        out[k] = gain * (p[k] - integral)
    return out


def thrust_and_speed_sum(vehicle, flight, t):
    """Control force (N, 3) body FRD, N, and Σϖ (N,) rad/s at times ``t``, from the flight's best source.

    From ``/esc`` rotor speeds when the log has them (each rotor's static
    thrust along its axis); otherwise from ``/collective_thrust``, with Σϖ
    inferred as if every rotor carried an equal share of the thrust
    (ϖ = sqrt(|T| / (n ρ D⁴ C_T)) — exact for equal rotors, and within about
    1 % for the differential thrust of normal attitude control).
    Returns (force, speed_sum, source) with source ``"esc"`` or ``"collective_thrust"``.
    """
    esc = getattr(flight, "esc", None)
    if esc is not None:
        w = np.stack([np.interp(t, esc.t, esc.rotor_speed[:, j]) for j in range(vehicle.n_rotors)], 1)
        # the force of control_wrench without its torque: drag needs no c_q or spin (a drag-only file has none)
        force = (vehicle.air_density * vehicle.diameters**4 * vehicle.c_t * np.square(w)) @ vehicle.rotor_axes
        return force, w.sum(1), "esc"
    ct = getattr(flight, "collective_thrust", None)
    if ct is None:
        raise ValueError("the flight has neither /esc nor /collective_thrust")
    force = np.stack([np.interp(t, ct.t, ct.thrust[:, j]) for j in range(3)], 1)
    per_rotor = np.linalg.norm(force, axis=1) / vehicle.n_rotors
    k = vehicle.air_density * vehicle.diameters**4 * vehicle.c_t
    speed_sum = np.sum(np.sqrt(per_rotor[:, None] / k[None, :]), axis=1)
    return force, speed_sum, "collective_thrust"
