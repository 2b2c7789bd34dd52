"""The Huber random walk's exact curvature for the smoother's Gauss–Newton steps.

GTSAM linearises a robust factor by reweighting (IRLS): whitened error e,
r = ‖e‖, weight w = k / r beyond the Huber threshold k, and the linear factor
√w (J δ + e).  Its gradient k Jᵀu (u = e / r) is the loss's, but its curvature
w JᵀJ is not: the Huber loss k r − k²/2 has curvature w Jᵀ(I − u uᵀ)J there,
none along u.  Where a wind step is in that linear part (a gust front), the
extra w Jᵀu uᵀJ outweighs the data at that interval and Gauss–Newton creeps
towards the solution: each step is w / (w + a) of the one before, a the data's
curvature, about 0.95 on the paper-training flights.  This module adds, per
walk factor in its linear part, the Hessian factor −(1 − β) w (Jᵀu)(Jᵀu)ᵀ,
which turns the step into Newton's for the loss (β = 0) while leaving the
gradient, hence the solution, unchanged.  A small β keeps a little of the
reweighted curvature, so that an interval whose only horizontal information is
two walk factors in their linear part (no drag data) is not left singular.

Frames and units: the walk factors act on the wind W (NED, m/s); their σ are
m/s per step.
"""

from __future__ import annotations

import gtsam
import numpy as np

from factors.power_factor import NEWTON_KEPT
from factorwind.estimation.symbols import WIND

BETA = NEWTON_KEPT  # share of the reweighted curvature kept along u (0: Newton for the Huber loss)
_LARGE = 1e6


class WalkCurvature:
    """The robust (Huber) random-walk factors of a whole-flight graph, by state index, and the Hessian
    factors that complete their linearisation (:meth:`corrections`)."""

    def __init__(self) -> None:
        self._a: list[int] = []
        self._b: list[int] = []
        self._sigma: list[np.ndarray] = []
        self._k: list[float] = []
        self._key_a: list[int] = []
        self._key_b: list[int] = []
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._a)

    def add(self, factor: gtsam.NonlinearFactor, k_a: int, k_b: int) -> None:
        """Record ``factor`` if it is a Huber random walk between wind states ``k_a`` and ``k_b``."""
        if not isinstance(factor, gtsam.BetweenFactorVector):
            return
        noise = factor.noiseModel()
        if not isinstance(noise, gtsam.noiseModel.Robust):
            return
        huber = noise.robust()
        if not isinstance(huber, gtsam.noiseModel.mEstimator.Huber):
            return
        keys = [WIND.key(k_a), WIND.key(k_b)]
        if list(factor.keys()) != keys:
            return
        self._key_a.append(keys[0])
        self._key_b.append(keys[1])
        self._a.append(k_a)
        self._b.append(k_b)
        self._sigma.append(np.asarray(noise.noise().sigmas(), dtype=float))
        self._k.append(float(huber.weight(_LARGE)) * _LARGE)  # k / r beyond k, so k

    def corrections(self, wind: np.ndarray) -> list[gtsam.HessianFactor]:
        """Hessian factors (zero gradient) for the walk factors in their linear part at ``wind`` (K, 3) NED m/s."""
        if not self._a:
            return []
        if self._arrays is None or len(self._arrays[0]) != len(self._a):  # factors added since the last call
            self._arrays = (np.asarray(self._a), np.asarray(self._b), np.asarray(self._sigma), np.asarray(self._k))
        a, b, sigma, k = self._arrays
        e = (wind[b] - wind[a]) / sigma
        r = np.linalg.norm(e, axis=1)
        beyond = np.nonzero(r > k)[0]
        if not len(beyond):
            return []
        e, r, sigma, k = e[beyond], r[beyond], sigma[beyond], k[beyond]
        v = e / (r[:, None] * sigma)  # Jᵀu per variable, up to sign: J = [−diag(1/σ), diag(1/σ)]
        G = (-(1.0 - BETA) * (k / r))[:, None, None] * (v[:, :, None] * v[:, None, :])
        zero = np.zeros(3)
        key_a, key_b = self._key_a, self._key_b
        return [gtsam.HessianFactor(key_a[i], key_b[i], g, -g, zero, g, zero, 0.0)
                for i, g in zip(beyond, G, strict=True)]
