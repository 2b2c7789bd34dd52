"""Every method of ``factorwind estimate``, graph and baseline, keeps the series contract on the bundled sample.

Graph methods: finite (K, 3) wind, symmetric positive-definite (K, 3, 3) covariance, times
increasing, a typed summary.  Baselines keep their documented contract: finite wind where they
estimate one (``drag-linear`` leaves the vertical NaN, ``px4-ekf`` writes 0 with PX4's huge
variance), and either a symmetric positive-definite covariance (``px4-ekf``) or none at all (NaN
everywhere: NEES and coverage are then skipped by ``evaluate``).
"""

import numpy as np
import pytest

from factorwind.baselines import VERTICAL_VARIANCE
from factorwind.baselines.flight import BASELINES, run_baseline
from factorwind.estimation import METHODS, EstimatorConfig, RunSummary, SensorNoise, estimate
from factorwind.flightlog import read_flight

WITH_COVARIANCE = ("px4-ekf",)


@pytest.fixture(scope="module")
def setup(sample_calibrated):
    cal = sample_calibrated.calibration
    flight = read_flight(sample_calibrated.path)
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
    return flight, cal, cfg.with_settings(cal.config_changes())


def _spd(cov):
    sym = np.allclose(cov, np.swapaxes(cov, 1, 2), rtol=1e-9, atol=1e-12)
    return sym and bool(np.all(np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, 1, 2))) > 0))


@pytest.mark.parametrize("method", METHODS)
def test_graph_methods_return_finite_wind_and_spd_covariance(setup, method):
    flight, cal, cfg = setup
    s = estimate(flight, method=method, config=cfg, calibration=cal)
    K = len(s.t)
    assert K > 100 and s.wind.shape == (K, 3) and s.covariance.shape == (K, 3, 3)
    assert np.all(np.diff(s.t) > 0)
    assert np.all(np.isfinite(s.wind)) and np.all(np.isfinite(s.covariance))
    assert _spd(s.covariance)
    assert isinstance(s.summary, RunSummary) and s.summary.states == K and s.summary.method == method
    assert s.summary.real_time_factor > 0


@pytest.mark.parametrize("method", BASELINES)
def test_baselines_keep_their_contract(setup, method):
    flight, cal, _ = setup
    s = run_baseline(flight, method, calibration=cal, stride=1.0)
    K = len(s.t)
    assert K > 10 and s.wind.shape == (K, 3) and s.covariance.shape == (K, 3, 3)
    assert np.all(np.diff(s.t) > 0)
    estimated = slice(0, 2) if s.summary.horizontal_only else slice(0, 3)
    finite = np.all(np.isfinite(s.wind[:, estimated]), axis=1)
    assert finite.mean() > 0.9
    if method == "drag-linear":
        assert np.all(np.isnan(s.wind[:, 2]))  # not estimated
    if method == "px4-ekf":  # vertical 0 with a huge variance, as PX4 reports it
        assert np.all(s.wind[:, 2] == 0.0) and np.all(s.covariance[finite, 2, 2] == VERTICAL_VARIANCE)
    if method in WITH_COVARIANCE:
        assert _spd(s.covariance[finite])
    else:
        assert np.all(np.isnan(s.covariance))
