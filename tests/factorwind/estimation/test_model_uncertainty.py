"""Uncalibrated means uncertain: the vehicle file's model errors enter the wind covariance."""

from dataclasses import replace

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.calibration.model import Calibration
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.model_uncertainty import NOTE
from factorwind.estimation.summary import report_lines
from factorwind.vehicle import Uncertainty, bundled_vehicle

NOISE = SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)
HEXA = bundled_vehicle("tomic2016-hexa")
OFF = {"calibration.model_drag_scale_sigma": 0.0, "calibration.model_drag_area_sigma": 0.0,
       "calibration.model_fm_sigma": 0.0}


def wind_fn(t):
    return np.c_[4 + 0 * t, -2.5 + 0 * t, 0.3 + 0 * t]


@pytest.fixture(scope="module")
def draggy():
    """A hexacopter whose true linear drag is 30 % above its vehicle file's (1σ of the default prior)."""
    true = replace(HEXA, drag=replace(HEXA.drag, linear=1.3 * np.asarray(HEXA.drag.linear)))
    return make_flight(true, wind_fn, duration=20.0, seed=5)


def _horizontal(s, skip=3.0):
    keep = s.t > skip
    err = s.wind[keep] - wind_fn(s.t[keep])
    return err[:, :2], s.sigma[keep][:, :2]


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_a_drag_scale_off_by_its_sigma_is_covered_only_with_the_model_uncertainty(draggy, method):
    cfg = EstimatorConfig(noise=NOISE)
    s = estimate(draggy, method=method, config=cfg, vehicle=HEXA)
    blind = estimate(draggy, method=method, config=cfg.with_settings(OFF), vehicle=HEXA)
    np.testing.assert_allclose(s.wind, blind.wind)  # considers change the σ, never the estimate
    err, sig = _horizontal(s)
    err_b, sig_b = _horizontal(blind)
    # the wind is under-read by the drag scale's error: ~30 % of the airspeed (4.7 m/s here)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) > 0.6
    assert np.mean(np.abs(err_b) < 2 * sig_b) < 0.5  # the file taken as exact: overconfident
    assert np.all(np.mean(np.abs(err) < 2 * sig, axis=0) > 0.9)
    assert np.all(np.median(sig, axis=0) < 3 * np.sqrt(np.mean(err**2, axis=0)))  # wide enough, not unbounded
    assert s.summary.model is not None and s.summary.model.drag_scale == 0.3
    assert blind.summary.model is None


def test_the_summary_and_the_report_say_uncalibrated(draggy):
    s = estimate(draggy, method="online", config=EstimatorConfig(noise=NOISE), vehicle=HEXA)
    assert s.summary.to_dict()["model"] == {"drag_scale": 0.3, "drag_area": 0.02, "figure_of_merit": 0.1,
                                            "from_file": ()}
    line = next(x for x in report_lines(s.summary) if NOTE in x)
    assert "linear drag ±30 %" in line and "figure of merit ±10 %" in line


def test_estimated_drag_parameters_are_not_considered_again(draggy):
    cfg = EstimatorConfig(noise=NOISE).with_settings({"calibration.states": ("force_bias", "drag")})
    s = estimate(draggy, method="online", config=cfg, vehicle=HEXA)
    assert s.summary.model is not None and s.summary.model.drag_scale is None


def test_a_calibrated_run_is_unchanged(draggy):
    cal = Calibration(vehicle=HEXA.name, n_rotors=HEXA.n_rotors)  # fits nothing: the file's figures stay
    cfg = EstimatorConfig(noise=NOISE)
    s = estimate(draggy, method="online", config=cfg, vehicle=HEXA, calibration=cal)
    blind = estimate(draggy, method="online", config=cfg.with_settings(OFF), vehicle=HEXA, calibration=cal)
    assert s.summary.model is None
    np.testing.assert_array_equal(s.covariance, blind.covariance)
    assert not any(NOTE in x for x in report_lines(s.summary))


def test_the_vehicle_files_own_sigma_replaces_the_defaults_and_a_set_still_wins(draggy):
    cfg = EstimatorConfig(noise=NOISE)
    stated = replace(HEXA, uncertainty=Uncertainty(drag_scale_sigma=0.05, drag_area_sigma=0.002,
                                                   force_bias_sigma=0.0))
    default = estimate(draggy, method="online", config=cfg, vehicle=HEXA)
    tight = estimate(draggy, method="online", config=cfg, vehicle=stated)
    np.testing.assert_allclose(tight.wind, default.wind)
    m = tight.summary.model
    assert m is not None and m.drag_scale == 0.05 and m.drag_area == 0.002 and m.figure_of_merit == 0.1
    assert m.from_file == ("drag_scale_sigma", "drag_area_sigma", "force_bias_sigma")
    assert tight.summary.considered.force_bias is None  # stated as 0: not considered
    line = next(x for x in report_lines(tight.summary) if NOTE in x)
    assert "linear drag ±5 %" in line and "drag_scale_sigma" in line
    # a drag scale truly 30 % off, stated as known to 5 %: the σ shrinks and the 30 % error is no longer covered
    err, sig = _horizontal(tight)
    _, sig_default = _horizontal(default)
    assert np.all(np.median(sig, axis=0) < 0.5 * np.median(sig_default, axis=0))
    assert np.mean(np.abs(err) < 2 * sig) < 0.5
    user = estimate(draggy, method="online", config=cfg.with_settings({"calibration.model_drag_scale_sigma": 0.3001}),
                    vehicle=stated)
    assert user.summary.model is not None and user.summary.model.drag_scale == 0.3001
    assert user.summary.model.from_file == ("drag_area_sigma", "force_bias_sigma")


def test_a_calibrated_run_ignores_the_vehicle_files_sigma(draggy):
    cal = Calibration(vehicle=HEXA.name, n_rotors=HEXA.n_rotors)
    stated = replace(HEXA, uncertainty=Uncertainty(drag_scale_sigma=0.05, force_bias_sigma=0.2))
    cfg = EstimatorConfig(noise=NOISE)
    a = estimate(draggy, method="online", config=cfg, vehicle=HEXA, calibration=cal)
    b = estimate(draggy, method="online", config=cfg, vehicle=stated, calibration=cal)
    np.testing.assert_array_equal(a.covariance, b.covariance)


def _without(flight, t0, t1):
    """``flight`` with no ESC or IMU samples in (t0, t1) s: no measurement there."""
    import copy

    f = copy.copy(flight)
    for stream, names in (("esc", ("t", "rotor_speed", "current")), ("imu", ("t", "accel", "gyro"))):
        s = copy.copy(getattr(flight, stream))
        keep = ~((s.t > t0) & (s.t < t1))
        for name in names:
            setattr(s, name, getattr(s, name)[keep])
        setattr(f, stream, s)
    return f


def test_over_gaps_holds_causally_and_blends_when_smoothing():
    from factorwind.estimation.consider import over_gaps

    extra = np.zeros((5, 3, 3))
    extra[0], extra[3] = np.diag([1.0, 2.0, 3.0]), np.diag([3.0, 4.0, 5.0])
    held = over_gaps(extra, causal=True)
    np.testing.assert_allclose(held[1], extra[0])
    np.testing.assert_allclose(held[2], extra[0])
    np.testing.assert_allclose(held[4], extra[3])
    blended = over_gaps(extra, causal=False)
    np.testing.assert_allclose(blended[1], np.diag([5 / 3, 8 / 3, 11 / 3]))
    np.testing.assert_allclose(blended[4], extra[3])
    # a block that starts in a gap carries the previous block's last term
    np.testing.assert_allclose(over_gaps(np.zeros((2, 3, 3)), causal=True, held=extra[3])[1], extra[3])
    np.testing.assert_array_equal(over_gaps(extra[[0, 3]], causal=True), extra[[0, 3]])


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_the_model_uncertainty_stays_over_a_gap(draggy, method):
    # a constant model error moves the wind the process model carries across a gap as much as its
    # neighbours': the σ there must not fall below theirs when the data stop
    s = estimate(_without(draggy, 10.0, 13.0), method=method, config=EstimatorConfig(noise=NOISE))
    last_before = np.flatnonzero(s.t < 9.8)[-1]
    inside = (s.t > 10.5) & (s.t < 12.5)
    assert np.min(s.sigma[inside, 0]) >= 0.9 * s.sigma[last_before, 0] > 0.5


def _per_interval_reference(wind, d, vehicle, cov_theta, scale):
    """The drag parameters' wind covariance solved one interval at a time (what the stacked solve must give)."""
    from factors.drag_factor import drag_residual_with_parameters

    out = np.zeros((len(wind), 3, 3))
    for k in np.flatnonzero(d.ok):
        if not np.all(np.isfinite(wind[k])):
            continue
        _, J, Jp = drag_residual_with_parameters(wind[k], np.zeros(3), scale, vehicle.quadratic_drag_coefficient,
                                                 d.A[k], d.b[k], d.force[k], d.R_bn[k], d.velocity[k])
        try:
            M = np.linalg.solve(J, Jp)
        except np.linalg.LinAlgError:
            continue
        out[k] = M @ cov_theta @ M.T
    return out


@pytest.mark.parametrize("singular", [False, True])
def test_the_stacked_drag_parameter_covariance_equals_the_per_interval_solves_bit_for_bit(singular):
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    from factorwind.estimation.model_uncertainty import drag_parameter_covariance

    rng, K = np.random.default_rng(3), 200
    d = SimpleNamespace(A=-0.5 * np.eye(3) - 0.3 * np.abs(rng.normal(size=(K, 3, 3))), b=rng.normal(size=(K, 3)),
                        force=rng.normal(size=(K, 3)), R_bn=Rotation.random(K, random_state=4).as_matrix(),
                        velocity=5 * rng.normal(size=(K, 3)), ok=rng.random(K) > 0.1)
    vehicle = SimpleNamespace(quadratic_drag_coefficient=np.array([0.0, 0.0, 0.0]) if singular else
                              np.array([0.01, 0.012, 0.03]))
    wind = 3 * rng.normal(size=(K, 3))
    wind[7] = np.nan  # an interval without an estimate is left at zero
    if singular:  # without quadratic drag J = s ⊙ A: a zero row makes that interval's J singular
        d.A[11, 1] = 0.0
        d.ok[11] = True
    cov = np.diag([0.09] * 3 + [1e-4] * 3)
    cov[0, 4] = cov[4, 0] = 2e-4
    scale = np.array([1.1, 0.9, 1.0])
    got = drag_parameter_covariance(wind, SimpleNamespace(drag=d), vehicle, cov, scale=scale)
    want = _per_interval_reference(wind, d, vehicle, cov, scale)
    assert np.array_equal(got, want)
    assert np.all(got[7] == 0) and np.any(got != 0)
    if singular:
        assert np.all(got[11] == 0)
