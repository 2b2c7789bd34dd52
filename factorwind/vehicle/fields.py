"""Every field a vehicle file may hold: type, unit, bounds, default, and what needs it.

One table serves the parser (:mod:`factorwind.vehicle.parse`), the file
writer (:mod:`factorwind.vehicle.render`) and docs/vehicle.md, so the three
cannot drift apart.  Frames: body FRD, origin at the reference point the
file chooses; units SI; rotor speeds ω in rad/s.

``needed_for`` says when a field without a default must be in the file:

* ``"always"``: the file does not load without it;
* ``"power"``: power-based estimation (and the power model of calibration);
* ``"simulate"``: the simulator (it also needs every ``"power"`` field).

Drag-based estimation needs only the ``"always"`` fields plus a non-zero
``drag.linear`` (from the file or a calibration file).
"""

from __future__ import annotations

from dataclasses import dataclass

USES = ("drag", "power", "simulate")
"""What a run can use a vehicle for (:meth:`Vehicle.require`)."""

NEEDS = {"drag": ("always",), "power": ("always", "power"), "simulate": ("always", "power", "simulate")}
"""The ``needed_for`` classes of fields each use needs."""


@dataclass(frozen=True)
class Spec:
    """One field: ``kind`` is number, vector (``shape``), matrix (3x3 or 3 diagonal values), string or choice."""

    key: str
    kind: str
    unit: str
    meaning: str
    needed_for: str = "always"  # always | power | simulate | optional (then ``default`` applies)
    default: object = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    shape: tuple[int, ...] = ()
    choices: tuple[str, ...] = ()

    def bounds_text(self) -> str:
        """The accepted range as text, for messages and docs ("> 0 and <= 1000")."""
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        return " and ".join(parts)


TOP = (
    Spec("format", "string", "", "file format tag", "optional", default="factorwind.vehicle/1"),
    Spec("name", "string", "", "vehicle name (printed in reports, written into calibration files)"),
    Spec("mass", "number", "kg", "take-off mass, everything that flies", lo=0.0, lo_open=True, hi=1000.0),
    Spec("inertia", "matrix", "kg m²", "body inertia about the centre of gravity, body FRD: 3 diagonal values "
         "or a 3x3 symmetric positive definite matrix", "simulate"),
    Spec("center_of_gravity", "vector", "m", "centre of gravity relative to the reference point, body FRD",
         "optional", default=[0.0, 0.0, 0.0], shape=(3,)),
    Spec("air_density", "number", "kg/m³", "air density ρ of the flights (1.225: sea level, 15 °C)", "optional",
         default=1.225, lo=0.3, hi=1.6),
    Spec("gravity", "number", "m/s²", "local gravity", "optional", default=9.80665, lo=9.7, hi=9.9),
)

ROTOR = (
    Spec("name", "string", "", "rotor name, unique (default: its index); ESC columns follow the file's order",
         "optional"),
    Spec("group", "string", "", "label grouping rotors in reports and plots (e.g. upper / lower)", "optional",
         default="rotor"),
    Spec("position", "vector", "m", "hub position relative to the reference point, body FRD", shape=(3,)),
    Spec("axis", "vector", "unit vector", "thrust direction, body FRD ([0, 0, -1]: upright rotor, thrust up)",
         "optional", default=[0.0, 0.0, -1.0], shape=(3,)),
    Spec("spin", "choice", "", "sense of rotation about the thrust axis: 'ccw' = right-handed (counter-clockwise "
         "seen from above for an upright rotor; reaction torque along -axis), 'cw' the other", "simulate",
         choices=("ccw", "cw")),
    Spec("diameter", "number", "m", "propeller diameter D", lo=0.01, hi=5.0),
    Spec("c_t", "number", "", "thrust coefficient: T = ρ D⁴ c_t ω², ω in rad/s", lo=0.0, lo_open=True, hi=0.1),
    Spec("c_q", "number", "", "torque coefficient: Q = ρ D⁵ c_q ω², ω in rad/s (momentum theory at hover: "
         "c_q ≈ c_t^1.5 / (FM sqrt(π/2)))", "simulate", lo=0.0, lo_open=True, hi=0.01),
    Spec("k_q0", "number", "N m/A", "motor torque constant K_q0 in τ = (K_q0 − K_q1 i) i (≈ 60 / (2π Kv))",
         "power", lo=0.0, lo_open=True, hi=10.0),
    Spec("k_q1", "number", "N m/A²", "motor torque saturation K_q1 in τ = (K_q0 − K_q1 i) i", "optional",
         default=0.0, lo=0.0, hi=1.0),
    Spec("inertia", "number", "kg m²", "rotor inertia I_r: propeller and motor bell about the spin axis", "power",
         lo=0.0, hi=1.0),
    Spec("figure_of_merit", "number", "", "figure of merit FM: aerodynamic power / shaft power at hover",
         "power", lo=0.0, lo_open=True, hi=1.0),
    Spec("max_speed", "number", "rad/s", "highest rotor speed (for the thrust-to-weight ratio only)", "optional",
         lo=0.0, lo_open=True, hi=20000.0),
    Spec("coaxial_partner", "string", "", "name of the rotor sharing this one's axis (coaxial pair)", "optional"),
    Spec("esc", "number", "", "index (0-based) of the ESC driving this rotor in MAVLink ESC messages "
         "(factorwind live); default: the rotor's place in the file", "optional", lo=0.0, hi=63.0),
)

DRAG = (
    Spec("linear", "matrix", "N/(m/s · rad/s)", "D_l in f_e = D_l v_r,B Σω (eq. 15): 3 diagonal values or a 3x3 "
         "matrix; negative diagonal (drag opposes the airspeed); drag-based estimation with the linear model "
         "needs it non-zero (here or from a calibration file)", "optional", default=[0.0, 0.0, 0.0]),
    Spec("px4_bcoef", "vector", "kg/m²", "PX4 EKF2_BCOEF_X, EKF2_BCOEF_Y ballistic coefficients (--drag-model px4)",
         "optional", default=[100.0, 100.0], lo=0.0, lo_open=True, hi=1000.0, shape=(2,)),
    Spec("px4_mcoef", "number", "1/s", "PX4 EKF2_MCOEF rotor momentum drag coefficient (--drag-model px4)",
         "optional", default=0.0, lo=0.0, hi=10.0),
    Spec("quadratic_area", "vector", "m²", "airframe drag areas C_D S per body axis; adds −½ ρ C_D S ⊙ v‖v‖ "
         "(0: linear drag only)", "optional", default=[0.0, 0.0, 0.0], lo=0.0, hi=10.0, shape=(3,)),
)

UNCERTAINTY = (
    Spec("drag_scale_sigma", "number", "1", "σ of the linear drag D_l as a relative scale per body axis (0.1: "
         "±10 %); without a calibration file it replaces calibration.model_drag_scale_sigma", "optional",
         lo=0.0, hi=3.0),
    Spec("drag_area_sigma", "number", "m²", "σ of the airframe drag area C_D S per body axis; without a "
         "calibration file it replaces calibration.model_drag_area_sigma", "optional", lo=0.0, hi=10.0),
    Spec("figure_of_merit_sigma", "number", "1", "relative σ of the figure of merit, one error common to all "
         "rotors; without a calibration file it replaces calibration.model_fm_sigma", "optional", lo=0.0, hi=1.0),
    Spec("force_bias_sigma", "number", "m/s²", "σ of a horizontal force bias / mass per body axis (accelerometer "
         "bias, thrust-axis tilt); without a calibration file it replaces calibration.accel_bias_sigma",
         "optional", lo=0.0, hi=10.0),
)

TABLES = {"": TOP, "rotor": ROTOR, "drag": DRAG, "uncertainty": UNCERTAINTY}
"""Field specs per table: "" the top level, "rotor" each [[rotor]], "drag" the [drag] table, "uncertainty" the
[uncertainty] table (the file's own σ of its model figures, all optional)."""
