"""Consistency tests, sensor faults and contact flags on kinematic synthetic flights with known wind."""

import numpy as np
import pytest
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.consistency import IntervalStatistics, window_sum, windowed_test
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.monitor import AMBIGUOUS, CONTACT, episodes, frozen_rotors
from factorwind.vehicle import bundled_vehicle

NOISE = SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01)
HEXA = bundled_vehicle("tomic2016-hexa")
SETTINGS = {"noise": NOISE, "calibration.states": ("force_bias",), "calibration.power_gain_sigma": 0.0,
            "wind.q_horizontal": 0.6, "wind.q_vertical": 0.6, "consistency.enabled": True}
PUSH = (10.0, 13.0)  # s
PUSH_FORCE = np.array([15.0, 0.0, 0.0])  # N, body FRD


def wind_fn(t):
    return np.c_[3 + np.sin(0.2 * t), -2 + 0 * t, 1.0 * np.sin(0.15 * t)]


def config(**settings):
    return EstimatorConfig().with_settings(SETTINGS | settings)


@pytest.fixture(scope="module")
def clean():
    return make_flight(HEXA, wind_fn, duration=24.0, seed=21)


@pytest.fixture(scope="module")
def pushed():
    """The same flight with a push: the accelerometer reads the contact force too (kinematics held)."""
    f = make_flight(HEXA, wind_fn, duration=24.0, seed=21)
    on = (f.imu.t >= PUSH[0]) & (f.imu.t < PUSH[1])
    f.imu.accel = f.imu.accel.copy()
    f.imu.accel[on] += PUSH_FORCE / HEXA.mass
    return f


def _error(series):
    return np.abs(series.wind - wind_fn(series.t))


def test_window_sums_match_a_loop():
    x = np.arange(10.0)[:, None] ** 2
    trailing, centred = window_sum(x, 3, causal=True), window_sum(x, 3, causal=False)
    for k in range(10):
        assert trailing[k, 0] == x[max(0, k - 2):k + 1, 0].sum()
        assert centred[k, 0] == x[max(0, k - 1):min(10, k + 2), 0].sum()


def test_drag_test_fails_at_its_false_alarm_rate_on_gaussian_residuals_and_on_a_bias():
    rng = np.random.default_rng(5)
    K = 20000
    chi = np.sum(rng.normal(size=(K, 3)) ** 2, axis=1)[:, None]
    stats = IntervalStatistics(("drag",), chi, np.full((K, 1), 3.0))
    test = windowed_test(stats, None, 1, True, 0.01, 30.0)
    assert 0.006 < test.fails.mean() < 0.014
    biased = IntervalStatistics(("drag",), np.sum((rng.normal(size=(K, 3)) + 3.0) ** 2, axis=1)[:, None],
                                stats.dof)
    assert windowed_test(biased, None, 5, True, 1e-4, 30.0).fails.mean() > 0.99


def test_frozen_telemetry_is_found_causally_after_its_duration():
    t = np.arange(0, 10, 0.01)
    current = np.random.default_rng(0).normal(5, 0.1, (len(t), 2))
    current[300:600, 1] = current[299, 1]
    esc = type("Esc", (), {"t": t, "current": current, "rotor_speed": current * 100})
    flight = type("F", (), {"esc": esc})
    inputs = GraphInputs(t_start=np.arange(0, 10, 0.2), dt=0.2)
    inputs.power = [object()] * len(inputs.t_start)  # only has_power is read
    masks = frozen_rotors(flight, inputs, 0.5, causal=True)
    frozen = inputs.t_start[masks["current"][:, 1]]
    assert not masks["current"][:, 0].any()
    assert frozen[0] == pytest.approx(3.4) and frozen[-1] == pytest.approx(5.8)
    offline = frozen_rotors(flight, inputs, 0.5, causal=False)["current"][:, 1]
    assert inputs.t_start[offline][0] == pytest.approx(2.8)  # the whole run, once it is known to last


def test_episodes_are_runs_of_one_flag():
    inputs = GraphInputs(t_start=np.arange(6) * 0.2, dt=0.2)
    flags = [[], ["contact"], ["contact", "rotor 1 inconsistent"], [], ["contact"], []]
    out = [(e.flag, round(e.start, 6), round(e.end, 6)) for e in episodes(flags, inputs)]
    assert out == [("contact", 0.2, 0.6), ("rotor 1 inconsistent", 0.4, 0.6), ("contact", 0.8, 1.0)]


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_no_flag_and_the_same_estimate_on_a_clean_flight(clean, method):
    on = estimate(clean, method=method, config=config())
    off = estimate(clean, method=method, config=config(**{"consistency.enabled": False}))
    assert on.summary.flag_episodes == [] and all(f == [] for f in on.flags)
    assert off.flags is None
    np.testing.assert_array_equal(on.wind, off.wind)
    np.testing.assert_array_equal(on.covariance, off.covariance)


def test_a_push_is_flagged_as_contact_and_does_not_become_wind(pushed):
    off = estimate(pushed, method="online", config=config(**{"consistency.enabled": False}))
    on = estimate(pushed, method="online", config=config())
    window = (on.t >= PUSH[0]) & (on.t < PUSH[1])
    # without the tests the push becomes wind; with them the horizontal wind rests on the power and
    # the wind process while it acts (this wind drifts by ~1 m/s over the push)
    assert _error(off)[window][:, :2].max() > 5.0
    assert _error(on)[window][:, :2].max() < 0.3 * _error(off)[window][:, :2].max()
    contact = [e for e in on.summary.flag_episodes if e.flag == CONTACT]
    assert contact and abs(contact[0].start - PUSH[0]) <= 0.3
    assert all(PUSH[0] - 0.3 <= e.start <= PUSH[1] + 2.0 for e in on.summary.flag_episodes)
    inside = np.abs(on.wind - wind_fn(on.t)) < 2 * on.sigma
    assert inside[window].mean() >= 0.9


def test_flags_travel_with_each_estimate_into_the_file(pushed, tmp_path):
    from factorwind.estimation.output import write_estimates
    from factorwind.flightlog import read_flight

    on = estimate(pushed, method="online", config=config())
    write_estimates(tmp_path / "est.mcap", [on], pushed)
    back = read_flight(tmp_path / "est.mcap", required=()).estimates["/wind/estimate"]
    assert [list(row) for row in back.flags] == on.flags
    assert any(CONTACT in row for row in back.flags)


def test_drag_only_push_is_ambiguous_and_its_sigma_covers_the_error(pushed):
    s = estimate(pushed, method="online", config=config(sources=("drag",)))
    window = (s.t >= PUSH[0]) & (s.t < PUSH[1])
    assert any(e.flag == AMBIGUOUS for e in s.summary.flag_episodes)
    assert not any(e.flag == CONTACT for e in s.summary.flag_episodes)
    inside = np.abs(s.wind - wind_fn(s.t))[:, :2] < 2 * s.sigma[:, :2]
    assert inside[window].mean() >= 0.9


def test_a_stuck_current_is_flagged_by_rotor_and_its_samples_excluded(clean):
    import copy

    stuck = copy.copy(clean)
    stuck.esc = copy.copy(clean.esc)
    stuck.esc.current = clean.esc.current.copy()
    on = (clean.esc.t >= 8.0) & (clean.esc.t < 16.0)
    i0 = np.flatnonzero(on)[0]
    stuck.esc.current[on, 2] = clean.esc.current[i0 - 1, 2] * 1.3  # frozen at a wrong reading
    s = estimate(stuck, method="online", config=config())
    frozen = [e for e in s.summary.flag_episodes if e.flag == "rotor 3 current frozen"]
    assert frozen and 8.0 <= frozen[0].start <= 10.0
    assert s.summary.excluded_power_samples > 0
    base = estimate(clean, method="online", config=config())
    keep = s.t > 2.0
    rmse = np.sqrt(np.mean(_error(s)[keep, 2] ** 2))
    assert rmse <= 1.2 * np.sqrt(np.mean(_error(base)[keep, 2] ** 2)) + 0.01


def test_the_contact_state_measures_the_push_and_keeps_it_out_of_the_wind(pushed):
    down = estimate(pushed, method="online", config=config(**{"consistency.contact_state": False}))
    s = estimate(pushed, method="online", config=config())
    c = s.contact
    assert down.contact is None and c is not None and c.force.shape == (len(s.t), 3)
    window = (c.t >= PUSH[0]) & (c.t < PUSH[1])
    sigma = np.sqrt(np.einsum("kii->ki", c.covariance))
    mean = c.force[window].mean(axis=0)
    assert abs(mean[0] - PUSH_FORCE[0]) < 0.2 * PUSH_FORCE[0]
    held = window & (sigma[:, 0] > 0)  # the state comes one interval after the push's start here
    assert c.t[held][0] - PUSH[0] <= 0.3 + 1e-9 and held.sum() >= window.sum() - 1
    assert np.all(np.abs(c.force[held] - PUSH_FORCE) < 2 * sigma[held])
    assert c.t[c.probability > 0.5][0] - PUSH[0] <= 0.3
    outside = (c.t < PUSH[0] - 0.5) | (c.t > PUSH[1] + 1.0)
    assert c.probability[outside].max() < 0.5 and np.all(c.covariance[outside & (c.t > PUSH[1] + 2.0)] == 0)
    [episode] = s.summary.contact_episodes
    assert abs(episode.start - PUSH[0]) <= 0.3 and abs(episode.end - PUSH[1]) <= 0.5
    assert abs(episode.mean_force[0] - PUSH_FORCE[0]) < 0.2 * PUSH_FORCE[0]
    window = (s.t >= PUSH[0]) & (s.t < PUSH[1])
    assert _error(s)[window][:, :2].max() <= _error(down)[window][:, :2].max() + 0.1


def test_the_contact_state_changes_nothing_on_a_clean_flight(clean):
    plain = estimate(clean, method="online", config=config())
    s = estimate(clean, method="online", config=config(**{"consistency.contact_state": True}))
    np.testing.assert_array_equal(s.wind, plain.wind)
    assert s.summary.contact_episodes == [] and s.contact.probability.max() < 0.5
    assert np.all(s.contact.covariance == 0)


def test_contact_series_is_written_and_read_back(pushed, tmp_path):
    from factorwind.estimation.output import write_estimates
    from factorwind.flightlog import read_flight

    s = estimate(pushed, method="online", config=config(**{"consistency.contact_state": True}))
    write_estimates(tmp_path / "est.mcap", [s], pushed)
    back = read_flight(tmp_path / "est.mcap", required=()).contacts["/contact"]
    np.testing.assert_allclose(back.force, s.contact.force)
    np.testing.assert_allclose(back.probability, s.contact.probability)
    np.testing.assert_allclose(back.covariance, s.contact.covariance)


def test_the_vectorised_statistics_equal_the_factors_own_residuals(clean):
    """The judge's rows (all power samples in one model call, the drag residuals as arrays) against each interval's
    power factor kernel and drag factor error, with a force bias and a contact force held in some intervals."""
    from dataclasses import replace

    import gtsam

    from factors.power_factor import whitened_residual
    from factorwind.estimation.consistency import interval_statistics
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.measurements import build_inputs
    from factorwind.estimation.symbols import CONTACT as CONTACT_CHAIN
    from factorwind.estimation.symbols import FORCE_BIAS, WIND

    cfg = config(**{"calibration.force_bias_min_heading_range": 0.0})
    inputs = build_inputs(clean, HEXA, cfg, causal=True)
    K = inputs.n_states
    held = np.zeros(K, bool)
    held[40:50] = True
    builder = GraphBuilder(inputs, cfg, HEXA, contact=held)
    rng = np.random.default_rng(3)
    wind = wind_fn(inputs.t_mid) + rng.normal(0.0, 0.3, (K, 3))
    track = [{FORCE_BIAS.key(int(builder.epoch[k])): rng.normal(0.0, 0.1, 3)} for k in range(K)]
    for k in np.flatnonzero(held):
        track[k][CONTACT_CHAIN.key(builder.k0 + k)] = rng.normal(0.0, 5.0, 3)
    stats, power = interval_statistics(builder, wind, track)
    assert builder.chains.force_bias and power is not None
    for k in range(K):
        block = inputs.power[k]
        if block is not None:
            op = builder.operating_point(k, wind[k])
            e, _, _ = whitened_residual(replace(block, huber_k=None), wind[k], None, op)
            ref = np.bincount(block.rotor[op.active], weights=e[op.active] ** 2, minlength=builder.n)
            assert np.allclose(power.sums[k], ref, rtol=1e-10, atol=1e-12)
            assert np.array_equal(power.counts[k], np.bincount(block.rotor[op.active], minlength=builder.n))
        factor = builder.drag_factor(k)
        values = gtsam.Values()
        for key in [] if factor is None else factor.keys():
            values.insert(key, wind[k] if key == WIND.key(builder.k0 + k) else track[k][key])
        chi = 0.0 if factor is None else 2.0 * factor.error(values)
        assert stats.chi2[k, 0] == pytest.approx(chi, rel=1e-10, abs=1e-12)
