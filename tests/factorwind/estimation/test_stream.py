"""The streaming online estimator against the batch one, and its input checks."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.errors import EstimationError
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate, stream
from factorwind.estimation.stream import OnlineEstimator
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)).with_settings(
    {"calibration.power_gain_sigma": 0.0, "wind.q_horizontal": 0.6, "wind.q_vertical": 0.6})


def wind_fn(t):
    return np.c_[3 + np.sin(0.2 * t), -2 + 0 * t, 1.0 * np.sin(0.15 * t)]


@pytest.fixture(scope="module")
def flight():
    return make_flight(HEXA, wind_fn, duration=16.0, seed=11)


def _feed(est, flight, chunk=0.37):
    """Push the flight in chunks of ``chunk`` s, each stream in turn, updating after each round."""
    out, sizes = [], []
    edges = np.arange(0.0, flight.pose.t[-1] + chunk, chunk)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        for s, add in ((flight.imu, lambda m: est.add_imu(flight.imu.t[m], flight.imu.accel[m], flight.imu.gyro[m])),
                       (flight.esc, lambda m: est.add_esc(flight.esc.t[m], flight.esc.rotor_speed[m],
                                                          flight.esc.current[m])),
                       (flight.pose, lambda m: est.add_pose(flight.pose.t[m], flight.pose.position[m],
                                                            flight.pose.velocity[m], flight.pose.orientation[m]))):
            m = (s.t >= a) & (s.t < b)
            if m.any():
                add(m)
        out += est.update()
        sizes.append(max(len(b["t"]) for b in est._buf.values()))
    return out, sizes


def test_streaming_matches_the_batch_online_estimate(flight):
    f = flight
    f.pose.angular_velocity = None  # the stream takes the body rate from the gyro, as the batch then does
    batch = estimate(f, method="online", config=CFG)
    est = OnlineEstimator(HEXA, CFG)
    out, sizes = _feed(est, f)
    t = np.array([e.t for e in out])
    assert len(out) == len(batch.t) and np.allclose(t, batch.t)
    wind = np.array([e.wind for e in out])
    sigma = np.sqrt(np.einsum("kii->ki", np.array([e.covariance for e in out])))
    # the same graph, the causal filters carried across updates: the batch's values to rounding
    assert np.max(np.abs(wind - batch.wind)) < 1e-8
    np.testing.assert_allclose(sigma, batch.sigma, rtol=1e-8)
    assert est.latest.t == out[-1].t
    assert est.latency == pytest.approx(batch.summary.latency_seconds, abs=1e-3)
    # memory: the buffers hold the window, not the flight (IMU 500 Hz × (1.5 s + latency + a chunk))
    assert max(sizes[len(sizes) // 2:]) < 500 * 2.5


def test_streaming_rejects_bad_samples_with_one_line():
    est = OnlineEstimator(HEXA, CFG)
    t = np.arange(5) * 0.01
    with pytest.raises(EstimationError, match=r"add_imu: accel: expected shape \(5, 3\)"):
        est.add_imu(t, np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(EstimationError, match=r"add_esc: current: sample 2 is not finite"):
        est.add_esc(t, np.ones((5, 6)), np.where(np.arange(5)[:, None] == 2, np.nan, 1.0) * np.ones((5, 6)))
    with pytest.raises(EstimationError, match=r"add_pose: orientation: sample 0 has norm 0; expected a unit"):
        est.add_pose(t, np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 4)))
    est.add_pose(t, np.zeros((5, 3)), np.zeros((5, 3)), np.tile([1.0, 0, 0, 0], (5, 1)))
    with pytest.raises(EstimationError, match=r"add_pose: t: sample 0 .* is not after the previous one"):
        est.add_pose(t[-1:], np.zeros((1, 3)), np.zeros((1, 3)), [[1.0, 0, 0, 0]])
    with pytest.raises(EstimationError, match="angular_velocity: given in some calls"):
        est.add_pose(t[-1:] + 1, np.zeros((1, 3)), np.zeros((1, 3)), [[1.0, 0, 0, 0]], np.zeros((1, 3)))
    assert est.update() == []  # no ESC or IMU data yet: nothing to estimate, no error
    with pytest.raises(EstimationError, match="history"):
        OnlineEstimator(HEXA, CFG, history=0.2)


def test_an_unsolvable_graph_is_one_clear_error(flight):
    # a power-gain walk 1e-9 against a prior σ of 0.2: GTSAM cannot factor the system
    cfg = CFG.with_(calibration=dict(states=("force_bias", "drag", "power_gain"), power_gain_sigma=0.2,
                                     hold_power_gains=False, power_gain_walk=1e-9, power_gain_common_walk=1e-10))
    est = OnlineEstimator(HEXA, cfg)
    with pytest.raises(EstimationError, match="indeterminate") as info:
        _feed(est, flight)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("error", "match"), [
    (RuntimeError("Indeterminate linear system detected while working near variable 1 (Symbol: s0)."),
     "near the power gains"),  # GTSAM's, named
    (EstimationError("online stream: topic /pose: needs at least two samples (pose and velocity)"),
     "needs at least two samples"),  # the estimator's own
])
def test_estimates_finished_before_a_failure_come_with_the_next_update(flight, monkeypatch, error, match):
    est = OnlineEstimator(HEXA, CFG)
    step, calls = stream.online_step, []

    def failing_third(smoother, builder, j, latest):
        calls.append(float(builder.inputs.t_start[j]))
        if len(calls) == 3:
            raise error
        return step(smoother, builder, j, latest)

    monkeypatch.setattr(stream, "online_step", failing_third)
    for s, add in ((flight.imu, lambda m: est.add_imu(flight.imu.t[m], flight.imu.accel[m], flight.imu.gyro[m])),
                   (flight.esc, lambda m: est.add_esc(flight.esc.t[m], flight.esc.rotor_speed[m],
                                                      flight.esc.current[m])),
                   (flight.pose, lambda m: est.add_pose(flight.pose.t[m], flight.pose.position[m],
                                                        flight.pose.velocity[m], flight.pose.orientation[m]))):
        add(s.t < 4.0)
    with pytest.raises(EstimationError, match=match):
        est.update()
    kept = est.update()  # the two finished before the failure, then the failed interval is tried again
    assert len(kept) >= 3 and kept[0].t < kept[1].t
    assert [e.t for e in kept[:3]] == pytest.approx([c + 0.5 * est.dt for c in calls[:3]])
