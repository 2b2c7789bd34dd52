"""scripts/foreign_rotorpy.py: RotorPy's frames, vehicle and flights converted to factorwind's (NED / FRD)."""

import foreign_rotorpy as fr
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from factorwind.flightlog import read_flight
from factorwind.signals.wrench import control_wrench
from factorwind.vehicle import vehicle_from_toml

G = 9.81


def _rotorpy_quat(yaw=0.0, pitch=0.0, roll=0.0):
    """RotorPy attitude [x, y, z, w] (body FLU → ENU) from intrinsic z-y-x angles about its own axes."""
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()


def test_world_vectors_enu_to_ned():
    east, north, up = np.eye(3)
    np.testing.assert_allclose(fr.enu_to_ned(east), [0, 1, 0])
    np.testing.assert_allclose(fr.enu_to_ned(north), [1, 0, 0])
    np.testing.assert_allclose(fr.enu_to_ned(up), [0, 0, -1])


def test_body_vectors_flu_to_frd():
    np.testing.assert_allclose(fr.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    # RotorPy's hover accelerometer (thrust up, FLU) is factorwind's (0, 0, -g) in FRD
    np.testing.assert_allclose(fr.flu_to_frd([0.0, 0.0, G]), [0.0, 0.0, -G])


@pytest.mark.parametrize(("yaw_enu_deg", "heading_ned_deg"), [(0, 90), (90, 0), (45, 45), (-90, 180), (180, -90)])
def test_yaw_becomes_ned_heading(yaw_enu_deg, heading_ned_deg):
    q = fr.quat_ned_frd(_rotorpy_quat(np.radians(yaw_enu_deg)))
    h = fr.heading_deg(q)[0]
    assert abs((h - heading_ned_deg + 180) % 360 - 180) < 1e-9


def test_attitude_maps_body_axes():
    # nose 30 deg down in RotorPy (positive rotation about body y = left) is a negative pitch in FRD / NED
    q = fr.quat_ned_frd(_rotorpy_quat(yaw=0.0, pitch=np.radians(30)))
    R = Rotation.from_quat(q, scalar_first=True).as_matrix()[0]  # FRD -> NED
    forward_ned = R @ [1, 0, 0]
    np.testing.assert_allclose(forward_ned, [0, np.cos(np.radians(30)), np.sin(np.radians(30))], atol=1e-12)
    pitch = Rotation.from_quat(q, scalar_first=True).as_euler("ZYX", degrees=True)[0, 1]
    assert pitch == pytest.approx(-30.0)
    # any attitude: R_NED<-FRD = P R_ENU<-FLU F on random rotations
    r = Rotation.random(20, random_state=1)
    got = Rotation.from_quat(fr.quat_ned_frd(r.as_quat()), scalar_first=True).as_matrix()
    np.testing.assert_allclose(got, fr.P_NED_ENU @ r.as_matrix() @ fr.F_FRD_FLU, atol=1e-12)


def test_quaternions_stay_continuous():
    yaw = np.linspace(0, 6 * np.pi, 400)
    q = fr.quat_ned_frd(Rotation.from_euler("z", yaw[:, None]).as_quat())
    assert np.all(np.einsum("ni,ni->n", q[1:], q[:-1]) > 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)


# ------------------------------------------------------------------------------------- with RotorPy


def test_vehicle_file_reproduces_rotorpy_thrust_and_torques():
    pytest.importorskip("rotorpy")
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    vehicle = vehicle_from_toml(fr.vehicle_toml(quad_params), "rotorpy")
    assert vehicle.n_rotors == 4 and vehicle.mass == quad_params["mass"]
    quad = Multirotor(quad_params, aero=False)
    rng = np.random.default_rng(3)
    speeds = 469.0 + 60.0 * rng.standard_normal((10, 4))
    force, torque = control_wrench(vehicle, speeds)
    for k in range(len(speeds)):
        f_flu, m_flu = quad.compute_body_wrench(np.zeros(3), speeds[k], np.zeros(3))
        np.testing.assert_allclose(force[k], fr.flu_to_frd(f_flu), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(torque[k], fr.flu_to_frd(m_flu), rtol=1e-10, atol=1e-12)
    # nominal linear drag equals RotorPy's H-force, summed over the rotors, at zero body rate
    quad = Multirotor({**quad_params, "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_h": 0.0})
    air_flu = np.array([2.0, -1.0, 0.5])
    f_flu, _ = quad.compute_body_wrench(np.zeros(3), speeds[0], air_flu)
    f_thrust, _ = control_wrench(vehicle, speeds[:1])
    drag = vehicle.drag.linear @ fr.flu_to_frd(air_flu) * speeds[0].sum()
    np.testing.assert_allclose(fr.flu_to_frd(f_flu) - f_thrust[0], drag, rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def hover_in_wind(tmp_path_factory):
    """A short RotorPy hover at heading east in a steady wind blowing to the north-east (E 2, N 1 m/s)."""
    pytest.importorskip("rotorpy")
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.wind.default_winds import ConstantWind

    flight = fr.fly("hover", "test", lambda: HoverTraj(x0=np.array([1.0, 2.0, 3.0])),
                    lambda dt: ConstantWind(2.0, 1.0, 0.0), duration=1.5, settle=0.5, rate=100.0, seed=5)
    text = fr.vehicle_toml(quad_params)
    path = fr.write_log(flight, tmp_path_factory.mktemp("foreign") / "hover.mcap", text)
    return flight, read_flight(path), vehicle_from_toml(text)


def test_flight_log_is_ned_frd(hover_in_wind):
    flight, log, _ = hover_in_wind
    np.testing.assert_allclose(log.wind_truth.wind, np.tile([1.0, 2.0, 0.0], (len(log.wind_truth.t), 1)))
    # RotorPy's position x east 1, y north 2, z up 3
    np.testing.assert_allclose(np.median(log.pose.position, axis=0), [2.0, 1.0, -3.0], atol=0.2)
    np.testing.assert_allclose(np.median(fr.heading_deg(log.pose.orientation)), 90.0, atol=3.0)
    # hovering nose east: the accelerometer reads the thrust, about (0, 0, -g) in FRD, and the drag of a wind
    # blowing towards the east (2 m/s: pushes forward, +x) and the north (1 m/s: to the left, -y in FRD)
    accel = np.median(log.imu.accel, axis=0)
    assert accel[2] == pytest.approx(-G, abs=0.3)
    assert accel[0] > 0.5 and accel[1] < -0.2
    assert np.all(log.esc.current == 0.0) and log.esc.rotor_speed.shape[1] == 4
    assert "RotorPy has no motor model" in log.metadata["esc_current"]
    np.testing.assert_allclose(log.imu.t, flight.t)


def test_specific_force_is_the_acceleration_less_gravity(hover_in_wind):
    flight, _, _ = hover_in_wind
    s = flight.state
    a_enu = np.gradient(s["v"], flight.t, axis=0)
    R = Rotation.from_quat(s["q"]).as_matrix()
    expected = np.einsum("nji,nj->ni", R, a_enu - [0.0, 0.0, -G])
    np.testing.assert_allclose(flight.specific_force[1:-1], expected[1:-1], atol=0.05)


def test_wind_pushes_the_vehicle_downwind(hover_in_wind):
    """The external force M a − f (body → NED) points with the wind, as the vehicle file's drag model says."""
    _, log, vehicle = hover_in_wind
    thrust, _ = control_wrench(vehicle, log.esc.rotor_speed)
    R = Rotation.from_quat(log.pose.orientation, scalar_first=True).as_matrix()
    f_ned = np.einsum("nij,nj->ni", R, vehicle.mass * log.imu.accel - thrust)
    v_body = np.einsum("nji,nj->ni", R, log.pose.velocity - log.wind_truth.wind)
    model = np.einsum("nij,nj->ni", R, (v_body @ vehicle.drag.linear.T) * log.esc.rotor_speed.sum(1)[:, None]
                      - vehicle.quadratic_drag_coefficient * v_body * np.linalg.norm(v_body, axis=1)[:, None])
    mean_f, mean_model = f_ned.mean(0), model.mean(0)
    assert mean_f[0] > 0.1 and mean_f[1] > 0.3  # N and E, wind E 2 N 1 m/s
    np.testing.assert_allclose(mean_f[:2], mean_model[:2], rtol=0.05, atol=0.02)
