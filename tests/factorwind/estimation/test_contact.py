"""The /contact series' pieces: drag residuals without a contact force, the contact probability, the episodes."""

import gtsam
import numpy as np
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise
from factorwind.estimation.contact import ContactSeries, contact_episodes, drag_residuals, probability
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.symbols import FORCE_BIAS, WIND
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")


def test_drag_residuals_are_the_drag_factors_own():
    flight = make_flight(HEXA, lambda t: np.c_[3 + 0 * t, -2 + 0 * t, 0.5 + 0 * t], duration=6.0, seed=4)
    cfg = EstimatorConfig().with_settings({"noise": SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0,
                                                                velocity=0.01),
                                           "calibration.states": ("force_bias",)})
    builder = GraphBuilder(build_inputs(flight, HEXA, cfg, causal=True), cfg, HEXA)
    assert builder.chains.force_bias
    K = builder.inputs.n_states
    wind = np.random.default_rng(1).normal(size=(K, 3))
    track = {FORCE_BIAS.key(j): np.array([0.3, -0.2, 0.1]) * (1 + j) for j in set(builder.epoch.tolist())}
    r, sigma = drag_residuals(builder, wind, track)
    for k in range(0, K, 5):
        factor = builder.drag_factor(k)
        values = gtsam.Values()
        values.insert(WIND.key(k), wind[k])
        key = FORCE_BIAS.key(int(builder.epoch[k]))
        values.insert(key, track[key])
        whitened = -factor.linearize(values).jacobian()[1]
        np.testing.assert_allclose(r[k] / sigma[k], whitened, rtol=1e-9, atol=1e-9)


def test_probability_is_low_for_noise_and_high_for_a_force():
    rng = np.random.default_rng(2)
    v = np.full((10000, 3), 0.25)
    noise = probability(rng.normal(size=(10000, 3)) * 0.5, v, 30.0, 1e-3)
    assert noise.max() < 0.01
    pushed = probability(np.tile([5.0, 0.0, 0.0], (10, 1)), v[:10], 30.0, 1e-3)
    assert pushed.min() > 0.99
    assert np.all(probability(np.zeros((3, 3)), v[:3], 30.0, 0.0) == 0.0)


def test_episodes_are_held_and_probable_runs_with_their_mean_force():
    t = np.arange(10) * 0.2 + 0.1
    force = np.zeros((10, 3))
    force[2:5] = [15.0, 0.0, 0.0]
    cov = np.zeros((10, 3, 3))
    cov[2:6] = np.eye(3)
    p = np.zeros(10)
    p[2:5] = 1.0
    [e] = contact_episodes(ContactSeries(t, force, cov, p), 0.2)
    assert (round(e.start, 6), round(e.end, 6)) == (0.4, 1.0) and e.mean_force == [15.0, 0.0, 0.0]
