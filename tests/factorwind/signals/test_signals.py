from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from factorwind.signals.interpolation import (
    attitude_velocity_at,
    gap_mask,
    pose_at,
    quaternion_matrices,
    slerp_matrices,
)
from factorwind.signals.rotor_acceleration import derivative_noise_gain, rotor_acceleration
from factorwind.signals.wrench import control_wrench, external_force_observer, external_torque_observer
from factorwind.vehicle import bundled_vehicle


def test_pose_interpolation_slerps_attitude_and_marks_gaps():
    t = np.array([0.0, 0.01, 0.02, 0.5, 0.51])
    yaw = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    q = Rotation.from_euler("z", yaw[:, None]).as_quat(scalar_first=True)
    pose = SimpleNamespace(t=t, position=np.c_[t, 2 * t, 0 * t], velocity=np.ones((5, 3)), orientation=q,
                           angular_velocity=None)
    p = pose_at(pose, np.array([0.005, 0.015, 0.3, 0.505]))
    got = Rotation.from_matrix(p.R_bn).as_euler("ZYX")[:, 0]
    np.testing.assert_allclose(got[:2], [0.05, 0.15], atol=1e-12)
    np.testing.assert_allclose(p.position[0], [0.005, 0.01, 0.0])
    assert p.valid.tolist() == [True, True, False, True]


def test_the_attitude_and_velocity_alone_are_pose_ats_and_its_gaps_gap_masks():
    t = np.array([0.0, 0.01, 0.02, 0.5, 0.51])
    q = Rotation.from_euler("z", np.array([0.0, 0.1, 0.2, 0.3, 0.4])[:, None]).as_quat(scalar_first=True)
    pose = SimpleNamespace(t=t, position=np.c_[t, 2 * t, 0 * t], velocity=np.c_[t, -t, t * t], orientation=q,
                           angular_velocity=None)
    at = np.array([-0.1, 0.0, 0.005, 0.02, 0.3, 0.505, 0.51, 0.7])  # outside, on samples, in the gap
    R, v, ok = attitude_velocity_at(pose, at)
    full = pose_at(pose, at)
    assert np.array_equal(R, full.R_bn) and np.array_equal(v, full.velocity) and np.array_equal(ok, full.valid)
    assert ok.tolist() == gap_mask(t, at, 0.1).tolist() == [False, True, True, True, False, True, True, False]
    assert np.array_equal(R, slerp_matrices(t, q, np.clip(at, 0.0, 0.51)))


def _numpy_slerp(t_src, q, t):
    """The numpy form the compiled slerp replaced: its numbers are the reference, bit for bit."""
    def mul(a, b):
        aw, ax, ay, az = np.moveaxis(a, -1, 0)
        bw, bx, by, bz = np.moveaxis(b, -1, 0)
        return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                         aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)

    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    j = np.clip(np.searchsorted(t_src, t) - 1, 0, len(t_src) - 2)
    rel = mul(q[:-1] * [1.0, -1.0, -1.0, -1.0], q[1:])
    rel *= np.where(rel[:, :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(rel[:, 1:], axis=1)
    rel, s, angle = rel[j], s[j], (2.0 * np.arctan2(s, rel[:, 0]))[j]
    alpha = (t - t_src[j]) / (t_src[j + 1] - t_src[j])
    half = 0.5 * alpha * angle
    scale = np.where(s > 1e-12, np.sin(half) / np.where(s > 1e-12, s, 1.0), alpha)
    step = np.concatenate([np.cos(half)[:, None], rel[:, 1:] * scale[:, None]], axis=1)
    return quaternion_matrices(mul(q[j], step))


def test_the_compiled_slerp_gives_the_numpy_forms_numbers():
    rng = np.random.default_rng(5)
    t_src = np.cumsum(rng.uniform(0.005, 0.015, 400))
    q = rng.normal(size=(400, 4)) * [1.0, 0.05, 0.05, 0.3] + [3.0, 0, 0, 0]  # small steps, not unit length
    q[::7] *= -1  # sign flips: the shorter arc
    q[100:110] = q[100]  # no rotation between samples: the vanishing-angle branch
    t = np.sort(rng.uniform(t_src[0], t_src[-1], 5000))
    t[:3] = t_src[0], t_src[-1], t_src[105]
    ours = slerp_matrices(t_src, q, t)
    assert np.array_equal(ours, _numpy_slerp(t_src, q, t))
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", ours, ours), np.broadcast_to(np.eye(3), ours.shape),
                               atol=1e-14)


def test_rotor_acceleration_tracks_a_ramp_and_filters_noise():
    fs = 500 / 6
    t = np.arange(0, 10, 1 / fs)
    w = (400 + 30 * np.sin(2 * np.pi * 0.5 * t))[:, None]
    truth = 30 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t)
    zp = rotor_acceleration(t, w, causal=False)[:, 0]
    np.testing.assert_allclose(zp[20:-20], truth[20:-20], atol=1.0)
    causal = rotor_acceleration(t, w, causal=True)[:, 0]
    # the causal filter lags: it matches the truth delayed by its group delay
    assert np.max(np.abs(causal[50:] - truth[50:])) < 15
    rng = np.random.default_rng(0)
    noisy = w + rng.normal(0, 2.0, w.shape)
    raw = np.std(np.diff(noisy[:, 0]) * fs)
    filt = np.std(rotor_acceleration(t, noisy, causal=False)[:, 0][50:-50] - truth[50:-50])
    assert filt < 0.2 * raw
    assert derivative_noise_gain(fs, 8.0, causal=False) < derivative_noise_gain(fs, 8.0, causal=True)


def test_control_wrench_hover_balances_weight_and_yaw_torques_cancel():
    v = bundled_vehicle("generic-quad-x")
    w = np.sqrt(v.weight / 4 / (v.air_density * v.diameters**4 * v.c_t))[None, :]
    f, m = control_wrench(v, w)
    np.testing.assert_allclose(f[0], [0, 0, -v.weight], atol=1e-9)
    np.testing.assert_allclose(m[0], 0.0, atol=1e-9)
    # speeding up the ccw rotors yaws the body clockwise (negative about body z... which is down)
    w2 = w.copy()
    w2[0, v.spins > 0] *= 1.05
    _, m2 = control_wrench(v, w2)
    assert m2[0, 2] > 0  # reaction of ccw (about the upward axis) rotors: torque along +z_body (down)


def test_force_observer_has_first_order_dynamics():
    t = np.arange(0, 2, 0.002)
    step = np.where(t >= 0.5, 1.0, 0.0)[:, None] * np.array([[2.0, -1.0, 0.5]])
    est = external_force_observer(t, step / 1.5, np.zeros_like(step), 1.5, gain=10.0)
    k0, k = np.searchsorted(t, 0.5), np.searchsorted(t, 0.6)
    updates = k - k0 + 1  # exact discretisation: 1 − e^{−K_I Δt n} after n samples of the step
    np.testing.assert_allclose(est[k], (1 - np.exp(-10.0 * 0.002 * updates)) * np.array([2.0, -1.0, 0.5]),
                               rtol=1e-9)
    np.testing.assert_allclose(est[-1], [2.0, -1.0, 0.5], rtol=1e-6)


def test_torque_observer_recovers_a_constant_external_torque():
    inertia = np.diag([0.03, 0.03, 0.05])
    dt, n = 0.002, 3000
    m_e = np.array([0.01, -0.02, 0.005])
    omega = np.zeros((n, 3))
    for k in range(1, n):
        w = omega[k - 1]
        wdot = np.linalg.solve(inertia, np.cross(inertia @ w, w) + m_e)
        omega[k] = w + dt * wdot
    est = external_torque_observer(np.arange(n) * dt, omega, np.zeros((n, 3)), inertia, gain=20.0)
    np.testing.assert_allclose(est[-1], m_e, rtol=2e-2, atol=1e-4)


@pytest.mark.parametrize("causal", [True, False])
def test_rotor_acceleration_handles_gaps(causal):
    t = np.r_[np.arange(0, 1, 0.012), np.arange(3, 4, 0.012)]
    w = np.r_[np.full(len(np.arange(0, 1, 0.012)), 400.0), np.full(len(np.arange(3, 4, 0.012)), 500.0)][:, None]
    d = rotor_acceleration(t, w, causal=causal)
    assert np.all(np.abs(d) < 1e-9)  # the jump across the gap is not a rotor acceleration
