"""Rotor kinematics: each rotor's velocity relative to the air (eq. 5).

    v_k = R_pb,k ( Rᵀ (ṙ − v_w) + ω × r_k )

``R`` rotates body FRD → NED, ``ṙ`` is the ground velocity (NED, m/s), ``v_w``
the wind (NED, m/s), ``ω`` the body rate (FRD, rad/s), ``r_k`` the rotor hub
relative to the centre of gravity (FRD, m) and ``R_pb,k`` body → rotor frame
(rotor +z = thrust axis).  Shapes: N samples, n rotors.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def rotor_air_velocity(R_bn: np.ndarray, velocity_ned: np.ndarray, wind_ned: np.ndarray, omega_body: np.ndarray,
                       rotor_positions: np.ndarray, body_to_rotor: np.ndarray) -> np.ndarray:
    """v_k in each rotor frame, m/s, shape (N, n, 3).

    R_bn (N, 3, 3) body → NED; velocity_ned, wind_ned, omega_body (N, 3) (the wind may be one (3,));
    rotor_positions (n, 3); body_to_rotor (n, 3, 3).  One compiled pass over the samples; its sums are
    taken in the order of ``np.einsum`` and ``np.cross`` (``tests/factors/test_kinematics.py`` holds them to
    the einsum form of eq. 5 bit for bit), so no (N, n, 3) temporary per term is made.
    """
    R = np.ascontiguousarray(R_bn, dtype=float)
    air = np.asarray(velocity_ned, dtype=float) - np.asarray(wind_ned, dtype=float)
    air = np.ascontiguousarray(np.broadcast_to(air, (len(R), 3)))
    omega = np.ascontiguousarray(np.broadcast_to(np.asarray(omega_body, dtype=float), (len(R), 3)))
    positions = np.ascontiguousarray(rotor_positions, dtype=float)
    out = np.empty((len(R), len(positions), 3))
    _air_velocity_kernel(R, air, omega, positions, np.ascontiguousarray(body_to_rotor, dtype=float), out)
    return out


@njit(cache=True)
def _air_velocity_kernel(R, v, omega, r, P, out):  # pragma: no cover - compiled
    for n in range(R.shape[0]):
        # Rᵀ (ṙ − v_w): einsum("nji,nj->ni") adds its three terms in order
        a0 = (R[n, 0, 0] * v[n, 0] + R[n, 1, 0] * v[n, 1]) + R[n, 2, 0] * v[n, 2]
        a1 = (R[n, 0, 1] * v[n, 0] + R[n, 1, 1] * v[n, 1]) + R[n, 2, 1] * v[n, 2]
        a2 = (R[n, 0, 2] * v[n, 0] + R[n, 1, 2] * v[n, 1]) + R[n, 2, 2] * v[n, 2]
        o0, o1, o2 = omega[n, 0], omega[n, 1], omega[n, 2]
        for k in range(r.shape[0]):
            # ω × r_k as np.cross takes it, then R_pb,k (…) in einsum's (x₀ + x₂) + x₁
            u0 = a0 + (o1 * r[k, 2] - o2 * r[k, 1])
            u1 = a1 + (o2 * r[k, 0] - o0 * r[k, 2])
            u2 = a2 + (o0 * r[k, 1] - o1 * r[k, 0])
            for i in range(3):
                out[n, k, i] = (P[k, i, 0] * u0 + P[k, i, 2] * u2) + P[k, i, 1] * u1


def rotor_air_velocity_jacobian_wind(R_bn: np.ndarray, body_to_rotor: np.ndarray) -> np.ndarray:
    """∂v_k/∂v_w = −R_pb,k Rᵀ, shape (N, n, 3, 3) (constant in the wind)."""
    return -np.einsum("kij,nlj->nkil", body_to_rotor, R_bn)


def split_axial(v_rotor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split rotor-frame velocities (..., 3) into (v_xy, v_xy², v_c): in-plane speed, its square, climb rate."""
    v_rotor = np.asarray(v_rotor)
    v_xy2 = v_rotor[..., 0] ** 2 + v_rotor[..., 1] ** 2
    return np.sqrt(v_xy2), v_xy2, v_rotor[..., 2]
