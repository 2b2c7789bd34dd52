"""The named scenarios: each runs with its default vehicle; the paper-like wind sequences."""

import numpy as np
import pytest

from factorwind.sim import SCENARIOS, simulate
from factorwind.sim.scenarios import (
    CALIBRATION_CLIMB_SPEED,
    CALIBRATION_SPEED,
    calibration_waypoints,
    survey_waypoints,
    updraft_limit,
    windeee_sequence,
)
from factorwind.sim.trajectory import duration_of_waypoints
from factorwind.vehicle import bundled_vehicle


def test_registry_names_default_vehicles_and_durations():
    assert list(SCENARIOS) == [
        "paper-training",
        "paper-validation",
        "gusts",
        "hover-no-yaw",
        "calibration-legs",
        "survey",
        "tunnel-sine",
        "steps",
        "contact",
    ]
    assert SCENARIOS["paper-training"].duration == 1080.0
    assert SCENARIOS["paper-validation"].duration == 160.0
    assert SCENARIOS["survey"].vehicle == "generic-quad-x"
    for s in SCENARIOS.values():
        bundled_vehicle(s.vehicle)
        assert s.description and len(s.description) < 80


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_every_scenario_flies_with_its_default_vehicle(name):
    r = simulate(name, duration=2.0)
    assert r.vehicle.name == SCENARIOS[name].vehicle and len(r.time) == 1000
    assert np.linalg.norm(r.position - r.reference_position, axis=1).max() < 0.3
    assert np.all(np.isfinite(r.rotor_current))


def test_paper_training_sequence_is_windeee_like():
    v_h = 5.7
    times, winds, ramps, rates = windeee_sequence(
        np.random.default_rng(0), 1080.0, v_h, hold=(20, 40), ramp=(3, 6), calm=20
    )
    assert np.all(winds[0] == 0) and times[1] == 20
    holds = np.diff(times)[1:] - ramps[1:-1]
    assert holds.min() >= 20 and holds.max() <= 40
    assert ramps[1:].min() >= 3 and ramps[1:].max() <= 6
    h, v = winds[1:, 0], winds[1:, 2]
    assert h.max() <= 8 and v.max() <= 5 and np.all(winds[:, 1] == 0)
    assert np.any(h == 0) and np.any(v == 0) and np.any((h > 0) & (v != 0))  # all three kinds
    assert np.any(v > 3) and np.any(v < 0) and np.any(h > 6)
    combined_up = (h > 0) & (v < 0)
    assert np.all(-v[combined_up] <= [updraft_limit(x, v_h) for x in h[combined_up]])
    assert np.all((np.abs(rates) >= 0.3) & (np.abs(rates) <= 0.6))


def test_paper_scenarios_differ_and_follow_the_seed():
    veh = bundled_vehicle("tomic2016-hexa")
    t = np.arange(0, 160, 0.002)
    train = SCENARIOS["paper-training"].build(t, np.random.default_rng(1), veh)
    valid = SCENARIOS["paper-validation"].build(t, np.random.default_rng(1), veh)
    again = SCENARIOS["paper-validation"].build(t, np.random.default_rng(1), veh)
    w = valid.wind.at(t, None)
    assert not np.allclose(train.wind.at(t, None), w)
    assert np.array_equal(w, again.wind.at(t, None))


def test_survey_pattern_lasts_about_ten_minutes():
    pts = survey_waypoints()
    assert set(-pts[:, 2]) == {10.0, 20.0}
    assert 560 < duration_of_waypoints(pts, speed=4.0, accel=1.5) < SCENARIOS["survey"].duration


@pytest.mark.slow
def test_calibration_legs_fly_both_speeds_and_climb():
    points, speeds = calibration_waypoints(60.0)
    assert len(speeds) == len(points) - 1
    assert duration_of_waypoints(points, speed=speeds, accel=1.5) >= 60.0
    vertical = np.abs(np.diff(points[:, 2])) > 0
    assert vertical.any() and np.all(speeds[vertical] == CALIBRATION_CLIMB_SPEED)
    assert np.all(speeds[~vertical] == CALIBRATION_SPEED)
    r = simulate("calibration-legs", duration=60.0)
    assert np.abs(r.velocity[:, 2]).max() > 0.8 * CALIBRATION_CLIMB_SPEED
    assert np.hypot(r.velocity[:, 0], r.velocity[:, 1]).max() > 0.8 * CALIBRATION_SPEED
    assert np.linalg.norm(r.position - r.reference_position, axis=1).max() < 0.5


def test_tunnel_sine_swings_the_wind_along_the_tunnel_while_flying_a_figure_8():
    from factorwind.sim.scenarios import FIGURE8_ACROSS, FIGURE8_PERIOD, FIGURE8_VERTICAL, TUNNEL_CENTRE

    r = simulate("tunnel-sine", seed=2, duration=20.0)
    t, north = r.time, r.wind[:, 0]
    # least squares of mean + a sin t + b cos t: the swing at 1 rad/s on the mean, under the turbulence
    basis = np.column_stack([np.ones_like(t), np.sin(t), np.cos(t)])
    (mean, a, b), *_ = np.linalg.lstsq(basis, north, rcond=None)
    assert mean == pytest.approx(8.0, abs=0.15) and np.hypot(a, b) == pytest.approx(2.4, abs=0.15)
    assert np.abs(north - basis @ [mean, a, b]).std() < 0.3  # the rest is the mild turbulence
    assert np.abs(r.wind[:, 1:]).max() < 1.0
    ref = r.reference_position - TUNNEL_CENTRE
    assert np.abs(ref[:, 0]).max() == 0.0  # across the tunnel only
    assert np.abs(ref[:, 1]).max() == pytest.approx(FIGURE8_ACROSS, rel=1e-3)
    assert np.abs(ref[:, 2]).max() == pytest.approx(FIGURE8_VERTICAL, rel=1e-3)
    crossings = np.flatnonzero(np.diff(np.sign(ref[1:, 1])) != 0)  # twice a period through the centre
    assert len(crossings) in (2 * int(20 / FIGURE8_PERIOD), 2 * int(20 / FIGURE8_PERIOD) + 1)
    assert np.linalg.norm(r.position - r.reference_position, axis=1).max() < 0.3
    other = simulate("tunnel-sine", seed=3, duration=2.0)
    assert not np.allclose(other.wind[:, 0], r.wind[: len(other.time), 0])  # another phase


def test_steps_fronts_change_speed_and_direction():
    from factorwind.sim.scenarios import steps_sequence

    times, winds, ramps = steps_sequence(np.random.default_rng(5), 600.0, 5.7)
    holds = np.diff(times) - ramps[:-1]  # held time after each front has passed
    assert holds.min() >= 10.0 and holds.max() <= 15.0 + 1e-9
    assert ramps[1:].min() >= 0.3 and ramps[1:].max() <= 1.0
    speed = np.hypot(winds[:, 0], winds[:, 1])
    assert speed.min() >= 1.0 and speed.max() <= 8.0
    heading = np.arctan2(winds[:, 1], winds[:, 0])
    turn = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(heading)))))
    assert turn.min() >= 30.0 - 1e-9 and turn.max() <= 150.0 + 1e-9
    assert winds[:, 2].min() >= -0.5 and winds[:, 2].max() <= 1.0
    r = simulate("steps", seed=1, duration=14.0)
    assert np.linalg.norm(r.position - r.reference_position, axis=1).max() < 0.3


def test_contact_scenario_flies_its_faults_on_the_gusts():
    from factorwind.sim.faults import Push
    from factorwind.sim.scenarios import CONTACT_FAULTS

    assert [f.kind for f in CONTACT_FAULTS] == ["push", "tether", "collision", "stuck-esc"]
    veh = bundled_vehicle("tomic2016-hexa")
    t = np.arange(0, 120, 0.002)
    setup = SCENARIOS["contact"].build(t, np.random.default_rng(0), veh)
    assert setup.faults == CONTACT_FAULTS
    assert setup.faults[0] == Push(start=20.0, duration=3.0, force=(15.0, 0.0, 0.0))
    gusts = SCENARIOS["gusts"].build(t, np.random.default_rng(0), veh)
    assert np.array_equal(setup.wind.at(t, None), gusts.wind.at(t, None))  # the gusts' winds
    r = simulate("contact", seed=0, duration=2.0)
    assert [e["kind"] for e in r.fault_episodes] == ["push", "tether", "collision", "stuck-esc"]
    assert not r.contact_force.any()  # nothing acts in the first 2 s
