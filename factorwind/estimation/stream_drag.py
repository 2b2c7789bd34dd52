"""The drag inputs of a stream's intervals from their IMU samples: :func:`~factorwind.estimation.drag_inputs.
build_drag`'s residuals, with the pose interpolated by :func:`~factorwind.signals.interpolation.pose_at`.

Per interval k, the mean over its IMU samples of the observed external force M a − f (body FRD, N; f the
rotors' static thrust from the ESC speeds) against the mean of the linear drag model D Σϖ Rᵀ(ṙ − W), so that
the residual is A_k W − b_k, with σ_k from the accelerometer noise over the samples, the thrust's noise over
the interval's ESC samples and the configured floors (``build_drag``'s noise model).  Unfiltered, so the
interval's own samples and what brackets them give the whole stream's values
(``tests/factorwind/estimation/test_stream.py`` holds it to ``build_drag``).  An ``/external_wrench`` and
the RBF model (not an online model) are ``build_drag``'s alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.inputs import DragInputs, GraphInputs
from factorwind.signals.interpolation import gap_mask, pose_at
from factorwind.signals.wrench import thrust_and_speed_sum

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Flight
    from factorwind.vehicle import Vehicle


def thrust_sigma(n_esc: np.ndarray, vehicle: Vehicle, cfg: EstimatorConfig) -> np.ndarray:
    """(K,3) N: the thrust's error in the body-z force of an interval's mean over ``n_esc`` (K,) ESC samples
    (rotor-speed noise through T ∝ ϖ² at hover, and the thrust coefficient's relative error)."""
    thrust_hover = vehicle.weight / vehicle.n_rotors
    omega_hover = np.sqrt(thrust_hover / (vehicle.air_density * vehicle.diameters**4 * vehicle.c_t))
    sigma_thrust = np.sqrt(vehicle.n_rotors) * np.mean(2 * thrust_hover / omega_hover) * cfg.noise.rotor_speed
    out = np.zeros((len(n_esc), 3))
    out[:, 2] = np.hypot(sigma_thrust / np.sqrt(np.maximum(n_esc, 1)), cfg.drag.thrust_sigma_rel * vehicle.weight)
    return out


def stream_drag(inputs: GraphInputs, window: Flight, vehicle: Vehicle, cfg: EstimatorConfig,
                cal: Calibration | None) -> None:
    """Fill ``inputs.drag`` and the drag counts of ``inputs`` (a block of the stream's grid: ``origin`` set)
    from ``window``'s /imu, /pose and /esc samples in and around its intervals."""
    assert window.imu is not None and window.pose is not None and window.esc is not None and inputs.origin
    n_states, imu, esc = inputs.n_states, window.imu, window.esc
    thrust, w_sum, source = thrust_and_speed_sum(vehicle, window, imu.t)
    force = vehicle.mass * imu.accel - thrust
    if cal is not None and cal.force_bias is not None:
        force = force - cal.force_bias
    pose = pose_at(window.pose, imu.t)
    ok = (inputs.inside(imu.t) & pose.valid & gap_mask(esc.t, imu.t, max_gap=0.1)
          & np.all(np.isfinite(force), axis=1))
    Kj = w_sum[:, None, None] * np.einsum("ij,nkj->nik", vehicle.drag.linear, pose.R_bn)  # D Σϖ Rᵀ
    cj = np.einsum("nij,nj->ni", Kj, pose.velocity)
    k = inputs.interval_of(imu.t)[ok]
    counts = np.bincount(k, minlength=n_states).astype(float)
    safe = np.maximum(counts, 1.0)

    def mean(x):
        out = np.zeros((n_states,) + x.shape[1:])
        np.add.at(out, k, x[ok])
        return out / safe.reshape((-1,) + (1,) * (x.ndim - 1))

    u, Kbar, cbar = mean(force), mean(Kj), mean(cj)
    t0, k0, _ = inputs.origin
    # the ESC samples of each interval, which the thrust's noise averages over (the first interval of the
    # stream takes those before it too, as a flight's first interval does)
    raw = np.floor((esc.t - t0) / inputs.dt) - k0
    n_esc = np.bincount(np.clip(raw[((raw >= 0) | (k0 == 0)) & (raw < n_states)], 0, None).astype(int),
                        minlength=n_states)
    sigma = np.sqrt((np.full(3, vehicle.mass * cfg.noise.accel) / np.sqrt(safe)[:, None]) ** 2
                    + thrust_sigma(n_esc, vehicle, cfg) ** 2 + np.asarray(cfg.drag.sigma) ** 2
                    + (cfg.drag.sigma_rel * np.abs(u)) ** 2)
    mid = pose_at(window.pose, inputs.t_mid)
    inputs.drag = DragInputs(A=-Kbar, b=u - cbar, sigma=sigma, ok=(counts > 0) & mid.valid, R_bn=mid.R_bn,
                             velocity=mid.velocity, accel_xy=u[:, :2] / vehicle.mass,
                             accel_sigma=sigma[:, :2] / vehicle.mass, force=u)
    c = inputs.counts
    c.thrust_source, c.drag_samples, c.drag_intervals = source, int(ok.sum()), int(((counts > 0) & mid.valid).sum())
