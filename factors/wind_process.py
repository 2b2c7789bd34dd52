"""Wind process priors between consecutive wind states (NED, m/s).

Random walk: W_{k+1} − W_k ~ N(0, q² Δt) per axis, q the spectral density
of the wind's rate in m/s per √s (``q_horizontal``, ``q_vertical``).
Optionally robust: a Huber loss on the whitened step (threshold ``huber_k``
in σ of one step) makes the increments Laplacian beyond k σ — the prior of
total-variation smoothing — so that a gust front or a held wind step costs
in proportion to its size instead of its square.  The wind then stays
smooth where it is steady and still follows steps, and the linearised
factor's weight (hence the covariance) reflects which of the two the data
show.  GTSAM applies a robust loss to the norm of a factor's whole whitened
error, so the horizontal and the vertical step are two factors: a
horizontal step must not loosen the vertical (with drag alone, whose
vertical information is weak, one factor let the vertical wander by 2 m/s).

First-order Gauss–Markov with time constant τ and stationary σ_w:
W_{k+1} = φ W_k + n, φ = e^{−Δt/τ}, Var n = σ_w² (1 − φ²).  For τ → ∞ with
σ_w² = q² τ / 2 it becomes the random walk.  Both are linear, so they are
C++ factors (``BetweenFactorVector``, ``JacobianFactor``).
"""

from __future__ import annotations

import functools

import gtsam
import numpy as np


def random_walk_sigmas(dt: float, q_horizontal: float, q_vertical: float) -> np.ndarray:
    """Per-axis σ (3,) m/s of the wind change over ``dt`` s."""
    return np.array([q_horizontal, q_horizontal, q_vertical]) * np.sqrt(dt)


_FREE = 1e6  # σ factor of the components a partial step factor leaves out (they weigh 1e-12)


def random_walk_factor(key_a: int, key_b: int, dt: float, q_horizontal: float,
                       q_vertical: float) -> gtsam.BetweenFactorVector:
    """W_b − W_a ~ N(0, diag(q² Δt)), Gaussian."""
    noise = gtsam.noiseModel.Diagonal.Sigmas(random_walk_sigmas(dt, q_horizontal, q_vertical))
    return gtsam.BetweenFactorVector(key_a, key_b, np.zeros(3), noise)


def robust_random_walk_factors(key_a: int, key_b: int, dt: float, q_horizontal: float, q_vertical: float,
                               huber_k: float) -> list[gtsam.BetweenFactorVector]:
    """[horizontal, vertical] step factors, each Huber beyond ``huber_k`` σ of its own whitened step.

    Each is a 3-vector ``BetweenFactorVector`` (C++) whose other components
    get σ × 1e6, so it carries only its own part of the step.
    """
    return [gtsam.BetweenFactorVector(key_a, key_b, _ZERO3, noise)
            for noise in _robust_step_noises(float(dt), float(q_horizontal), float(q_vertical), float(huber_k))]


_ZERO3 = np.zeros(3)


@functools.lru_cache(maxsize=16)
def _robust_step_noises(dt: float, q_horizontal: float, q_vertical: float, huber_k: float) -> tuple:
    """The (horizontal, vertical) noise models of :func:`robust_random_walk_factors` (immutable in GTSAM, so
    every step of a run shares one pair)."""
    sig = random_walk_sigmas(dt, q_horizontal, q_vertical)
    huber = gtsam.noiseModel.mEstimator.Huber.Create(huber_k)
    out = []
    for keep in (np.array([1.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        part = np.where(keep > 0, sig, sig * _FREE)
        out.append(gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Diagonal.Sigmas(part)))
    return tuple(out)


def gauss_markov_factor(key_a: int, key_b: int, dt: float, tau: float, sigma_horizontal: float, sigma_vertical: float,
                        mean: np.ndarray | None = None) -> gtsam.LinearContainerFactor:
    """W_b − m = φ (W_a − m) + n, with φ = e^{−Δt/τ} and stationary σ per axis."""
    phi = np.exp(-dt / tau)
    stationary = np.array([sigma_horizontal, sigma_horizontal, sigma_vertical])
    sig = stationary * np.sqrt(1.0 - phi**2)
    m = np.zeros(3) if mean is None else np.asarray(mean, dtype=float)
    jf = gtsam.JacobianFactor(key_a, -phi * np.eye(3), key_b, np.eye(3), (1.0 - phi) * m,
                              gtsam.noiseModel.Diagonal.Sigmas(sig))
    zero = gtsam.Values()
    zero.insert(key_a, np.zeros(3))
    zero.insert(key_b, np.zeros(3))
    return gtsam.LinearContainerFactor(jf, zero)


def wind_prior(key: int, mean: np.ndarray, sigmas: np.ndarray) -> gtsam.PriorFactorVector:
    """Prior W ~ N(mean, diag(σ²)), m/s."""
    return gtsam.PriorFactorVector(key, np.asarray(mean, dtype=float),
                                   gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, dtype=float)))
