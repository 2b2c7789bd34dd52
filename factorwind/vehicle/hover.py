"""What follows from a vehicle file: its hover operating point, per rotor.

Momentum theory (physics.md): each rotor carries an equal share of the
weight along its thrust axis, T = M g / Σ(−a_z), and spins at
ω = sqrt(T / (ρ D⁴ c_t)) rad/s; its hover induced velocity is
v_h = sqrt(T / (2 ρ A)) m/s and its ideal aerodynamic power P_a = T v_h W.
The motor model (eqs. 10–14) turns that into shaft power P_a / FM, shaft
torque P_a / (FM ω) N m and current (K_q0 − K_q1 i) i = torque, A.  The
thrust-to-weight ratio needs each rotor's ``max_speed``.  Equal thrust is an
assumption: a coaxial pair with different c_t shares the load as its yaw
balance dictates, which this does not model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from factors.momentum import hover_induced_velocity_from_thrust
from factors.motor import current_for_torque
from factorwind.errors import VehicleError
from factorwind.vehicle.model import Vehicle


@dataclass(frozen=True)
class Hover:
    """Hover operating point, arrays (n,) in rotor order; None where the file lacks what it needs."""

    thrust: np.ndarray  # N, along each rotor's axis
    speed: np.ndarray  # rad/s
    induced_velocity: np.ndarray  # m/s
    aero_power: np.ndarray  # W, ideal (momentum theory)
    shaft_power: np.ndarray | None  # W, P_a / FM
    torque: np.ndarray | None  # N m, shaft torque
    current: np.ndarray | None  # A (NaN above the motor model's maximum torque)
    c_q_power: np.ndarray | None  # W, ρ D⁵ c_q ω³: the shaft power the file's c_q implies
    thrust_to_weight: float | None  # Σ max thrust along the vertical / M g

    @property
    def rpm(self) -> np.ndarray:
        return self.speed * 60.0 / (2.0 * np.pi)


def hover(vehicle: Vehicle) -> Hover:
    """The hover operating point of ``vehicle`` (see the module docstring)."""
    lift = -vehicle.rotor_axes[:, 2]  # the upward (−z in FRD) part of each thrust axis
    if lift.sum() <= 1e-9:
        raise VehicleError(f"{vehicle.source}: field 'rotor[*].axis': no rotor thrusts upward (axis z < 0), "
                           "so the vehicle cannot hover")
    rho, d = vehicle.air_density, vehicle.diameters
    thrust = np.full(vehicle.n_rotors, vehicle.weight / lift.sum())
    speed = np.sqrt(thrust / (rho * d**4 * vehicle.c_t))
    v_h = hover_induced_velocity_from_thrust(rho, vehicle.areas, thrust)
    p_a = thrust * v_h
    rotors = vehicle.rotors
    shaft = torque = current = c_q_power = t_w = None
    if all(r.figure_of_merit is not None for r in rotors):
        shaft = p_a / vehicle.figure_of_merit
        torque = shaft / speed
        if all(r.k_q0 is not None for r in rotors):
            current = np.array([_current(t, r.k_q0, r.k_q1) for t, r in zip(torque, rotors, strict=True)])
    if all(r.c_q is not None for r in rotors):
        c_q_power = rho * d**5 * vehicle.c_q * speed**3
    w_max = vehicle.max_speeds
    if w_max is not None:
        t_w = float(np.sum(rho * d**4 * vehicle.c_t * w_max**2 * lift) / vehicle.weight)
    return Hover(thrust, speed, v_h, p_a, shaft, torque, current, c_q_power, t_w)


def _current(torque: float, k_q0: float, k_q1: float) -> float:
    try:
        return float(current_for_torque(torque, k_q0, k_q1))
    except ValueError:  # above the motor model's maximum torque K_q0² / (4 K_q1)
        return float("nan")
