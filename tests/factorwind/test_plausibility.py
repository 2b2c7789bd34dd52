"""Unit plausibility against the vehicle file: hover rotor speed and current, and the unit each mistake names."""

from types import SimpleNamespace

import numpy as np
import pytest

from factors import momentum, motor
from factorwind.plausibility import (
    current_problem,
    figure_of_merit_problem,
    hover_current,
    hover_rotor_speed,
    rotor_speed_problem,
)
from factorwind.vehicle import bundled_vehicle


@pytest.fixture(scope="module")
def quad():
    return bundled_vehicle("generic-quad-x")


def _flight(speed, current):
    n = 200
    return SimpleNamespace(esc=SimpleNamespace(rotor_speed=np.full((n, 4), speed), current=np.full((n, 4), current)))


def test_hover_speed_carries_the_weight_and_the_current_makes_the_ideal_power(quad):
    w = hover_rotor_speed(quad)
    thrust = momentum.hover_thrust(quad.air_density, quad.diameters, quad.c_t, w)
    np.testing.assert_allclose(thrust.sum(), quad.weight, rtol=1e-12)
    i = hover_current(quad)
    v_h = momentum.hover_induced_velocity(quad.diameters, quad.c_t, w)
    shaft = motor.motor_torque(i, quad.k_q0, quad.k_q1) * w
    np.testing.assert_allclose(quad.figure_of_merit * shaft, thrust * v_h, rtol=1e-9)


@pytest.mark.parametrize("factor, unit", [(60 / (2 * np.pi), "rpm"), (180 / np.pi, "deg/s"),
                                          (1 / (2 * np.pi), "rev/s (Hz)")])
def test_rotor_speed_unit_mistakes_are_named(quad, factor, unit):
    w = float(np.mean(hover_rotor_speed(quad)))
    assert rotor_speed_problem(_flight(w * 1.1, 8.0), quad) is None
    assert f"it looks like {unit} instead of rad/s" in rotor_speed_problem(_flight(w * factor, 8.0), quad)


def test_current_mistakes_are_named(quad):
    w, i = float(np.mean(hover_rotor_speed(quad))), float(np.mean(hover_current(quad)))
    assert current_problem(_flight(w, i), quad) is None
    assert "it looks like mA instead of A" in current_problem(_flight(w, 1000 * i), quad)
    assert "zero throughout (not measured)" in current_problem(_flight(w, 0.0), quad)
    assert "NaN or inf" in current_problem(_flight(w, np.nan), quad)
    assert "check the unit of the log (A)" in current_problem(_flight(w, 30 * i), quad)


def test_a_grounded_log_is_not_judged(quad):
    assert rotor_speed_problem(_flight(0.0, 0.0), quad) is None


def test_figure_of_merit_outside_0_1_names_the_likely_mistake():
    assert figure_of_merit_problem(0.7, "1") is None
    assert "rpm instead of rad/s?" in figure_of_merit_problem(57.96, "1")
    assert "<= 0" in figure_of_merit_problem(-0.1, "1")
