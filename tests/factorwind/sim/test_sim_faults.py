"""Faults: contact forces in the dynamics, ESC telemetry faults in the log, and their truth in the metadata."""

import json
import warnings

import numpy as np
import pytest

from factorwind.errors import FactorwindError
from factorwind.flightlog import read_flight
from factorwind.sim import Scenario, ScenarioSetup, SensorNoise, simulate, trajectory
from factorwind.sim.faults import Collision, DroppedEsc, Push, StuckEsc, Tether
from factorwind.sim.rigid_body import quat_to_matrix
from factorwind.sim.wind import ConstantWind

HOVER = (0.0, 0.0, -1.5)
DT = 0.002


def _hover(faults=(), duration=4.0, yaw_rate=0.4, wind=(3.0, 0.0, 0.0)):
    def build(t, rng, veh):
        return ScenarioSetup(ConstantWind(wind), trajectory.hover(t, HOVER, rates=(yaw_rate,)), faults)

    return Scenario("test-faults", "test", "tomic2016-hexa", duration, build)


def _window(r, start, end):
    return (r.time >= start - 1e-9) & (r.time < end - 1e-9)


def _world(r, force_body):
    return np.einsum("nij,nj->ni", quat_to_matrix(r.orientation), force_body)


def test_body_push_is_in_the_imu_and_moves_the_vehicle():
    push = Push(start=1.0, duration=1.5, force=(15.0, 0.0, 0.0))
    r = simulate(_hover((push,)), sensor_noise=SensorNoise.none())
    inside = _window(r, 1.0, 2.5)
    assert inside.sum() == 750
    np.testing.assert_array_equal(r.contact_force[inside], np.tile([15.0, 0, 0], (750, 1)))
    assert not r.contact_force[~inside].any()
    # the accelerometer measures it with thrust and drag, and it is what moved the vehicle
    force = r.thrust @ r.vehicle.rotor_axes + r.external_force + r.contact_force
    np.testing.assert_allclose(r.sensors["/imu"]["accel"], force / r.vehicle.mass, atol=1e-12)
    R = quat_to_matrix(r.orientation)
    dv = np.diff(r.velocity, axis=0) / DT
    expected = np.einsum("nij,nj->ni", R[:-1], r.specific_force[:-1]) + [0, 0, r.vehicle.gravity]
    np.testing.assert_allclose(dv, expected, atol=1e-9)
    # the same flight without the push is the same before it, and pushed away during it
    free = simulate(_hover(()), sensor_noise=SensorNoise.none())
    before = r.time < 1.0
    assert np.array_equal(free.position[before], r.position[before])
    assert np.linalg.norm(r.position - free.position, axis=1)[inside].max() > 0.05


def test_world_push_and_tether_point_where_they_should():
    push = Push(start=0.5, duration=1.0, force=(0.0, -8.0, 2.0), frame="world")
    anchor = np.array([-10.0, 5.0, 0.0])
    tether = Tether(start=2.0, duration=1.5, anchor=tuple(anchor), tension=5.0)
    r = simulate(_hover((push, tether)))
    world = _world(r, r.contact_force)
    np.testing.assert_allclose(world[_window(r, 0.5, 1.5)], np.tile([0, -8.0, 2.0], (500, 1)), atol=1e-12)
    on = _window(r, 2.0, 3.5)
    np.testing.assert_allclose(np.linalg.norm(world[on], axis=1), 5.0, rtol=1e-12)
    towards = (anchor - r.position[on]) / np.linalg.norm(anchor - r.position[on], axis=1, keepdims=True)
    np.testing.assert_allclose(world[on] / 5.0, towards, atol=1e-12)
    assert not r.contact_force[~(on | _window(r, 0.5, 1.5))].any()


def test_collision_delivers_its_impulse():
    hit = Collision(start=1.0, force=(0.0, 50.0, 0.0))
    r = simulate(_hover((hit,), yaw_rate=0.0), sensor_noise=SensorNoise.none())
    free = simulate(_hover((), yaw_rate=0.0), sensor_noise=SensorNoise.none())
    on = _window(r, 1.0, 1.05)
    assert on.sum() == 25  # 50 ms of 2 ms steps
    np.testing.assert_allclose(r.contact_force.sum(axis=0) * DT, [0.0, 2.5, 0.0], rtol=1e-12)
    impulse = _world(r, r.contact_force).sum(axis=0) * DT
    assert np.linalg.norm(impulse) == pytest.approx(2.5, rel=1e-4) and impulse[1] > 2.49  # body y ≈ east
    # momentum: the velocity jump over the hit is the impulse over the mass (the controller has
    # no time to react in 50 ms; the rest of the forces are those of the hover)
    i0, i1 = np.flatnonzero(on)[[0, -1]]
    jump = (r.velocity[i1 + 1] - r.velocity[i0]) - (free.velocity[i1 + 1] - free.velocity[i0])
    np.testing.assert_allclose(jump, [0.0, 2.5 / r.vehicle.mass, 0.0], atol=0.05 * 2.5 / r.vehicle.mass)


def test_stuck_current_repeats_the_last_reading_and_leaves_the_rest():
    stuck = StuckEsc(start=1.0, duration=2.0, rotor=3)
    r = simulate(_hover((stuck,)), seed=4)
    free = simulate(_hover(()), seed=4)
    esc, ref = r.sensors["/esc"], free.sensors["/esc"]
    t = esc["t_ns"] * 1e-9
    inside = (t >= 1.0) & (t < 3.0)
    last = np.flatnonzero(t < 1.0)[-1]
    assert np.all(esc["current"][inside, 3] == ref["current"][last, 3])
    mask = np.ones_like(esc["current"], dtype=bool)
    mask[inside, 3] = False
    np.testing.assert_array_equal(esc["current"][mask], ref["current"][mask])
    np.testing.assert_array_equal(esc["rotor_speed"], ref["rotor_speed"])
    np.testing.assert_array_equal(r.rotor_current, free.rotor_current)  # the motor does not notice
    (episode,) = r.fault_episodes
    assert episode == {
        "kind": "stuck-esc", "start": 1.0, "end": 3.0, "rotor": 3, "rotor_name": r.vehicle.rotors[3].name,
        "reading": "current", "value": {"current": ref["current"][last, 3]}, "samples": int(inside.sum()),
    }


def test_dropped_esc_gap_is_a_gap_in_the_log_and_zero_mode_reads_zero(tmp_path):
    gap = DroppedEsc(start=1.0, duration=0.5, rotor=1)
    r = simulate(_hover((gap,)), seed=2)
    path = r.write(tmp_path / "gap.mcap")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flight = read_flight(path, required=("/imu", "/pose", "/esc"))
    assert any("/esc" in str(w.message) and "gap" in str(w.message) for w in caught)
    ((a, b),) = flight.gaps["/esc"]
    assert a < 1.0 <= 1.5 <= b and b - a < 0.53
    t_all = simulate(_hover(()), seed=2).sensors["/esc"]["t_ns"] * 1e-9
    removed = int(((t_all >= 1.0) & (t_all < 1.5)).sum())
    assert r.fault_episodes[0]["samples_removed"] == removed and removed in (41, 42)  # 0.5 s at 83.3 Hz
    assert len(r.sensors["/esc"]["t_ns"]) == len(t_all) - removed
    zero = simulate(_hover((DroppedEsc(start=1.0, duration=0.5, rotor=1, mode="zero"),)), seed=2)
    esc = zero.sensors["/esc"]
    t = esc["t_ns"] * 1e-9
    inside = (t >= 1.0) & (t < 1.5)
    assert np.all(esc["rotor_speed"][inside, 1] == 0) and np.all(esc["current"][inside, 1] == 0)
    assert np.all(esc["rotor_speed"][inside, 0] > 100)


def test_truth_is_in_the_flight_log_metadata(tmp_path):
    faults = (Push(start=0.5, duration=0.4, force=(0.0, 0.0, -5.0)), Tether(1.0, 1.0, (0.0, -20.0, 0.0), 4.0))
    r = simulate(_hover(faults, duration=2.5))
    meta = read_flight(r.write(tmp_path / "f.mcap")).metadata
    episodes = json.loads(meta["faults"])
    assert [e["kind"] for e in episodes] == ["push", "tether"]
    assert episodes[0]["mean_force_body"] == [0.0, 0.0, -5.0] and episodes[0]["frame"] == "body"
    assert episodes[1]["anchor_ned"] == [0.0, -20.0, 0.0] and episodes[1]["tension"] == 4.0
    assert np.linalg.norm(episodes[1]["mean_force_world"]) == pytest.approx(4.0, rel=1e-3)
    series = json.loads(meta["contact_force"])
    assert series["frame"] == "body FRD" and series["unit"] == "N"
    t_ns = np.array(series["t_ns"])
    steps = t_ns // 2_000_000
    np.testing.assert_allclose(series["force"], r.contact_force[steps], atol=1e-4)
    assert len(t_ns) == 40 + 100  # 100 Hz while a contact acts
    no_faults = simulate(_hover(()), duration=1.0).metadata()
    assert json.loads(no_faults["faults"]) == [] and "contact_force" not in no_faults


def test_faults_argument_replaces_the_scenarios():
    scenario = _hover((Push(start=0.2, duration=0.3, force=(5.0, 0, 0)),), duration=1.0)
    assert simulate(scenario).contact_force.any()
    free = simulate(scenario, faults=())
    assert not free.contact_force.any() and free.faults == ()
    other = simulate(scenario, faults=[StuckEsc(0.5, 0.2, rotor=0)])
    assert [f.kind for f in other.faults] == ["stuck-esc"]


def test_bad_faults_raise_one_clear_error():
    with pytest.raises(FactorwindError, match="rotor must be an index 0..5"):
        simulate(_hover(()), faults=[StuckEsc(0.5, 1.0, rotor=6)], duration=1.0)
    with pytest.raises(FactorwindError, match="duration > 0"):
        Push(start=1.0, duration=0.0, force=(1, 0, 0))
    with pytest.raises(FactorwindError, match="frame must be one of"):
        Push(start=1.0, duration=1.0, force=(1, 0, 0), frame="ned")
    with pytest.raises(FactorwindError, match="force must be 3 finite numbers"):
        Collision(start=1.0, force=(1.0, float("nan"), 0.0))
    with pytest.raises(FactorwindError, match="tension"):
        Tether(0.0, 1.0, (0, 0, 0), -1.0)
    with pytest.raises(FactorwindError, match="reading must be one of"):
        StuckEsc(0.0, 1.0, rotor=0, reading="voltage")
    with pytest.raises(FactorwindError, match="mode must be one of"):
        DroppedEsc(0.0, 1.0, rotor=0, mode="nan")
    with pytest.raises(FactorwindError, match="unknown fault"):
        simulate(_hover(()), faults=["push"], duration=1.0)


def test_rotor_efficiency_loss_draws_more_current_for_the_same_power():
    from factors import motor
    from factorwind.sim import Mismatch, RotorEfficiencyLoss

    loss = RotorEfficiencyLoss(start=1.0, duration=1.5, rotor=2, factor=0.8)
    r = simulate(_hover((loss,)), mismatch=Mismatch.none())
    free = simulate(_hover(()), mismatch=Mismatch.none())
    on = _window(r, 1.0, 2.5)
    nominal = r.vehicle.figure_of_merit[2]
    np.testing.assert_array_equal(r.figure_of_merit[on, 2], nominal * 0.8)
    np.testing.assert_array_equal(r.figure_of_merit[~on], free.figure_of_merit[~on])
    late = on & (r.time > 1.5)
    assert np.all(r.rotor_current[late, 2] > 1.15 * free.rotor_current[late, 2])
    # eq. (14) with the true FM gives the power back; with the vehicle file's FM it is 25 % high
    v = r.vehicle
    p = motor.aero_power_from_esc(r.rotor_current, r.rotor_speed, r.rotor_acceleration,
                                  v.k_q0, v.k_q1, v.rotor_inertia, r.figure_of_merit)
    np.testing.assert_allclose(p, r.aero_power, rtol=1e-9)
    p_file = motor.aero_power_from_esc(r.rotor_current, r.rotor_speed, r.rotor_acceleration,
                                       v.k_q0, v.k_q1, v.rotor_inertia, v.figure_of_merit)
    np.testing.assert_allclose(p_file[late, 2] / r.aero_power[late, 2], 1.25, rtol=1e-9)
    np.testing.assert_allclose(p_file[~on], r.aero_power[~on], rtol=1e-9)
    assert r.fault_episodes == [{"kind": "rotor-efficiency", "start": 1.0, "end": 2.5, "rotor": 2,
                                 "rotor_name": v.rotors[2].name, "factor": 0.8}]
    with pytest.raises(FactorwindError, match=r"factor must be in \(0, 1\]"):
        RotorEfficiencyLoss(0.0, 1.0, rotor=0, factor=1.5)


def test_wrongly_typed_fault_parameters_are_one_clear_error_too():
    from factorwind.sim import RotorEfficiencyLoss

    for make in (
        lambda: Push(start="1", duration=1.0, force=(1, 0, 0)),
        lambda: Push(start=1.0, duration=1.0, force="north"),
        lambda: Collision(1.0, duration=(1, 2)),
        lambda: Tether(0.0, 1.0, (0, 0, 0), "5"),
        lambda: RotorEfficiencyLoss(0.0, 1.0, rotor=0, factor=None),
    ):
        with pytest.raises(FactorwindError, match="fault "):
            make()
    assert Collision(75.0, (0, 50, 0)).force == (0.0, 50.0, 0.0)  # positional: start, force
