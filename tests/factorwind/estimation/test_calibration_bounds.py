"""Self-calibration never hides what it could not determine, and refuses drag parameters out of bounds."""

from dataclasses import replace

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.calibration_bounds import inseparable_drag, refused_drag, undetermined_covariance
from factorwind.estimation.calibration_report import CalibrationState
from factorwind.estimation.consider import force_covariance
from factorwind.estimation.measurements import build_inputs
from factorwind.vehicle import bundled_vehicle

NOISE = SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)
HEXA = bundled_vehicle("tomic2016-hexa")


def wind_fn(t):
    return np.c_[4 + 0 * t, -2.5 + 0 * t, 0.3 + 0 * t]


def scaled_drag(k):
    return replace(HEXA, drag=replace(HEXA.drag, linear=k * np.asarray(HEXA.drag.linear)))


def _state(value, sigma, prior):
    determined = [s < 0.5 * p for s, p in zip(sigma, prior, strict=True)]
    return CalibrationState(list(value), list(sigma), list(prior), determined, "1")


def test_bounds_refuse_negative_and_far_values_only():
    prior_s, prior_c = [0.3] * 3, [0.02] * 3
    fine = {"drag_scale": _state([1.5, 0.4, 1.0], [0.1] * 3, prior_s),
            "drag_quadratic": _state([-0.01, 0.03, 0.0], [0.01] * 3, prior_c)}  # −0.01±0.01: noise around zero
    assert refused_drag(fine, HEXA) == []
    bad = {"drag_scale": _state([1.95, -0.3, 1.0], [0.1] * 3, prior_s),
           "drag_quadratic": _state([-0.05, 0.0, 0.0], [0.01] * 3, prior_c)}
    reasons = refused_drag(bad, HEXA)
    assert reasons[0] == "drag_scale x 1.95 is 3.2 prior σ from 1 (bound 3)"
    assert reasons[1].startswith("drag_scale y -0.3±0.1 is negative")
    assert reasons[2].startswith("drag_quadratic x -0.05±0.01 is negative")
    assert len(reasons) == 3


def test_a_drag_scale_undetermined_on_both_horizontal_axes_is_inseparable_from_the_wind():
    prior = [0.3] * 3
    assert inseparable_drag({"drag_scale": _state([1.1, 1.0, 1.0], [0.05, 0.2, 0.3], prior)}) == []  # x determined
    assert inseparable_drag({"force_bias": _state([0, 0, 0], [0.1] * 3, [0.1] * 3)}) == []
    why = inseparable_drag({"drag_scale": _state([1.9, 1.8, 1.0], [0.25, 0.24, 0.3], prior)})
    assert len(why) == 1 and why[0].startswith("drag_scale x 1.9±0.25, y 1.8±0.24 not determined")
    assert "did not separate the drag scale from the wind" in why[0]


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_a_yawing_hover_refuses_the_drag_scale_it_cannot_separate_from_the_wind(method):
    # a yawing hover, drag only: the drag scale trades with the wind speed, and the truth is 30 % off the file;
    # the scale is refused with a note that says why, held at the file's, and its prior σ covers the error
    flight = make_flight(scaled_drag(1.3), wind_fn, duration=20.0, seed=5)
    cfg = EstimatorConfig(noise=NOISE, sources=("drag",)).with_settings({"calibration.states": ("force_bias", "drag")})
    s = estimate(flight, method=method, config=cfg, vehicle=HEXA)
    note = next(n for n in s.summary.notes if "refused" in n)
    assert "drag_scale x" in note and "did not separate" in note
    assert "drag_scale" not in s.summary.calibration
    keep = s.t > 3
    err = s.wind[keep, :2] - wind_fn(s.t[keep])[:, :2]
    assert np.sqrt(np.mean(err**2)) > 0.4  # the wind is off by the scale's error...
    assert np.all(np.mean(np.abs(err) < 2 * s.sigma[keep, :2], axis=0) > 0.9)  # ...and its σ says so


def test_a_drag_scale_beyond_its_bound_is_held_at_the_prior_with_a_note():
    # the true linear drag is a fifth of the file's; a tight prior and a slow walk let the data pull the
    # scale beyond 3 prior σ, which is refused: the run is the one without drag-parameter states
    flight = make_flight(scaled_drag(0.2), wind_fn, duration=20.0, seed=5)
    base = {"calibration.drag_scale_sigma": 0.2, "power.horizontal": True, "wind.q_horizontal": 0.02}
    cfg = EstimatorConfig(noise=NOISE).with_settings({**base, "calibration.states": ("force_bias", "drag")})
    s = estimate(flight, method="online", config=cfg, vehicle=HEXA)
    note = next(n for n in s.summary.notes if "refused" in n)
    assert "drag_scale y" in note and "prior σ from 1 (bound 3)" in note
    assert "drag_scale" not in s.summary.calibration
    held = estimate(flight, method="online", vehicle=HEXA,
                    config=EstimatorConfig(noise=NOISE).with_settings({**base, "calibration.states": ("force_bias",)}))
    np.testing.assert_allclose(s.wind, held.wind)
    assert np.all(s.sigma[5:, :2] > held.sigma[5:, :2])  # the refused parameters' uncertainty is in the σ


def test_an_undetermined_state_adds_only_what_the_marginal_lacks_of_its_prior():
    # the smoother's marginal holds the posterior σ already: prior σ² − posterior σ² is added, not the prior
    flight = make_flight(HEXA, wind_fn, duration=5.0, seed=3)
    cfg = EstimatorConfig(noise=NOISE, sources=("drag",))
    inputs = build_inputs(flight, HEXA, cfg, causal=False)
    wind = np.tile(wind_fn(np.zeros(1)), (inputs.n_states, 1))
    prior = [0.1, 0.1, 0.0]
    none, names = undetermined_covariance(wind, inputs, HEXA, {"force_bias": _state([0, 0, 0], prior, prior)})
    assert names == ["force_bias x", "force_bias y"] and np.all(none == 0)
    part, _ = undetermined_covariance(wind, inputs, HEXA, {"force_bias": _state([0, 0, 0], [0.06, 0.08, 0.0], prior)})
    want = force_covariance(wind, inputs, HEXA, np.diag([0.1**2 - 0.06**2, 0.1**2 - 0.08**2, 0.0]))
    np.testing.assert_allclose(part, want)
    assert np.any(part != 0)
