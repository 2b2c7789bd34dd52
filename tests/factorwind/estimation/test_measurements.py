"""Input building shared between passes: the drag inputs taken from another build of the same grid."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.errors import EstimationError
from factorwind.estimation import EstimatorConfig, SensorNoise
from factorwind.estimation.measurements import build_inputs
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01))


@pytest.fixture(scope="module")
def flight():
    return make_flight(HEXA, lambda t: np.c_[2 + 0 * t, -1 + 0 * t, 0.5 + 0 * t], duration=8.0, seed=3)


def test_drag_taken_from_a_zero_phase_build_equals_the_causal_builds_own(flight):
    smooth = build_inputs(flight, HEXA, CFG, causal=False)
    own = build_inputs(flight, HEXA, CFG.with_settings({"power.esc_cutoff": 1.0}), causal=True)
    shared = build_inputs(flight, HEXA, CFG.with_settings({"power.esc_cutoff": 1.0}), causal=True, drag_from=smooth)
    for name in ("A", "b", "sigma", "ok", "R_bn", "velocity", "force"):
        np.testing.assert_array_equal(getattr(shared.drag, name), getattr(own.drag, name))
    assert shared.counts == own.counts
    assert shared.power_delay == own.power_delay > 0  # the power side is still the causal one


def test_drag_from_another_grid_is_refused(flight):
    other = build_inputs(flight, HEXA, CFG.with_settings({"state_rate": 4.0}), causal=False)
    with pytest.raises(EstimationError, match="drag_from"):
        build_inputs(flight, HEXA, CFG, causal=True, drag_from=other)


def test_the_power_model_at_the_estimates_in_one_call_equals_it_interval_by_interval(flight):
    from dataclasses import replace

    from factors.power_factor import power_model
    from factorwind.estimation.power_at import power_at_estimates

    inputs = build_inputs(flight, HEXA, CFG, causal=True)
    rng = np.random.default_rng(0)
    wind = rng.normal(size=(inputs.n_states, 3)) * 2
    wind[3] = np.nan  # an interval without a finite estimate is left out
    at = power_at_estimates(inputs, wind)
    assert at is not None and len(at.bounds) == inputs.n_states + 1
    checked = 0
    for k, block in enumerate(inputs.power):
        a, b = at.bounds[k], at.bounds[k + 1]
        if block is None or k == 3:
            assert block is not None or a == b
            continue
        p, J, state = power_model(replace(block, horizontal=True), wind[k])
        assert np.array_equal(at.ev.p[a:b], p) and np.array_equal(at.ev.J[a:b], J)
        assert np.array_equal(at.ev.state[a:b], state) and np.array_equal(at.rotor[a:b], block.rotor)
        checked += 1
    assert checked > 10


@pytest.mark.parametrize("horizontal", [False, True])
def test_the_power_counts_from_one_evaluation_equal_the_whole_flight_runs(flight, horizontal):
    from factorwind.estimation.power_at import power_counts
    from factorwind.estimation.run import power_counts as interval_by_interval

    cfg = CFG.with_settings({"power.horizontal": horizontal})
    inputs = build_inputs(flight, HEXA, cfg, causal=True)
    rng = np.random.default_rng(5)
    # winds that put some samples out of the normal working state
    wind = np.array([2.0, -1.0, 0.5]) + rng.normal(size=(inputs.n_states, 3)) * np.array([3.0, 3.0, 8.0])
    wind[2, :2] = np.nan  # a vertical-only block judges its states at zero horizontal wind
    ours, theirs = power_counts(inputs, wind), interval_by_interval(inputs, wind)
    assert ours == theirs
    assert ours.used > 0 and ours.vortex_ring + ours.windmill > 0


def test_a_long_input_is_evaluated_a_run_of_intervals_at_a_time_with_the_same_results(flight, monkeypatch):
    from factorwind.estimation import power_at
    from factorwind.estimation.consider import vertical
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.rotor_reference import power_sums

    inputs = build_inputs(flight, HEXA, CFG, causal=True)
    rng = np.random.default_rng(7)
    wind = np.array([2.0, -1.0, 0.5]) + rng.normal(size=(inputs.n_states, 3))
    cov = np.tile(np.eye(3) * 0.1, (inputs.n_states, 1, 1))
    builder = GraphBuilder(inputs, CFG, HEXA)
    whole = (vertical(wind, cov, inputs, CFG, HEXA)[0], power_sums(builder, wind, {}),
             power_at.power_counts(inputs, wind))
    monkeypatch.setattr(power_at, "CHUNK", 7)  # 40 intervals: six runs and a short one
    runs = (vertical(wind, cov, inputs, CFG, HEXA)[0], power_sums(builder, wind, {}),
            power_at.power_counts(inputs, wind))
    assert np.array_equal(whole[0], runs[0]) and whole[0].any()
    assert all(np.array_equal(a, b) for a, b in zip(whole[1], runs[1], strict=True)) and whole[1][0].any()
    assert whole[2] == runs[2]
    with pytest.raises(ValueError, match="at most 7"):
        power_at.power_at_estimates(inputs, wind)
