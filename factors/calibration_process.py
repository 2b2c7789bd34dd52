"""Priors and random walks of the calibration chains estimated with the wind.

Each chain is one vector variable per calibration epoch (``dt`` s long),
its first variable under a prior and consecutive ones linked by a random
walk (``BetweenFactorVector``, C++):

* force bias B(j): a body-frame force, N (FRD); only the horizontal axes are
  estimated, the vertical is pinned at zero (it trades with the vertical wind
  and with a thrust-coefficient error);
* drag parameters G(j): a 6-vector, per body axis the scale of the linear drag
  D_l (1) and the airframe's quadratic coefficient c = ½ρC_D S (N s²/m²);
* power gains S(j): one per rotor, measured / modelled aerodynamic power (1).
  Their common mode trades with the vertical wind, so it walks by its own,
  smaller density, while the rotors' differences walk freely.

Densities are per √s: a walk of q over ``dt`` s has σ = q √dt.
"""

from __future__ import annotations

import gtsam
import numpy as np

PINNED = 1e-6
"""σ (N) of the force bias's vertical axis: held at zero."""


def _prior(key: int, mean: np.ndarray, sigmas: np.ndarray) -> gtsam.PriorFactorVector:
    return gtsam.PriorFactorVector(key, np.asarray(mean, dtype=float),
                                   gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, dtype=float)))


def _walk(key_a: int, key_b: int, noise: gtsam.noiseModel.Base, size: int) -> gtsam.BetweenFactorVector:
    return gtsam.BetweenFactorVector(key_a, key_b, np.zeros(size), noise)


def force_bias_prior(key: int, sigma_horizontal: float) -> gtsam.PriorFactorVector:
    """B ~ N(0, diag(σ_h², σ_h², pinned²)), N body FRD."""
    return _prior(key, np.zeros(3), np.array([sigma_horizontal, sigma_horizontal, PINNED]))


def force_bias_walk(key_a: int, key_b: int, walk_horizontal: float, dt: float) -> gtsam.BetweenFactorVector:
    """B_b − B_a ~ N(0, diag(q² dt, q² dt, pinned²)); ``walk_horizontal`` q in N per √s."""
    step = walk_horizontal * np.sqrt(dt)
    return _walk(key_a, key_b, gtsam.noiseModel.Diagonal.Sigmas(np.array([step, step, PINNED])), 3)


def drag_parameters_mean(quadratic: np.ndarray) -> np.ndarray:
    """Prior mean (6,) of the drag parameters: scale 1 per axis, then the file's quadratic coefficients."""
    return np.concatenate([np.ones(3), np.asarray(quadratic, dtype=float)])


def drag_parameters_prior(key: int, quadratic: np.ndarray, scale_sigma: float,
                          quadratic_sigma: float) -> gtsam.PriorFactorVector:
    """G ~ N([1, 1, 1, c], diag(σ_s² ×3, σ_c² ×3))."""
    sig = np.concatenate([np.full(3, scale_sigma), np.full(3, quadratic_sigma)])
    return _prior(key, drag_parameters_mean(quadratic), sig)


def drag_parameters_walk(key_a: int, key_b: int, scale_walk: float, quadratic_walk: float,
                         dt: float) -> gtsam.BetweenFactorVector:
    """G_b − G_a ~ N(0, diag(q_s² dt ×3, q_c² dt ×3)); q per √s."""
    walk = np.concatenate([np.full(3, scale_walk), np.full(3, quadratic_walk)]) * np.sqrt(dt)
    return _walk(key_a, key_b, gtsam.noiseModel.Diagonal.Sigmas(walk), 6)


def power_gain_prior(key: int, n_rotors: int, sigma: float) -> gtsam.PriorFactorVector:
    """S ~ N(1, σ² I), one gain per rotor."""
    return _prior(key, np.ones(n_rotors), np.full(n_rotors, sigma))


def power_gain_walk_noise(n_rotors: int, walk: float, common_walk: float, dt: float) -> gtsam.noiseModel.Base:
    """Covariance of one step of the n gains: the differences walk by ``walk``, their mean by ``common_walk``.

    With M = 11ᵀ/n the projector on the mean: Σ = (q dt^½)² (I − M) + (q_c dt^½)² n M, so that the
    mean's step has σ q_c √dt and every difference from it σ q √dt.
    """
    n = n_rotors
    mean = np.full((n, n), 1.0 / n)
    step = np.sqrt(dt)
    cov = (walk * step) ** 2 * (np.eye(n) - mean)
    cov += (common_walk * step) ** 2 * n * mean
    return gtsam.noiseModel.Gaussian.Covariance(cov)


def power_gain_walk(key_a: int, key_b: int, noise: gtsam.noiseModel.Base, n_rotors: int) -> gtsam.BetweenFactorVector:
    """S_b − S_a ~ N(0, Σ) with Σ from :func:`power_gain_walk_noise`."""
    return _walk(key_a, key_b, noise, n_rotors)
