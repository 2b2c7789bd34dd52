"""The rotors left after an exclusion keep the all-rotor estimate: per-rotor model errors that cancel."""

import copy

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.monitor import from_onset
from factorwind.estimation.rotor_reference import referred_power, with_power_scaled
from factorwind.vehicle import bundled_vehicle

NOISE = SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)
HEXA = bundled_vehicle("tomic2016-hexa")
SETTINGS = {"noise": NOISE, "calibration.states": ("force_bias",), "calibration.power_gain_sigma": 0.0,
            "wind.q_horizontal": 0.6, "wind.q_vertical": 0.6, "consistency.enabled": True}
STUCK = (10.0, 18.0)  # s, rotor 1 (0-based 0) current frozen
BIAS = {0: 1.08, 1: 0.92}  # per-rotor errors of the measured current that cancel in the six rotors' mean


def wind_fn(t):
    return np.c_[3 + np.sin(0.2 * t), -2 + 0 * t, 0.5 * np.sin(0.15 * t)]


def config(**settings):
    return EstimatorConfig().with_settings(SETTINGS | settings)


def _biased(flight):
    f = copy.copy(flight)
    f.esc = copy.copy(flight.esc)
    f.esc.current = flight.esc.current.copy()
    for i, b in BIAS.items():
        f.esc.current[:, i] *= b
    return f


@pytest.fixture(scope="module")
def flights():
    biased = _biased(make_flight(HEXA, wind_fn, duration=24.0, seed=23))
    stuck = copy.copy(biased)
    stuck.esc = copy.copy(biased.esc)
    stuck.esc.current = biased.esc.current.copy()
    on = (biased.esc.t >= STUCK[0]) & (biased.esc.t < STUCK[1])
    stuck.esc.current[on, 0] = biased.esc.current[np.flatnonzero(on)[0] - 1, 0]
    return biased, stuck


def _vertical_rmse(s):
    win = (s.t >= STUCK[0]) & (s.t < STUCK[1])
    return float(np.sqrt(np.mean((s.wind[win, 2] - wind_fn(s.t[win])[:, 2]) ** 2)))


def test_from_onset_extends_each_run_back():
    mask = np.zeros((10, 2), bool)
    mask[5:8, 1] = True
    out = from_onset(mask, 2)
    assert np.flatnonzero(out[:, 1]).tolist() == [3, 4, 5, 6, 7] and not out[:, 0].any()
    assert np.array_equal(from_onset(mask, 0), mask)


def test_referred_power_makes_the_reference_residual_zero_and_leaves_the_rest(flights):
    biased, _ = flights
    cfg = config()
    inputs = build_inputs(biased, HEXA, cfg, causal=True)
    builder = GraphBuilder(inputs, cfg, HEXA)
    wind = wind_fn(inputs.t_mid)
    excluded = np.zeros((inputs.n_states, builder.n), bool)
    a = int(np.searchsorted(inputs.t_start, STUCK[0]))
    excluded[a:a + 20, 0] = True
    scale = referred_power(builder, wind, {}, excluded, 5.0)
    assert np.all(scale[:a] == 1.0) and np.all(scale[a + 20:] == 1.0) and np.all(scale[a:a + 20, 0] == 1.0)
    # a current read 8 % high reads ~8 % more power: its factor takes it back (the model's own error is small)
    assert scale[a, 1] == pytest.approx(1 / 0.92, rel=0.03)
    assert np.allclose(scale[a:a + 20], scale[a]) and np.all(np.abs(scale[a, 2:] - 1.0) < 0.03)
    # applied to the reference itself, the remaining rotors' residuals there have one common ratio left
    ref = np.arange(a - 25, a)
    fixed = with_power_scaled(inputs, np.where(np.isin(np.arange(inputs.n_states), ref)[:, None], scale[a], 1.0))
    check = referred_power(GraphBuilder(fixed, cfg, HEXA), wind, {}, excluded, 5.0)
    assert np.ptp(check[a, 1:]) < 1e-9 and abs(check[a, 1] - 1.0) < 0.03
    assert referred_power(builder, wind, {}, excluded, 0.0).tolist() == np.ones_like(scale).tolist()


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_a_stuck_rotor_excluded_keeps_the_vertical_of_all_rotors(flights, method):
    biased, stuck = flights
    base = _vertical_rmse(estimate(biased, method=method, config=config()))
    s = estimate(stuck, method=method, config=config())
    assert [e.flag for e in s.summary.flag_episodes] == ["rotor 1 current frozen"]
    unreferred = _vertical_rmse(estimate(stuck, method=method, config=config(**{"consistency.reference_seconds": 0})))
    assert _vertical_rmse(s) <= 1.2 * base + 0.01
    assert unreferred > 1.5 * base  # the test can fail: without the reference the remaining rotors' bias shows


def test_a_frozen_reading_is_excluded_from_its_onset_online_and_flagged_when_found(flights):
    _, stuck = flights
    s = estimate(stuck, method="online", config=config())
    frozen = [e for e in s.summary.flag_episodes if e.flag == "rotor 1 current frozen"]
    # flagged where the test fired (0.5 s into the run, less the ESC's delay, at an interval's start), not back-dated
    assert frozen and STUCK[0] < frozen[0].start <= STUCK[0] + 0.5
    on = (stuck.esc.t >= STUCK[0]) & (stuck.esc.t < STUCK[1])
    # every sample of the constant run is out, the 0.5 s before the flag too (whole intervals: at most 0.6 s more)
    assert on.sum() <= s.summary.excluded_power_samples <= on.sum() + 0.6 * 500 / 6


def _sums_interval_by_interval(builder, wind, track, intervals):
    """The reference sums as first written: the operating point and the model per interval, np.add.at."""
    from factors.power_factor import evaluate_power
    from factorwind.estimation.consistency import track_at
    from factorwind.estimation.symbols import POWER_GAIN

    model, meas = np.zeros((len(intervals), builder.n)), np.zeros((len(intervals), builder.n))
    for row, k in enumerate(intervals):
        block = builder.inputs.power[k]
        if block is None:
            continue
        operating = builder.operating_point(k, wind[k])
        p = evaluate_power(block, wind[k], horizontal_ref=operating.horizontal_ref).p
        gain = track_at(track, k).get(POWER_GAIN.key(int(builder.epoch[k]))) if builder.chains.power_gain else None
        if gain is not None:
            p = p * np.asarray(gain)[block.rotor]
        use = operating.active
        np.add.at(model[row], block.rotor[use], p[use])
        np.add.at(meas[row], block.rotor[use], block.p_meas[use])
    return model, meas


@pytest.mark.parametrize("states", [("force_bias",), ("force_bias", "power_gain")])
def test_the_reference_sums_in_one_call_equal_them_interval_by_interval(flights, states):
    from factorwind.estimation.rotor_reference import _power_sums
    from factorwind.estimation.symbols import POWER_GAIN

    cfg = config(**{"calibration.states": states})
    inputs = build_inputs(flights[0], HEXA, cfg, causal=True)
    builder = GraphBuilder(inputs, cfg, HEXA)
    rng = np.random.default_rng(1)
    wind = np.c_[3 + 0 * inputs.t_start, -2 + 0 * inputs.t_start, 0 * inputs.t_start] + rng.normal(
        size=(inputs.n_states, 3)) * 0.5
    gains = {POWER_GAIN.key(j): 1 + 0.05 * rng.normal(size=HEXA.n_rotors) for j in range(int(builder.epoch.max()) + 1)}
    track = [gains] * inputs.n_states
    for intervals in (np.arange(inputs.n_states), np.array([5, 2, 40, 41, 90])):
        ours, theirs = _power_sums(builder, wind, track, intervals), _sums_interval_by_interval(
            builder, wind, track, intervals)
        assert np.array_equal(ours[0], theirs[0]) and np.array_equal(ours[1], theirs[1])
        assert ours[0].any()
