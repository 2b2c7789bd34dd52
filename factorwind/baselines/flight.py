"""The baselines on a flight log: ``run_baseline(flight, method)`` gives a WindSeries.

Every baseline is fed from a :class:`~factorwind.flightlog.Flight` the way the factor graph is
fed: the vehicle with the calibration applied (``Calibration.apply``: C_T scale, figures of
merit, drag coefficients), and the graph's own preprocessing,
:func:`factorwind.estimation.measurements.build_inputs`, run offline (zero-phase filters): the
force bias of the calibration removed, the interval-mean observer force ``M a − f`` over
intervals of :data:`INTERVAL` s (the calibration's bin), the ESC low-pass, rotor acceleration
and measured aerodynamic power per rotor (with the coaxial form P_0 + β P_m when the
calibration uses it).  The estimators themselves are those of :mod:`factorwind.baselines`.

Output grid: windows of ``window`` s starting every ``stride`` s from the first ESC sample
(``/collective_thrust`` sample for the drag methods on logs without ESC) inside the pose data, as
in :func:`~factorwind.baselines.power_nls_window`; ``t`` is the window
centre (s, the flight's clock).  Wind NED, m/s.  Methods (:data:`BASELINES`):

* ``drag-linear`` (eq. 16): per interval, the calibrated drag model
  ``f_e = D_l Σϖ v_r,B − ½ρ C_D S ⊙ v_r,B‖v_r,B‖`` solved for the wind (the linear model
  inverted exactly, then Newton steps on :func:`factors.drag_factor.drag_residual` for the
  quadratic airframe term when the calibration has one; without it this is eq. 16 with
  ``D = D_l⁻¹``); window mean.  **Horizontal only**, as in the paper: the vertical is NaN
  (the vertical force carries every thrust-model error).
* ``drag-rbf`` (eqs. 17–20): the calibration's RBF network on ``f_e / Σϖ · 1e3`` gives the body
  airspeed per interval, :func:`~factorwind.baselines.wind_from_airspeed` the wind; window
  mean; all three components.  Needs a calibration with RBF weights.
* ``power-nls`` (eqs. 21–26): :func:`~factorwind.baselines.power_nls_window` over all rotors'
  ESC samples; all three components; windows with too few usable measurements are NaN.
* ``combined``, ``combined-rbf`` (Section III-C): the horizontal of ``drag-linear`` (or
  ``drag-rbf``) per interval, interpolated to the ESC samples, held at its window mean while the
  power NLS solves for the vertical (``power_nls_window(..., horizontal_ned=...)``, what
  :func:`~factorwind.baselines.combined_wind` does).
* ``px4-ekf``: :func:`~factorwind.baselines.px4_drag_wind` at the IMU rate with PX4's default
  settings and the vehicle's ``px4_bcoef`` / ``px4_mcoef`` (the calibration's when given), fed
  the observed external specific force ``(M a − f − bias) / M`` (body x, y: for rotors along
  body z, the accelerometer with its bias removed; ``f`` from
  :func:`~factorwind.signals.wrench.thrust_and_speed_sum`); sampled at each window centre (the
  filter state after the samples up to it).  Horizontal only: vertical 0 with variance
  :data:`~factorwind.baselines.VERTICAL_VARIANCE`.

Only ``px4-ekf`` has a covariance; the others report NaN covariance (``factorwind.evaluation``
skips NEES and coverage for rows without a finite covariance).  Methods that do not estimate
the vertical say so in ``summary.horizontal_only``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from factors.drag_factor import drag_residual
from factors.momentum import hover_induced_velocity
from factorwind.baselines.drag_inversion import wind_from_airspeed
from factorwind.baselines.power_window import power_nls_window
from factorwind.baselines.px4_ekf import px4_drag_wind
from factorwind.calibration.fit import BIN
from factorwind.errors import EstimationError
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.series import WindSeries
from factorwind.estimation.summary import RunSummary
from factorwind.signals.interpolation import gap_mask, pose_at
from factorwind.signals.rotor_acceleration import lowpass
from factorwind.signals.wrench import thrust_and_speed_sum

BASELINES = ("drag-linear", "drag-rbf", "power-nls", "combined", "combined-rbf", "px4-ekf")
TOPIC_PREFIX = "/wind/baseline/"
INTERVAL = BIN
"""Interval (s) of the force means fed to the drag inversions: the calibration's bin."""

_DRAG = {"drag-linear": "linear", "drag-rbf": "rbf", "combined": "linear", "combined-rbf": "rbf"}
_POWER = ("power-nls", "combined", "combined-rbf")
_SOURCES = {  # what build_inputs prepares for each method
    "drag-linear": ("drag",),
    "drag-rbf": ("drag",),
    "power-nls": ("power",),
    "combined": ("power", "drag"),
    "combined-rbf": ("power", "drag"),
    "px4-ekf": ("drag",),
}
_HORIZONTAL_ONLY = ("drag-linear", "px4-ekf")
_NEWTON_ITERATIONS = 20
_NEWTON_TOL = 1e-6  # m/s


@dataclass
class BaselineSummary(RunSummary):
    """A baseline's summary: the window (s) and stride (s) it ran with; per method, the windows the power
    NLS solved, or the samples PX4's filter fused and rejected."""

    window_seconds: float = 0.0
    stride_seconds: float = 0.0
    windows_solved: int | None = None
    fused: int | None = None
    rejected: int | None = None


@dataclass
class BaselineSeries(WindSeries):
    """A baseline's wind: the fields of :class:`~factorwind.estimation.WindSeries`.

    ``t`` (K,) window centres, s; ``wind`` (K, 3) NED m/s (NaN where a window gave nothing, and
    the vertical of horizontal-only methods); ``covariance`` (K, 3, 3) (m/s)², NaN for methods
    without one.  Written to the topic ``/wind/baseline/<method>``.
    """

    @property
    def topic(self) -> str:
        return TOPIC_PREFIX + self.method


def run_baseline(
    flight,
    method: str,
    *,
    vehicle=None,
    calibration=None,
    window: float = 1.0,
    stride: float = 0.2,
) -> BaselineSeries:
    """Run baseline ``method`` (one of :data:`BASELINES`) on ``flight``.

    ``vehicle`` defaults to the flight's attachment; ``calibration`` (a
    :class:`~factorwind.calibration.Calibration`) is applied to it.  ``window`` and ``stride``
    in s.  Raises :class:`EstimationError` (one line naming the flight, method and what is
    missing) when the flight or the calibration cannot serve the method.
    """
    if not (window > 0 and stride > 0):
        raise EstimationError(f"{method}: window and stride must be > 0 s")
    vehicle = check_baseline(flight, method, vehicle=vehicle, calibration=calibration)
    tic = time.perf_counter()
    cfg = EstimatorConfig(
        sources=_SOURCES[method],
        state_rate=1.0 / INTERVAL,
    ).with_(drag={"model": _DRAG.get(method, "linear")})
    inputs = build_inputs(flight, vehicle, cfg, causal=False, calibration=calibration)
    thrust_t = flight.esc.t if flight.esc is not None else flight.collective_thrust.t
    in_span = (thrust_t >= inputs.t_start[0]) & (thrust_t <= inputs.t_end[-1])
    times = thrust_t[in_span]
    if len(times) < 2 or times[-1] - times[0] < window:
        raise EstimationError(
            f"{flight.path}: {method}: the flight is shorter than one window ({window:g} s)"
        )
    prepare = time.perf_counter() - tic
    tic = time.perf_counter()
    counts: dict = {}
    if method == "px4-ekf":
        t, wind, cov = _px4(flight, vehicle, calibration, times, window, stride, counts)
    else:
        drag_wind = None
        if method in _DRAG:
            drag_wind = _drag_wind(inputs, vehicle, _DRAG[method], flight.path, method)
        if method in _POWER:
            horizontal = None
            if drag_wind is not None:
                horizontal = _at(times, inputs.t_mid, drag_wind[:, :2])
            result = _power(flight, vehicle, cfg, inputs, in_span, window, stride, horizontal)
            t, wind = result.times, result.wind
            counts["windows_solved"] = int(np.sum(np.isfinite(wind[:, 2])))
        else:
            t = _grid(times, window, stride)
            wind = _window_mean(inputs.t_mid, drag_wind, t - 0.5 * window, window)
        cov = np.full((len(t), 3, 3), np.nan)
    if method == "drag-linear":
        wind[:, 2] = np.nan
    solve = time.perf_counter() - tic
    duration = float(times[-1] - times[0])
    summary = BaselineSummary(method, len(t), duration, prepare, solve, horizontal_only=method in _HORIZONTAL_ONLY,
                              window_seconds=window, stride_seconds=stride, **counts)
    return BaselineSeries(method, t, wind, cov, summary=summary)


def check_baseline(flight, method: str, *, vehicle=None, calibration=None):
    """Check that ``flight`` and ``calibration`` can serve baseline ``method``.

    Returns the vehicle to use (``vehicle`` or the flight's attachment, with the calibration
    applied).  Raises :class:`EstimationError`, one line naming the flight, the method and the
    missing topic, coefficient or calibration.
    """
    if method not in BASELINES:
        raise EstimationError(f"baseline: expected one of {list(BASELINES)}, got {method!r}")
    vehicle = vehicle or flight.vehicle
    if vehicle is None:
        raise EstimationError(
            f"{flight.path}: no vehicle.toml attachment; pass a vehicle file (--vehicle)"
        )
    if calibration is not None:
        vehicle = calibration.apply(vehicle)
    where = f"{flight.path}: {method}"
    if flight.pose is None or len(flight.pose.t) < 2:
        raise EstimationError(
            f"{where}: topic /pose: needs at least two samples (pose and velocity)"
        )
    esc = flight.esc
    if method in _POWER and (esc is None or len(esc.t) < 2):
        raise EstimationError(
            f"{where}: topic /esc is missing: the power NLS needs rotor speeds and currents"
        )
    if esc is None and getattr(flight, "collective_thrust", None) is None:
        raise EstimationError(
            f"{where}: topics /esc and /collective_thrust are missing: "
            "the drag needs the thrust and Σϖ"
        )
    if esc is not None and esc.rotor_speed.shape[1] != vehicle.n_rotors:
        raise EstimationError(
            f"{where}: topic /esc: {flight.esc.rotor_speed.shape[1]} rotors per message, "
            f"but vehicle {vehicle.name} has {vehicle.n_rotors}"
        )
    if method == "px4-ekf" and flight.imu is None:
        raise EstimationError(
            f"{where}: topic /imu is missing: PX4's drag fusion needs the accelerometer"
        )
    if method in _DRAG and flight.imu is None and getattr(flight, "external_wrench", None) is None:
        raise EstimationError(
            f"{where}: topic /imu is missing: the drag inversion needs the accelerometer"
        )
    if _DRAG.get(method) == "rbf" and (calibration is None or calibration.rbf is None):
        raise EstimationError(
            f"{where}: needs a calibration with RBF weights "
            "(factorwind calibrate; --calibration FILE)"
        )
    if _DRAG.get(method) == "linear":
        D = np.asarray(vehicle.drag.linear, dtype=float)
        if not np.all(np.isfinite(D)) or np.linalg.cond(D) > 1e8:
            raise EstimationError(
                f"{where}: the linear drag D_l of vehicle {vehicle.name} is singular "
                "(not identified); pass a calibration (--calibration FILE)"
            )
    return vehicle


def _grid(times, window, stride):
    """Window centres (M,) s: windows of ``window`` s every ``stride`` s from ``times[0]``."""
    n = int(np.floor((times[-1] - times[0] - window) / stride)) + 1
    return times[0] + stride * np.arange(n) + 0.5 * window


def _window_mean(t, values, starts, window):
    """Mean (M, 3) per window [start, start + window) of the finite rows of ``values`` (K, 3)."""
    ok = np.all(np.isfinite(values), axis=1)
    csum = np.vstack([np.zeros(3), np.cumsum(np.where(ok[:, None], values, 0.0), axis=0)])
    count = np.concatenate([[0], np.cumsum(ok)])
    lo = np.searchsorted(t, starts, side="left")
    hi = np.searchsorted(t, starts + window, side="left")
    n = (count[hi] - count[lo]).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n[:, None] > 0, (csum[hi] - csum[lo]) / n[:, None], np.nan)


def _at(t, t_src, values):
    """``values`` (K, m) at times ``t`` by linear interpolation over the finite rows."""
    ok = np.all(np.isfinite(values), axis=1)
    if ok.sum() < 2:
        raise EstimationError("combined: the drag inversion gave fewer than two usable intervals")
    columns = [np.interp(t, t_src[ok], values[ok, j]) for j in range(values.shape[1])]
    return np.stack(columns, axis=1)


def _drag_wind(inputs, vehicle, model, path, method):
    """Wind (K, 3) NED m/s per force interval from the drag inversion; NaN where no data."""
    d = inputs.drag
    wind = np.full((inputs.n_states, 3), np.nan)
    ok = np.flatnonzero(d.ok)
    if model == "rbf":
        wind[ok] = wind_from_airspeed(d.R_bn[ok], d.velocity[ok], d.rbf_airspeed[ok])
    else:
        quad = vehicle.quadratic_drag_coefficient
        for k in ok:
            wind[k] = _invert_drag(d.A[k], d.b[k], d.R_bn[k], d.velocity[k], quad)
    if not np.any(np.isfinite(wind[:, 0])):
        raise EstimationError(f"{path}: {method}: no interval has IMU, pose and ESC data together")
    return wind


def _invert_drag(A, b, R_bn, velocity, quad):
    """The wind (3,) that zeroes the interval's drag residual: linear solve, then Newton."""
    wind = np.linalg.solve(A, b)
    if not np.any(quad > 0):
        return wind
    zero = np.zeros(3)
    for _ in range(_NEWTON_ITERATIONS):
        r, J = drag_residual(wind, zero, A, b, R_bn, velocity, quad)
        step = np.linalg.solve(J, r)
        wind = wind - step
        if np.max(np.abs(step)) < _NEWTON_TOL:
            break
    return wind


def _power(flight, vehicle, cfg, inputs, in_span, window, stride, horizontal):
    """The windowed power NLS on the ESC samples inside the pose data."""
    esc = flight.esc
    t = esc.t
    speed = lowpass(t, esc.rotor_speed, causal=False, cutoff_hz=cfg.power.esc_cutoff)[in_span]
    p_a = inputs.p_meas[in_span]
    imu = flight.imu
    pose = pose_at(
        flight.pose,
        t[in_span],
        gyro_t=None if imu is None else imu.t,
        gyro=None if imu is None else imu.gyro,
    )
    fs = 1.0 / np.median(np.diff(t))
    usable = (
        (pose.valid & gap_mask(t, t[in_span], max_gap=5.0 / fs))[:, None]
        & (np.abs(speed) >= cfg.power.min_rotor_speed)
        & np.isfinite(p_a)
    )
    v_h = np.where(usable, hover_induced_velocity(vehicle.diameters, vehicle.c_t, speed), 0.0)
    return power_nls_window(
        t[in_span],
        pose.R_bn,
        pose.velocity,
        pose.omega_body,
        v_h,
        np.where(usable, p_a, 0.0),
        rotor_positions=vehicle.rotor_positions,
        body_to_rotor=vehicle.body_to_rotor,
        rho=vehicle.air_density,
        area=vehicle.areas,
        window=window,
        stride=stride,
        horizontal_ned=horizontal,
    )


def _px4(flight, vehicle, calibration, times, window, stride, counts):
    """PX4's drag fusion at the IMU rate, sampled at the window centres."""
    imu = flight.imu
    sel = (imu.t >= times[0]) & (imu.t <= times[-1])
    t = imu.t[sel]
    force = vehicle.mass * imu.accel[sel] - thrust_and_speed_sum(vehicle, flight, t)[0]
    if calibration is not None and calibration.force_bias is not None:
        force = force - calibration.force_bias
    pose = pose_at(flight.pose, t)
    keep = pose.valid & gap_mask(times, t, max_gap=0.1)
    if keep.sum() < 2:
        raise EstimationError(f"{flight.path}: px4-ekf: no IMU samples with pose and ESC data")
    result = px4_drag_wind(
        t[keep],
        force[keep] / vehicle.mass,
        pose.R_bn[keep],
        pose.velocity[keep],
        vehicle.drag.px4_bcoef,
        vehicle.drag.px4_mcoef,
        vehicle.air_density,
    )
    centres = _grid(times, window, stride)
    i = np.searchsorted(result.times, centres, side="right") - 1
    wind = np.full((len(centres), 3), np.nan)
    cov = np.full((len(centres), 3, 3), np.nan)
    seen = i >= 0
    wind[seen], cov[seen] = result.wind[i[seen]], result.covariance[i[seen]]
    counts["fused"] = int(result.fused.sum())
    counts["rejected"] = int(np.sum(np.isfinite(result.innovation) & ~result.fused))
    return centres, wind, cov
