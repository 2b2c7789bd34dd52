"""Consider parameters: errors the graph takes as known, added to the wind covariance afterwards.

Each function returns the covariance (K,3,3) (m/s)² to add to the wind's and
the σ it considered; nothing here changes its inputs.

* an unestimated horizontal force bias (prior σ = M ``accel_bias_sigma``),
  alike for every interval flown at one heading;
* drag alone: the thrust model's error (``thrust_sigma_rel`` × weight), one
  error for the whole flight, which the weak vertical drag turns into m/s;
* power: the figure of merit's common error and, for vertical-only power
  factors, the horizontal wind they take as known.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from factors.drag_factor import drag_residual
from factors.momentum import NORMAL
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.drag_models import DRAG_MODELS
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.power_at import runs

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle


@dataclass
class ConsiderSigmas:
    """The σ of each consider parameter that was added (None where it was not): force bias N, thrust N,
    common power gain (1); ``widened``: the fraction of intervals whose horizontal σ the drag fixes'
    innovations widened (``wind.widen_window``, online; None: off)."""

    force_bias: float | None = None
    thrust: float | None = None
    common_gain: float | None = None
    widened: float | None = None


def force_covariance(wind: np.ndarray, inputs: GraphInputs, vehicle: Vehicle, cov_force: np.ndarray) -> np.ndarray:
    """(K,3,3): a body-frame force error of covariance ``cov_force`` (3×3, N²), one for the whole flight,
    through the drag residual of every drag interval: Δw = −J⁻¹ ΔF (J = ∂r/∂W at the estimate), alike for
    every interval, so it does not average out."""
    d, K = inputs.drag, len(wind)
    out = np.zeros((K, 3, 3))
    if d is None:
        return out
    quad = vehicle.quadratic_drag_coefficient
    for k in np.flatnonzero(d.ok):
        if not np.all(np.isfinite(wind[k])):
            continue
        _, J = drag_residual(wind[k], np.zeros(3), d.A[k], d.b[k], d.R_bn[k], d.velocity[k], quad)
        try:
            M = np.linalg.solve(J, np.eye(3))
        except np.linalg.LinAlgError:
            continue
        out[k] = M @ cov_force @ M.T
    return out


def _force_model(inputs: GraphInputs, cfg: EstimatorConfig) -> bool:
    return inputs.drag is not None and DRAG_MODELS[cfg.drag.model].force_model


def force_bias(wind: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle
               ) -> tuple[np.ndarray | None, float | None]:
    """An unestimated horizontal force bias (prior σ M ``accel_bias_sigma`` per horizontal body axis)."""
    if not _force_model(inputs, cfg) or cfg.calibration.accel_bias_sigma <= 0:
        return None, None
    sigma_b = vehicle.mass * cfg.calibration.accel_bias_sigma
    return force_covariance(wind, inputs, vehicle, np.diag([sigma_b**2, sigma_b**2, 0.0])), sigma_b


def thrust(wind: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle
           ) -> tuple[np.ndarray | None, float | None]:
    """Drag alone: the vertical force model's error, one for the whole flight."""
    if not _force_model(inputs, cfg) or cfg.drag.thrust_sigma_rel <= 0:
        return None, None
    sigma_f = cfg.drag.thrust_sigma_rel * vehicle.weight
    return force_covariance(wind, inputs, vehicle, np.diag([0.0, 0.0, sigma_f**2])), sigma_f


def vertical(wind: np.ndarray, cov: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle,
             common_gain_sigma: float | None = None) -> tuple[np.ndarray, float]:
    """What the power factors take as known, added to each interval's vertical variance.

    * An unestimated common power gain (σ_g = power_gain_sigma / √n for independent rotors; the
      estimated gains' ``power_gain_floor`` otherwise) moves the vertical wind by
      Δw_z = −ΣP / Σ∂P/∂w_z · Δg, alike for every sample of an interval; ``common_gain_sigma``, when
      given, is the least σ_g (an uncalibrated vehicle's figure of merit, one error common to all rotors).
    * Vertical-only power factors take the horizontal wind as known; its covariance Σ_h (from
      ``cov``) moves the vertical by Δw_z = −(Σ∂P/∂w_h / Σ∂P/∂w_z) Δw_h.
    """
    c = cfg.calibration
    sigma_g = c.power_gain_sigma / np.sqrt(vehicle.n_rotors) if "power_gain" not in c.states else c.power_gain_floor
    if common_gain_sigma is not None:
        sigma_g = max(sigma_g, common_gain_sigma)
    out = np.zeros((len(wind), 3, 3))
    finite = np.all(np.isfinite(wind), axis=1)
    vertical_only = np.array([b is not None and not b.horizontal for b in inputs.power])
    for at in runs(inputs, wind):  # power_model per interval, at the estimate, a run of intervals per call
        n = len(at.bounds) - 1
        rows = slice(at.start, at.start + n)
        used = (at.ev.state == NORMAL) & finite[at.interval]
        ku = at.interval[used] - at.start
        # per interval, over its normal-state samples: Σ∂P/∂w (one sum per column) and ΣP
        sums = [np.bincount(ku, weights=x[used], minlength=n) for x in (*at.ev.J.T, at.ev.p)]
        slope = sums[2]
        on = (np.bincount(ku, minlength=n) > 0) & (np.abs(slope) >= 1e-9)
        safe = np.where(on, slope, 1.0)
        extra = (sums[3] / safe * sigma_g) ** 2
        h = -np.stack(sums[:2], axis=1) / safe[:, None]
        extra += np.where(vertical_only[rows], np.einsum("ki,kij,kj->k", h, cov[rows, :2, :2], h), 0.0)
        out[rows, 2, 2] = np.where(on, extra, 0.0)
    return out, sigma_g


def add_considers(wind: np.ndarray, cov: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle, *,
                  force_bias_estimated: bool, common_gain_sigma: float | None = None
                  ) -> tuple[np.ndarray, ConsiderSigmas]:
    """The covariance with every consider parameter that applies added, and their σ (``common_gain_sigma``:
    see :func:`vertical`)."""
    cov = cov.copy()
    sigmas = ConsiderSigmas()
    if not force_bias_estimated:
        extra, sigmas.force_bias = force_bias(wind, inputs, cfg, vehicle)
        if extra is not None:
            cov += extra
    if "power" in cfg.sources:
        extra, sigmas.common_gain = vertical(wind, cov, inputs, cfg, vehicle, common_gain_sigma)
    else:
        extra, sigmas.thrust = thrust(wind, inputs, cfg, vehicle)
    if extra is not None:
        cov += extra
    return cov, sigmas


def over_gaps(extra: np.ndarray, *, causal: bool, held: np.ndarray | None = None) -> np.ndarray:
    """The considered covariance ``extra`` (K,3,3) carried into the intervals that have none (no measurement).

    A consider parameter is one error for the whole flight; where an interval has no data its wind is the
    process model's carry of its neighbours', and so is its error.  Causally (online) that is the last
    covered interval's term (``held``: the one before this block); smoothed, the linear blend of the
    covered neighbours' terms, an upper bound of the blended estimate's (x ↦ x xᵀ is convex); before the
    first and after the last covered interval, the nearest one's.  An interval counts as covered when any
    of its terms is non-zero.
    """
    covered = np.any(extra != 0.0, axis=(1, 2))
    if covered.all() or (not covered.any() and (held is None or not causal)):
        return extra
    out, idx = extra.copy(), np.arange(len(extra))
    if causal:
        last = np.maximum.accumulate(np.where(covered, idx, -1))
        gap = ~covered
        fill_from = last[gap]
        out[gap] = np.where((fill_from >= 0)[:, None, None], extra[np.maximum(fill_from, 0)],
                            held if held is not None else 0.0)
        return out
    known = np.flatnonzero(covered)
    for i, j in zip(*np.triu_indices(3), strict=True):
        out[:, i, j] = out[:, j, i] = np.interp(idx, known, extra[known, i, j])
    return out
