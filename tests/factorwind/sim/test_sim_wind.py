"""Wind fields: the protocol, schedules, Dryden statistics, and the spatial fields' formulas."""

import numpy as np
import pytest

from factorwind.sim import schedule
from factorwind.sim.wind import (
    CompositeWind,
    ConstantWind,
    Downburst,
    DrydenTurbulence,
    LambOseenVortex,
    ScheduledWind,
    ShearLayer,
    WindField,
    dryden_low_altitude,
    split_uniform,
)


def _points(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform([-50, -50, -40], [50, 50, -0.5], (n, 3))


def test_every_field_follows_the_protocol():
    t = np.linspace(0, 5, 50)
    fields = [
        ConstantWind([1, 2, 3]),
        ScheduledWind([0, 1], [[0, 0, 0], [1, 0, 0]], 0.5),
        DrydenTurbulence(0.5, 10.0, 5.0, 10.0, seed=1),
        ShearLayer((1, 0), 1, 4, 10, 3),
        Downburst((0, 0), 20, 3),
        LambOseenVortex((0, 0), 100, 10),
    ]
    for f in fields:
        assert isinstance(f, WindField)
        w = f.at(t, _points())
        assert w.shape == (50, 3) and np.all(np.isfinite(w))


def test_schedule_steps_ramps_and_smooth_transitions():
    times, values, ramps = schedule.check_knots([0, 10, 20], [[0.0], [2.0], [4.0]], [0, 0, 4])
    x = schedule.evaluate(np.array([5, 9.999, 10, 15, 20, 22, 24, 30]), times, values, ramps)[:, 0]
    np.testing.assert_allclose(x, [0, 0, 2, 2, 2, 3, 4, 4])
    lin = schedule.evaluate(np.array([21.0]), times, values, ramps, shape="linear")[0, 0]
    smooth = schedule.evaluate(np.array([21.0]), times, values, ramps)[0, 0]
    assert lin == pytest.approx(2.5) and smooth == pytest.approx(
        2 + 2 * (3 * 0.25**2 - 2 * 0.25**3)
    )
    # a smooth transition has no kink: the rate is continuous at both ends
    tt = np.array([20 - 1e-6, 20 + 1e-6, 24 - 1e-6, 24 + 1e-6])
    y = schedule.evaluate(tt, times, values, ramps)[:, 0]
    assert abs(y[1] - y[0]) < 1e-9 and abs(y[3] - y[2]) < 1e-9
    with pytest.raises(ValueError, match="overlap"):
        schedule.check_knots([0, 10, 12], [0, 1, 2], [0, 5, 0])


def test_scheduled_wind_holds_its_segments():
    w = ScheduledWind([0, 5], [[0, 0, 0], [8, 0, -2]], 2.0)
    np.testing.assert_allclose(
        w.at(np.array([0.0, 4.9, 7.0, 100.0])), [[0, 0, 0], [0, 0, 0], [8, 0, -2], [8, 0, -2]]
    )


def test_dryden_is_deterministic_per_seed():
    a = DrydenTurbulence((1, 1, 0.5), (20, 20, 5), 5.0, 60.0, seed=3).at(np.linspace(0, 60, 500))
    b = DrydenTurbulence((1, 1, 0.5), (20, 20, 5), 5.0, 60.0, seed=3).at(np.linspace(0, 60, 500))
    c = DrydenTurbulence((1, 1, 0.5), (20, 20, 5), 5.0, 60.0, seed=4).at(np.linspace(0, 60, 500))
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_dryden_has_the_documented_statistics():
    sigma, length, speed = np.array([1.2, 0.8, 0.5]), np.array([10.0, 10.0, 4.0]), 5.0
    turb = DrydenTurbulence(sigma, length, speed, 4000.0, direction=(0.0, 1.0), seed=7, dt=0.05)
    w = turb.values  # NED; u along east (the direction), v towards south (right of east), w down
    u, v, wz = w[:, 1], -w[:, 0], w[:, 2]
    np.testing.assert_allclose([u.std(), v.std(), wz.std()], sigma, rtol=0.2)
    assert abs(u.mean()) < 0.2 * sigma[0]
    # u is first order with time constant L/V: autocorrelation e^-1 one time constant apart
    lag = int(round(length[0] / speed / turb.dt))
    rho = np.corrcoef(u[:-lag], u[lag:])[0, 1]
    assert rho == pytest.approx(np.exp(-1), abs=0.1)


def test_dryden_low_altitude_follows_mil_f_8785c():
    sigma, length = dryden_low_altitude(15.0, 5.0)
    h = 15.0 / 0.3048
    assert sigma[2] == pytest.approx(0.5) and length[2] == pytest.approx(15.0)
    assert sigma[0] == pytest.approx(0.5 / (0.177 + 0.000823 * h) ** 0.4)
    assert length[0] == pytest.approx(15.0 / (0.177 + 0.000823 * h) ** 1.2)


def test_shear_layer_profile():
    f = ShearLayer((0, 1), 2.0, 6.0, 10.0, 2.0)
    w = f.at(np.zeros(3), np.array([[0, 0, -10.0], [0, 0, -100.0], [0, 0, 0.0]]))
    np.testing.assert_allclose(w[:, 1], [4.0, 6.0, 2.0 + 4.0 * (1 + np.tanh(-5)) / 2])
    np.testing.assert_allclose(w[:, [0, 2]], 0.0)


def _divergence(field, p, h=1e-4):
    div = np.zeros(len(p))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        div += (field.at(None, p + e)[:, k] - field.at(None, p - e)[:, k]) / (2 * h)
    return div


def test_downburst_is_divergence_free_smooth_and_scaled():
    f = Downburst((10.0, -5.0), 20.0, 3.0, outflow_depth=40.0, boundary_depth=2.0)
    p = _points(200)
    assert np.max(np.abs(_divergence(f, p))) < 1e-6
    core = f.at(
        None, np.array([[10.0, -5.0, -1000.0], [10.0, -5.0, 0.0], [10.0 + 1e-9, -5.0, -20]])
    )
    assert core[0, 2] == pytest.approx(3.0, rel=1e-6)  # the downdraft aloft
    np.testing.assert_allclose(core[1], 0.0, atol=1e-12)  # no flow through the ground
    assert np.all(np.isfinite(core)) and np.allclose(core[2, :2], 0.0, atol=1e-8)
    out = f.at(None, np.array([[40.0, -5.0, -3.0]]))[0]
    assert out[0] > 0 and out[2] > -1e-9  # outflow near the ground points away from the core


def test_lamb_oseen_vortex_peak_and_sense():
    f = LambOseenVortex((0, 0), 100.0, 10.0)
    r = np.linspace(0.0, 60.0, 6001)
    w = f.at(None, np.column_stack([r, np.zeros_like(r), np.full_like(r, -5)]))
    speed = np.abs(w[:, 1])
    assert speed.max() == pytest.approx(0.1017 * 100 / 10, rel=2e-3)
    assert r[speed.argmax()] == pytest.approx(11.21, abs=0.02)
    assert w[100, 1] > 0  # north of the centre the air moves east: clockwise seen from above
    assert np.max(np.abs(_divergence(f, _points()))) < 1e-6


def test_composite_sums_and_splits():
    a, b, c = ConstantWind([1, 0, 0]), ShearLayer((1, 0), 0, 2, 5, 1), ConstantWind([0, 0, 1])
    comp = CompositeWind(a, CompositeWind(b, c))
    p = _points(5)
    np.testing.assert_allclose(
        comp.at(np.zeros(5), p), a.at(np.zeros(5)) + b.at(None, p) + c.at(None)
    )
    assert not comp.uniform and CompositeWind(a, c).uniform
    uniform, spatial = split_uniform(comp)
    assert uniform == [a, c] and spatial == [b]


def test_sine_wind_is_its_formula():
    from factorwind.sim.wind import SineWind

    w = SineWind([8.0, 0.0, 0.5], [2.4, 0.0, 0.0], 1.0, phase=0.3)
    t = np.linspace(0, 20, 101)
    expected = np.column_stack([8.0 + 2.4 * np.sin(t + 0.3), np.zeros_like(t), np.full_like(t, 0.5)])
    np.testing.assert_allclose(w.at(t, None), expected, rtol=1e-14)
    assert w.uniform
