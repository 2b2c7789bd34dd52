"""In-graph self-calibration of the drag model (issue 6's second part): observable only with ground motion."""

import numpy as np
import pytest

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.evaluation import metrics
from factorwind.flightlog import read_flight
from factorwind.sim import Mismatch, simulate
from factorwind.vehicle import bundled_vehicle_path, vehicle_from_toml


def _hexa(drag_scale):
    text = bundled_vehicle_path("tomic2016-hexa").read_text()
    text = text.replace("linear = [-1.5e-4, -1.5e-4, -0.5e-4]",
                        f"linear = [{-1.5e-4 * drag_scale}, {-1.5e-4 * drag_scale}, {-0.5e-4 * drag_scale}]")
    vehicle = vehicle_from_toml(text, f"hexa drag x{drag_scale}")
    assert np.isclose(vehicle.drag.linear[0, 0], -1.5e-4 * drag_scale), "the bundled hexa's drag line changed"
    return vehicle


TRUTH, FILE = _hexa(1.2), _hexa(1.0)
CONFIG = {"calibration.states": ("force_bias", "drag"), "drag.sigma_rel": 0.03, "power.horizontal": True}


def _run(tmp_path, scenario, duration, seed, **top):
    path = tmp_path / f"{scenario}.mcap"
    simulate(scenario, vehicle=TRUTH, seed=seed, duration=duration, mismatch=Mismatch.none()).write(path)
    flight = read_flight(path)
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    s = estimate(flight, method="smooth", vehicle=FILE, config=EstimatorConfig(noise=noise).with_settings(CONFIG | top))
    m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
    plain = estimate(flight, method="smooth", vehicle=FILE, config=EstimatorConfig(noise=noise).with_settings(
        CONFIG | top | {"calibration.states": ("force_bias",)}))
    m_plain = metrics(plain.t, plain.wind, plain.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
    m["rmse_uncalibrated"] = m_plain["rmse"]
    m["notes"] = s.summary.notes
    return s.summary.calibration, m


@pytest.mark.slow
def test_drag_scale_is_learned_from_legs_and_refused_in_a_yawing_hover(tmp_path):
    cal, m = _run(tmp_path, "calibration-legs", 120.0, 5)
    scale = cal["drag_scale"]
    value, sigma = np.array(scale.value[:2]), np.array(scale.sigma[:2])
    assert all(scale.determined[:2]), scale
    assert np.all(np.abs(value - 1.2) < 3 * sigma), scale  # the truth inside 3σ
    assert np.all(np.abs(value - 1.2) < np.abs(1.0 - 1.2)), scale  # nearer the truth than the file
    horizontal, uncalibrated = np.hypot(*m["rmse"][:2]), np.hypot(*m["rmse_uncalibrated"][:2])
    assert horizontal < 0.8 * uncalibrated, (horizontal, uncalibrated)

    # yawing hover, drag alone: the drag scale trades with the wind speed; the estimate refuses it (held at the
    # file's, its prior σ in the covariance) and says why, instead of guessing
    cal, m = _run(tmp_path, "paper-validation", 60.0, 5, sources=("drag",))
    assert "drag_scale" not in cal or not any(cal["drag_scale"].determined[:2]), cal.get("drag_scale")
    assert any("did not separate the drag scale from the wind" in note for note in m["notes"]), m["notes"]
    assert np.all(np.array(m["coverage_2sigma"][:2]) >= 0.9), m["coverage_2sigma"]
    # with power (figure of merit known) the rotors measure the airspeed's size, which fixes the scale in hover too
    cal, _ = _run(tmp_path, "paper-validation", 60.0, 5)
    scale = cal["drag_scale"]
    assert all(scale.determined[:2]) and np.all(np.abs(np.array(scale.value[:2]) - 1.2) < 0.1), scale
