"""Estimator settings, every one in physical units with a documented default."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace

from factorwind.errors import EstimationError

SOURCES = ("power", "drag")
DRAG_MODELS = ("linear", "px4", "rbf")
SELF_CALIBRATION = ("force_bias", "drag", "power_gain")


@dataclass(frozen=True)
class SensorNoise:
    """White-noise standard deviations per sample of the logged signals.

    ``accel`` m/s² (IMU, per sample); ``current`` A and ``rotor_speed`` rad/s
    (ESC, per sample, per rotor); ``velocity`` m/s (pose, per sample).
    Defaults are typical of a MEMS IMU at 500 Hz, an ESC with telemetry at
    ~80 Hz and motion capture; a flight log made by ``factorwind simulate``
    carries its own figures in its metadata and those are used instead.
    """

    accel: float = 0.08
    current: float = 0.1
    rotor_speed: float = 2.0
    velocity: float = 0.02

    @classmethod
    def from_metadata(cls, meta) -> SensorNoise:
        """Take the figures a simulated flight records (metadata ``sensor_noise``: a dict or JSON text)."""
        if isinstance(meta, str):
            try:
                meta = json.loads(meta)
            except ValueError:
                return cls()
        if not isinstance(meta, dict):
            return cls()
        known = {f.name for f in fields(cls)}
        meta = dict(meta)
        # the simulator records the accelerometer as a density: per-sample σ = density √rate
        rate = (meta.get("rates_hz") or {}).get("imu") if isinstance(meta.get("rates_hz"), dict) else None
        if isinstance(meta.get("accel_noise_density"), int | float) and rate:
            meta.setdefault("accel_sigma", meta["accel_noise_density"] * math.sqrt(rate))
        aliases = {
            "accel": ("accel", "accel_sigma", "imu_accel"),
            "current": ("current", "current_sigma", "esc_current"),
            "rotor_speed": ("rotor_speed", "rotor_speed_sigma", "esc_speed", "speed"),
            "velocity": ("velocity", "velocity_sigma", "pose_velocity"),
        }
        values = {}
        for name in known:
            for alias in aliases[name]:
                if isinstance(meta.get(alias), int | float):
                    values[name] = float(meta[alias])
                    break
        return cls(**values)


@dataclass(frozen=True)
class EstimatorConfig:
    """How the graph is built.  Units: s, Hz, m/s, W, N.

    * ``sources``: which measurements enter the graph, any of ``power``, ``drag``.
    * ``state_rate``: wind variables per second (Hz).  All ESC and IMU samples
      of one interval share one wind variable (the wind is held constant over
      1/state_rate; the random walk links the intervals).
    * ``q_horizontal`` / ``q_vertical``: random-walk spectral density of the
      wind, m/s per √s: the wind's change over Δt has σ = q √Δt.
    * ``process_huber_k``: Huber threshold of the random walk, in σ of one
      step (None: Gaussian).  Beyond it the steps are Laplacian (the prior of
      total-variation smoothing): steady wind stays smooth, a step or a gust
      front is followed.  With it the density can be smaller.  Chosen
      together with ``accel_bias_walk`` on the tuning flights (paper-validation
      seed 1, paper-training seeds 11 and 12): q_h 0.6 Gaussian → 0.2 with
      k = 1 (and the bias walk 2e-3 → 2e-4) took the online horizontal RMSE
      from 0.18 / 0.18 / 0.14 to 0.08 / 0.09 / 0.08 m/s (with the online stamp
      at the interval's middle, below) and the smoothed from 0.10 / 0.09 /
      0.07 to 0.07 / 0.06 / 0.06, with 2σ coverage 0.96–0.99 (was 0.98–1.00:
      the wider walk let the wind mimic a turning bias, so both looked less
      certain than they were).  Horizontal and vertical steps are separate
      factors, each with its own loss.  Random walk only.  The price: a wind
      that drifts smoothly faster than q allows is followed late (a 0.2 m/s²
      sinusoid: 0.17 m/s RMS online against 0.07 with the former Gaussian q 0.6); set q to the
      wind's variability where that is known (strong turbulence, fast flight;
      ``factorwind estimate --wind-walk``).
    * ``gauss_markov_tau``: if set (s), a first-order Gauss–Markov process with
      that time constant and stationary σ ``wind_sigma`` replaces the random walk.
    * ``wind_prior_sigma``: prior σ of the first wind state, m/s.
    * ``lag``: window of the fixed-lag smoother (online and fixed-lag), s.
    * ``power_sigma_rel`` / ``power_sigma_abs``: model floor added to the
      sensor-derived power noise (relative to the power, and absolute in W):
      figure-of-merit and momentum-theory error that no sensor noise explains.
    * ``drag_sigma``: model floor of the drag force residual per body axis, N;
      the vertical is large because rotor thrust errors dominate it.
    * ``drag_sigma_rel``: drag model error relative to the predicted drag force.
    * ``drag_model``: ``linear`` (eq. 15), ``px4`` (EKF2 ballistic + momentum)
      or ``rbf`` (needs a calibration with RBF weights).
    * ``vrs_weight``: weight of power samples outside the normal working state
      (0 excludes them; the summary counts them either way).
    * ``huber_k``: Huber threshold in σ for the power (per rotor) and drag
      factors; None for plain least squares.
    * ``rotor_accel_cutoff``: low-pass of the rotor-speed derivative, Hz (at most ``esc_cutoff``).
    * ``esc_cutoff``: low-pass of the ESC rotor speed and current before they
      enter the power model, Hz (causal online, zero-phase offline).  Speed
      noise reaches both the measured and the modelled power; filtered less,
      it lets a free power gain lower the cost by explaining noise (errors in
      variables; measured: gain 0.39 unfiltered, 0.95 at 8 Hz, 0.99 at 3 Hz
      on a 60 s flight with 2 rad/s speed noise).  The power model's kinematic
      inputs (the rotors' velocity and attitude) pass the same filter, so that
      model and measurement are smoothed alike in manoeuvres.
    * ``gain_pass_cutoff``: offline (``smooth``) with ``power_gain`` in
      ``self_calibration`` and ``hold_power_gains``, the gains are estimated by
      a whole-flight pass whose ESC low-pass is this (Hz), then held there in
      the final smoothing at ``esc_cutoff`` (the wind and the other states
      solved again).  Rotor-speed noise biases free gains by the bandwidth it
      passes, while the vertical wind wants the bandwidth: on simulated legs
      (true vehicle, free gains) the common gain came out −0.8 / −1.2 / −1.7 %
      off at 1 / 2 / 4 Hz, −0.6 % at every cutoff without speed noise, and the
      data at the true wind fit gain 1.000 at every cutoff (docs/calibration.md).
      None: the gains are held at the online pass's estimates instead.
    * ``relinearize_threshold`` / ``relinearize_skip``: iSAM2 settings.
    * ``self_calibration``: calibration states estimated jointly with the wind,
      any of ``force_bias`` (a body-frame force bias, N: the accelerometer bias
      times the mass plus any constant force error; observable when the vehicle
      yaws, because a body-fixed bias turns in NED while the wind does not) and
      ``power_gain`` (one factor per rotor: measured aerodynamic power = gain ×
      momentum-theory power, i.e. gain = FM_file / FM_true).  Each is a chain
      of variables, one per ``calibration_interval`` s, linked by a random walk.
      Default: ``force_bias`` only.  Free power gains trade their common mode
      with the vertical wind (both scale every rotor's power alike); on
      simulated flights they let the vertical drift by up to 1 m/s in forward
      flight.  Instead, the figure of merit's uncertainty (``power_gain_sigma``)
      enters the vertical covariance as a consider parameter.
    * ``force_bias_min_heading_range`` (degrees): ``force_bias`` is dropped,
      with a note in the summary, when the flight's heading spans less than
      this: without turning, a body-fixed force and a steady wind look alike,
      and model errors push the bias (on the simulated survey, flown at a
      fixed heading, the smoothed east wind was 0.4 m/s RMS off with it,
      0.14 without).  0 always estimates it.
    * ``accel_bias_sigma`` (m/s², prior σ per axis of force_bias / M) and
      ``accel_bias_walk`` (m/s² per √s: twice the simulated IMU's bias walk,
      room for a slowly drifting force-model error); ``power_gain_sigma`` (prior σ of the
      gain), ``power_gain_walk`` (per √s, of the rotors' differences) and
      ``power_gain_common_walk`` (per √s, of the mean of the gains: the part
      that trades with the vertical wind).  The default walk, 0.006/√s, is
      what a figure of merit wandering by 3 % with a one-minute correlation
      time needs (σ √(2/τ)); the mean of n rotors drifting independently so
      walks by that / √n, 0.0025/√s for six (until 2026-12-13 the common walk
      was 0.006 too: on a simulated legs flight with that drift it let the
      gains' mean settle 10 % off and the vertical 1.2 m/s, against 0.3 % and
      0.22 m/s at 0.0025).
    * The ``drag`` states (a 6-vector: per body axis the scale of the
      vehicle's linear drag D_l and the airframe's quadratic coefficient
      c = ½ρC_D S, N s²/m²): prior mean 1 and the vehicle's (or
      calibration's) c, σ ``drag_scale_sigma`` and ``drag_quadratic_sigma``,
      walks ``drag_scale_walk`` (per √s) and ``drag_quadratic_walk``
      (N s²/m² per √s).  Observable when the vehicle's velocity over the
      ground changes faster than the wind (legs, turns), or in hover through
      the power factors when the figure of merit is right; with drag alone in
      a hover flight they trade with the wind speed and stay at their prior.
    * ``power_gain_floor``: systematic accuracy of the power model, as a gain:
      added in quadrature to the estimated gains' σ and, as the consider σ of
      their common mode, to the vertical covariance.  With models matching the
      simulator exactly, free gains came out 0.9–1.3 % off while their formal
      σ was 0.2 % (`docs/calibration.md`); 0.01 is that.
    * ``power_horizontal``: let the power factors inform the horizontal wind.
      Off by default when drag is a source: the horizontal wind then comes from
      drag (the paper's Sec. III-C split, inside the graph) and power informs
      the vertical, evaluated at the horizontal of a reference estimate; the
      horizontal's uncertainty and the figure of merit's are added to the
      vertical covariance (consider parameters, ``_consider_vertical``).  The
      power factors' horizontal information (through V_xy²) is what a
      figure-of-merit error biases: on simulated validation flights the fused
      horizontal was worse than drag alone with it on.  Power alone always
      uses all three components.
    * ``thrust_sigma_rel``: uncertainty of the vertical force model, as a
      fraction of the weight, added to the vertical σ of every drag residual:
      a thrust-coefficient error, the vertical accelerometer bias (not
      estimated: it trades with the vertical wind) and the vertical drag
      model's error all land there, and no calibration flight separates them.
      The default, 0.1, is what gave honest vertical 2σ coverage (0.91–0.94)
      on simulated training flights; it leaves the vertical to the power factors.
    """

    sources: tuple[str, ...] = SOURCES
    state_rate: float = 5.0
    q_horizontal: float = 0.2
    q_vertical: float = 0.4
    process_huber_k: float | None = 1.0
    gauss_markov_tau: float | None = None
    wind_sigma: float = 5.0
    wind_prior_sigma: float = 10.0
    lag: float = 2.0
    power_sigma_rel: float = 0.01
    power_sigma_abs: float = 0.2
    drag_sigma: tuple[float, float, float] = (0.08, 0.08, 1.0)
    drag_sigma_rel: float = 0.08
    drag_model: str = "linear"
    vrs_weight: float = 0.0
    huber_k: float | None = 3.0
    rotor_accel_cutoff: float = 8.0
    esc_cutoff: float = 2.0
    gain_pass_cutoff: float | None = 1.0
    relinearize_threshold: float = 0.05
    relinearize_skip: int = 10
    min_rotor_speed: float = 50.0
    self_calibration: tuple[str, ...] = ("force_bias",)
    calibration_interval: float = 1.0
    accel_bias_sigma: float = 0.05
    accel_bias_walk: float = 2e-4
    drag_scale_sigma: float = 0.3
    drag_scale_walk: float = 1e-3
    drag_quadratic_sigma: float = 0.02
    drag_quadratic_walk: float = 1e-4
    power_gain_sigma: float = 0.03
    power_gain_walk: float = 6e-3
    power_gain_common_walk: float = 2.5e-3
    power_gain_floor: float = 0.01
    thrust_sigma_rel: float = 0.1
    power_horizontal: bool = False
    hold_power_gains: bool = True
    force_bias_min_heading_range: float = 90.0
    noise: SensorNoise = field(default_factory=SensorNoise)

    def __post_init__(self):
        bad = [s for s in self.sources if s not in SOURCES]
        if bad or not self.sources:
            raise EstimationError(f"sources: expected a non-empty subset of {list(SOURCES)}, got {list(self.sources)}")
        bad = [c for c in self.self_calibration if c not in SELF_CALIBRATION]
        if bad:
            raise EstimationError(f"self-calibration: expected some of {list(SELF_CALIBRATION)}, got {bad}")
        if self.drag_model not in DRAG_MODELS:
            raise EstimationError(f"drag model: expected one of {list(DRAG_MODELS)}, got {self.drag_model!r}")
        if "drag" in self.self_calibration and self.drag_model != "linear":
            raise EstimationError(f"self-calibration 'drag' scales the linear (+ quadratic) drag model; "
                                  f"it does not apply to drag model {self.drag_model!r}")
        for name in ("state_rate", "q_horizontal", "q_vertical", "wind_prior_sigma", "lag", "drag_scale_sigma",
                     "drag_scale_walk", "drag_quadratic_sigma", "drag_quadratic_walk"):
            if not getattr(self, name) > 0:
                raise EstimationError(f"{name}: expected a positive number, got {getattr(self, name)!r}")
        if self.gain_pass_cutoff is not None and not self.gain_pass_cutoff > 0:
            raise EstimationError(f"gain_pass_cutoff: expected a positive number (Hz) or None, "
                                  f"got {self.gain_pass_cutoff!r}")
        if self.process_huber_k is not None and not self.process_huber_k > 0:
            raise EstimationError(f"process_huber_k: expected a positive number or None, got {self.process_huber_k!r}")
        for name in ("power_gain_floor", "force_bias_min_heading_range"):
            if not getattr(self, name) >= 0:
                raise EstimationError(f"{name}: expected a number >= 0, got {getattr(self, name)!r}")

    def with_(self, **changes) -> EstimatorConfig:
        return replace(self, **changes)
