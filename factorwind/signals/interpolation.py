"""The pose at other sensors' times: linear for vectors, slerp for attitude.

numpy and one compiled loop (no scipy): the estimator's whole process imports what it runs, and the attitude is
interpolated only at the requested times, not over every pose sample.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


class PoseAt(NamedTuple):
    """Pose sampled at requested times; ``valid`` is False outside the pose data or inside a gap.

    position (N,3) NED m; velocity (N,3) NED m/s; R_bn (N,3,3) body → NED;
    omega_body (N,3) rad/s (NaN-free; zeros where unknown).
    """

    position: np.ndarray
    velocity: np.ndarray
    R_bn: np.ndarray
    omega_body: np.ndarray
    valid: np.ndarray


class PoseTrack(NamedTuple):
    """What every interpolation of one ``Pose`` shares: its unit quaternions ``q`` (M,4), and per pair of
    successive samples the relative rotation ``rel`` (M−1,4) on the shorter arc, the norm ``s`` of its vector
    part and its angle (M−1,) rad.  Made once by :func:`pose_track` for the pose interpolations of one block."""

    q: np.ndarray
    rel: np.ndarray
    s: np.ndarray
    angle: np.ndarray


def pose_track(pose) -> PoseTrack:
    """The :class:`PoseTrack` of a flight-log ``Pose`` (or anything with ``orientation`` (M,4) [w, x, y, z])."""
    return _track(pose.orientation)


def _track(q) -> PoseTrack:
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return PoseTrack(q, *_relative_rotations(q))


def _interp_columns(t_src, values, t):
    return np.stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])], axis=1)


def gap_mask(t_src, t, max_gap):
    """True where ``t`` falls inside [t_src[0], t_src[-1]] and not inside an interval longer than ``max_gap`` s."""
    t_src = np.asarray(t_src)
    return _gap_mask_after(t_src, t, np.searchsorted(t_src, t), max_gap)


def _gap_mask_after(t_src, t, after, max_gap):
    """gap_mask with ``after`` = np.searchsorted(t_src, t) given; wherever ``t`` is inside, that of ``t`` clipped
    to [t_src[0], t_src[-1]] is the same, so the attitude's search serves here too."""
    inside = (t >= t_src[0]) & (t <= t_src[-1])
    j = np.clip(after, 1, len(t_src) - 1)
    return inside & ((t_src[j] - t_src[j - 1]) <= max_gap)


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (..., 4) quaternions [w, x, y, z]."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(N,3,3) rotation matrices of unit quaternions ``q`` (N,4) [w, x, y, z] (body → NED for a pose)."""
    w, x, y, z = q.T
    out = np.empty((len(q), 3, 3))
    out[:, 0, 0] = w * w + x * x - y * y - z * z
    out[:, 0, 1] = 2 * (x * y - z * w)
    out[:, 0, 2] = 2 * (x * z + y * w)
    out[:, 1, 0] = 2 * (x * y + z * w)
    out[:, 1, 1] = w * w - x * x + y * y - z * z
    out[:, 1, 2] = 2 * (y * z - x * w)
    out[:, 2, 0] = 2 * (x * z - y * w)
    out[:, 2, 1] = 2 * (y * z + x * w)
    out[:, 2, 2] = w * w - x * x - y * y + z * z
    return out


def _relative_rotations(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pair of successive unit quaternions ``q`` (M,4): q_j⁻¹ ⊗ q_j+1 on the shorter arc (M−1,4), the norm
    of its vector part and its rotation angle (M−1,) rad."""
    rel = _quat_multiply(q[:-1] * [1.0, -1.0, -1.0, -1.0], q[1:])
    rel *= np.where(rel[:, :1] < 0, -1.0, 1.0)  # the shorter arc: rotation angle in [0, π]
    s = np.linalg.norm(rel[:, 1:], axis=1)
    return rel, s, 2.0 * np.arctan2(s, rel[:, 0])


def slerp_matrices(t_src: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Attitude at times ``t`` (inside [t_src[0], t_src[-1]]) as (N,3,3) matrices, by spherical linear
    interpolation of the quaternions ``q`` (M,4) [w, x, y, z] at ``t_src`` (M,) s along the shorter arc.

    The relative rotation of each pair of source samples is taken once per pair, not once per requested
    time (the sensors' times are several per pose sample); the sines and cosines are numpy's, the products
    after them one compiled pass per sample in the numpy form's order (the same numbers)."""
    return _slerp_after(t_src, _track(q), t, np.searchsorted(t_src, t))


def _slerp_after(t_src, track: PoseTrack, t, after):
    """slerp_matrices with the source's ``track`` and ``after`` = np.searchsorted(t_src, t) given."""
    q, rel, s, angle = track
    j = np.clip(after - 1, 0, len(t_src) - 2)  # t in (t_src[j], t_src[j+1]]
    alpha = (t - t_src[j]) / (t_src[j + 1] - t_src[j])
    half = 0.5 * alpha * angle[j]
    out = np.empty((len(j), 3, 3))
    _slerp_kernel(q, rel, s, j, alpha, np.sin(half), np.cos(half), out)
    return out


@njit(cache=True)
def _slerp_kernel(q, rel, s, j, alpha, sin_half, cos_half, out):  # pragma: no cover - compiled
    """q_j ⊗ [cos(αθ/2), sin(αθ/2) axis] as a matrix per sample: _quat_multiply's and quaternion_matrices'
    expressions term for term (α itself for a vanishing angle)."""
    for n in range(len(j)):
        jj = j[n]
        scale = sin_half[n] / s[jj] if s[jj] > 1e-12 else alpha[n]
        aw, ax, ay, az = q[jj, 0], q[jj, 1], q[jj, 2], q[jj, 3]
        bw, bx, by, bz = cos_half[n], rel[jj, 1] * scale, rel[jj, 2] * scale, rel[jj, 3] * scale
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        out[n, 0, 0] = w * w + x * x - y * y - z * z
        out[n, 0, 1] = 2 * (x * y - z * w)
        out[n, 0, 2] = 2 * (x * z + y * w)
        out[n, 1, 0] = 2 * (x * y + z * w)
        out[n, 1, 1] = w * w - x * x + y * y - z * z
        out[n, 1, 2] = 2 * (y * z - x * w)
        out[n, 2, 0] = 2 * (x * z - y * w)
        out[n, 2, 1] = 2 * (y * z + x * w)
        out[n, 2, 2] = w * w - x * x - y * y + z * z


def attitude_velocity_at(pose, t, *, max_gap=0.1, track: PoseTrack | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R_bn (N,3,3) body → NED, velocity (N,3) NED m/s, valid (N,)) of a flight-log ``Pose`` at times ``t``:
    :func:`pose_at`'s, without the position and body rate the drag inputs do not read.  ``track``: the pose's
    :func:`pose_track`, when several interpolations of it share one."""
    t = np.asarray(t, dtype=float)
    tc = np.clip(t, pose.t[0], pose.t[-1])
    after = np.searchsorted(pose.t, tc)
    track = pose_track(pose) if track is None else track
    return (_slerp_after(pose.t, track, tc, after), _interp_columns(pose.t, pose.velocity, tc),
            _gap_mask_after(pose.t, t, after, max_gap))


def pose_at(pose, t, *, gyro_t=None, gyro=None, max_gap=0.1, track: PoseTrack | None = None) -> PoseAt:
    """Interpolate a flight-log ``Pose`` to times ``t`` (s, same clock).

    Attitude by spherical linear interpolation of the body → NED rotation;
    position and velocity linearly.  The body rate comes from the pose's
    ``angular_velocity`` when the log has it, else from the gyro (``gyro_t``,
    ``gyro`` (M,3) body rad/s), else it is zero.  Samples farther than
    ``max_gap`` seconds from pose data are marked invalid.  ``track``: the pose's :func:`pose_track`, when
    several interpolations of it share one.
    """
    t = np.asarray(t, dtype=float)
    R_bn, velocity, valid = attitude_velocity_at(pose, t, max_gap=max_gap, track=track)  # orientation is [w, x, y, z]
    tc = np.clip(t, pose.t[0], pose.t[-1])
    if pose.angular_velocity is not None:
        omega = _interp_columns(pose.t, pose.angular_velocity, tc)
    elif gyro is not None:
        omega = _interp_columns(gyro_t, gyro, np.clip(t, gyro_t[0], gyro_t[-1]))
    else:
        omega = np.zeros((len(t), 3))
    return PoseAt(position=_interp_columns(pose.t, pose.position, tc), velocity=velocity, R_bn=R_bn,
                  omega_body=omega, valid=valid)
