"""Calibration recovers coefficients that differ from the vehicle file (issue 6's first criterion)."""

import re

import numpy as np
import pytest

from factorwind.calibration import calibrate
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.evaluation import metrics
from factorwind.flightlog import read_flight
from factorwind.sim import Mismatch, simulate
from factorwind.vehicle import bundled_vehicle_path, vehicle_from_toml


def _vehicle(drag_scale, fm):
    text = bundled_vehicle_path("tomic2016-hexa").read_text()
    text = re.sub(r"figure_of_merit = [0-9.]+", f"figure_of_merit = {fm}", text)
    text = text.replace("linear = [-1.5e-4, -1.5e-4, -0.5e-4]",
                        f"linear = [{-1.5e-4 * drag_scale}, {-1.5e-4 * drag_scale}, {-0.5e-4 * drag_scale}]")
    return vehicle_from_toml(text, f"hexa drag x{drag_scale} FM {fm}")


TRUTH, FILE = _vehicle(1.2, 0.7), _vehicle(1.0, 0.6)


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    """``calibrate`` on a 240 s training flight of the mismatched vehicle, with its wind truth."""
    train = tmp_path_factory.mktemp("train") / "train.mcap"
    simulate("paper-training", vehicle=TRUTH, seed=41, duration=240.0, mismatch=Mismatch.none()).write(train)
    cal, _ = calibrate([read_flight(train)], vehicle=FILE)
    return cal


def _rmse(flight, **kw):
    """Horizontal and vertical RMSE (m/s) of a smoothed estimate, and the estimate's calibration summary."""
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    s = estimate(flight, method="smooth", config=EstimatorConfig(noise=noise).with_settings(kw.pop("cfg", {})), **kw)
    m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
    return np.hypot(*m["rmse"][:2]), m["rmse"][2], s.summary.calibration


@pytest.mark.slow
def test_calibration_recovers_a_mismatched_vehicle(tmp_path, calibration):
    truth, file, cal = TRUTH, FILE, calibration
    no_mismatch = Mismatch.none()
    # horizontal drag within 5 %; the vertical row shares its signal with the quadratic term (12 % here)
    np.testing.assert_allclose(np.diag(cal.drag_linear)[:2], np.diag(truth.drag.linear)[:2], rtol=0.05)
    np.testing.assert_allclose(cal.figure_of_merit, 0.7, rtol=0.05)

    val = tmp_path / "val.mcap"
    simulate("paper-validation", vehicle=truth, seed=42, duration=60.0, mismatch=no_mismatch).write(val)
    flight = read_flight(val)

    def rmse(**kw):  # over the three axes: (N² + E² + D²) / 3 = (horizontal² + vertical²) / 3
        h, v, _ = _rmse(flight, **kw)
        return np.sqrt((h**2 + v**2) / 3)

    with_truth = rmse(vehicle=truth)
    with_cal = rmse(vehicle=file, calibration=cal, cfg=cal.config_changes())
    uncalibrated = rmse(vehicle=file)
    assert with_cal <= 1.1 * with_truth + 0.02, (with_cal, with_truth)
    assert uncalibrated > 1.5 * with_cal, (uncalibrated, with_cal)


@pytest.mark.slow
def test_self_calibration_without_wind_truth_comes_near_the_truth_calibrated_estimate(tmp_path, calibration):
    # issue 6's second criterion: the same mismatched vehicle, a flight with legs and climbs, no wind truth used;
    # the gains from a 1 Hz whole-flight pass, held while the rest is smoothed again (the estimator's default).
    # Seeds 21 / 22 / 23 at 240 s: horizontal 0.71 / 1.17 / 0.89 and vertical 0.89 / 1.02 / 1.09 of the reference
    path = tmp_path / "legs.mcap"
    simulate("calibration-legs", vehicle=TRUTH, seed=23, duration=240.0, mismatch=Mismatch.none()).write(path)
    flight = read_flight(path)
    h_ref, v_ref, _ = _rmse(flight, vehicle=FILE, calibration=calibration, cfg=calibration.config_changes())
    h_file, v_file, _ = _rmse(flight, vehicle=FILE)
    walks = {"calibration.power_gain_walk": 2e-4, "calibration.power_gain_common_walk": 3e-5,
             "calibration.drag_scale_walk": 1e-4, "calibration.drag_quadratic_walk": 1e-5}
    h, v, cal = _rmse(flight, vehicle=FILE, cfg={
        "calibration.states": ("force_bias", "drag", "power_gain"), "calibration.power_gain_sigma": 0.2,
        "power.horizontal": True, "drag.sigma_rel": 0.03, **walks})
    assert h <= 1.2 * h_ref and v <= 1.2 * v_ref, (h, h_ref, v, v_ref)
    assert h_file > 2 * h_ref and v_file > 10 * v_ref, (h_file, v_file)  # the file alone is far off
    gain, scale = cal["power_gain"], cal["drag_scale"]
    g, g_sigma = np.array(gain.value), np.array(gain.sigma)
    assert np.all(np.abs(g - 0.6 / 0.7) < 2 * g_sigma), gain  # covered by its σ ...
    assert abs(np.mean(g) - 0.6 / 0.7) < 0.003, gain  # ... and the mean well inside it
    d, d_sigma = np.array(scale.value[:2]), np.array(scale.sigma[:2])
    assert np.all(np.abs(d - 1.2) < 2 * d_sigma) and all(scale.determined[:2]), scale
