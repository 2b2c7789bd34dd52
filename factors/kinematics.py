"""Rotor kinematics: each rotor's velocity relative to the air (eq. 5).

    v_k = R_pb,k ( Rᵀ (ṙ − v_w) + ω × r_k )

``R`` rotates body FRD → NED, ``ṙ`` is the ground velocity (NED, m/s), ``v_w``
the wind (NED, m/s), ``ω`` the body rate (FRD, rad/s), ``r_k`` the rotor hub
relative to the centre of gravity (FRD, m) and ``R_pb,k`` body → rotor frame
(rotor +z = thrust axis).  Shapes: N samples, n rotors.
"""

from __future__ import annotations

import numpy as np


def rotor_air_velocity(R_bn: np.ndarray, velocity_ned: np.ndarray, wind_ned: np.ndarray, omega_body: np.ndarray,
                       rotor_positions: np.ndarray, body_to_rotor: np.ndarray) -> np.ndarray:
    """v_k in each rotor frame, m/s, shape (N, n, 3).

    R_bn (N, 3, 3) body → NED; velocity_ned, wind_ned, omega_body (N, 3);
    rotor_positions (n, 3); body_to_rotor (n, 3, 3).
    """
    airspeed_body = np.einsum("nji,nj->ni", R_bn, np.asarray(velocity_ned) - np.asarray(wind_ned))
    lever = np.cross(np.asarray(omega_body)[:, None, :], rotor_positions[None, :, :])
    return np.einsum("kij,nkj->nki", body_to_rotor, airspeed_body[:, None, :] + lever)


def rotor_air_velocity_jacobian_wind(R_bn: np.ndarray, body_to_rotor: np.ndarray) -> np.ndarray:
    """∂v_k/∂v_w = −R_pb,k Rᵀ, shape (N, n, 3, 3) (constant in the wind)."""
    return -np.einsum("kij,nlj->nkil", body_to_rotor, R_bn)


def split_axial(v_rotor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split rotor-frame velocities (..., 3) into (v_xy, v_xy², v_c): in-plane speed, its square, climb rate."""
    v_rotor = np.asarray(v_rotor)
    v_xy2 = v_rotor[..., 0] ** 2 + v_rotor[..., 1] ** 2
    return np.sqrt(v_xy2), v_xy2, v_rotor[..., 2]
