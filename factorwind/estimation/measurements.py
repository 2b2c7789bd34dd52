"""From a flight log to the per-interval inputs of the wind graph (vectorised).

The flight is cut into wind-state intervals of 1/state_rate seconds.  For
interval k this module prepares

* a :class:`~factors.power_factor.PowerBlock` with every valid rotor-power
  measurement of the ESC samples inside it (eq. 14 against eqs. 5–9), and
* a linear drag residual (A_k, b_k, σ_k): the mean over its IMU samples of
  the observer input M a − f (the finite-window form of the observer of
  eq. 4, whose noise is then independent between intervals and known),
  against the mean of the drag model D_l Σϖ Rᵀ(ṙ − W).

Power noise σ_P comes from the sensor noise through the motor model
(current, rotor speed — which also moves v_h — and the filtered rotor
acceleration) plus the model floor of the configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from factors import momentum, motor
from factors.kinematics import rotor_air_velocity
from factors.power_factor import PowerBlock
from factorwind.errors import EstimationError
from factorwind.signals.interpolation import gap_mask, pose_at
from factorwind.signals.rotor_acceleration import derivative_noise_gain, lowpass, rotor_acceleration
from factorwind.signals.wrench import thrust_and_speed_sum


@dataclass
class DragInputs:
    """Linear drag residuals per interval: A (K,3,3), b (K,3), sigma (K,3); ``ok`` (K,) where present.

    Also the interval-midpoint pose and mean body-frame specific drag
    (for the nonlinear PX4 model): R_bn (K,3,3), velocity (K,3), accel_xy (K,2),
    accel_sigma (K,2).
    """

    A: np.ndarray
    b: np.ndarray
    sigma: np.ndarray
    ok: np.ndarray
    R_bn: np.ndarray
    velocity: np.ndarray
    accel_xy: np.ndarray
    accel_sigma: np.ndarray
    force: np.ndarray | None = None  # (K,3) N, the interval's mean observed external force M a − f
    rbf_airspeed: np.ndarray | None = None
    rbf_sigma: np.ndarray | None = None


@dataclass
class GraphInputs:
    """Everything the estimators need, per wind-state interval k = 0..K-1."""

    t_start: np.ndarray
    dt: float
    power: list = field(default_factory=list)  # PowerBlock | None per interval
    drag: DragInputs | None = None
    counts: dict = field(default_factory=dict)
    esc_t: np.ndarray | None = None
    p_meas: np.ndarray | None = None  # (N, n) measured aerodynamic power, W, for plots
    power_delay: float = 0.0  # s, the causal ESC low-pass's group delay the power samples were binned back by

    @property
    def n_states(self) -> int:
        return len(self.t_start)

    @property
    def t_mid(self) -> np.ndarray:
        return self.t_start + 0.5 * self.dt

    @property
    def t_end(self) -> np.ndarray:
        return self.t_start + self.dt


def power_filter_delay(cutoff_hz: float, sample_rate_hz: float) -> float:
    """DC group delay (s) of the causal second-order Butterworth ESC low-pass: √2 / (2π f_c).

    0 when the cutoff is at or above the Nyquist rate (the filter is then skipped).
    """
    if cutoff_hz >= sample_rate_hz / 2:
        return 0.0
    return float(np.sqrt(2.0) / (2.0 * np.pi * cutoff_hz))


def _state_index(t, t0, dt, n_states):
    k = np.floor((t - t0) / dt).astype(int)
    return np.clip(k, 0, n_states - 1)


def build_inputs(flight, vehicle, config, *, causal: bool, calibration=None,
                 grid: tuple[float, int] | None = None) -> GraphInputs:
    """Prepare the graph inputs for ``flight`` (a :class:`factorwind.flightlog.Flight`).

    ``grid`` (first interval's start, s; number of intervals) overrides the
    intervals the flight's spans imply: a streaming estimator builds one
    interval at a time from a window of recent samples.

    ``vehicle`` carries the coefficients to use (a calibration already applied
    to it); ``calibration`` adds what a vehicle file cannot hold: the force
    bias (subtracted from the observed force), the coaxial power form
    P_a = P_0 + β P_m and the RBF inverse drag model.
    """
    want_power = "power" in config.sources
    want_drag = "drag" in config.sources
    if flight.pose is None or len(flight.pose.t) < 2:
        raise EstimationError(f"{flight.path}: topic /pose: needs at least two samples (pose and velocity)")
    if want_power and (flight.esc is None or len(flight.esc.t) < 2):
        raise EstimationError(
            f"{flight.path}: topic /esc is missing: power-based estimation needs rotor speed and current "
            "(use --sources drag)"
        )
    if want_drag and flight.imu is None and getattr(flight, "external_wrench", None) is None:
        raise EstimationError(f"{flight.path}: topic /imu is missing: drag-based estimation needs the accelerometer")
    if want_drag and flight.esc is None and getattr(flight, "collective_thrust", None) is None:
        raise EstimationError(
            f"{flight.path}: topics /esc and /collective_thrust are missing: the drag model needs the thrust "
            "and Σϖ from one of them"
        )
    if flight.esc is not None and flight.esc.rotor_speed.shape[1] != vehicle.n_rotors:
        raise EstimationError(
            f"{flight.path}: topic /esc: {flight.esc.rotor_speed.shape[1]} rotors per message, "
            f"but vehicle {vehicle.source} has {vehicle.n_rotors}"
        )
    spans = [flight.pose.t[[0, -1]]]
    if flight.esc is not None:
        spans.append(flight.esc.t[[0, -1]])
    elif getattr(flight, "collective_thrust", None) is not None:
        spans.append(flight.collective_thrust.t[[0, -1]])
    t0 = max(s[0] for s in spans)
    t1 = min(s[-1] for s in spans)
    dt = 1.0 / config.state_rate
    n_states = int(np.floor((t1 - t0) / dt))
    if grid is not None:
        t0, n_states = float(grid[0]), int(grid[1])
    if n_states < 1:
        raise EstimationError(f"{flight.path}: the flight is shorter than one wind-state interval ({dt:g} s)")
    inputs = GraphInputs(t_start=t0 + dt * np.arange(n_states), dt=dt)
    inputs.power = [None] * n_states
    cal = calibration
    if want_power:
        _build_power(inputs, flight, vehicle, config, causal, cal)
    if want_drag:
        _build_drag(inputs, flight, vehicle, config, cal)
    return inputs


def _build_power(inputs, flight, vehicle, cfg, causal, cal):
    esc = flight.esc
    t = esc.t
    n_states, dt = inputs.n_states, inputs.dt
    fs = 1.0 / np.median(np.diff(t))
    # Online, every input of the power model passes the causal low-pass below, which delays it by its
    # DC group delay √2 / (2π f_c) (0.11 s at 2 Hz): a filtered sample at t tells of the wind at
    # t − delay, so it is binned there (zero-phase offline: no delay).  Without this the online
    # vertical wind lagged by the delay (tuning flight, validation seed 1: 0.096 against 0.086 m/s RMS).
    delay = power_filter_delay(cfg.esc_cutoff, fs) if causal else 0.0
    inputs.power_delay = delay
    t_ref = t - delay
    inside = (t_ref >= inputs.t_start[0]) & (t_ref < inputs.t_end[-1])
    # ϖ̇ takes the current's low-pass too: the current carries the rotor's inertial torque I_r ϖ̇, and
    # subtracting a less filtered ϖ̇ from a filtered current leaves a residual in every manoeuvre
    w_dot = rotor_acceleration(t, esc.rotor_speed, causal=causal,
                               cutoff_hz=min(cfg.rotor_accel_cutoff, cfg.esc_cutoff))
    # Speed noise enters both the measured power (∝ ϖ) and the model (v_h ∝ ϖ); left raw, a
    # free power gain would shrink the model to explain that noise away (errors in variables).
    # Speed and current pass the same low-pass, so the pair stays in step; per-sample σ stays
    # the raw one, which keeps the information of an interval's mean what it was.
    w = lowpass(t, esc.rotor_speed, causal=causal, cutoff_hz=cfg.esc_cutoff)
    cur = lowpass(t, esc.current, causal=causal, cutoff_hz=cfg.esc_cutoff)
    fm = vehicle.figure_of_merit
    p_meas = motor.aero_power_from_esc(cur, w, w_dot, vehicle.k_q0, vehicle.k_q1, vehicle.rotor_inertia, fm)
    if cal is not None and cal.power_model == "affine":
        # the coaxial form P_a = P_0 + β P_m: β plays the figure of merit's part in the noise model
        p_meas = cal.power_p0 + cal.power_beta * p_meas / fm
        fm = cal.power_beta
    pose = pose_at(flight.pose, t, gyro_t=None if flight.imu is None else flight.imu.t,
                   gyro=None if flight.imu is None else flight.imu.gyro)
    v_h = momentum.hover_induced_velocity(vehicle.diameters, vehicle.c_t, w)
    Rpb = vehicle.body_to_rotor
    motion = rotor_air_velocity(pose.R_bn, pose.velocity, np.zeros_like(pose.velocity), pose.omega_body,
                                vehicle.rotor_positions, Rpb)
    W2R = np.einsum("kij,nlj->nkil", Rpb, pose.R_bn)
    # The model's kinematic inputs pass the same low-pass as the measured power's: a filtered P_meas
    # against a model that follows every climb and tilt at once leaves residuals correlated with the
    # power, which a free figure of merit absorbs (on simulated legs and climbs: common gain 1.03 for
    # a true 1.00, vertical wind 0.3 m/s off; with the same filter on both sides 1.00 and 0.07 m/s).
    motion = lowpass(t, motion, causal=causal, cutoff_hz=cfg.esc_cutoff)
    W2R = lowpass(t, W2R, causal=causal, cutoff_hz=cfg.esc_cutoff)

    # sensor noise → power noise; the speed error moves both P_meas and the modelled v_h
    sens = motor.aero_power_sensitivity(cur, w, w_dot, vehicle.k_q0, vehicle.k_q1, vehicle.rotor_inertia, fm)
    area = vehicle.areas
    rho = vehicle.air_density
    dvh_dw = vehicle.diameters * np.sqrt(2.0 * vehicle.c_t / np.pi)
    dpmodel_dw = 6.0 * rho * area * v_h**2 * dvh_dw  # hover slope of 2ρA v_h³
    sigma_wdot = cfg.noise.rotor_speed * derivative_noise_gain(
        fs, min(cfg.rotor_accel_cutoff, cfg.esc_cutoff), causal=causal)
    dp_dvc = rho * area * v_h**2  # ≈ 2ρA v_h² (∂v_i/∂V_c + 1) at hover
    speed_meas = sens.d_omega * cfg.noise.rotor_speed
    vh_speed = np.broadcast_to(dvh_dw * cfg.noise.rotor_speed, w.shape)
    speed_model = dpmodel_dw * cfg.noise.rotor_speed
    sigma_rest = np.sqrt(
        (sens.d_current * cfg.noise.current) ** 2
        + (sens.d_omega_dot * sigma_wdot) ** 2
        + (dp_dvc * cfg.noise.velocity) ** 2
        + (cfg.power_sigma_rel * np.abs(p_meas)) ** 2
        + cfg.power_sigma_abs**2
    )
    sigma = np.sqrt(sigma_rest**2 + (speed_meas - speed_model) ** 2)
    valid = (
        inside[:, None]
        & pose.valid[:, None]
        & (np.abs(w) >= cfg.min_rotor_speed)
        & np.isfinite(p_meas)
        & np.isfinite(sigma)
    )
    # an ESC gap: samples right after it have a derivative across the gap
    valid &= gap_mask(t, t, max_gap=5.0 / fs)[:, None]
    inputs.esc_t, inputs.p_meas = t, p_meas
    k = _state_index(t_ref, inputs.t_start[0], dt, n_states)
    n_rot = vehicle.n_rotors
    kk = np.repeat(k, n_rot)[valid.ravel()]
    flat = valid.ravel()
    arrays = dict(
        W2R=W2R.reshape(-1, 3, 3)[flat], motion=motion.reshape(-1, 3)[flat], v_h=v_h.reshape(-1)[flat],
        p=p_meas.reshape(-1)[flat], sigma=sigma.reshape(-1)[flat],
        area=np.broadcast_to(area, w.shape).reshape(-1)[flat],
        rotor=np.broadcast_to(np.arange(n_rot), w.shape).reshape(-1)[flat],
        sigma_rest=sigma_rest.reshape(-1)[flat], speed_meas=speed_meas.reshape(-1)[flat],
        vh_speed=vh_speed.reshape(-1)[flat],
    )
    bounds = np.searchsorted(kk, np.arange(n_states + 1))
    for s in range(n_states):
        a, b = bounds[s], bounds[s + 1]
        if b > a:
            inputs.power[s] = PowerBlock(
                arrays["W2R"][a:b], arrays["motion"][a:b], arrays["v_h"][a:b], arrays["p"][a:b],
                arrays["sigma"][a:b], arrays["area"][a:b], rho, vrs_weight=cfg.vrs_weight, huber_k=cfg.huber_k,
                rotor=arrays["rotor"][a:b], sigma_rest=arrays["sigma_rest"][a:b],
                horizontal=cfg.power_horizontal or "drag" not in cfg.sources,
                speed_meas=arrays["speed_meas"][a:b], vh_speed=arrays["vh_speed"][a:b],
            )
    inputs.counts["power_samples"] = int(valid.sum())
    inputs.counts["power_invalid"] = int((inside[:, None] & ~valid).sum())


def _build_drag(inputs, flight, vehicle, cfg, cal):
    n_states, dt = inputs.n_states, inputs.dt
    if getattr(flight, "external_wrench", None) is not None:
        src_t, src_force = flight.external_wrench.t, flight.external_wrench.force
        f_per_sample_sigma = np.zeros(3)
        _, w_sum, thrust_source = thrust_and_speed_sum(vehicle, flight, src_t)
    else:
        src_t = flight.imu.t
        force, w_sum, thrust_source = thrust_and_speed_sum(vehicle, flight, src_t)
        src_force = vehicle.mass * flight.imu.accel - force
        f_per_sample_sigma = np.full(3, vehicle.mass * cfg.noise.accel)
    inputs.counts["thrust_source"] = thrust_source
    if cal is not None and cal.force_bias is not None:
        src_force = src_force - cal.force_bias
    inside = (src_t >= inputs.t_start[0]) & (src_t < inputs.t_end[-1])
    pose = pose_at(flight.pose, src_t, gyro_t=None, gyro=None)
    thrust_t = flight.esc.t if flight.esc is not None else flight.collective_thrust.t
    esc_ok = gap_mask(thrust_t, src_t, max_gap=0.1)
    ok = inside & pose.valid & esc_ok & np.all(np.isfinite(src_force), axis=1)
    D = vehicle.drag.linear
    Kj = w_sum[:, None, None] * np.einsum("ij,nkj->nik", D, pose.R_bn)  # D Σϖ Rᵀ
    cj = np.einsum("nij,nj->ni", Kj, pose.velocity)
    k = _state_index(src_t, inputs.t_start[0], dt, n_states)[ok]
    counts = np.bincount(k, minlength=n_states).astype(float)
    has = counts > 0
    safe = np.maximum(counts, 1.0)

    def mean(x):
        out = np.zeros((n_states,) + x.shape[1:])
        np.add.at(out, k, x[ok])
        return out / safe.reshape((-1,) + (1,) * (x.ndim - 1))

    u, Kbar, cbar = mean(src_force), mean(Kj), mean(cj)
    A = -Kbar
    b = u - cbar
    # thrust noise (rotor-speed noise through T ∝ ϖ²) averages over the interval's ESC samples only
    n_esc = np.maximum(np.bincount(_state_index(thrust_t, inputs.t_start[0], dt, n_states), minlength=n_states), 1)
    thrust_hover = vehicle.weight / vehicle.n_rotors
    omega_hover = np.sqrt(thrust_hover / (vehicle.air_density * vehicle.diameters**4 * vehicle.c_t))
    sigma_thrust = np.sqrt(vehicle.n_rotors) * np.mean(2 * thrust_hover / omega_hover) * cfg.noise.rotor_speed
    thrust_term = np.zeros((n_states, 3))
    # a thrust-coefficient error moves the vertical force by that fraction of the thrust; it is
    # not fitted away by a calibration flight (it trades with the vertical accelerometer bias there)
    thrust_term[:, 2] = np.hypot(sigma_thrust / np.sqrt(n_esc), cfg.thrust_sigma_rel * vehicle.weight)
    sigma = np.sqrt(
        (f_per_sample_sigma / np.sqrt(safe)[:, None]) ** 2
        + thrust_term**2
        + np.asarray(cfg.drag_sigma) ** 2
        + (cfg.drag_sigma_rel * np.abs(u)) ** 2
    )
    mid = pose_at(flight.pose, inputs.t_mid)
    inputs.drag = DragInputs(
        A=A, b=b, sigma=sigma, ok=has & mid.valid, R_bn=mid.R_bn, velocity=mid.velocity,
        accel_xy=u[:, :2] / vehicle.mass, accel_sigma=sigma[:, :2] / vehicle.mass, force=u,
    )
    if cfg.drag_model == "rbf":
        if cal is None or cal.rbf is None:
            raise EstimationError("drag model 'rbf' needs a calibration file with RBF weights "
                                  "(factorwind calibrate)")
        w_mean = mean(w_sum[:, None])[:, 0]
        inputs.drag.rbf_airspeed = cal.rbf.predict(u / np.maximum(w_mean, 1.0)[:, None] * 1e3)
        inputs.drag.rbf_sigma = np.asarray(cal.rbf_sigma if cal.rbf_sigma is not None else [0.3, 0.3, 0.5])
    inputs.counts["drag_samples"] = int(ok.sum())
    inputs.counts["drag_intervals"] = int((has & mid.valid).sum())
