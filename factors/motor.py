"""Simplified BLDC motor model (Tomić et al. 2016, eqs. 10–14), vectorised.

Units: current i_a in A, rotor speed ϖ in rad/s, rotor acceleration ϖ̇ in
rad/s², torque constant K_q0 in N m/A, K_q1 in N m/A², rotor inertia I_r in
kg m², power in W.  Every function broadcasts over samples and rotors.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def motor_torque(current: np.ndarray, k_q0: np.ndarray | float, k_q1: np.ndarray | float) -> np.ndarray:
    """τ_m = (K_q0 − K_q1 i_a) i_a (eq. 10), N m."""
    current = np.asarray(current, dtype=float)
    return (k_q0 - k_q1 * current) * current


def motor_power(current: np.ndarray, omega: np.ndarray, k_q0: np.ndarray | float,
                k_q1: np.ndarray | float) -> np.ndarray:
    """Mechanical motor power P_m = τ_m ϖ (eq. 12), W."""
    return motor_torque(current, k_q0, k_q1) * omega


def aero_power_from_esc(current: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, k_q0: np.ndarray | float,
                        k_q1: np.ndarray | float, rotor_inertia: np.ndarray | float,
                        figure_of_merit: np.ndarray | float) -> np.ndarray:
    """Aerodynamic power P_a = FM ((K_q0 − K_q1 i_a) i_a − I_r ϖ̇) ϖ (eq. 14), W."""
    return figure_of_merit * (motor_torque(current, k_q0, k_q1) - rotor_inertia * omega_dot) * omega


class AeroPowerSensitivity(NamedTuple):
    """∂P_a/∂(i_a, ϖ, ϖ̇, FM) of eq. (14): W/A, W/(rad/s), W/(rad/s²), W."""

    d_current: np.ndarray
    d_omega: np.ndarray
    d_omega_dot: np.ndarray
    d_figure_of_merit: np.ndarray


def aero_power_sensitivity(current: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, k_q0: np.ndarray | float,
                           k_q1: np.ndarray | float, rotor_inertia: np.ndarray | float,
                           figure_of_merit: np.ndarray | float) -> AeroPowerSensitivity:
    """Partial derivatives of eq. (14), used to turn sensor noise into power noise."""
    current = np.asarray(current, dtype=float)
    net_torque = motor_torque(current, k_q0, k_q1) - rotor_inertia * np.asarray(omega_dot)
    return AeroPowerSensitivity(
        d_current=figure_of_merit * (k_q0 - 2.0 * k_q1 * current) * omega,
        d_omega=figure_of_merit * net_torque,
        d_omega_dot=-figure_of_merit * rotor_inertia * np.asarray(omega),
        d_figure_of_merit=net_torque * omega,
    )


def aero_power_coaxial(p_motor: np.ndarray, p0: np.ndarray | float, beta: np.ndarray | float) -> np.ndarray:
    """The paper's coaxial fit P_a = P_0 + β P_m (Fig. 10), W."""
    return p0 + beta * np.asarray(p_motor)


def current_for_torque(torque: np.ndarray, k_q0: np.ndarray | float, k_q1: np.ndarray | float) -> np.ndarray:
    """Current that makes motor torque ``torque`` (inverse of eq. 10), A.

    Takes the smaller root of K_q1 i² − K_q0 i + τ = 0 (the one continuous
    with τ/K_q0 as K_q1 → 0).  Raises ValueError where the torque exceeds the
    model's maximum K_q0² / (4 K_q1).
    """
    torque, k_q0, k_q1 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (torque, k_q0, k_q1)))
    disc = k_q0**2 - 4.0 * k_q1 * torque
    if np.any(disc < 0):
        raise ValueError("torque above the motor model's maximum K_q0^2 / (4 K_q1)")
    # (K_q0 − sqrt(disc)) / (2 K_q1) written without cancellation: 2τ / (K_q0 + sqrt(disc)).
    return 2.0 * torque / (k_q0 + np.sqrt(disc))


def rotor_speed_dynamics(motor_torque_nm: np.ndarray, aero_torque_nm: np.ndarray,
                         rotor_inertia: np.ndarray | float) -> np.ndarray:
    """ϖ̇ = (τ_m − D_r) / I_r (eq. 11), rad/s²."""
    return (np.asarray(motor_torque_nm) - aero_torque_nm) / rotor_inertia
