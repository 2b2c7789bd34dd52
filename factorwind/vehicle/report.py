"""The text ``factorwind vehicle check`` prints: the parsed vehicle, its hover point, and what it can be used for."""

from __future__ import annotations

import numpy as np

from factorwind.vehicle.fields import USES
from factorwind.vehicle.hover import Hover, hover
from factorwind.vehicle.model import Vehicle, compact_paths

_USE_LABEL = {"drag": "drag-based estimation (linear drag model)", "power": "power-based estimation",
              "simulate": "simulation"}


def _g(x, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _vec(a) -> str:
    a = np.asarray(a)
    if a.ndim == 2 and np.array_equal(a, np.diag(np.diag(a))):
        return "diag" + _vec(np.diag(a))
    return "[" + ", ".join(f"{x:.4g}" for x in a.ravel()) + "]"


def cautions(vehicle: Vehicle, h: Hover) -> list[str]:
    """Physically doubtful but loadable values, one line each."""
    out = []
    diag = np.diag(vehicle.drag.linear)
    if np.any(diag > 0):
        axes = ", ".join("xyz"[i] for i in np.flatnonzero(diag > 0))
        out.append(f"drag.linear: positive diagonal on {axes}: drag would push along the airspeed (expected < 0)")
    if np.any(vehicle.drag.linear) and np.any(diag == 0):
        axes = ", ".join("xyz"[i] for i in np.flatnonzero(diag == 0))
        out.append(f"drag.linear: zero diagonal on {axes}: the linear drag model sees no airspeed on that axis")
    if all(r.spin is not None for r in vehicle.rotors) and abs(vehicle.spins.sum()) > 0:
        out.append(f"spin: {int((vehicle.spins > 0).sum())} ccw and {int((vehicle.spins < 0).sum())} cw rotors: "
                   "equal rotors then cannot balance their yaw torques")
    if h.current is not None and np.any(~np.isfinite(h.current)):
        out.append("k_q0/k_q1: the hover torque is above the motor model's maximum K_q0² / (4 K_q1)")
    if h.shaft_power is not None and h.c_q_power is not None:
        ratio = h.c_q_power / h.shaft_power
        if np.any(np.abs(ratio - 1.0) > 0.3):
            out.append("c_q and figure_of_merit disagree: the hover shaft power from c_q is "
                       f"{_vec(ratio)} times the momentum-theory value P_a / FM (expected about 1)")
    if h.thrust_to_weight is not None and h.thrust_to_weight < 1.2:
        out.append(f"max_speed: thrust-to-weight {h.thrust_to_weight:.2f} leaves little margin to manoeuvre "
                   "(below 1: cannot hover)")
    speed = h.speed
    if np.any(speed > 3000) or np.any(speed < 50):
        out.append(f"hover speed {_vec(speed)} rad/s is far outside 50-3000 rad/s: check c_t (ω in rad/s, "
                   "not rpm) and the diameter (m)")
    return out


def format_vehicle(vehicle: Vehicle) -> str:
    """The parsed vehicle and what follows from it, as printed by ``factorwind vehicle check``."""
    v, h = vehicle, hover(vehicle)
    lines = [f"{v.source}: vehicle {v.name!r}, {v.n_rotors} rotors",
             f"  mass {v.mass:g} kg (weight {v.weight:.4g} N), air density {v.air_density:g} kg/m³, "
             f"gravity {v.gravity:g} m/s²",
             "  inertia " + ("- (not set)" if v.body_inertia is None else f"{_vec(v.body_inertia)} kg m²")
             + f", centre of gravity {_vec(v.center_of_gravity)} m (body FRD)",
             f"  drag: linear D_l {_vec(v.drag.linear)} N/(m/s·rad/s), quadratic area "
             f"{_vec(v.drag.quadratic_area)} m², PX4 BCOEF {_vec(v.drag.px4_bcoef)} kg/m², "
             f"MCOEF {v.drag.px4_mcoef:g} 1/s",
             "  rotors (position relative to the centre of gravity, body FRD):",
             f"    {'name':6} {'group':6} {'position m':>26} {'axis':>18} {'spin':4} {'D m':>6} {'c_t':>8} "
             f"{'c_q':>9} {'k_q0':>8} {'k_q1':>8} {'I_r':>8} {'FM':>5} {'max rad/s':>9} partner"]
    for r, pos in zip(v.rotors, v.rotor_positions, strict=True):
        spin = "-" if r.spin is None else ("ccw" if r.spin > 0 else "cw")
        lines.append(f"    {r.name:6} {r.group:6} {_vec(pos):>26} {_vec(r.axis):>18} {spin:4} {r.diameter:6.4g} "
                     f"{r.c_t:8.4g} {_g(r.c_q):>9} {_g(r.k_q0):>8} {r.k_q1:8.3g} {_g(r.inertia):>8} "
                     f"{_g(r.figure_of_merit, 3):>5} {_g(r.max_speed):>9} {r.coaxial_partner or '-'}")
    lines += ["", "hover (every rotor carries an equal share of the weight along its axis; momentum theory):",
              f"    {'name':6} {'thrust N':>8} {'ω rad/s':>8} {'rpm':>7} {'v_h m/s':>8} {'P_a W':>7} "
              f"{'shaft W':>8} {'torque Nm':>9} {'current A':>9} {'c_q shaft W':>11}"]
    for k, r in enumerate(v.rotors):
        def at(a, k=k):
            return None if a is None else a[k]
        lines.append(f"    {r.name:6} {h.thrust[k]:8.4g} {h.speed[k]:8.4g} {h.rpm[k]:7.0f} "
                     f"{h.induced_velocity[k]:8.3g} {h.aero_power[k]:7.4g} {_g(at(h.shaft_power)):>8} "
                     f"{_g(at(h.torque)):>9} {_g(at(h.current)):>9} {_g(at(h.c_q_power)):>11}")
    total = [f"total ideal aerodynamic power {h.aero_power.sum():.4g} W"]
    if h.shaft_power is not None:
        total.append(f"shaft power {h.shaft_power.sum():.4g} W")
    if h.current is not None:
        total.append(f"motor current {np.sum(h.current):.4g} A")
    lines.append("  " + ", ".join(total))
    lines.append("  thrust-to-weight " + ("- (needs max_speed on every rotor)" if h.thrust_to_weight is None
                                          else f"{h.thrust_to_weight:.3g} at max_speed"))
    lines += ["", "usable for:"]
    for use in USES:
        missing = v.missing((use,))
        state = "yes" if not missing else f"no: needs {compact_paths(missing)}"
        if use == "drag" and missing == ["drag.linear"]:
            state += " (or a calibration file that fits it)"
        lines.append(f"  {_USE_LABEL[use]}: {state}")
    warn = cautions(v, h)
    if warn:
        lines += ["", "cautions:"] + [f"  {w}" for w in warn]
    return "\n".join(lines)
