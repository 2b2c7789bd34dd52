"""Rotor-power inputs of a stream, sample by sample: the causal ESC filters carried from one update to the next.

:func:`~factorwind.estimation.power_inputs.build_power` filters a whole flight (or a window of it) causally
from its first sample; a stream that rebuilt every interval from a window would filter the window's 1.5 s
again for each 0.2 s interval.  :class:`PowerStream` instead runs each ESC sample once through the same
second-order Butterworth low-passes (rotor speed, current, rotor acceleration, the rotors' air motion and the
world → rotor rotations), keeping the filters' state (``scipy.signal.lfilter``'s ``zi``) between calls, so
sample for sample it gives what the whole flight's causal filter gives: the filters start at the first sample
and again after a gap longer than ``MAX_GAP`` (the segments of :func:`~factorwind.signals.rotor_acceleration.
lowpass`).  It then computes the same measured power (eq. 14), noise and validity as ``build_power`` and
hands out one :class:`~factors.power_factor.PowerBlock` per wind-state interval.  Differences: the filter's
sample rate is fixed by the first samples (``build_power`` takes each segment's median period), and a segment
shorter than 16 samples is filtered (``lowpass`` leaves it raw, which only a finished segment can know).

Frames and units as ``build_power``: times in s, rotor speed rad/s, current A, power W, rotations world (NED)
→ rotor, motion m/s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factors import momentum
from factors.kinematics import rotor_air_velocity
from factors.power_factor import PowerBlock
from factorwind.estimation.power_inputs import measured_power, power_noise
from factorwind.signals.interpolation import pose_at
from factorwind.signals.rotor_acceleration import derivative_noise_gain

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Imu, Pose
    from factorwind.vehicle import Vehicle

MAX_GAP = 0.1  # s between ESC samples that restarts the filters (lowpass' segment break)
_ARRAYS = ("t_ref", "W2R", "motion", "v_h", "p", "sigma", "sigma_rest", "speed_meas", "vh_speed", "ok")


class _Lowpass:
    """One causal second-order Butterworth low-pass with its state carried across calls."""

    def __init__(self, b: np.ndarray, a: np.ndarray) -> None:
        from scipy.signal import lfilter_zi  # here: recorded flights never stream, and scipy.signal is slow to load

        self.b, self.a, self.zi = b, a, lfilter_zi(b, a)
        self.z: np.ndarray | None = None

    def __call__(self, x: np.ndarray, restart: bool) -> np.ndarray:
        if restart or self.z is None:
            # started at steady state on the first sample, as lowpass does at a segment's start
            self.z = self.zi.reshape((-1,) + (1,) * (x.ndim - 1)) * x[:1]
        from scipy.signal import lfilter

        y, self.z = lfilter(self.b, self.a, x, axis=0, zi=self.z)
        return y


class PowerStream:
    """ESC samples in (:meth:`add`, in time order, with the pose and IMU samples around them), power blocks
    out (:meth:`blocks`).  ``period`` (s): the ESC sample period the filters are designed for."""

    def __init__(self, vehicle: Vehicle, cfg: EstimatorConfig, calibration: Calibration | None, period: float,
                 delay: float) -> None:
        from scipy.signal import butter

        self.vehicle, self.cfg, self.cal, self.delay = vehicle, cfg, calibration, delay
        pw = cfg.power
        self.fs = 1.0 / period
        self.accel_cutoff = min(pw.rotor_accel_cutoff, pw.esc_cutoff)
        self.filtered = pw.esc_cutoff / (self.fs / 2) < 1.0  # else lowpass skips the filter
        self._lp = _Lowpass(*butter(2, pw.esc_cutoff / (self.fs / 2))) if self.filtered else None
        self._acc = _Lowpass(*butter(2, min(self.accel_cutoff / (self.fs / 2), 0.99)))
        self.sigma_wdot = cfg.noise.rotor_speed * derivative_noise_gain(self.fs, self.accel_cutoff, causal=True)
        self.body_to_rotor = vehicle.body_to_rotor  # (n,3,3), a property computed on every access
        self.horizontal = pw.horizontal or "drag" not in cfg.sources
        self._last: tuple[float, np.ndarray] | None = None  # the newest sample filtered: (t, rotor speed)
        self._held: dict[str, np.ndarray] = {}

    def add(self, t: np.ndarray, rotor_speed: np.ndarray, current: np.ndarray, pose: Pose, imu: Imu | None) -> None:
        """Filter new ESC samples ``t`` (N,) s, ``rotor_speed`` (N, n) rad/s, ``current`` (N, n) A, after every
        sample added before; ``pose`` / ``imu``: samples bracketing them (interpolated to their times)."""
        if len(t) == 0:
            return
        prev = np.r_[self._last[0] if self._last is not None else t[0], t[:-1]]
        gap = t - prev
        starts = np.flatnonzero(gap > MAX_GAP)
        edges = np.r_[0, starts[starts > 0], len(t)]
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            restart = self._last is None or bool(gap[a] > MAX_GAP)
            self._segment(t[a:b], rotor_speed[a:b], current[a:b], gap[a:b], pose, imu, restart)

    def _segment(self, t, rotor_speed, current, gap, pose, imu, restart: bool) -> None:
        v, cal, pw = self.vehicle, self.cal, self.cfg.power
        # the causal derivative: 0 at a segment's first sample, then the backward difference
        w_prev = rotor_speed[:1] if restart or self._last is None else self._last[1][None, :]
        t_prev = np.r_[t[0] if restart or self._last is None else self._last[0], t[:-1]]
        steps = np.where(t - t_prev > 0, t - t_prev, 1.0)[:, None]
        d = np.diff(np.vstack([w_prev, rotor_speed]), axis=0) / steps
        w_dot = self._acc(d, restart)
        at = pose_at(pose, t, gyro_t=None if imu is None else imu.t, gyro=None if imu is None else imu.gyro)
        motion = rotor_air_velocity(at.R_bn, at.velocity, np.zeros_like(at.velocity), at.omega_body,
                                    v.rotor_positions, self.body_to_rotor)
        W2R = np.einsum("kij,nlj->nkil", self.body_to_rotor, at.R_bn)
        w, cur = rotor_speed, current
        if self._lp is not None:  # one filter over every column: speed, current, the air motion, the rotations
            N, n = rotor_speed.shape
            f = self._lp(np.concatenate([rotor_speed, current, motion.reshape(N, -1), W2R.reshape(N, -1)], axis=1),
                         restart)
            w, cur, motion, W2R = (f[:, :n], f[:, n:2 * n], f[:, 2 * n:5 * n].reshape(N, n, 3),
                                   f[:, 5 * n:].reshape(N, n, 3, 3))
        p_meas, fm = measured_power(cur, w, w_dot, v, cal)
        v_h = momentum.hover_induced_velocity(v.diameters, v.c_t, w)
        noise = power_noise(self.cfg, v, cur, w, w_dot, v_h, p_meas, fm, self.sigma_wdot)
        # gap_mask(t, t, 5 / fs) of build_power: no sample right after an ESC gap (its derivative spans it)
        after_gap = gap > 5.0 / self.fs
        ok = (at.valid[:, None] & (np.abs(w) >= pw.min_rotor_speed) & np.isfinite(p_meas)
              & np.isfinite(noise["sigma"]) & ~after_gap[:, None])
        self._hold(t_ref=t - self.delay, W2R=W2R, motion=motion, v_h=v_h, p=p_meas, ok=ok, **noise)
        self._last = (float(t[-1]), rotor_speed[-1].copy())

    def _hold(self, **arrays: np.ndarray) -> None:
        if not self._held:
            self._held = {k: np.asarray(arrays[k]) for k in _ARRAYS}
        else:
            self._held = {k: np.concatenate([self._held[k], arrays[k]]) for k in _ARRAYS}

    @property
    def last(self) -> float:
        """Time (s) of the newest ESC sample filtered (−inf before the first)."""
        return self._last[0] if self._last is not None else -np.inf

    def drop(self, t0: float, dt: float, k0: int) -> None:
        """Forget the filtered samples of the intervals before global interval ``k0`` of the grid t0 + k dt."""
        if self._held:
            keep = np.floor((self._held["t_ref"] - t0) / dt) >= k0
            self._held = {name: a[keep] for name, a in self._held.items()}

    def blocks(self, t0: float, dt: float, k0: int, m: int) -> tuple[list, int, int]:
        """Power blocks (or None) of global intervals k0 … k0+m−1 of the grid t0 + k dt, the valid samples and
        the invalid ones among theirs."""
        h, v, pw = self._held, self.vehicle, self.cfg.power
        out: list = [None] * m
        if not h:
            return out, 0, 0
        k = np.floor((h["t_ref"] - t0) / dt).astype(int) - k0
        n_ok = n_bad = 0
        for j in range(m):
            rows = np.flatnonzero(k == j)
            ok = h["ok"][rows]
            n_ok, n_bad = n_ok + int(ok.sum()), n_bad + int((~ok).sum())
            if not ok.any():
                continue
            r, rotor = np.nonzero(ok)
            r = rows[r]
            out[j] = PowerBlock(h["W2R"][r, rotor], h["motion"][r, rotor], h["v_h"][r, rotor], h["p"][r, rotor],
                                h["sigma"][r, rotor], v.areas[rotor].astype(float), v.air_density,
                                vrs_weight=pw.vrs_weight, huber_k=pw.huber_k, rotor=rotor,
                                sigma_rest=h["sigma_rest"][r, rotor], speed_meas=h["speed_meas"][r, rotor],
                                vh_speed=h["vh_speed"][r, rotor], horizontal=self.horizontal)
        return out, n_ok, n_bad
