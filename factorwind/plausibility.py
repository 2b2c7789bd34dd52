"""Plausibility of a flight's units against what its vehicle file implies.

A log in the wrong unit (rotor speed in rpm, current in mA) reads like valid data and makes every
estimate wrong by a large factor without an error.  The vehicle file says what to expect:

* the hover rotor speed ϖ_h from mass and C_T: each rotor carries its share of the weight,
  T = ρ D⁴ C_T ϖ², so ϖ_h = sqrt(T / (ρ D⁴ C_T)) (``physics.md``), in rad/s;
* the hover current from the motor model: the ideal hover power T v_h (v_h = sqrt(T / (2 ρ A)))
  is FM times the shaft power (eq. 14), so the motor torque is T v_h / (FM ϖ_h) and the current
  is eq. (10) solved for it, in A.

A logged value far from these (outside :data:`SPEED_RANGE` or :data:`CURRENT_RANGE` times the
expected value) is an error whose one line names the likely unit mistake when the factor matches
one (rpm ≈ 9.55 × rad/s, mA = 1000 × A).  Flight-log frames: body FRD, world NED; SI units.
"""

from __future__ import annotations

import math

import numpy as np

from factorwind.errors import FactorwindError

SPEED_RANGE = (0.5, 2.5)
"""Plausible ratio of the logged in-flight rotor speed (90th percentile) to the hover speed.
Thrust goes with ϖ², so 0.5 means a quarter of the weight carried, 2.5 six times it."""

CURRENT_RANGE = (0.2, 5.0)
"""Plausible ratio of the logged in-flight current (90th percentile) to the modelled hover current
(wide: the figure of merit and motor constants of a vehicle file are often guesses)."""

MIN_SPINNING = 10
"""Fewer spinning ESC samples than this are too few to judge a unit by."""

SPEED_UNITS = {"rpm": 60.0 / (2.0 * math.pi), "deg/s": 180.0 / math.pi, "rev/s (Hz)": 1.0 / (2.0 * math.pi)}
"""Rotor-speed units mistaken for rad/s, by the factor they read high (rpm: ×9.55)."""

CURRENT_UNITS = {"mA": 1000.0}
"""Current units mistaken for A, by the factor they read high."""


class ImplausibleInputError(FactorwindError):
    """A flight's rotor speed or current does not fit its vehicle (most often a unit mistake)."""


def hover_thrust_per_rotor(vehicle) -> float:
    """Thrust per rotor, N, when the rotors share the weight equally along their axes (body FRD)."""
    lift = float(np.sum(np.maximum(-np.asarray(vehicle.rotor_axes)[:, 2], 1e-6)))
    return vehicle.weight / lift


def hover_rotor_speed(vehicle) -> np.ndarray:
    """(n,) hover rotor speed ϖ_h = sqrt(T / (ρ D⁴ C_T)), rad/s."""
    k = vehicle.air_density * np.asarray(vehicle.diameters) ** 4 * np.asarray(vehicle.c_t)
    return np.sqrt(hover_thrust_per_rotor(vehicle) / k)


def _motor_model(vehicle):
    """(k_q0, k_q1, figure of merit) arrays, or None when the vehicle file gives no motor model."""
    from factorwind.errors import VehicleError

    try:
        k_q0, k_q1 = np.asarray(vehicle.k_q0, dtype=float), np.asarray(vehicle.k_q1, dtype=float)
        fm = np.asarray(vehicle.figure_of_merit, dtype=float)
    except (TypeError, ValueError, AttributeError, VehicleError):  # a drag-only vehicle file
        return None
    if not (np.all(np.isfinite(k_q0)) and np.all(k_q0 > 0) and np.all(np.isfinite(fm)) and np.all(fm > 0)):
        return None
    return k_q0, k_q1, fm


def hover_current(vehicle) -> np.ndarray | None:
    """(n,) hover current, A, from the ideal hover power and the motor model; None when the vehicle
    file has no motor model (no k_q0 or figure of merit) or the model cannot make the torque."""
    from factors import motor

    model = _motor_model(vehicle)
    if model is None:
        return None
    k_q0, k_q1, fm = model
    thrust = hover_thrust_per_rotor(vehicle)
    v_h = np.sqrt(thrust / (2.0 * vehicle.air_density * np.asarray(vehicle.areas)))
    torque = thrust * v_h / (fm * hover_rotor_speed(vehicle))
    try:
        return motor.current_for_torque(torque, k_q0, np.nan_to_num(k_q1))
    except ValueError:
        return None


def _typical(values: np.ndarray) -> tuple[float, int]:
    """90th percentile of the per-sample rotor mean over samples where it is non-zero, and their count.

    The mean over rotors is what carries the weight; samples with every rotor stopped (on the ground)
    say nothing about the unit, and the upper percentile keeps idling on the ground out of it."""
    mean = np.mean(np.abs(values), axis=1)
    spinning = mean[np.isfinite(mean) & (mean > 0)]
    if len(spinning) < MIN_SPINNING:
        return float("nan"), len(spinning)
    return float(np.percentile(spinning, 90)), len(spinning)


def _unit_hint(ratio: float, units: dict[str, float], lo: float, hi: float) -> str | None:
    """The unit whose factor explains ``ratio`` best (the ratio over it falls in [lo, hi])."""
    fits = {u: abs(math.log(ratio / f)) for u, f in units.items() if lo <= ratio / f <= hi}
    return min(fits, key=fits.get) if fits else None


def rotor_speed_problem(flight, vehicle, where: str = "") -> str | None:
    """One line naming what is wrong with ``/esc`` rotor_speed for ``vehicle``, or None when plausible.

    None also when the flight has no /esc or too few spinning samples to judge."""
    esc = getattr(flight, "esc", None)
    if esc is None:
        return None
    speed = np.asarray(esc.rotor_speed, dtype=float)
    if not np.all(np.isfinite(speed)):
        bad = int(np.count_nonzero(~np.isfinite(speed)))
        return f"{where}/esc rotor_speed: {bad} values are NaN or inf; expected finite speeds in rad/s"
    typical, n = _typical(speed)
    if not math.isfinite(typical):
        return None
    expected = float(np.mean(hover_rotor_speed(vehicle)))
    ratio = typical / expected
    if SPEED_RANGE[0] <= ratio <= SPEED_RANGE[1]:
        return None
    hint = _unit_hint(ratio, SPEED_UNITS, *SPEED_RANGE)
    cause = (f"it looks like {hint} instead of rad/s (×{SPEED_UNITS[hint]:.3g}); convert the log" if hint else
             "check the unit of the log (rad/s) and the vehicle's mass, diameter and c_t")
    return (f"{where}/esc rotor_speed: {typical:.4g} rad/s in flight (90th percentile of {n} spinning samples), but "
            f"vehicle {vehicle.name!r} ({vehicle.mass:g} kg) hovers at {expected:.4g} rad/s (T = ρ D⁴ C_T ϖ²), "
            f"{ratio:.3g}x that: {cause}")


def current_problem(flight, vehicle, where: str = "") -> str | None:
    """Why ``/esc`` current cannot feed the power model, in one line, or None when it can.

    Not finite, zero throughout (not measured), or far from the modelled hover current (a unit
    mistake).  A vehicle without a motor model is not judged on the magnitude."""
    esc = getattr(flight, "esc", None)
    if esc is None:
        return f"{where}no /esc topic: no rotor speed or current"
    current = np.asarray(esc.current, dtype=float)
    finite = np.isfinite(current)
    if not finite.all():
        return (f"{where}/esc current: {int(np.count_nonzero(~finite))} of {current.size} values are NaN or inf "
                "(not measured)")
    if not np.any(current != 0):
        return f"{where}/esc current: zero throughout (not measured)"
    if _motor_model(vehicle) is None:
        lacking = vehicle.missing(("power",)) if hasattr(vehicle, "missing") else []
        what = ", ".join(lacking[:3]) + (", ..." if len(lacking) > 3 else "") if lacking else "k_q0, figure_of_merit"
        return f"vehicle {vehicle.name!r} has no motor model ({what}), which power needs"
    expected = hover_current(vehicle)
    if expected is None:
        return (f"vehicle {vehicle.name!r}: its motor model (k_q0, k_q1) cannot make the hover torque "
                "(k_q1 too large)")
    typical, _ = _typical(current)
    if not math.isfinite(typical):
        return None
    ratio = typical / float(np.mean(expected))
    if CURRENT_RANGE[0] <= ratio <= CURRENT_RANGE[1]:
        return None
    hint = _unit_hint(ratio, CURRENT_UNITS, *CURRENT_RANGE)
    cause = (f"it looks like {hint} instead of A (×{CURRENT_UNITS[hint]:g})" if hint else
             "check the unit of the log (A) and the vehicle's k_q0, k_q1 and figure_of_merit")
    return (f"{where}/esc current: {typical:.4g} A in flight (90th percentile), but vehicle {vehicle.name!r} "
            f"draws about {float(np.mean(expected)):.3g} A per rotor in hover (motor model), {ratio:.3g}x that: "
            f"{cause}")


def figure_of_merit_problem(value: float, rotor: str) -> str | None:
    """Why a fitted figure of merit is unphysical, or None when it lies in (0, 1]."""
    if 0 < value <= 1:
        return None
    if value > 1:
        return (f"rotor {rotor}: fitted figure of merit {value:.4g} > 1 (less shaft power than momentum theory's "
                "ideal): the current reads low (mA instead of A?), k_q0 is too small, or the rotor speed reads "
                "high (rpm instead of rad/s?)")
    return (f"rotor {rotor}: fitted figure of merit {value:.4g} <= 0 (the shaft power does not grow with the "
            "aerodynamic power): the current or rotor speed does not belong to this rotor")


def check_units(flight, vehicle, where: str = "", *, power: bool) -> None:
    """Raise :class:`ImplausibleInputError` when the rotor speed (always, it gives the thrust) or, with
    ``power``, the current does not fit ``vehicle``."""
    problem = rotor_speed_problem(flight, vehicle, where)
    if problem is None and power:
        problem = current_problem(flight, vehicle, where)
    if problem is not None:
        raise ImplausibleInputError(problem)
