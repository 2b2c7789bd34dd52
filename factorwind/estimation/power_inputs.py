"""Rotor-power measurements per wind-state interval: eq. 14 from the ESC against eqs. 5–9.

Power noise σ_P comes from the sensor noise through the motor model
(current, rotor speed — which also moves v_h — and the filtered rotor
acceleration) plus the model floor of the configuration.  Every input of the
power model, measured and modelled, passes the same ESC low-pass (causal
online, zero-phase offline).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factors import momentum, motor
from factors.kinematics import rotor_air_velocity
from factors.power_factor import PowerBlock
from factorwind.estimation.inputs import GraphInputs
from factorwind.signals.interpolation import PoseTrack, gap_mask, pose_at
from factorwind.signals.products import rotated_frames
from factorwind.signals.rotor_acceleration import derivative_noise_gain, lowpass, rotor_acceleration

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Flight
    from factorwind.vehicle import Vehicle


def power_filter_delay(cutoff_hz: float, sample_rate_hz: float) -> float:
    """DC group delay (s) of the causal second-order Butterworth ESC low-pass: √2 / (2π f_c).

    0 when the cutoff is at or above the Nyquist rate (the filter is then skipped).
    """
    if cutoff_hz >= sample_rate_hz / 2:
        return 0.0
    return float(np.sqrt(2.0) / (2.0 * np.pi * cutoff_hz))


def measured_power(cur: np.ndarray, w: np.ndarray, w_dot: np.ndarray, vehicle: Vehicle, cal: Calibration | None
                   ) -> tuple[np.ndarray, np.ndarray | float]:
    """(W, (N, n)) the aerodynamic power the motor model reads from the ESC's current ``cur`` (A), speed ``w``
    (rad/s) and its rate ``w_dot`` (rad/s²), and the figure of merit the noise model then uses."""
    fm: np.ndarray | float = vehicle.figure_of_merit
    p_meas = motor.aero_power_from_esc(cur, w, w_dot, vehicle.k_q0, vehicle.k_q1, vehicle.rotor_inertia, fm)
    if cal is not None and cal.power_model == "affine":
        # the coaxial form P_a = P_0 + β P_m: β plays the figure of merit's part in the noise model
        assert cal.power_p0 is not None and cal.power_beta is not None  # checked when the file is read
        p_meas = cal.power_p0 + cal.power_beta * p_meas / fm
        fm = cal.power_beta
    return p_meas, fm


def build_power(inputs: GraphInputs, flight: Flight, vehicle: Vehicle, cfg: EstimatorConfig, causal: bool,
                cal: Calibration | None, *, track: PoseTrack | None = None) -> None:
    """Fill ``inputs.power`` (a block or None per interval), ``esc_t``, ``p_meas``, ``power_delay`` and counts
    (``track``: the pose's, when the drag inputs share it)."""
    esc = flight.esc
    assert esc is not None and flight.pose is not None  # checked by build_inputs
    t = esc.t
    pw = cfg.power
    fs = 1.0 / np.median(np.diff(t))
    # Online, every input of the power model passes the causal low-pass below, which delays it by its
    # DC group delay √2 / (2π f_c) (0.11 s at 2 Hz): a filtered sample at t tells of the wind at
    # t − delay, so it is binned there (zero-phase offline: no delay).
    delay = power_filter_delay(pw.esc_cutoff, fs) if causal else 0.0
    inputs.power_delay = delay
    t_ref = t - delay
    inside = inputs.inside(t_ref)
    # ϖ̇ takes the current's low-pass too: the current carries the rotor's inertial torque I_r ϖ̇, and
    # subtracting a less filtered ϖ̇ from a filtered current leaves a residual in every manoeuvre
    accel_cutoff = min(pw.rotor_accel_cutoff, pw.esc_cutoff)
    w_dot = rotor_acceleration(t, esc.rotor_speed, causal=causal, cutoff_hz=accel_cutoff)
    # Speed noise enters both the measured power (∝ ϖ) and the model (v_h ∝ ϖ); left raw, a
    # free power gain would shrink the model to explain that noise away (errors in variables).
    # Speed and current pass the same low-pass, so the pair stays in step; per-sample σ stays
    # the raw one, which keeps the information of an interval's mean what it was.
    w = lowpass(t, esc.rotor_speed, causal=causal, cutoff_hz=pw.esc_cutoff)
    cur = lowpass(t, esc.current, causal=causal, cutoff_hz=pw.esc_cutoff)
    p_meas, fm = measured_power(cur, w, w_dot, vehicle, cal)
    pose = pose_at(flight.pose, t, gyro_t=None if flight.imu is None else flight.imu.t,
                   gyro=None if flight.imu is None else flight.imu.gyro, track=track)
    v_h = momentum.hover_induced_velocity(vehicle.diameters, vehicle.c_t, w)
    Rpb = vehicle.body_to_rotor
    motion = rotor_air_velocity(pose.R_bn, pose.velocity, np.zeros(3), pose.omega_body, vehicle.rotor_positions, Rpb)
    W2R = rotated_frames(Rpb, pose.R_bn)
    # The model's kinematic inputs pass the same low-pass as the measured power's: a filtered P_meas
    # against a model that follows every climb and tilt at once leaves residuals correlated with the
    # power, which a free figure of merit absorbs.
    motion = lowpass(t, motion, causal=causal, cutoff_hz=pw.esc_cutoff)
    W2R = lowpass(t, W2R, causal=causal, cutoff_hz=pw.esc_cutoff)
    sigma_wdot = cfg.noise.rotor_speed * derivative_noise_gain(fs, accel_cutoff, causal=causal)
    noise = power_noise(cfg, vehicle, cur, w, w_dot, v_h, p_meas, fm, sigma_wdot)
    valid = (inside[:, None] & pose.valid[:, None] & (np.abs(w) >= pw.min_rotor_speed) & np.isfinite(p_meas)
             & np.isfinite(noise["sigma"]))
    # an ESC gap: samples right after it have a derivative across the gap
    valid &= gap_mask(t, t, max_gap=5.0 / fs)[:, None]
    inputs.esc_t, inputs.p_meas = t, p_meas
    per_sample = dict(W2R=W2R, motion=motion, v_h=v_h, p=p_meas, area=np.broadcast_to(vehicle.areas, w.shape),
                      rotor=np.broadcast_to(np.arange(vehicle.n_rotors), w.shape), **noise)
    k = inputs.interval_of(t_ref)
    inputs.power = _blocks(k, valid, per_sample, inputs.n_states, vehicle, cfg)
    inputs.counts.power_samples = int(valid.sum())
    inputs.counts.power_invalid = int((inside[:, None] & ~valid).sum())


def power_noise(cfg: EstimatorConfig, vehicle: Vehicle, cur: np.ndarray, w: np.ndarray, w_dot: np.ndarray,
                v_h: np.ndarray, p_meas: np.ndarray, fm: np.ndarray | float, sigma_wdot: float) -> dict:
    """σ of every rotor-power sample (N, n) W, and its split: the rotor-speed noise reaching the measured
    power (``speed_meas``) and the modelled v_h (``vh_speed``), and the rest (``sigma_rest``);
    ``sigma_wdot`` (rad/s²) is the noise of the filtered rotor-speed derivative."""
    noise, pw = cfg.noise, cfg.power
    sens = motor.aero_power_sensitivity(cur, w, w_dot, vehicle.k_q0, vehicle.k_q1, vehicle.rotor_inertia, fm)
    area, rho = vehicle.areas, vehicle.air_density
    dvh_dw = vehicle.diameters * np.sqrt(2.0 * vehicle.c_t / np.pi)
    dpmodel_dw = 6.0 * rho * area * v_h**2 * dvh_dw  # hover slope of 2ρA v_h³
    dp_dvc = rho * area * v_h**2  # ≈ 2ρA v_h² (∂v_i/∂V_c + 1) at hover
    speed_meas = sens.d_omega * noise.rotor_speed
    vh_speed = np.broadcast_to(dvh_dw * noise.rotor_speed, w.shape)
    speed_model = dpmodel_dw * noise.rotor_speed
    sigma_rest = np.sqrt(
        (sens.d_current * noise.current) ** 2
        + (sens.d_omega_dot * sigma_wdot) ** 2
        + (dp_dvc * noise.velocity) ** 2
        + (pw.sigma_rel * np.abs(p_meas)) ** 2
        + pw.sigma_abs**2
    )
    sigma = np.sqrt(sigma_rest**2 + (speed_meas - speed_model) ** 2)
    return dict(sigma=sigma, sigma_rest=sigma_rest, speed_meas=speed_meas, vh_speed=vh_speed)


def _blocks(k: np.ndarray, valid: np.ndarray, per_sample: dict, n_states: int, vehicle, cfg) -> list:
    """One PowerBlock per interval from the valid (sample, rotor) entries, None where an interval has none.

    ``per_sample``: arrays of shape (N, n, ...) per ESC sample and rotor; ``k`` (N,) their intervals.
    """
    flat = valid.ravel()
    kk = np.repeat(k, vehicle.n_rotors)[flat]
    every = bool(flat.all())  # the usual case: nothing to mask out, the rows as they are (the same numbers)
    arrays = {}
    for name, a in per_sample.items():
        rows = np.asarray(a).reshape((-1,) + np.shape(a)[2:])
        arrays[name] = rows if every else rows[flat]
    bounds = np.searchsorted(kk, np.arange(n_states + 1))
    horizontal = cfg.power.horizontal or "drag" not in cfg.sources
    out: list = [None] * n_states
    for s in range(n_states):
        a, b = bounds[s], bounds[s + 1]
        if b > a:
            out[s] = PowerBlock(
                arrays["W2R"][a:b], arrays["motion"][a:b], arrays["v_h"][a:b], arrays["p"][a:b],
                arrays["sigma"][a:b], arrays["area"][a:b], vehicle.air_density, vrs_weight=cfg.power.vrs_weight,
                huber_k=cfg.power.huber_k, rotor=arrays["rotor"][a:b], sigma_rest=arrays["sigma_rest"][a:b],
                speed_meas=arrays["speed_meas"][a:b], vh_speed=arrays["vh_speed"][a:b], horizontal=horizontal,
            )
    return out
