"""The consistency tests on the windowed online path against the whole-flight judged run."""

from types import SimpleNamespace

import numpy as np
import pytest

from factorwind.demo import SAMPLE
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.block_judge import FrozenReadings
from factorwind.estimation.chunked import ChunkedOnline, estimate_online_chunks, estimate_online_file
from factorwind.estimation.monitor import frozen_masks, frozen_rotors
from factorwind.flightlog import iter_chunks, read_flight
from factorwind.flightlog.flight import Esc

TOPICS = ("/pose", "/esc", "/imu")


def sample_config(flight):
    return EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))


def assert_same_judged(windowed, whole):
    np.testing.assert_array_equal(windowed.t, whole.t)
    np.testing.assert_allclose(windowed.wind, whole.wind, rtol=0, atol=1e-9)
    np.testing.assert_allclose(windowed.covariance, whole.covariance, rtol=1e-9, atol=1e-12)
    assert windowed.flags == whole.flags
    a, b = windowed.summary, whole.summary
    assert (a.flag_episodes, a.contact_episodes, a.excluded_power_samples) == (
        b.flag_episodes, b.contact_episodes, b.excluded_power_samples)
    assert (windowed.contact is None) == (whole.contact is None)
    if whole.contact is not None:
        np.testing.assert_array_equal(windowed.contact.t, whole.contact.t)
        np.testing.assert_allclose(windowed.contact.force, whole.contact.force, atol=1e-9)
        np.testing.assert_allclose(windowed.contact.covariance, whole.contact.covariance, atol=1e-12)
        np.testing.assert_allclose(windowed.contact.probability, whole.contact.probability, atol=1e-9)


def test_the_windowed_judged_sample_equals_the_whole_flight_judged_run():
    flight = read_flight(SAMPLE, required=("/pose",))
    cfg = sample_config(flight)
    assert cfg.consistency.enabled  # on by default
    run = ChunkedOnline(flight.vehicle, cfg, block_seconds=6.0)  # blocks shorter than the tests' window
    for chunk in iter_chunks(SAMPLE, seconds=7.0, required=("/pose",), topics=TOPICS):
        run.add(chunk)
    windowed = run.finish()
    whole = estimate(flight, method="online", config=cfg)
    assert not run.verdict.asks_more(None)
    assert (run.verdict.scale > 1.0).any()  # some intervals' covariance is widened: the scale crossed blocks
    assert_same_judged(windowed, whole)
    assert_same_judged(estimate_online_file(SAMPLE, flight.vehicle, cfg, seconds=7.0), whole)
    off = estimate(flight, method="online", config=cfg.with_settings({"consistency.enabled": False}))
    assert not np.allclose(off.covariance, whole.covariance)


def test_frozen_readings_found_window_by_window_equal_the_whole_flights():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.005, 0.015, 3000))
    current, speed = rng.normal(5, 0.1, (len(t), 3)), rng.normal(600, 5, (len(t), 3))
    current[500:900, 1] = current[499, 1]  # frozen for ~4 s, across windows
    speed[1200:1300, 2] = speed[1199, 2]  # ~1 s
    current[2000:2600, 0] = 0.0
    esc = Esc(t=t, rotor_speed=speed, current=current)
    found = FrozenReadings(0.5)
    edges = np.r_[0, np.sort(rng.choice(len(t), 12, replace=False)), len(t)]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        found.add(Esc(t=t[a:b], rotor_speed=speed[a:b], current=current[a:b]))
    K, dt, delay = int((t[-1] - t[0]) / 0.1), 0.1, 0.03

    grid = SimpleNamespace(t_start=t[0] + dt * np.arange(K), dt=dt, n_states=K, power_delay=delay, has_power=True)
    expected = frozen_rotors(SimpleNamespace(esc=esc), grid, 0.5, causal=True)
    got = found.masks(t[0], dt, K, delay)
    assert expected.keys() == got.keys() == {"current", "rotor_speed"}
    for name in expected:
        np.testing.assert_array_equal(got[name], expected[name])
    assert got["current"][:, 1].any() and got["rotor_speed"][:, 2].any() and got["current"][:, 0].any()
    assert not frozen_masks({"current": [np.zeros(0)]}, 0.0, 0.1, 5, 0.0)["current"].any()


def _faulty_flight(tmp_path, fault):
    from factorwind.sim import simulate

    path = tmp_path / "faulty.mcap"
    simulate("paper-training", seed=3, duration=30.0, faults=(fault,)).write(path)
    return path


def test_a_stuck_esc_is_re_solved_in_windows_and_equals_the_whole_flight(tmp_path):
    from factorwind.sim.faults import StuckEsc

    path = _faulty_flight(tmp_path, StuckEsc(start=12.0, duration=8.0, rotor=2))
    flight = read_flight(path, required=("/pose",), topics=TOPICS)
    cfg = sample_config(flight)
    windowed = estimate_online_file(path, flight.vehicle, cfg, seconds=7.0, block_seconds=10.0)
    whole = estimate(flight, method="online", config=cfg)
    assert any(e.flag == "rotor 3 current frozen" for e in whole.summary.flag_episodes)
    assert whole.summary.excluded_power_samples > 0
    assert not any("whole flight" in note for note in windowed.summary.notes)  # excluded and re-solved in windows
    assert_same_judged(windowed, whole)
    # windows without a file to read again: the plain windowed estimate, and a note
    chunks = estimate_online_chunks(iter_chunks(path, seconds=7.0, required=("/pose",), topics=TOPICS),
                                    flight.vehicle, cfg)
    assert any("rotor 3 current frozen: not re-solved" in note for note in chunks.summary.notes)


def test_a_push_falls_back_to_the_whole_flight_and_says_so(tmp_path):
    from factorwind.sim.faults import Push

    path = _faulty_flight(tmp_path, Push(start=14.0, duration=4.0, force=(12.0, 0.0, 0.0)))
    flight = read_flight(path, required=("/pose",), topics=TOPICS)
    cfg = sample_config(flight)
    windowed = estimate_online_file(path, flight.vehicle, cfg, seconds=7.0, block_seconds=10.0)
    whole = estimate(flight, method="online", config=cfg)
    assert any(e.flag == "contact" for e in whole.summary.flag_episodes)
    assert any("re-solved on the whole flight" in note and "contact" in note for note in windowed.summary.notes)
    assert_same_judged(windowed, whole)


@pytest.mark.slow
def test_a_five_minute_clean_flight_judged_in_windows_equals_the_whole_flight(tmp_path):
    from factorwind.sim import simulate

    path = tmp_path / "five.mcap"
    simulate("paper-training", seed=808, duration=300.0, faults=()).write(path)
    flight = read_flight(path, required=("/pose",), topics=TOPICS)
    cfg = sample_config(flight)
    windowed = estimate_online_file(path, flight.vehicle, cfg)
    assert not any("re-solved" in note for note in windowed.summary.notes)
    assert_same_judged(windowed, estimate(flight, method="online", config=cfg))


def test_only_rotor_exclusions_with_a_solve_left_are_re_solved_in_windows():
    from factorwind.estimation.block_judge import resolvable
    from factorwind.estimation.monitor import CONTACT, Verdict

    excluded = np.zeros((4, 2), bool)
    excluded[2, 1] = True
    rotor = Verdict([[], [], ["rotor 2 inconsistent"], []], np.ones(4), excluded, np.ones(4))
    assert resolvable(rotor, again=True)
    assert not resolvable(rotor, again=False)  # the last allowed solve: the whole flight's verdict holds
    contact = Verdict([[], [CONTACT], [], []], np.ones(4), np.zeros((4, 2), bool), np.r_[1.0, 2.0, 1.0, 1.0])
    assert not resolvable(contact, again=True)
