"""The factor-graph estimator on kinematic synthetic flights with known wind."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.errors import EstimationError
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.config import CalibrationSettings
from factorwind.vehicle import bundled_vehicle

NOISE = SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)
# the synthetic flights follow the vehicle file's models exactly: a vehicle as good as calibrated, whose
# model errors (considered by default without a calibration file; test_model_uncertainty.py) are zero
EXACT_MODEL = {"model_drag_scale_sigma": 0.0, "model_drag_area_sigma": 0.0, "model_fm_sigma": 0.0}
KNOWN = CalibrationSettings(**EXACT_MODEL)
HEXA = bundled_vehicle("tomic2016-hexa")


def wind_fn(t):
    return np.c_[3 + np.sin(0.2 * t), -2 + 0 * t, 1.0 * np.sin(0.15 * t)]


@pytest.fixture(scope="module")
def flight():
    return make_flight(HEXA, wind_fn, duration=24.0, seed=11)


def _errors(series, truth=wind_fn, skip=2.0):
    keep = np.isfinite(series.wind[:, 0]) & (series.t > skip)
    return series.wind[keep] - truth(series.t[keep]), series.sigma[keep]


# the synthetic flight has the vehicle file's exact figure of merit: no power-gain states.  Its wind
# changes smoothly at up to 0.2 m/s², faster than the default walk (0.2 m/s/√s) expects and too
# smoothly for the Huber tails to take it up: the walk is set to match it, as a user would.
EXACT_FM = {"noise": NOISE, "calibration.states": ("force_bias",), "calibration.power_gain_sigma": 0.0,
            "wind.q_horizontal": 0.6, "wind.q_vertical": 0.6,
            **{f"calibration.{k}": v for k, v in EXACT_MODEL.items()}}


def config(**top):
    """The exact-figure-of-merit settings, with top-level ``top`` changes."""
    return EstimatorConfig().with_settings(EXACT_FM | top)


@pytest.mark.parametrize("method", ["online", "fixed-lag", "smooth"])
def test_estimates_the_wind_with_covering_sigma(flight, method):
    s = estimate(flight, method=method, config=config())
    err, sig = _errors(s)
    rmse = np.sqrt(np.mean(err**2, axis=0))
    # causal methods: the force-bias state is still converging early in this short flight
    assert np.all(rmse < (0.1 if method == "smooth" else 0.15)), rmse
    assert np.mean(np.abs(err) < 2 * sig) > 0.9
    assert s.covariance.shape == (len(s.t), 3, 3)
    assert np.allclose(s.covariance, np.swapaxes(s.covariance, 1, 2))
    assert s.summary.power.used > 0 and s.summary.factor_failures == 0


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_figure_of_merit_uncertainty_widens_the_vertical_sigma(flight, method):
    # the unestimated common power gain enters the vertical covariance (a consider parameter)
    base = EstimatorConfig(noise=NOISE, calibration=KNOWN)
    s = estimate(flight, method=method, config=base)
    known = estimate(flight, method=method, config=base.with_(calibration={"power_gain_sigma": 0.0}))
    err, sig = _errors(s)
    assert np.median(sig[:, 2]) > 1.1 * np.median(_errors(known)[1][:, 2])
    assert np.mean(np.abs(err[:, 2]) < 2 * sig[:, 2]) > 0.9
    np.testing.assert_allclose(s.wind, known.wind)  # the estimate itself is the same
    # with power-gain states the vertical σ grows too, by estimating them
    gains = base.with_(calibration={"states": ("force_bias", "power_gain")})
    g = estimate(flight, method=method, config=gains)
    assert np.mean(np.abs(_errors(g)[0][:, 2]) < 2 * _errors(g)[1][:, 2]) > 0.9
    # estimated gains keep the power model's systematic error (power_gain_floor) in their σ
    assert min(g.summary.calibration["power_gain"].sigma) >= gains.calibration.power_gain_floor
    assert g.summary.considered.common_gain == gains.calibration.power_gain_floor


def test_smoothing_beats_online(flight):
    cfg = config()
    on = np.sqrt(np.mean(_errors(estimate(flight, method="online", config=cfg))[0] ** 2))
    sm = np.sqrt(np.mean(_errors(estimate(flight, method="smooth", config=cfg))[0] ** 2))
    assert sm < on


def test_power_adds_vertical_information_to_drag(flight):
    both = estimate(flight, method="smooth", config=config())
    drag = estimate(flight, method="smooth", config=config(sources=("drag",)))
    assert np.median(both.sigma[:, 2]) < 0.5 * np.median(drag.sigma[:, 2])
    assert np.sqrt(np.mean(_errors(both)[0][:, 2] ** 2)) < np.sqrt(np.mean(_errors(drag)[0][:, 2] ** 2))


def test_power_only_without_yaw_reports_a_large_horizontal_sigma(flight):
    still = make_flight(HEXA, lambda t: np.c_[3 + 0 * t, 0 * t, 0 * t], duration=12.0, yaw_rate=0.0, tilt=0.0, seed=2)
    cfg = EstimatorConfig(noise=NOISE, calibration=KNOWN, sources=("power",))
    s = estimate(still, method="smooth", config=cfg)
    _, sig = _errors(s)
    yawing = estimate(flight, method="smooth", config=cfg)
    _, sig_yaw = _errors(yawing)
    # flat rotors at hover see only |v_xy|: the direction is unobservable, and σ says so
    no_yaw = np.median(np.max(sig[:, :2], axis=1))
    assert no_yaw > 1.0
    assert no_yaw > 1.5 * np.median(np.max(sig_yaw[:, :2], axis=1))


def test_gap_widens_the_covariance_and_does_not_crash(flight):
    import copy

    f = copy.copy(flight)
    f.esc = copy.copy(flight.esc)
    f.imu = copy.copy(flight.imu)
    cut = (flight.esc.t > 10) & (flight.esc.t < 13)
    for name in ("t", "rotor_speed", "current"):
        setattr(f.esc, name, getattr(flight.esc, name)[~cut])
    cut_imu = (flight.imu.t > 10) & (flight.imu.t < 13)
    for name in ("t", "accel", "gyro"):
        setattr(f.imu, name, getattr(flight.imu, name)[~cut_imu])
    s = estimate(f, method="online", config=EstimatorConfig(noise=NOISE, calibration=KNOWN))
    # stamps are interval middles; online, power samples move back by the ESC filter's delay (0.11 s),
    # so the last interval of the gap already holds samples from after it
    inside = (s.t > 12.0) & (s.t < 12.7)
    before = (s.t > 8.0) & (s.t < 10.0)
    assert np.all(np.isfinite(s.wind))
    assert np.min(s.sigma[inside, 2]) > 2 * np.max(s.sigma[before, 2])


def test_vortex_ring_samples_are_counted_and_excluded():
    # a hovering hexacopter in a 6 m/s updraft puts its rotors deep in the VRS
    vrs = make_flight(HEXA, lambda t: np.c_[0 * t, 0 * t, -6.0 + 0 * t], duration=5.0, seed=3)
    s = estimate(vrs, method="smooth",
                 config=EstimatorConfig(noise=NOISE, calibration=KNOWN, sources=("power", "drag")))
    assert s.summary.power.vortex_ring > 0.9 * s.summary.power.samples
    assert np.all(np.isfinite(s.wind))


def test_missing_esc_for_power_is_one_clear_error(flight):
    import copy

    f = copy.copy(flight)
    f.esc = None
    with pytest.raises(EstimationError, match="/esc"):
        estimate(f, method="online")
    with pytest.raises(EstimationError, match="method"):
        estimate(flight, method="kalman")
    with pytest.raises(EstimationError, match="sources"):
        EstimatorConfig(sources=("sonar",))


def test_force_bias_is_not_estimated_without_heading_change():
    still = make_flight(HEXA, wind_fn, duration=8.0, yaw_rate=0.0, seed=3)
    s = estimate(still, method="online", config=EstimatorConfig(noise=NOISE, calibration=KNOWN))
    assert "force_bias" not in s.summary.calibration
    assert any("heading spans only" in n for n in s.summary.notes)
    turning = make_flight(HEXA, wind_fn, duration=8.0, yaw_rate=0.5, seed=3)
    s = estimate(turning, method="online", config=EstimatorConfig(noise=NOISE, calibration=KNOWN))
    assert "force_bias" in s.summary.calibration and not s.summary.notes
    forced = EstimatorConfig(noise=NOISE, calibration=KNOWN).with_(calibration={"force_bias_min_heading_range": 0.0})
    assert "force_bias" in estimate(still, method="online", config=forced).summary.calibration


def test_unestimated_force_bias_widens_the_horizontal_sigma():
    # a consider parameter: the bias the state would carry still moves the wind, alike at every interval
    still = make_flight(HEXA, wind_fn, duration=8.0, yaw_rate=0.0, seed=3)
    skipped = estimate(still, method="smooth", config=EstimatorConfig(noise=NOISE, calibration=KNOWN))
    ignored = estimate(still, method="smooth",
                       config=EstimatorConfig(noise=NOISE, calibration=KNOWN).with_(
                           calibration={"accel_bias_sigma": 0.0}))
    np.testing.assert_allclose(skipped.wind, ignored.wind)
    h_skipped = np.median(skipped.sigma[:, :2])
    assert h_skipped > 1.5 * np.median(ignored.sigma[:, :2])
    # about the prior's effect: σ_B / (∂f/∂w) = M σ_a / (|D| Σϖ)
    assert skipped.summary.considered.force_bias == pytest.approx(HEXA.mass * 0.05)


def _crossing(series, level):
    """Time at which the vertical estimate first passes ``level`` (linear between stamps)."""
    w = series.wind[:, 2]
    k = int(np.flatnonzero((series.t > 10.0) & (w < level))[0])
    return series.t[k - 1] + (level - w[k - 1]) / (w[k] - w[k - 1]) * (series.t[k] - series.t[k - 1])


def test_online_vertical_is_not_late_by_the_esc_filter_delay():
    from scipy.signal import butter, group_delay

    from factorwind.estimation.measurements import power_filter_delay

    # the DC group delay of the causal 2nd-order Butterworth, against scipy's
    b, a = butter(2, 2.0 / (83.0 / 2))
    assert power_filter_delay(2.0, 83.0) == pytest.approx(group_delay((b, a), [1e-4])[1][0] / 83.0, rel=0.01)
    assert power_filter_delay(50.0, 83.0) == 0.0  # above Nyquist the filter is skipped

    def updraft(t):  # 1 m/s updraft ramping in over 12-13 s
        return np.c_[3 + 0 * t, -2 + 0 * t, -np.clip(t - 12.0, 0.0, 1.0)]

    f = make_flight(HEXA, updraft, duration=20.0, seed=5)
    online = estimate(f, method="online", config=config())
    smooth = estimate(f, method="smooth", config=config())
    # stamped at the time each state stands for, power binned back by the causal filter's delay, the
    # online estimate passes mid-ramp when the truth does (without the delay it was ~0.1 s late)
    assert abs(_crossing(online, -0.5) - 12.5) < 0.05
    assert abs(_crossing(smooth, -0.5) - 12.5) < 0.05
    assert online.summary.latency_seconds == pytest.approx(0.1 + power_filter_delay(2.0, 83.0), abs=0.01)


def test_drag_alone_reports_the_vertical_as_barely_determined(flight):
    # the thrust-model error (10 % of the weight) is one error for the whole flight: through the weak
    # vertical drag it leaves the vertical wind to metres per second, and the covariance says so
    drag = estimate(flight, method="smooth", config=config(sources=("drag",)))
    both = estimate(flight, method="smooth", config=config())
    assert drag.summary.considered.thrust == pytest.approx(0.1 * HEXA.weight)
    assert both.summary.considered.thrust is None
    assert np.median(drag.sigma[:, 2]) > 1.0 > 5 * np.median(both.sigma[:, 2])
    err, sig = _errors(drag)
    assert np.mean(np.abs(err[:, 2]) < 2 * sig[:, 2]) > 0.95


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_an_unsolvable_graph_is_one_clear_error(flight, method):
    # a power-gain walk 1e-9 against a prior σ of 0.2: GTSAM's IndeterminateLinearSystemException, named
    cfg = EstimatorConfig(noise=NOISE, calibration=KNOWN).with_(calibration=dict(
        states=("force_bias", "drag", "power_gain"), power_gain_sigma=0.2, hold_power_gains=False,
        power_gain_walk=1e-9, power_gain_common_walk=1e-10))
    with pytest.raises(EstimationError, match="indeterminate near the .* walk so small") as info:
        estimate(flight, method=method, config=cfg)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("method", ["online", "fixed-lag"])
def test_a_calibration_epoch_longer_than_the_window_is_kept_while_used(flight, method):
    # 3 s epochs against the 2 s window: the smoother must not drop a bias its newest factors still use
    long_epochs = config(**{"calibration.interval": 3.0, "solver.lag": 2.0})
    s = estimate(flight, method=method, config=long_epochs)
    err, sig = _errors(s)
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.15)
    assert np.mean(np.abs(err) < 2 * sig) > 0.9
    assert "force_bias" in s.summary.calibration
