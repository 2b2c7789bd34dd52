"""Estimator settings in groups, every field with its unit, valid range and meaning (see :mod:`.settings`).

    cfg = EstimatorConfig(sources=("power", "drag"))
    cfg = cfg.with_settings({"power.esc_cutoff": 1.5, "calibration.power_gain_sigma": 0.2})
    cfg.power.esc_cutoff, cfg.calibration.states

Groups: ``wind`` (the wind process), ``power`` (rotor-power factors), ``drag``
(drag factors), ``calibration`` (states estimated with the wind), ``solver``
(iSAM2 and Gauss–Newton).  ``docs/estimator.md`` holds the table generated
from these declarations (``python scripts/settings_table.py``) and why each
default is what it is; measured figures behind them are in ``docs/performance.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

from factorwind.errors import EstimationError
from factorwind.estimation.noise import SensorNoise
from factorwind.estimation.settings import Check, setting, settings_table, validate

__all__ = ["EstimatorConfig", "SensorNoise", "GROUPS", "FORMER_NAMES", "SOURCES", "DRAG_MODELS", "SELF_CALIBRATION"]

SOURCES = ("power", "drag")
DRAG_MODELS = ("linear", "px4", "rbf")
SELF_CALIBRATION = ("force_bias", "drag", "power_gain")

_POS, _NONNEG = Check("positive"), Check("nonnegative")
_POS_OR_NONE = Check("positive", optional=True)


@dataclass(frozen=True)
class WindProcess:
    """The wind between consecutive wind states."""

    q_horizontal: float = setting(0.2, unit="m/s per sqrt(s)", check=_POS,
                                  meaning="random-walk density of the horizontal wind: a change over dt has "
                                  "sigma q sqrt(dt)")
    q_vertical: float = setting(0.4, unit="m/s per sqrt(s)", check=_POS,
                                meaning="random-walk density of the vertical wind")
    huber_k: float | None = setting(1.0, unit="sigma of one step", check=_POS_OR_NONE,
                                    meaning="Huber threshold of the walk (none: Gaussian); beyond it steps are "
                                    "Laplacian, so fronts are followed and steady wind stays smooth")
    gauss_markov_tau: float | None = setting(None, unit="s", check=_POS_OR_NONE,
                                             meaning="if set, a first-order Gauss-Markov process with this time "
                                             "constant replaces the random walk")
    stationary_sigma: float = setting(5.0, unit="m/s", check=_POS,
                                      meaning="stationary sigma of the Gauss-Markov process")
    prior_sigma: float = setting(10.0, unit="m/s", check=_POS, meaning="prior sigma of the first wind state")
    learn_intensity: bool = setting(False, unit="", check=Check("bool"),
                                    meaning="replace q_horizontal by the maximum-likelihood walk density of the "
                                    "whole flight's drag fixes (recorded flights; reported with its sigma)")
    learn_window: float | None = setting(None, unit="s", check=_POS_OR_NONE,
                                         meaning="if set, each interval's horizontal walk density is the "
                                         "maximum-likelihood one over the drag fixes of this trailing window "
                                         "(causal; recorded flights; q_horizontal where the window cannot tell)")
    widen_window: float | None = setting(None, unit="s", check=_POS_OR_NONE,
                                         meaning="if set, online: where the drag fixes' innovations over this "
                                         "trailing window exceed their chi-square 95 % bound, the horizontal "
                                         "covariance gains their excess (fronts the walk does not allow)")


@dataclass(frozen=True)
class PowerSettings:
    """The rotor-power factors (momentum theory against the motor model)."""

    sigma_rel: float = setting(0.01, unit="1", check=_NONNEG,
                               meaning="model floor relative to the power (figure-of-merit and momentum-theory "
                               "error no sensor noise explains)")
    sigma_abs: float = setting(0.2, unit="W", check=_NONNEG, meaning="absolute model floor of the power")
    vrs_weight: float = setting(0.0, unit="1", check=Check("fraction"),
                                meaning="weight of samples outside the normal working state (0 excludes them)")
    huber_k: float | None = setting(3.0, unit="sigma", check=_POS_OR_NONE,
                                    meaning="Huber threshold per rotor (none: plain least squares)")
    rotor_accel_cutoff: float = setting(8.0, unit="Hz", check=_POS,
                                        meaning="low-pass of the rotor-speed derivative (at most esc_cutoff is "
                                        "used)")
    esc_cutoff: float = setting(2.0, unit="Hz", check=_POS,
                                meaning="low-pass of ESC speed, current and the model's kinematic inputs (causal "
                                "online, zero-phase offline)")
    min_rotor_speed: float = setting(50.0, unit="rad/s", check=_NONNEG,
                                     meaning="samples of a rotor turning slower are not used")
    horizontal: bool = setting(False, unit="", check=Check("bool"),
                               meaning="let power inform the horizontal wind when drag is a source too (power "
                               "alone always does)")


@dataclass(frozen=True)
class DragSettings:
    """The drag factors (external force against the drag model)."""

    model: str = setting("linear", unit="", check=Check("choice", choices=DRAG_MODELS),
                         meaning="linear (eq. 15, + quadratic airframe drag), px4 (EKF2 ballistic + momentum) "
                         "or rbf (needs a calibration with RBF weights)")
    sigma: tuple[float, float, float] = setting((0.08, 0.08, 1.0), unit="N", check=Check("positive", size=3),
                                                meaning="model floor of the interval-mean force per body axis")
    sigma_rel: float = setting(0.08, unit="1", check=_NONNEG,
                               meaning="drag model error relative to the observed force")
    thrust_sigma_rel: float = setting(0.1, unit="of the weight", check=_NONNEG,
                                      meaning="vertical force-model error (thrust coefficient, vertical "
                                      "accelerometer bias), one error for the whole flight")


@dataclass(frozen=True)
class CalibrationSettings:
    """Calibration states estimated with the wind, one chain of variables per ``interval``."""

    states: tuple[str, ...] = setting(("force_bias",), unit="", check=Check("subset", choices=SELF_CALIBRATION),
                                      meaning="force_bias (body-frame force), drag (linear scale + quadratic "
                                      "coefficients), power_gain (figure of merit per rotor)")
    interval: float = setting(1.0, unit="s", check=_POS, meaning="length of one calibration epoch")
    force_bias_min_heading_range: float = setting(90.0, unit="deg", check=_NONNEG,
                                                  meaning="force_bias is dropped (with a note) when the heading "
                                                  "spans less: without turning it looks like the wind")
    accel_bias_sigma: float = setting(0.05, unit="m/s^2", check=_NONNEG,
                                      meaning="prior sigma of force_bias / mass per horizontal axis (also the "
                                      "consider sigma when it is not estimated)")
    accel_bias_walk: float = setting(2e-4, unit="m/s^2 per sqrt(s)", check=_POS,
                                     meaning="random walk of force_bias / mass")
    drag_scale_sigma: float = setting(0.3, unit="1", check=_POS, meaning="prior sigma of the linear-drag scale")
    drag_scale_walk: float = setting(1e-3, unit="per sqrt(s)", check=_POS,
                                     meaning="random walk of the linear-drag scale")
    drag_quadratic_sigma: float = setting(0.02, unit="N s^2/m^2", check=_POS,
                                          meaning="prior sigma of the quadratic drag coefficient")
    drag_quadratic_walk: float = setting(1e-4, unit="N s^2/m^2 per sqrt(s)", check=_POS,
                                         meaning="random walk of the quadratic drag coefficient")
    power_gain_sigma: float = setting(0.03, unit="1", check=_NONNEG,
                                      meaning="prior sigma of each power gain (FM_file / FM_true); the consider "
                                      "sigma of the figure of merit when gains are not estimated")
    power_gain_walk: float = setting(6e-3, unit="per sqrt(s)", check=_POS,
                                     meaning="random walk of the rotors' gain differences")
    power_gain_common_walk: float = setting(2.5e-3, unit="per sqrt(s)", check=_POS,
                                            meaning="random walk of the gains' mean (the part that trades with "
                                            "the vertical wind)")
    power_gain_floor: float = setting(0.01, unit="1", check=_NONNEG,
                                      meaning="systematic accuracy of the power model as a gain, added to the "
                                      "estimated gains' sigma and to the vertical's consider term")
    model_drag_scale_sigma: float = setting(0.3, unit="1", check=_NONNEG,
                                            meaning="without a calibration file: sigma of the vehicle file's "
                                            "linear-drag scale per body axis, a consider parameter (0: not "
                                            "considered)")
    model_drag_area_sigma: float = setting(0.02, unit="m^2", check=_NONNEG,
                                           meaning="without a calibration file: sigma of the airframe's quadratic "
                                           "drag area C_D S per body axis, a consider parameter")
    model_fm_sigma: float = setting(0.1, unit="1", check=_NONNEG,
                                    meaning="without a calibration file: relative sigma of the figure of merit, "
                                    "common to all rotors, a consider parameter of the vertical")
    hold_power_gains: bool = setting(True, unit="", check=Check("bool"),
                                     meaning="smoothing holds the gains where the gain pass (or the online pass) "
                                     "put them")
    gain_pass_cutoff: float | None = setting(1.0, unit="Hz", check=_POS_OR_NONE,
                                             meaning="ESC low-pass of the whole-flight pass that estimates the "
                                             "gains before smoothing (none: the online pass's gains)")


@dataclass(frozen=True)
class SolverSettings:
    """The online fixed-lag smoother (iSAM2) and the offline Gauss–Newton."""

    lag: float = setting(2.0, unit="s", check=_POS, meaning="window of the fixed-lag smoother (online, fixed-lag)")
    relinearize_threshold: float = setting(0.05, unit="1", check=_POS, meaning="iSAM2 relinearisation threshold")
    relinearize_skip: int = setting(10, unit="updates", check=Check("integer>=1"),
                                    meaning="iSAM2 relinearises every this many updates")
    max_iterations: int = setting(30, unit="", check=Check("integer>=1"),
                                  meaning="Gauss-Newton iterations per smoothing round")
    tolerance: float = setting(1e-4, unit="m/s", check=_POS,
                               meaning="Gauss-Newton stops when the largest wind step is below this")
    max_rounds: int = setting(5, unit="", check=Check("integer>=1"),
                              meaning="smoothing rounds (operating states judged again at each solution)")


@dataclass(frozen=True)
class ConsistencySettings:
    """The windowed consistency tests of each source and the sensor-fault tests (:mod:`.monitor`)."""

    enabled: bool = setting(True, unit="", check=Check("bool"),
                            meaning="judge the estimate: flags, widened covariance, faulty rotors excluded, contacts "
                            "held (on contact-free flights ~3 % of the online estimate and ~1 % smoothed on 160 s "
                            "flights, 12 % online on an 18-minute one)")
    window: float = setting(1.0, unit="s", check=_POS, meaning="window of the consistency tests")
    false_alarm: float = setting(1e-4, unit="1", check=Check("fraction"),
                                 meaning="drag: false-alarm probability of one window's chi-square test")
    power_gate: float = setting(30.0, unit="sigma^2 per sample", check=_POS,
                                meaning="power: a rotor fails above this mean squared whitened residual")
    rotor_outlier: float = setting(10.0, unit="1", check=_POS,
                                   meaning="a failing rotor is faulty above this many times the rotors' median")
    max_passes: int = setting(10, unit="", check=Check("integer>=1"),
                              meaning="solves at most, each judged, with its faulty sources excluded or down-weighted")
    frozen_seconds: float = setting(0.5, unit="s", check=_POS,
                                    meaning="a rotor's ESC current or speed repeating one value this long is frozen")
    reference_seconds: float = setting(10.0, unit="s", check=_NONNEG,
                                       meaning="while a rotor is excluded, the others' power is referred to the "
                                       "all-rotor estimate over this span before the exclusion (0: not referred)")
    contact_state: bool = setting(True, unit="", check=Check("bool"),
                                  meaning="with enabled: a contact-force state (body FRD) in the drag factors where "
                                  "a contact is found, written to /contact (else the contact's drag is down-weighted)")
    contact_sigma: float = setting(30.0, unit="N", check=_POS,
                                   meaning="prior sigma per axis of a contact force where the tests found one")
    contact_walk: float = setting(10.0, unit="N/sqrt(s)", check=_POS,
                                  meaning="random walk of the contact force between consecutive contact intervals")
    contact_prior: float = setting(1e-3, unit="1", check=Check("fraction"),
                                   meaning="prior probability that a contact acts in an interval (for /contact "
                                   "probability)")


GROUPS = {"wind": WindProcess, "power": PowerSettings, "drag": DragSettings, "calibration": CalibrationSettings,
          "solver": SolverSettings, "consistency": ConsistencySettings}

# the flat names of the settings before they were grouped, for one-line errors that name the new one
FORMER_NAMES = {
    "q_horizontal": "wind.q_horizontal", "q_vertical": "wind.q_vertical", "process_huber_k": "wind.huber_k",
    "gauss_markov_tau": "wind.gauss_markov_tau", "wind_sigma": "wind.stationary_sigma",
    "wind_prior_sigma": "wind.prior_sigma", "lag": "solver.lag", "power_sigma_rel": "power.sigma_rel",
    "power_sigma_abs": "power.sigma_abs", "drag_sigma": "drag.sigma", "drag_sigma_rel": "drag.sigma_rel",
    "drag_model": "drag.model", "vrs_weight": "power.vrs_weight", "huber_k": "power.huber_k",
    "rotor_accel_cutoff": "power.rotor_accel_cutoff", "esc_cutoff": "power.esc_cutoff",
    "gain_pass_cutoff": "calibration.gain_pass_cutoff", "relinearize_threshold": "solver.relinearize_threshold",
    "relinearize_skip": "solver.relinearize_skip", "min_rotor_speed": "power.min_rotor_speed",
    "self_calibration": "calibration.states", "calibration_interval": "calibration.interval",
    "thrust_sigma_rel": "drag.thrust_sigma_rel", "power_horizontal": "power.horizontal",
    **{name: f"calibration.{name}" for name in (
        "accel_bias_sigma", "accel_bias_walk", "drag_scale_sigma", "drag_scale_walk", "drag_quadratic_sigma",
        "drag_quadratic_walk", "power_gain_sigma", "power_gain_walk", "power_gain_common_walk", "power_gain_floor",
        "hold_power_gains", "force_bias_min_heading_range")},
}


@dataclass(frozen=True)
class EstimatorConfig:
    """How the graph is built: which sources, how many wind states, and the groups' settings."""

    sources: tuple[str, ...] = setting(SOURCES, unit="", check=Check("subset", choices=SOURCES, nonempty=True),
                                       meaning="measurements in the graph: power, drag")
    state_rate: float = setting(5.0, unit="Hz", check=_POS,
                                meaning="wind states per second; the samples of one interval share one state")
    wind: WindProcess = field(default_factory=WindProcess)
    power: PowerSettings = field(default_factory=PowerSettings)
    drag: DragSettings = field(default_factory=DragSettings)
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    consistency: ConsistencySettings = field(default_factory=ConsistencySettings)
    noise: SensorNoise = field(default_factory=SensorNoise)

    def __post_init__(self) -> None:
        validate(self)
        for name in GROUPS:
            validate(getattr(self, name), f"{name}.")
        if "drag" in self.calibration.states and self.drag.model != "linear":
            raise EstimationError(f"calibration.states 'drag' scales the linear (+ quadratic) drag model; "
                                  f"it does not apply to drag.model {self.drag.model!r}")

    def with_(self, **changes: Any) -> EstimatorConfig:
        """A copy with top-level fields replaced; a group may be given as a dict of its fields' changes."""
        for name, value in list(changes.items()):
            if name in GROUPS and isinstance(value, dict):
                changes[name] = _replace_group(getattr(self, name), name, value)
        return replace(self, **changes)

    def with_settings(self, settings: dict[str, Any]) -> EstimatorConfig:
        """A copy with settings given by dotted name (``power.esc_cutoff``) or top-level name."""
        top: dict[str, Any] = {}
        grouped: dict[str, dict[str, Any]] = {}
        for name, value in settings.items():
            group, dot, field_name = name.partition(".")
            if dot:
                grouped.setdefault(group, {})[field_name] = value
            else:
                top[name] = value
        for group in grouped:
            if group not in GROUPS:
                raise EstimationError(f"{group}: unknown settings group; expected one of {list(GROUPS)}")
        return self.with_(**top, **grouped)

    def get(self, name: str) -> Any:
        """The value of a setting by dotted or top-level name."""
        group, dot, field_name = name.partition(".")
        return getattr(getattr(self, group), field_name) if dot else getattr(self, name)


def _replace_group(group: Any, prefix: str, changes: dict[str, Any]) -> Any:
    known = {f.name for f in fields(group)}
    for name in changes:
        if name not in known:
            raise EstimationError(f"{prefix}.{name}: unknown setting; {prefix} has {sorted(known)}")
    return replace(group, **changes)


def settings_markdown() -> str:
    """The settings table of ``docs/estimator.md``, from the declarations above."""
    return settings_table({"": EstimatorConfig, **GROUPS, "noise": SensorNoise})
