"""scripts/bench_foreign.py: its drag fit, the WindUKF refit and the WindUKF's body → NED wind, on known answers."""

import bench_foreign as bench
import foreign_rotorpy as fr
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from factorwind.flightlog import Esc, Flight, Imu, Pose, Wind
from factorwind.signals.wrench import control_wrench
from factorwind.vehicle import vehicle_from_toml

PARAMS = {"mass": 0.5, "Ixx": 3.65e-3, "Iyy": 3.68e-3, "Izz": 7.03e-3, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
          "num_rotors": 4, "rotor_radius": 0.1,
          "rotor_pos": {f"r{k + 1}": 0.17 * np.array([np.cos(a), np.sin(a), 0.0])
                        for k, a in enumerate(np.radians([45, -45, -135, 135]))},
          "rotor_directions": np.array([1, -1, 1, -1]), "c_Dx": 5e-3, "c_Dy": 5e-3, "c_Dz": 1e-2,
          "k_eta": 5.57e-6, "k_m": 1.36e-7, "k_d": 1.19e-4, "k_z": 2.32e-4}


def _synthetic_flight(vehicle, D, area, bias, wind_ned, seed):
    """A yawing, wandering flight whose accelerometer holds exactly thrust + D Σϖ v + quadratic drag + bias."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 40, 0.01)
    yaw = 0.4 * t + rng.uniform(0, 6)
    R = Rotation.from_euler("ZYX", np.c_[yaw, 0.05 * np.sin(0.7 * t), 0.05 * np.cos(0.5 * t)])
    vel = np.c_[1.5 * np.sin(0.3 * t + seed), 1.2 * np.cos(0.23 * t), 0.4 * np.sin(0.9 * t)]
    speeds = 469.0 + 20.0 * np.sin(np.outer(t, [1.0, 1.3, 0.7, 1.1]))
    v_body = R.inv().apply(vel - wind_ned)
    thrust, _ = control_wrench(vehicle, speeds)
    quad = 0.5 * vehicle.air_density * np.asarray(area)
    f = thrust + speeds.sum(1)[:, None] * v_body @ np.asarray(D).T - quad * v_body * np.linalg.norm(v_body, axis=1)[
        :, None] + bias
    q = R.as_quat(scalar_first=True)
    return Flight(imu=Imu(t, accel=f / vehicle.mass, gyro=np.zeros_like(f)),
                  pose=Pose(t, position=np.cumsum(vel, 0) * 0.01, velocity=vel, orientation=q),
                  esc=Esc(t, rotor_speed=speeds, current=np.zeros_like(speeds)),
                  wind_truth=Wind(t, wind=np.tile(wind_ned, (len(t), 1))))


def test_drag_fit_recovers_known_coefficients_and_per_flight_biases():
    vehicle = vehicle_from_toml(fr.vehicle_toml(PARAMS))
    D = np.array([[-1.3e-4, 4e-6, 0.0], [-3e-6, -1.1e-4, 2e-6], [1e-6, 0.0, -2.5e-4]])
    area = [0.01, 0.012, 0.0]
    biases = [np.array([0.02, -0.01, 0.0]), np.array([-0.015, 0.03, 0.0])]
    flights = [_synthetic_flight(vehicle, D, area, b, w, seed)
               for seed, (b, w) in enumerate(zip(biases, [np.array([2.0, -1.0, 0.3]), np.zeros(3)], strict=True))]
    cal, lines, priors = bench.fit_drag(flights, vehicle)
    np.testing.assert_allclose(cal.drag_linear, D, atol=2e-7)
    np.testing.assert_allclose(cal.drag_quadratic_area, area, atol=2e-4)
    np.testing.assert_array_equal(cal.force_bias, 0.0)  # a new flight's accelerometer bias is its own
    assert np.all(cal.drag_sigma < 2e-3)
    assert "+0.020 -0.015" in lines[0] and "-0.010 +0.030" in lines[1]
    # the force-bias prior is the spread of the flights' own biases: RMS over x, y and flights, per mass
    spread = np.sqrt(np.mean(np.square([0.02, -0.015, -0.01, 0.03])))
    assert priors["calibration.accel_bias_sigma"] == pytest.approx(spread / vehicle.mass, rel=0.02)
    # the vertical force error is the RMS vertical residual over the weight (as factorwind calibrate's)
    assert 0 < priors["drag.thrust_sigma_rel"] < 2e-3 / vehicle.weight
    # both are written in the calibration file, which estimate reads
    assert (cal.force_bias_sigma, cal.thrust_sigma_rel) == (priors["calibration.accel_bias_sigma"],
                                                            priors["drag.thrust_sigma_rel"])


def test_ukf_drag_refit_recovers_quadratic_drag():
    rng = np.random.default_rng(2)
    n, m = 3000, PARAMS["mass"]
    c_d = np.array([0.05, 0.07, 0.09])
    R = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi, (n, 1)))
    v = rng.normal(0, 2, (n, 3))
    wind = np.tile([1.0, -2.0, 0.0], (n, 1))
    v_a = R.inv().apply(v - wind)
    thrust = m * 9.81 + rng.normal(0, 0.1, n)
    accel = -c_d / m * v_a * np.linalg.norm(v_a, axis=1)[:, None]
    accel[:, 2] += thrust / m
    flight = fr.RotorPyFlight("f", "train", 100.0, PARAMS, np.arange(n) * 0.01, {"wind": wind}, accel,
                              {"cmd_thrust": thrust}, meas={"accel": accel, "q": R.as_quat(), "v": v})
    np.testing.assert_allclose(bench.refit_ukf_drag([flight]), c_d, rtol=1e-9)


def test_windukf_body_wind_is_turned_into_ned(monkeypatch):
    """run_wind_ukf hands the filter RotorPy-frame samples and turns its body FLU wind into NED."""
    pytest.importorskip("rotorpy")
    pytest.importorskip("filterpy")
    import rotorpy.estimators.wind_ukf as wind_ukf

    wind_enu = np.array([2.0, -1.0, 0.5])

    class Oracle:
        """Stands in for WindUKF: reports the true wind in the body frame of the attitude it is given."""

        def __init__(self, params, dt):
            self.dt = dt

        def step(self, state, command, imu, mocap):
            R = Rotation.from_quat(mocap["q"]).as_matrix()
            cov = np.diag(np.r_[np.ones(6), 0.01, 0.04, 0.09])
            return {"filter_state": np.r_[np.zeros(6), R.T @ wind_enu], "covariance": cov}

    monkeypatch.setattr(wind_ukf, "WindUKF", Oracle)
    n = 50
    q = Rotation.from_euler("ZYX", np.c_[np.linspace(-3, 3, n), np.full(n, 0.2), np.full(n, -0.1)]).as_quat()
    flight = fr.RotorPyFlight("f", "test", 100.0, PARAMS, np.arange(n) * 0.01,
                              {"w": np.zeros((n, 3)), "wind": np.tile(wind_enu, (n, 1))}, np.zeros((n, 3)),
                              {"cmd_thrust": np.ones(n)},
                              meas={"accel": np.zeros((n, 3)), "q": q, "v": np.zeros((n, 3))})
    t, wind, cov = bench.run_wind_ukf(flight)
    np.testing.assert_allclose(wind, np.tile([-1.0, 2.0, -0.5], (n, 1)), atol=1e-12)
    # the body-frame covariance turns with the attitude; its trace and eigenvalues stay
    np.testing.assert_allclose(np.trace(cov, axis1=1, axis2=2), 0.14)
    np.testing.assert_allclose(np.linalg.eigvalsh(cov), np.tile([0.01, 0.04, 0.09], (n, 1)), atol=1e-12)


def test_implied_wind_error_of_a_force_residual_is_the_inverse_drag_slope_turned_to_ned():
    D = np.diag([-1.2e-4, -1.2e-4, -2.3e-4])
    model = lambda v, ss: ss[:, None] * v @ D.T  # noqa: E731
    v = np.array([[3.0, 0.0, 0.0], [0.0, 2.0, 0.5]])
    ss = np.array([1800.0, 1900.0])
    yaw90 = Rotation.from_euler("z", 90, degrees=True).as_matrix()  # body x → NED east
    R = np.stack([np.eye(3), yaw90])
    r = np.array([[0.02, 0.0, 0.0], [0.02, 0.0, 0.0]])
    dw = bench.implied_wind_error(model, v, ss, R, r)
    # the model reads a force 0.02 N more along body x as an airspeed 0.02 / (1.2e-4 Σϖ) less, i.e. that much more wind
    assert dw[0] == pytest.approx([0.02 / (1.2e-4 * 1800), 0.0, 0.0], abs=1e-9)
    assert dw[1] == pytest.approx([0.0, 0.02 / (1.2e-4 * 1900), 0.0], abs=1e-9)
