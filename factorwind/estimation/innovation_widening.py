"""Online: the horizontal σ widens where the drag fixes' innovations show a wind change the walk did not allow.

A front (a step of the wind) is not a random walk: for a few seconds after it the
online estimate lags, and its marginal, made under the walk, does not know. Each
drag interval alone fixes the wind (:func:`.process_intensity.interval_winds`: z_k, R_k,
NED); against the estimate one interval before, its horizontal innovation is
ν_k = z_k − ŵ_{k−1}, with covariance under the model S_k = P_{k−1} + q² Δt I + R_k
(P the reported covariance, q the walk's density). Over the trailing ``window``
seconds the normalised innovations Σ νᵀS⁻¹ν are χ² with 2n degrees of freedom when
the model holds; where they exceed its ``TRIGGER`` quantile, the estimate's
horizontal covariance gains the innovations' excess, mean(ννᵀ) − mean(S) (its
positive part): the prediction error the model did not account for, attributed
to the state since R_k is the fit's measured noise. Causal: interval k uses the
fixes up to its own. The estimate itself does not change.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.process_intensity import interval_winds

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle

TRIGGER = 0.95
"""The χ² quantile of a window's normalised innovations above which its excess is added."""


def _cumulative(a: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, axis=0)])


def innovations(t_mid: np.ndarray, wind: np.ndarray, cov: np.ndarray, fixes: tuple, q: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per interval (K,): whether it has an innovation, ν (K,2) m/s and S (K,2,2) (m/s)² (zero where none)."""
    tz, z, R = fixes
    K = len(t_mid)
    k = np.searchsorted(t_mid, tz)
    use = (k > 0) & (k < K)
    k, z, R = k[use], z[use], R[use]
    have, nu, S = np.zeros(K, dtype=bool), np.zeros((K, 2)), np.zeros((K, 2, 2))
    have[k] = True
    nu[k] = z[:, :2] - wind[k - 1, :2]
    S[k] = cov[k - 1, :2, :2] + R[:, :2, :2] + (q**2 * (t_mid[k] - t_mid[k - 1]))[:, None, None] * np.eye(2)
    return have, nu, S


def widening(inputs: GraphInputs, vehicle: Vehicle, wind: np.ndarray, cov: np.ndarray, q: float, window: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(K,3,3) (m/s)² to add to the online covariance ``cov`` of ``wind`` (K,3) NED, and (K,) whether each
    interval was widened; ``q`` the horizontal walk density (m/s/√s), ``window`` s."""
    from scipy.stats import chi2  # only when the widening is on: estimate does not import scipy.stats otherwise

    K = len(wind)
    out, widened = np.zeros((K, 3, 3)), np.zeros(K, dtype=bool)
    fixes = interval_winds(inputs, vehicle)
    if len(fixes[0]) == 0:
        return out, widened
    have, nu, S = innovations(inputs.t_mid, wind, cov, fixes, q)
    nis = np.zeros(K)
    nis[have] = np.einsum("ki,kij,kj->k", nu[have], np.linalg.inv(S[have]), nu[have])
    count, total = _cumulative(have.astype(float)), _cumulative(nis)
    outer, model = _cumulative(np.einsum("ki,kj->kij", nu, nu)), _cumulative(S)
    hi = np.arange(1, K + 1)
    lo = np.searchsorted(inputs.t_mid, inputs.t_mid - window, side="right")
    n = count[hi] - count[lo]
    widened = (n > 0) & (total[hi] - total[lo] > chi2.ppf(TRIGGER, np.maximum(2 * n, 1)))
    k = np.flatnonzero(widened)
    if len(k):
        excess = (outer[hi[k]] - outer[lo[k]] - model[hi[k]] + model[lo[k]]) / n[k, None, None]
        w, V = np.linalg.eigh(excess)
        out[k, :2, :2] = np.einsum("kij,kj,klj->kil", V, np.maximum(w, 0.0), V)
    return out, widened
