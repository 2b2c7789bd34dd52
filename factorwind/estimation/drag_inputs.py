"""Drag residuals per wind-state interval: the mean observed external force against the drag model.

The observed force is the external wrench observer's (``/external_wrench``)
where the log has one, else M a − f from the accelerometer and the thrust
(the finite-window form of the observer of eq. 4, whose noise is then
independent between intervals and known).  The linear model D_l Σϖ Rᵀ(ṙ − W)
is averaged over the same samples, so interval k's residual is A_k W − b_k
(N, body FRD).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import EstimationError
from factorwind.estimation.inputs import DragInputs, GraphInputs
from factorwind.signals.interpolation import PoseTrack, attitude_velocity_at, gap_mask
from factorwind.signals.products import drag_model_sums
from factorwind.signals.wrench import thrust_and_speed_sum

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Flight
    from factorwind.vehicle import Vehicle


def _observed_force(flight, vehicle, cfg, inputs: GraphInputs):
    """(t (N,) s, force (N,3) N body FRD, Σϖ (N,) rad/s, per-sample σ (3,) N, thrust source) of the samples
    inside ``inputs``' intervals (every other sample's would be dropped: a block's window holds its history)."""
    if getattr(flight, "external_wrench", None) is not None:
        inside = inputs.inside(flight.external_wrench.t)
        t, force = flight.external_wrench.t[inside], flight.external_wrench.force[inside]
        _, w_sum, thrust_source = thrust_and_speed_sum(vehicle, flight, t)
        return t, force, w_sum, np.zeros(3), thrust_source
    inside = inputs.inside(flight.imu.t)
    t = flight.imu.t[inside]
    thrust, w_sum, thrust_source = thrust_and_speed_sum(vehicle, flight, t)
    return t, vehicle.mass * flight.imu.accel[inside] - thrust, w_sum, np.full(3, vehicle.mass * cfg.noise.accel), \
        thrust_source


def _thrust_sigma(inputs: GraphInputs, thrust_t: np.ndarray, vehicle, cfg) -> np.ndarray:
    """(K,3) N: the thrust's error in the body-z force of each interval's mean."""
    n_states = inputs.n_states
    # thrust noise (rotor-speed noise through T ∝ ϖ²) averages over the interval's ESC samples only
    if inputs.origin is not None:  # a block of a longer flight: its neighbours' samples are theirs
        t0, k0, last = inputs.origin
        raw = np.floor((thrust_t - t0) / inputs.dt) - k0
        thrust_t = thrust_t[((raw >= 0) | (k0 == 0)) & ((raw < n_states) | last)]
    n_esc = np.maximum(np.bincount(inputs.interval_of(thrust_t), minlength=n_states), 1)
    thrust_hover = vehicle.weight / vehicle.n_rotors
    omega_hover = np.sqrt(thrust_hover / (vehicle.air_density * vehicle.diameters**4 * vehicle.c_t))
    sigma_thrust = np.sqrt(vehicle.n_rotors) * np.mean(2 * thrust_hover / omega_hover) * cfg.noise.rotor_speed
    out = np.zeros((n_states, 3))
    # a thrust-coefficient error moves the vertical force by that fraction of the thrust; it is
    # not fitted away by a calibration flight (it trades with the vertical accelerometer bias there)
    out[:, 2] = np.hypot(sigma_thrust / np.sqrt(n_esc), cfg.drag.thrust_sigma_rel * vehicle.weight)
    return out


def build_drag(inputs: GraphInputs, flight: Flight, vehicle: Vehicle, cfg: EstimatorConfig,
               cal: Calibration | None, *, track: PoseTrack | None = None) -> None:
    """Fill ``inputs.drag`` and the drag counts (``track``: the pose's, when the power inputs share it)."""
    n_states = inputs.n_states
    src_t, src_force, w_sum, f_per_sample_sigma, thrust_source = _observed_force(flight, vehicle, cfg, inputs)
    inputs.counts.thrust_source = thrust_source
    if cal is not None and cal.force_bias is not None:
        src_force = src_force - cal.force_bias
    assert flight.pose is not None and (flight.esc is not None or flight.collective_thrust is not None)
    R_bn, velocity, pose_ok = attitude_velocity_at(flight.pose, src_t, track=track)
    thrust_t = flight.esc.t if flight.esc is not None else flight.collective_thrust.t  # type: ignore[union-attr]
    esc_ok = gap_mask(thrust_t, src_t, max_gap=0.1)
    ok = pose_ok & esc_ok & np.all(np.isfinite(src_force), axis=1)
    k_all = inputs.interval_of(src_t)
    k = k_all[ok]
    counts = np.bincount(k, minlength=n_states).astype(float)
    has = counts > 0
    safe = np.maximum(counts, 1.0)

    def mean(x):
        # per column, a bincount sums in sample order as np.add.at does (the same numbers), several times faster
        flat = x[ok].reshape(len(k), int(np.prod(x.shape[1:])))
        out = np.stack([np.bincount(k, weights=flat[:, c], minlength=n_states) for c in range(flat.shape[1])], axis=1)
        return out.reshape((n_states,) + x.shape[1:]) / safe.reshape((-1,) + (1,) * (x.ndim - 1))

    # the means of the force, of K = D Σϖ Rᵀ and of c = K ṙ: one compiled pass, the same sums as mean()'s bincounts
    sum_u, sum_K, sum_c = drag_model_sums(vehicle.drag.linear, R_bn, w_sum, velocity, src_force, ok, k_all,
                                          n_states)
    u, Kbar, cbar = sum_u / safe[:, None], sum_K / safe[:, None, None], sum_c / safe[:, None]
    sigma = np.sqrt(
        (f_per_sample_sigma / np.sqrt(safe)[:, None]) ** 2
        + _thrust_sigma(inputs, thrust_t, vehicle, cfg) ** 2
        + np.asarray(cfg.drag.sigma) ** 2
        + (cfg.drag.sigma_rel * np.abs(u)) ** 2
    )
    mid_R, mid_velocity, mid_ok = attitude_velocity_at(flight.pose, inputs.t_mid, track=track)
    inputs.drag = DragInputs(
        A=-Kbar, b=u - cbar, sigma=sigma, ok=has & mid_ok, R_bn=mid_R, velocity=mid_velocity,
        accel_xy=u[:, :2] / vehicle.mass, accel_sigma=sigma[:, :2] / vehicle.mass, force=u,
    )
    if cfg.drag.model == "rbf":  # the inverse model's airspeeds are inputs, not a residual the graph evaluates
        if cal is None or cal.rbf is None:
            raise EstimationError("drag model 'rbf' needs a calibration file with RBF weights "
                                  "(factorwind calibrate)")
        w_mean = mean(w_sum[:, None])[:, 0]
        inputs.drag.rbf_airspeed = cal.rbf.predict(u / np.maximum(w_mean, 1.0)[:, None] * 1e3)
        inputs.drag.rbf_sigma = np.asarray(cal.rbf_sigma if cal.rbf_sigma is not None else [0.3, 0.3, 0.5])
    inputs.counts.drag_samples = int(ok.sum())
    inputs.counts.drag_intervals = int((has & mid_ok).sum())
