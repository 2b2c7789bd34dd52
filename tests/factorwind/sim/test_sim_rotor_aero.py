"""Rotor aerodynamics beyond the estimators' models: H-force, thrust law (inflow ratio, translational lift)."""

import numpy as np
import pytest

from factors import kinematics, momentum
from factorwind.sim import Mismatch, Scenario, ScenarioSetup, SensorNoise, simulate, trajectory
from factorwind.sim.rigid_body import quat_to_matrix
from factorwind.sim.rotors import RotorSet, _thrust_ratio_ufunc
from factorwind.sim.wind import ConstantWind, ScheduledWind
from factorwind.vehicle import bundled_vehicle

HOVER = (0.0, 0.0, -1.5)


@pytest.fixture(scope="module")
def quad():
    return bundled_vehicle("generic-quad-x")


def _axial_closed_form(v_h, v_c, s):
    """u = v_i + V_c of the thrust law in pure axial flow: u² + (s v_h − V_c) u − (1 + s) v_h² = 0."""
    b = s * v_h - v_c
    return 0.5 * (-b + np.sqrt(b * b + 4.0 * (1.0 + s) * v_h * v_h))


@pytest.mark.parametrize("s", [0.0, 0.5, 1.0, 1.5])
def test_thrust_law_in_axial_flow_is_the_closed_form(s):
    v_h = 5.0
    v_c = np.array([-1.0, -0.3, 0.0, 0.5, 1.0, 2.0, 4.0])  # descent (outside the VRS) to climb
    tau = _thrust_ratio_ufunc(v_h, 0.0, v_c, s, 0.0)
    u = _axial_closed_form(v_h, v_c, s)
    np.testing.assert_allclose(tau, 1.0 + s - s * u / v_h, rtol=1e-12)
    # momentum theory at that thrust: T = 2 ρ A v_i u, i.e. τ v_h² = (u − V_c) u
    np.testing.assert_allclose(tau * v_h**2, (u - v_c) * u, rtol=1e-12)
    if s > 0:
        assert np.all(np.diff(tau) < 0)  # thrust falls with the climb rate
        assert tau[2] == pytest.approx(1.0, rel=1e-13)  # hover is the static thrust


def test_thrust_law_solves_momentum_and_the_law_together():
    rng = np.random.default_rng(3)
    v_h = rng.uniform(3, 7, 500)
    v_xy = rng.uniform(0, 12, 500)
    v_c = rng.uniform(-0.5, 3, 500)
    s, lift = rng.uniform(0, 2, 500), rng.uniform(0, 0.3, 500)
    tau = _thrust_ratio_ufunc(v_h, v_xy, v_c, s, lift)
    # v_i from momentum theory at the thrust τ T_h, independently of the law's solve
    v_i = momentum.induced_velocity(v_h * np.sqrt(tau), v_xy, v_c)
    np.testing.assert_allclose(tau, 1 + s + lift - s * (v_i + v_c) / v_h, rtol=1e-10)
    # translational lift alone (s = 0) is exactly additive
    np.testing.assert_allclose(_thrust_ratio_ufunc(v_h, v_xy, v_c, 0.0, lift), 1.0 + lift, rtol=1e-14)
    # the inflow law gains thrust with in-plane airspeed (the inflow drops)
    gain = _thrust_ratio_ufunc(5.0, np.array([0.0, 3.0, 6.0, 9.0]), 0.0, 1.0, 0.0)
    assert gain[0] == pytest.approx(1.0) and np.all(np.diff(gain) > 0)


def test_h_force_is_minus_kd_times_rotor_speed_times_inplane_airspeed(quad):
    rotors = RotorSet(quad)
    rng = np.random.default_rng(1)
    v, w = rng.normal(0, 4, (20, 3)), rng.normal(0, 1, (20, 3))
    speed = rng.uniform(300, 600, (20, rotors.n))
    force, torque = rotors.h_force(v, w, speed, 2e-4)
    f_ref, m_ref = np.zeros((20, 3)), np.zeros((20, 3))
    for k in range(rotors.n):  # rotor by rotor, with the rotor frame of the vehicle file
        local = v + np.cross(w, quad.rotor_positions[k])
        in_rotor = local @ quad.body_to_rotor[k].T
        in_rotor[:, 2] = 0.0  # drop the axial part
        f_k = -2e-4 * speed[:, k : k + 1] * (in_rotor @ quad.body_to_rotor[k])
        f_ref += f_k
        m_ref += np.cross(quad.rotor_positions[k], f_k)
    np.testing.assert_allclose(force, f_ref, atol=1e-12)
    np.testing.assert_allclose(torque, m_ref, atol=1e-12)
    for i in range(3):
        step = rotors.h_wrench_step(np.r_[v[i], w[i]], speed[i], 2e-4)
        np.testing.assert_allclose(step, np.r_[force[i], torque[i]], atol=1e-12)


def _hover(wind, duration, yaw_rate=0.0):
    def build(t, rng, veh):
        return ScenarioSetup(wind, trajectory.hover(t, HOVER, rates=(yaw_rate,)))

    return Scenario("test-hover", "test", "tomic2016-hexa", duration, build)


def _climb(speed, duration):
    def build(t, rng, veh):
        n = len(t)
        vel = np.tile([0.0, 0.0, -speed], (n, 1))
        ref = trajectory.Reference(t, HOVER + vel * t[:, None], vel, np.zeros((n, 3)), np.zeros(n), np.zeros(n))
        return ScenarioSetup(ConstantWind([0, 0, 0]), ref)

    return Scenario("test-climb", "test", "generic-quad-x", duration, build)


def _ideal(scenario, mismatch):
    return simulate(scenario, sensor_noise=SensorNoise.none(), mismatch=mismatch)


def _rotor_flow(r):
    R = quat_to_matrix(r.orientation)
    v = kinematics.rotor_air_velocity(
        R, r.velocity, r.wind, r.omega, r.vehicle.rotor_positions, r.vehicle.body_to_rotor
    )
    v_xy, _, v_c = kinematics.split_axial(v)
    return v_xy, v_c


def test_steady_climb_thrust_is_the_closed_form_and_momentum_holds():
    s = 1.0
    r = _ideal(_climb(2.0, 6.0), Mismatch(fm_drift=0.0, drag_area=(0, 0, 0), inflow_thrust=s))
    rotors = RotorSet(r.vehicle)
    tau = r.thrust / (rotors.thrust_coeff * r.rotor_speed**2)
    v_xy, v_c = _rotor_flow(r)
    late = r.time > 4.0
    assert np.abs(v_c[late] - 2.0).max() < 0.05 and np.abs(v_xy[late]).max() < 0.05
    v_h = momentum.hover_induced_velocity(rotors.diameters, rotors.c_t, r.rotor_speed)
    expected = 1 + s - s * _axial_closed_form(v_h, v_c, s) / v_h
    # the ratio is predicted per 50 ms block from the held state: steady flight leaves no error
    np.testing.assert_allclose(tau[late], expected[late], rtol=2e-3)
    assert np.all(tau[late] < 0.9)  # less thrust at the same rotor speed in a 2 m/s climb
    # the recorded power is momentum theory at the applied thrust: T = 2ρA v_i U, P_a = T (v_i + V_c)
    rho, area = r.vehicle.air_density, r.vehicle.areas
    v_i = r.induced_velocity
    np.testing.assert_allclose(r.thrust, momentum.thrust(rho, area, v_xy, v_c, v_i), rtol=1e-9)
    np.testing.assert_allclose(r.aero_power, r.thrust * (v_i + v_c), rtol=1e-9)
    # and the vehicle still climbs as told: the rotors spin faster to make up the thrust
    assert np.abs(r.position - r.reference_position).max() < 0.1


def test_translational_lift_in_a_steady_wind_and_the_imu_sees_every_force():
    k_h, k_d = 0.01, 1.5e-4
    mm = Mismatch(fm_drift=0.0, drag_area=(0, 0, 0), linear_drag_scale=0.0, rotor_drag=k_d, translational_lift=k_h)
    r = _ideal(_hover(ConstantWind([5.0, 0.0, 0.0]), 5.0, yaw_rate=0.3), mm)
    rotors = RotorSet(r.vehicle)
    v_xy, _ = _rotor_flow(r)
    t_h = rotors.thrust_coeff * r.rotor_speed**2
    late = r.time > 3.0
    np.testing.assert_allclose(r.thrust[late], (t_h + k_h * v_xy**2)[late], rtol=2e-3)
    # no linear airframe drag: the external force is the rotors' H-force alone
    f_h, _ = rotors.h_force(r.airspeed_body, r.omega, r.rotor_speed, k_d)
    np.testing.assert_allclose(r.external_force, f_h, atol=1e-12)
    assert np.linalg.norm(r.external_force[late, :2], axis=1).min() > 0.5 * k_d * 5.0 * r.rotor_speed[late].sum(1).min()
    # the accelerometer measures thrust plus H-force, and that moved the vehicle in every step
    accel = (r.thrust @ r.vehicle.rotor_axes + r.external_force) / r.vehicle.mass
    np.testing.assert_allclose(r.specific_force, accel, atol=1e-12)
    R = quat_to_matrix(r.orientation)
    dv = np.diff(r.velocity, axis=0) / 0.002
    expected = np.einsum("nij,nj->ni", R[:-1], r.specific_force[:-1]) + [0, 0, r.vehicle.gravity]
    np.testing.assert_allclose(dv, expected, atol=1e-9)
    assert np.abs(r.position - r.reference_position).max() < 0.3


def test_thrust_knobs_follow_a_gust_and_keep_momentum_theory_exact():
    mm = Mismatch(inflow_thrust=1.0, translational_lift=0.005, rotor_drag=1e-4)
    wind = ScheduledWind([0, 1], [[0, 0, 0], [6, -2, 0]], 0.0)  # a sharp horizontal gust
    r = simulate(_hover(wind, 3.0, yaw_rate=0.4), mismatch=mm)
    v_xy, v_c = _rotor_flow(r)
    rho, area = r.vehicle.air_density, r.vehicle.areas
    np.testing.assert_allclose(r.thrust, momentum.thrust(rho, area, v_xy, v_c, r.induced_velocity), rtol=1e-9)
    tau = r.thrust / (RotorSet(r.vehicle).thrust_coeff * r.rotor_speed**2)
    # still air: the static thrust; after the gust more (the inflow drops), less where the tilt
    # into the wind turns part of it into a climb through the disks
    assert tau[r.time < 0.9].max() == pytest.approx(1.0, abs=0.001)
    assert tau[r.time > 1.5].min() > 1.0 and tau[r.time > 1.5].mean() > 1.05
    assert np.abs(r.position - r.reference_position).max() < 0.3


def test_knobs_are_off_by_default_and_in_the_metadata():
    m = Mismatch()
    assert (m.rotor_drag, m.translational_lift, m.inflow_thrust, m.linear_drag_scale) == (0.0, 0.0, 0.0, 1.0)
    assert not m.thrust_law and not Mismatch.none().thrust_law
    js = Mismatch(rotor_drag=1e-4).to_json()
    assert js["rotor_drag"] == 1e-4 and js["units"]["rotor_drag"] == "N/(rad/s m/s)"
    with pytest.raises(ValueError, match="inflow_thrust"):
        Mismatch(inflow_thrust=-1.0)
    with pytest.raises(ValueError, match="rotor_drag"):
        Mismatch(rotor_drag=float("nan"))


def test_thrust_ratio_predicted_per_block_follows_the_exact_law():
    # the ratio is predicted once per 50 ms block from the held state; rebuild it at every step
    r = simulate("gusts", seed=0, duration=12.0, mismatch=Mismatch(inflow_thrust=1.0, translational_lift=0.005))
    rotors = RotorSet(r.vehicle)
    applied = r.thrust / (rotors.thrust_coeff * r.rotor_speed**2)
    exact = rotors.thrust_ratio(
        quat_to_matrix(r.orientation), r.velocity, r.wind, r.omega, r.rotor_speed,
        inflow_thrust=1.0, translational_lift=0.005,
    )
    rel = applied / exact - 1
    assert np.abs(rel).max() < 0.05 and np.sqrt(np.mean(rel**2)) < 0.005
    assert applied.max() - applied.min() > 0.1  # the gusts do move it
