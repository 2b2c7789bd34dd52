"""The online method over a flight read in windows against the same method over the whole flight."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.demo import SAMPLE
from factorwind.errors import EstimationError
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.chunked import ChunkedOnline, estimate_online_chunks, estimate_online_file
from factorwind.flightlog import read_flight
from factorwind.flightlog.flight import Esc, Flight, Imu, Pose
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)).with_settings(
    {"calibration.states": ("force_bias", "power_gain"),
     "wind.q_horizontal": 0.6, "wind.q_vertical": 0.6, "consistency.enabled": False})

SERIES = {"pose": Pose, "esc": Esc, "imu": Imu}


def windows(flight, seconds):
    """``flight`` cut into consecutive windows of ``seconds``, as iter_chunks yields them."""
    end = max(s.t[-1] for s in (flight.pose, flight.esc, flight.imu))
    edges = np.arange(0.0, end + 2 * seconds, seconds)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        w = Flight(path=flight.path)
        for name in ("pose", "esc", "imu"):
            s = getattr(flight, name)
            keep = (s.t >= a) & (s.t < b)
            arrays = {k: v[keep] for k, v in vars(s).items() if isinstance(v, np.ndarray) and len(v) == len(s.t)}
            setattr(w, name, SERIES[name](**arrays))
        yield w


def assert_same(chunked, batch):
    assert len(chunked.t) == len(batch.t)
    np.testing.assert_array_equal(chunked.t, batch.t)
    np.testing.assert_allclose(chunked.wind, batch.wind, rtol=0, atol=1e-9)
    np.testing.assert_allclose(chunked.covariance, batch.covariance, rtol=1e-9, atol=1e-12)
    a, b = chunked.summary, batch.summary
    assert (a.states, a.power, a.drag, a.latency_seconds, a.considered, a.notes, a.factor_failures) == (
        b.states, b.power, b.drag, b.latency_seconds, b.considered, b.notes, b.factor_failures)
    assert a.flight_seconds == pytest.approx(b.flight_seconds, abs=1e-9)
    assert a.calibration.keys() == b.calibration.keys()
    for name, state in a.calibration.items():
        np.testing.assert_allclose(state.value, b.calibration[name].value, atol=1e-9)
        np.testing.assert_allclose(state.sigma, b.calibration[name].sigma, rtol=1e-9)


def test_the_bundled_sample_read_in_windows_gives_the_whole_flight_estimate():
    flight = read_flight(SAMPLE, required=("/pose",))
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
    # the windowed path does not run the consistency tests (their re-solves need the whole flight)
    cfg = cfg.with_settings({"sources": ("power", "drag"), "consistency.enabled": False})
    assert_same(estimate_online_file(SAMPLE, flight.vehicle, cfg, seconds=7.0),
                estimate(flight, method="online", config=cfg))


@pytest.fixture(scope="module")
def flight():
    f = make_flight(HEXA, lambda t: np.c_[3 + np.sin(0.2 * t), -2 + 0 * t, np.sin(0.15 * t)], duration=24.0,
                    seed=5)
    f.pose.angular_velocity = None
    return f


@pytest.mark.parametrize(("seconds", "block"), [(0.77, 3.0), (5.0, 1.1)])
def test_a_simulated_flight_in_odd_windows_and_blocks_gives_the_whole_flight_estimate(flight, seconds, block):
    batch = estimate(flight, method="online", config=CFG)
    chunked = estimate_online_chunks(windows(flight, seconds), HEXA, CFG, block_seconds=block)
    assert_same(chunked, batch)
    assert "power_gain" in chunked.summary.calibration  # the calibration chains crossed blocks


def test_the_samples_held_are_bounded_by_the_window_not_the_flight(flight):
    run = ChunkedOnline(HEXA, CFG, block_seconds=2.0)
    held = []
    for w in windows(flight, 0.5):
        run.add(w)
        held.append(len(run.window.series["imu"].t))
    run.finish()
    bound = 500.0 * (run.history + 2.0 + 0.5 + 1.0)  # IMU rate × (history + block + window + margin)
    assert max(held) < bound < 0.6 * len(flight.imu.t)


def test_a_flight_without_pose_is_one_clear_error(flight):
    run = ChunkedOnline(HEXA, CFG)
    w = next(windows(flight, 1.0))
    w.pose = None
    run.add(w)
    with pytest.raises(EstimationError, match="/pose"):
        run.finish()
