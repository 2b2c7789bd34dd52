"""The pose at other samples' times for the stream's few samples an update: numpy slerp, no scipy objects.

:func:`~factorwind.signals.interpolation.pose_at` builds scipy ``Rotation`` / ``Slerp`` objects, whose fixed
cost (~0.5 ms) is most of an interval's when it interpolates twenty samples; :func:`pose_between` gives the
same values (the attitude by spherical linear interpolation of the body → NED rotation between the two
bracketing pose samples, the vectors linearly, ``valid`` False outside the data or inside a gap longer than
``max_gap``) with a handful of vectorised operations.  Frames: body FRD → NED; units SI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.signals.interpolation import PoseAt, gap_mask

if TYPE_CHECKING:
    from factorwind.flightlog.flight import Imu, Pose


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(N,3,3) rotation matrices of unit quaternions ``q`` (N,4) [w, x, y, z]."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)


def slerp(t_src: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit quaternions (N,4) at times ``t`` (inside [t_src[0], t_src[-1]]) between the samples ``q`` (M,4) at
    ``t_src`` (M,): the shorter arc between the two that bracket each time."""
    i = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)
    span = t_src[i + 1] - t_src[i]
    s = np.where(span > 0, (t - t_src[i]) / np.where(span > 0, span, 1.0), 0.0)
    q0, q1 = q[i], q[i + 1]
    d = np.einsum("ij,ij->i", q0, q1)
    q1 = np.where(d[:, None] < 0, -q1, q1)
    theta = np.arccos(np.clip(np.abs(d), 0.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-9  # (nearly) the same attitude: linear, then normalised
    safe = np.where(near, 1.0, sin_theta)
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / safe)
    w1 = np.where(near, s, np.sin(s * theta) / safe)
    out = w0[:, None] * q0 + w1[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _interp(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])], axis=1)


def pose_between(pose: Pose, t: np.ndarray, imu: Imu | None = None, max_gap: float = 0.1) -> PoseAt:
    """``pose_at(pose, t, gyro_t=imu.t, gyro=imu.gyro)``: the pose at times ``t`` (N,) s, the body rate from
    the pose's ``angular_velocity`` if it has one, else from the gyro of ``imu``, else zero."""
    t = np.asarray(t, dtype=float)
    tc = np.clip(t, pose.t[0], pose.t[-1])
    R_bn = quaternion_matrices(slerp(pose.t, pose.orientation, tc))
    if pose.angular_velocity is not None:
        omega = _interp(pose.t, pose.angular_velocity, tc)
    elif imu is not None:
        omega = _interp(imu.t, imu.gyro, np.clip(t, imu.t[0], imu.t[-1]))
    else:
        omega = np.zeros((len(t), 3))
    return PoseAt(position=_interp(pose.t, pose.position, tc), velocity=_interp(pose.t, pose.velocity, tc),
                  R_bn=R_bn, omega_body=omega, valid=gap_mask(pose.t, t, max_gap))
