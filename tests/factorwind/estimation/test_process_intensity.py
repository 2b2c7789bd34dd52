"""The wind walk's intensity learned from a flight: a known simulated intensity is recovered within its σ."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.process_intensity import learn_horizontal, windowed_horizontal
from factorwind.estimation.summary import report_lines
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
# the synthetic drag is the file's exactly: floors at the sensor level, as a calibration's fit residuals would be
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)).with_settings(
    {"drag.sigma": (0.01, 0.01, 1.0), "drag.sigma_rel": 0.0})


def walk_flight(q, seed, duration=40.0):
    """A hover in a horizontal random-walk wind of density q (m/s/√s), drawn every 10 ms."""
    rng = np.random.default_rng(seed)
    tg = np.arange(0, duration + 1, 0.01)
    walk = np.cumsum(rng.normal(0, q * np.sqrt(0.01), (len(tg), 3)), axis=0) * [1, 1, 0] + [3, -2, 0.2]

    def wind(t):
        return np.stack([np.interp(t, tg, walk[:, j]) for j in range(3)], axis=1)

    return make_flight(HEXA, wind, duration=duration, seed=seed)


@pytest.mark.parametrize(("q", "seed"), [(0.1, 3), (0.4, 4), (1.5, 5)])
def test_a_known_walk_intensity_is_recovered_within_its_sigma(q, seed):
    flight = walk_flight(q, seed)
    learned = learn_horizontal(build_inputs(flight, HEXA, CFG, causal=False), HEXA)
    assert learned is not None and learned.bound is None and learned.intervals > 150
    assert abs(np.log(learned.q / q)) < 2 * learned.sigma_log
    assert learned.sigma_log < 0.15  # a 40 s flight pins it to ~10 %


def test_steady_wind_learns_a_small_walk_and_estimate_uses_it():
    flight = make_flight(HEXA, lambda t: np.c_[3 + 0 * t, -2 + 0 * t, 0.2 + 0 * t], duration=20.0, seed=6)
    exact = CFG.with_settings({"calibration.model_drag_scale_sigma": 0.0, "calibration.model_drag_area_sigma": 0.0})
    s = estimate(flight, method="online", config=exact.with_settings({"wind.learn_intensity": True}), vehicle=HEXA)
    learned = s.summary.learned_walk
    assert learned is not None and learned.q < 0.05 and learned.bound != "upper"  # the default walk is 0.2
    assert any("wind walk learned" in line for line in report_lines(s.summary))
    fixed = estimate(flight, method="online", config=exact, vehicle=HEXA)
    assert fixed.summary.learned_walk is None
    # the smaller walk is used: a steadier wind and a narrower σ
    assert np.median(s.sigma[20:, :2]) < 0.8 * np.median(fixed.sigma[20:, :2])
    assert np.std(np.diff(s.wind[20:, :2], axis=0)) < np.std(np.diff(fixed.wind[20:, :2], axis=0))


def test_the_windowed_walk_follows_a_change_of_intensity_causally():
    # a walk of density 0.1 m/s/√s for 30 s, then 1.0: each interval's q comes from the 10 s before it
    rng = np.random.default_rng(8)
    tg = np.arange(0, 61, 0.01)
    q_true = np.where(tg < 30, 0.1, 1.0)
    steps = rng.normal(0, 1, (len(tg), 3)) * (q_true * np.sqrt(0.01))[:, None] * [1, 1, 0]
    walk = np.cumsum(steps, axis=0) + [3, -2, 0.2]

    def wind(t):
        return np.stack([np.interp(t, tg, walk[:, j]) for j in range(3)], axis=1)

    flight = make_flight(HEXA, wind, duration=60.0, seed=8)
    inputs = build_inputs(flight, HEXA, CFG, causal=True)
    q = windowed_horizontal(inputs, HEXA, window=10.0, fallback=0.2)
    t = inputs.t_mid
    assert np.all(q[t < 4.8] == 0.2)  # fewer than 25 fixes: the set density
    calm, windy = q[(t > 12) & (t < 30)], q[t > 42]
    assert np.all((calm > 0.04) & (calm < 0.25)) and np.all((windy > 0.5) & (windy < 2.0))
    # causal: the change is not seen before it happens
    assert np.all(q[(t > 12) & (t < 29.9)] < 0.25)
    # the online estimate uses it: in the calm part its σ is narrower than the set walk's and still covers,
    # after the change it follows the wind better (at q = 1 both under-cover: the wind moves 0.13 m/s within
    # one 0.2 s interval, which no walk density represents)
    exact = CFG.with_settings({"calibration.model_drag_scale_sigma": 0.0, "calibration.model_drag_area_sigma": 0.0})
    s = estimate(flight, method="online", config=exact.with_settings({"wind.learn_window": 10.0}), vehicle=HEXA)
    fixed = estimate(flight, method="online", config=exact, vehicle=HEXA)

    def part(series, keep):
        err = series.wind[keep, :2] - wind(series.t[keep])[:, :2]
        cover = np.mean(np.abs(err) < 2 * series.sigma[keep, :2], axis=0)
        return np.sqrt(np.mean(err**2)), cover, np.median(series.sigma[keep, :2])

    late, calm = s.t > 42, (s.t > 12) & (s.t < 30)
    assert part(s, late)[0] < 0.9 * part(fixed, late)[0]
    _, cover, sigma = part(s, calm)
    assert np.all(cover > 0.9) and sigma < 0.7 * part(fixed, calm)[2]
