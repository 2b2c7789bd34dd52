"""The hover point a vehicle file implies, against physics.md's reference values and the motor model."""

import numpy as np
import pytest

from factors.motor import motor_torque
from factorwind.errors import VehicleError
from factorwind.vehicle import bundled_vehicle, bundled_vehicle_path, load_vehicle, template_path, vehicle_from_toml
from factorwind.vehicle.hover import hover
from factorwind.vehicle.report import format_vehicle


def test_tomic_hexa_upper_rotor_matches_physics_md():
    h = hover(bundled_vehicle("tomic2016-hexa"))
    upper = 0  # rotor "1u": M g / 6 = 4.0 N at about 404 rad/s, v_h about 5.7 m/s (physics.md)
    assert h.thrust[upper] == pytest.approx(2.445 * 9.80665 / 6)
    assert h.speed[upper] == pytest.approx(404, abs=3)
    assert h.induced_velocity[upper] == pytest.approx(5.7, abs=0.05)
    assert h.thrust_to_weight is None  # no max_speed in that file


def test_power_and_current_close_the_motor_model():
    v = bundled_vehicle("generic-quad-x")
    h = hover(v)
    # P_a = T v_h = 2 rho A v_h^3 (momentum theory), and FM * tau_m(i) * w gives it back (eq. 14, steady)
    np.testing.assert_allclose(h.aero_power, 2 * v.air_density * v.areas * h.induced_velocity**3)
    np.testing.assert_allclose(v.figure_of_merit * motor_torque(h.current, v.k_q0, v.k_q1) * h.speed, h.aero_power)
    assert np.all((h.current > 5) & (h.current < 15))  # a 1.5 kg quad on 10 in propellers: ~9 A per motor
    # this file's c_q was chosen from momentum theory, so its torque implies the same shaft power
    np.testing.assert_allclose(h.c_q_power, h.shaft_power, rtol=1e-3)


def test_thrust_to_weight_from_max_speed():
    v = load_vehicle(template_path("quad-x"))
    h = hover(v)
    assert h.thrust_to_weight == pytest.approx((700.0 / h.speed[0]) ** 2)


def test_tilted_rotors_carry_more_thrust():
    text = bundled_vehicle_path("generic-quad-x").read_text().replace(
        "axis = [0.0, 0.0, -1.0]", "axis = [0.0, 0.5, -0.8660254037844386]")
    h = hover(vehicle_from_toml(text, "tilted.toml"))
    assert h.thrust[0] == pytest.approx(1.5 * 9.80665 / 4 / np.cos(np.radians(30)))


def test_no_upward_thrust_cannot_hover():
    text = bundled_vehicle_path("generic-quad-x").read_text().replace("axis = [0.0, 0.0, -1.0]",
                                                                      "axis = [1.0, 0.0, 0.0]")
    with pytest.raises(VehicleError, match="cannot hover"):
        hover(vehicle_from_toml(text, "sideways.toml"))


def test_report_names_what_the_file_is_complete_for_and_doubtful_values():
    text = bundled_vehicle_path("generic-quad-x").read_text()
    drag_only = "\n".join(x for x in text.splitlines() if x.split("=")[0].strip() not in ("k_q0", "figure_of_merit"))
    out = format_vehicle(vehicle_from_toml(drag_only.replace("-1.4e-4, -1.4e-4", "1.4e-4, -1.4e-4"), "d.toml"))
    assert "drag-based estimation (linear drag model): yes" in out
    assert "power-based estimation: no: needs 'rotor[0..3].k_q0', 'rotor[0..3].figure_of_merit'" in out
    assert "positive diagonal on x" in out
    assert "387.6" in out  # hover speed, rad/s
    rpm = format_vehicle(vehicle_from_toml(text.replace("c_t = 0.0048", "c_t = 0.0048e-4"), "rpm.toml"))
    assert "not rpm" in rpm
