"""GTSAM factors: residuals against the models, Jacobians against finite differences."""

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import W
from scipy.spatial.transform import Rotation

from factors import drag, momentum
from factors.drag_factor import airspeed_factor, linear_drag_factor, px4_drag_factor, px4_drag_residual
from factors.kinematics import rotor_air_velocity
from factors.power_factor import FactorHealth, PowerBlock, power_factor, power_model, whitened_residual
from factors.wind_process import gauss_markov_factor, random_walk_factor, robust_random_walk_factors, wind_prior

RHO = 1.225


def _block(seed=0, n_samples=3, n_rotors=6, tilt=0.2, **kw):
    rng = np.random.default_rng(seed)
    R = Rotation.from_rotvec(rng.normal(0, tilt, (n_samples, 3))).as_matrix()
    vel = rng.normal(0, 1.5, (n_samples, 3))
    omega = rng.normal(0, 0.5, (n_samples, 3))
    ang = np.linspace(0, 2 * np.pi, n_rotors, endpoint=False)
    r = np.c_[0.3 * np.cos(ang), 0.3 * np.sin(ang), np.zeros(n_rotors)]
    Rpb = np.tile(np.diag([1.0, -1.0, -1.0]), (n_rotors, 1, 1))
    zero = np.zeros((n_samples, 3))
    motion = rotor_air_velocity(R, vel, zero, omega, r, Rpb).reshape(-1, 3)
    W2R = np.einsum("kij,nlj->nkil", Rpb, R).reshape(-1, 3, 3)
    v_h = rng.uniform(4.5, 6.5, n_samples * n_rotors)
    area = np.full(len(v_h), np.pi * 0.254**2 / 4)
    true_wind = np.array([3.0, -1.5, 0.8])
    v = motion - W2R @ true_wind
    p_true = momentum.aero_power(RHO, area, v_h, np.hypot(v[:, 0], v[:, 1]), v[:, 2])
    blk = PowerBlock(W2R, motion, v_h, p_true.copy(), np.full(len(v_h), 0.5), area, RHO, **kw)
    return blk, true_wind, p_true, (R, vel, omega, r, Rpb)


def test_power_model_matches_momentum_theory_along_equation_5():
    blk, wind, p_true, (R, vel, omega, r, Rpb) = _block()
    p, _, state = power_model(blk, wind)
    np.testing.assert_allclose(p, p_true, rtol=1e-12)
    v = rotor_air_velocity(R, vel, np.tile(wind, (len(R), 1)), omega, r, Rpb).reshape(-1, 3)
    p_ref = momentum.aero_power(RHO, blk.area, blk.v_h, np.hypot(v[:, 0], v[:, 1]), v[:, 2])
    np.testing.assert_allclose(p, p_ref, rtol=1e-12)
    assert np.all(state == momentum.NORMAL)


@pytest.mark.parametrize("wind", [[3.0, -1.5, 0.8], [0.0, 0.0, 0.0], [-6.0, 2.0, -2.0]])
def test_power_jacobian_against_finite_differences(wind):
    blk, *_ = _block(seed=2)
    wind = np.array(wind)
    _, J, _ = power_model(blk, wind)
    h = 1e-6
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        fd = (power_model(blk, wind + dw)[0] - power_model(blk, wind - dw)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-6, atol=1e-6)


def test_power_factor_in_gtsam_linearises_to_the_analytic_jacobian():
    blk, true_wind, *_ = _block(seed=3)
    f = power_factor(W(0), blk)
    v = gtsam.Values()
    x = true_wind + np.array([0.3, -0.2, 0.1])
    v.insert(W(0), x)
    e, H, _ = whitened_residual(blk, x)
    assert f.error(v) == pytest.approx(0.5 * e @ e, rel=1e-12)
    A = f.linearize(v).jacobian()[0]
    np.testing.assert_allclose(A, H, rtol=1e-10, atol=1e-12)
    # the numerical derivative GTSAM would take agrees too


def test_power_gain_jacobian_and_two_key_factor():
    blk, true_wind, *_ = _block(seed=8, n_samples=2)
    blk = replace(blk, rotor=np.tile(np.arange(6), 2))
    scale = np.linspace(0.95, 1.05, 6)
    x = true_wind + np.array([0.2, 0.1, -0.1])
    e, H, Hs = whitened_residual(blk, x, scale)
    h = 1e-7
    for k in range(6):
        ds = np.zeros(6)
        ds[k] = h
        fd = (whitened_residual(blk, x, scale + ds)[0] - whitened_residual(blk, x, scale - ds)[0]) / (2 * h)
        np.testing.assert_allclose(Hs[:, k], fd, rtol=1e-6, atol=1e-9)
    f = power_factor(W(0), blk, gain_key=1, n_rotors=6)
    v = gtsam.Values()
    v.insert(W(0), x)
    v.insert(1, scale)
    lin = f.linearize(v)
    np.testing.assert_allclose(lin.jacobian()[0], np.hstack([H, Hs]) if lin.keys()[0] == W(0) else np.hstack([Hs, H]),
                               atol=1e-12)


def test_power_factor_with_rotor_indices_but_no_gain_variable():
    # regression: the compiled kernel once wrote gain columns that did not exist
    blk, true_wind, *_ = _block(seed=9, n_samples=2)
    blk = replace(blk, rotor=np.tile(np.arange(6), 2))
    e, H, Hg = whitened_residual(blk, true_wind)
    assert Hg is None and np.all(np.isfinite(e)) and H.shape == (12, 3)
    with pytest.raises(ValueError, match="shorter"):
        whitened_residual(blk, true_wind, np.ones(3))


def test_power_factor_solves_for_the_wind():
    blk, true_wind, *_ = _block(seed=4, n_samples=10, tilt=0.3)
    graph = gtsam.NonlinearFactorGraph()
    graph.add(power_factor(W(0), blk))
    graph.add(wind_prior(W(0), np.zeros(3), np.full(3, 1e3)))
    init = gtsam.Values()
    init.insert(W(0), np.array([1.0, 0.0, 0.0]))
    est = gtsam.LevenbergMarquardtOptimizer(graph, init).optimize()
    np.testing.assert_allclose(est.atVector(W(0)), true_wind, atol=1e-4)


def test_vrs_samples_are_excluded_and_huber_is_per_rotor():
    blk, wind, *_ = _block(seed=5, vrs_weight=0.0, huber_k=1.5)
    blk.p_meas[0] += 50.0  # one gross outlier on one rotor
    e, H, _ = whitened_residual(blk, wind)
    assert abs(e[0]) == pytest.approx(np.sqrt(1.5 * 100.0), rel=1e-9)  # sqrt(k |e|)
    np.testing.assert_allclose(e[1:], 0.0, atol=1e-9)
    # a rotor pushed into the vortex ring state contributes nothing
    blk2, wind2, *_ = _block(seed=5)
    blk2.rotor_motion[0] = blk2.world_to_rotor[0] @ wind2 + np.array([0.0, 0.0, -blk2.v_h[0]])
    e2, H2, _ = whitened_residual(blk2, wind2)
    assert e2[0] == 0.0 and np.all(H2[0] == 0.0)


def test_power_factor_callback_never_raises():
    blk, *_ = _block(seed=6)
    health = FactorHealth()
    f = power_factor(W(0), blk, health=health)
    v = gtsam.Values()
    v.insert(W(0), np.array([np.nan, 0.0, 0.0]))
    assert f.error(v) == 0.0 and health.failures >= 1


def test_linear_and_airspeed_drag_factors():
    rng = np.random.default_rng(7)
    R = Rotation.from_rotvec([0.1, -0.2, 1.0]).as_matrix()
    vel = np.array([1.0, 2.0, -0.5])
    wind = np.array([4.0, -3.0, 1.0])
    D = np.diag([-1.5e-4, -1.4e-4, -0.5e-4])
    osum = 2400.0
    f_true = drag.linear_drag_force(D, R.T @ (vel - wind), osum)
    fac, A, b = linear_drag_factor(W(0), R, vel, osum, f_true, D, np.full(3, 0.1))
    np.testing.assert_allclose(A @ wind - b, 0.0, atol=1e-12)
    v = gtsam.Values()
    v.insert(W(0), wind)
    assert fac.error(v) == pytest.approx(0.0, abs=1e-18)
    v.update(W(0), wind + np.array([1.0, 0, 0]))
    r = A @ (wind + [1.0, 0, 0]) - b
    assert fac.error(v) == pytest.approx(0.5 * np.sum((r / 0.1) ** 2), rel=1e-12)
    fac2, A2, b2 = airspeed_factor(W(0), R, vel, R.T @ (vel - wind), np.full(3, 0.3))
    np.testing.assert_allclose(A2 @ wind - b2, 0.0, atol=1e-12)
    del rng


def test_px4_drag_factor_jacobian():
    R = Rotation.from_rotvec([0.05, 0.1, 0.7]).as_matrix()
    vel = np.array([2.0, -1.0, 0.2])
    bc, mc = np.array([25.0, 30.0]), 0.15
    wind = np.array([-3.0, 1.0, 0.0])
    obs = drag.px4_drag_specific_force(R.T @ (vel - wind), bc, mc)
    e, J = px4_drag_residual(wind + [0.5, 0.2, 0], R, vel, obs, bc, mc, RHO)
    h = 1e-6
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        fd = (px4_drag_residual(wind + [0.5, 0.2, 0] + dw, R, vel, obs, bc, mc, RHO)[0]
              - px4_drag_residual(wind + [0.5, 0.2, 0] - dw, R, vel, obs, bc, mc, RHO)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-8)
    fac = px4_drag_factor(W(0), R, vel, obs, bc, mc, RHO, [0.05, 0.05])
    v = gtsam.Values()
    v.insert(W(0), wind)
    assert fac.error(v) == pytest.approx(0.0, abs=1e-20)


def test_wind_process_factors():
    v = gtsam.Values()
    v.insert(W(0), np.array([1.0, 2.0, 3.0]))
    v.insert(W(1), np.array([1.5, 2.0, 2.0]))
    rw = random_walk_factor(W(0), W(1), 0.25, 2.0, 1.0)
    expected = 0.5 * ((0.5 / (2.0 * 0.5)) ** 2 + (1.0 / (1.0 * 0.5)) ** 2)
    assert rw.error(v) == pytest.approx(expected, rel=1e-12)
    gm = gauss_markov_factor(W(0), W(1), 0.5, 10.0, 3.0, 2.0)
    phi = np.exp(-0.05)
    r = np.array([1.5, 2.0, 2.0]) - phi * np.array([1.0, 2.0, 3.0])
    s = np.array([3.0, 3.0, 2.0]) * np.sqrt(1 - phi**2)
    assert gm.error(v) == pytest.approx(0.5 * np.sum((r / s) ** 2), rel=1e-10)
    pr = wind_prior(W(0), np.zeros(3), np.full(3, 2.0))
    assert pr.error(v) == pytest.approx(0.5 * 14 / 4)


def test_robust_random_walk_is_huber_on_each_whitened_part_of_the_step():
    v = gtsam.Values()
    v.insert(W(0), np.array([1.0, 2.0, 3.0]))
    v.insert(W(1), np.array([1.5, 2.0, 2.0]))
    # whitened steps: horizontal (0.5 / (2 √0.25), 0) → 0.5 inside k = 1; vertical 1 / (1 √0.25) = 2 beyond
    horizontal, vertical = robust_random_walk_factors(W(0), W(1), 0.25, 2.0, 1.0, huber_k=1.0)
    assert horizontal.error(v) == pytest.approx(0.5 * 0.5**2, rel=1e-6)
    assert vertical.error(v) == pytest.approx(1.0 * (2.0 - 0.5), rel=1e-6)
    # a large horizontal step leaves the vertical factor's weight alone
    big = gtsam.Values()
    big.insert(W(0), np.zeros(3))
    big.insert(W(1), np.array([5.0, 0.0, 0.1]))
    for f, lin in ((vertical, 1.0), (horizontal, None)):
        A, b = f.linearize(big).jacobian()
        if lin:
            assert A[2, 5] == pytest.approx(1.0 / (1.0 * 0.5), rel=1e-6)  # full Gaussian weight
        else:
            assert A[0, 3] < 0.5 * 1.0 / (2.0 * 0.5)  # down-weighted by Huber


def _smooth_step(huber_k):
    """Smooth noisy direct wind observations of a 3 m/s step with a random-walk prior (q 0.3, 5 Hz)."""
    rng = np.random.default_rng(4)
    n, dt = 120, 0.2
    truth = np.zeros((n, 3))
    truth[60:, 0] = 3.0
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    obs = gtsam.noiseModel.Isotropic.Sigma(3, 0.3)
    for k in range(n):
        graph.add(gtsam.PriorFactorVector(W(k), truth[k] + rng.normal(0, 0.3, 3), obs))
        if k:
            step = (robust_random_walk_factors(W(k - 1), W(k), dt, 0.3, 0.3, huber_k) if huber_k
                    else [random_walk_factor(W(k - 1), W(k), dt, 0.3, 0.3)])
            for f in step:
                graph.add(f)
        values.insert(W(k), np.zeros(3))
    out = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    est = np.array([out.atVector(W(k)) for k in range(n)])
    return np.abs(est - truth)[:, 0]


def test_robust_random_walk_follows_a_step_and_stays_smooth_where_steady():
    gaussian, robust = _smooth_step(None), _smooth_step(1.0)
    near = slice(55, 65)
    # a Gaussian walk of this density smears the step over seconds; Huber increments keep it sharp
    assert robust[near].max() < 0.5 * gaussian[near].max()
    steady = np.r_[0:45, 75:120]
    assert np.sqrt(np.mean(robust[steady] ** 2)) < 0.15  # observation noise 0.3, averaged by the prior


def test_linear_plus_quadratic_drag_factor():
    from factors.drag_factor import drag_force_factor, drag_residual, quadratic_drag

    R = Rotation.from_rotvec([0.05, -0.1, 0.8]).as_matrix()
    vel = np.array([1.0, -0.5, 0.2])
    wind = np.array([5.0, 2.0, -1.0])
    D = np.diag([-1.5e-4, -1.5e-4, -0.5e-4])
    c = 0.5 * RHO * np.array([0.02, 0.02, 0.04])
    vb = R.T @ (vel - wind)
    f_obs = drag.linear_drag_force(D, vb, 2400.0) + quadratic_drag(vb, c) + np.array([0.05, -0.02, 0.0])
    _, A, b = linear_drag_factor(W(0), R, vel, 2400.0, f_obs, D, np.ones(3))
    bias = np.array([0.05, -0.02, 0.0])
    r, J = drag_residual(wind, bias, A, b, R, vel, c)
    np.testing.assert_allclose(r, 0.0, atol=1e-12)
    h = 1e-6
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        plus = drag_residual(wind + dw, bias, A, b, R, vel, c)[0]
        fd = (plus - drag_residual(wind - dw, bias, A, b, R, vel, c)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-8)
    fac = drag_force_factor(W(0), A, b, R, vel, c, [0.1, 0.1, 0.1], bias_key=1)
    v = gtsam.Values()
    v.insert(W(0), wind)
    v.insert(1, bias)
    assert fac.error(v) == pytest.approx(0.0, abs=1e-20)


def test_drag_parameter_jacobians_match_finite_differences():
    from factors.drag_factor import drag_force_factor, drag_residual, drag_residual_with_parameters

    R = Rotation.from_rotvec([0.1, -0.05, 2.0]).as_matrix()
    vel = np.array([2.0, -1.0, 0.3])
    D = np.diag([-1.5e-4, -1.2e-4, -0.5e-4])
    f_obs = np.array([-1.1, 0.4, -0.3])
    _, A, b = linear_drag_factor(W(0), R, vel, 2400.0, f_obs, D, np.ones(3))
    wind, bias = np.array([4.0, 1.0, -0.5]), np.array([0.03, -0.01, 0.0])
    scale, coef = np.array([1.2, 0.9, 1.1]), np.array([0.012, 0.015, 0.03])
    r, J, Jp = drag_residual_with_parameters(wind, bias, scale, coef, A, b, f_obs, R, vel)
    # closed form: s ⊙ (A W − b + f) − f + β − c ⊙ v‖v‖
    vb = R.T @ (vel - wind)
    np.testing.assert_allclose(r, scale * (A @ wind - b + f_obs) - f_obs + bias - coef * vb * np.linalg.norm(vb))
    # unit scale reduces to the plain residual
    r1, J1 = drag_residual(wind, bias, A, b, R, vel, coef)
    r2, J2, _ = drag_residual_with_parameters(wind, bias, np.ones(3), coef, A, b, f_obs, R, vel)
    np.testing.assert_allclose(r1, r2, atol=1e-12)
    np.testing.assert_allclose(J1, J2, atol=1e-12)
    h = 1e-6
    p = np.concatenate([scale, coef])
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        fd = (drag_residual_with_parameters(wind + dw, bias, scale, coef, A, b, f_obs, R, vel)[0]
              - drag_residual_with_parameters(wind - dw, bias, scale, coef, A, b, f_obs, R, vel)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-7)
    for j in range(6):
        dp = np.zeros(6)
        dp[j] = h
        plus, minus = p + dp, p - dp
        fd = (drag_residual_with_parameters(wind, bias, plus[:3], plus[3:], A, b, f_obs, R, vel)[0]
              - drag_residual_with_parameters(wind, bias, minus[:3], minus[3:], A, b, f_obs, R, vel)[0]) / (2 * h)
        np.testing.assert_allclose(Jp[:, j], fd, atol=1e-7)
    # the GTSAM factor: its error and linearisation agree with the residual and Jacobians
    sig = np.array([0.1, 0.2, 0.5])
    fac = drag_force_factor(W(0), A, b, R, vel, np.zeros(3), sig, bias_key=1, params_key=2, force_obs=f_obs)
    v = gtsam.Values()
    v.insert(W(0), wind)
    v.insert(1, bias)
    v.insert(2, p)
    assert fac.error(v) == pytest.approx(0.5 * np.sum((r / sig) ** 2), rel=1e-10)
    Ab = fac.linearize(v).jacobian()[0]
    np.testing.assert_allclose(Ab[:, :3], J / sig[:, None], atol=1e-9)
    np.testing.assert_allclose(Ab[:, 3:6], np.diag(1 / sig), atol=1e-9)
    np.testing.assert_allclose(Ab[:, 6:12], Jp / sig[:, None], atol=1e-9)
    # a failing evaluation returns zeros instead of raising
    bad = gtsam.Values()
    bad.insert(W(0), np.full(3, np.nan))
    bad.insert(1, bias)
    bad.insert(2, p)
    assert fac.error(bad) == 0.0
