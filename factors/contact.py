"""Contact force: a body-frame force C(k) (FRD, N) on the airframe per wind-state interval, and its priors.

A contact (a hand, a wall, a cable) adds its force to the observed external force, so the drag
residual of interval k becomes r = A W − b + β + C(k) (:mod:`factors.drag_factor`, linear in C with
Jacobian I); the rotor-power factors do not see it.  The wind graph holds C(k) only in the
intervals where the consistency tests found a contact (a switch decided by a hypothesis test:
elsewhere C is zero and has no variable), with

* a zero-mean prior of σ ``sigma`` per axis: weak, so that the drag there measures the force, and
* a random walk between the contact forces of consecutive intervals, σ = ``walk`` √dt: a push
  changes slowly, so the drag still tells the wind's changes within the episode.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np


def contact_prior(key: int, sigma: float) -> gtsam.PriorFactorVector:
    """½‖C/σ‖²: a contact force (body FRD, N) of σ ``sigma`` N per axis about zero."""
    return gtsam.PriorFactorVector(key, np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, float(sigma)))


def contact_walk(key_a: int, key_b: int, walk: float, dt: float) -> gtsam.BetweenFactorVector:
    """C(k) − C(k−1) ~ N(0, walk² dt I): ``walk`` N/√s, ``dt`` s between the intervals."""
    return gtsam.BetweenFactorVector(key_a, key_b, np.zeros(3),
                                     gtsam.noiseModel.Isotropic.Sigma(3, float(walk) * math.sqrt(dt)))


def linear_drag_contact_factor(wind_key: int, contact_key: int, A: np.ndarray, b: np.ndarray, sigmas: np.ndarray,
                               bias_key: int | None = None) -> gtsam.LinearContainerFactor:
    """½‖(A W + β + C − b)/σ‖² on the wind, the force bias (when ``bias_key``) and the contact force (linear, C++)."""
    A, b = np.asarray(A, float), np.asarray(b, float)
    model = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float))
    if bias_key is None:
        jf = gtsam.JacobianFactor(wind_key, A, contact_key, np.eye(3), b, model)
    else:
        jf = gtsam.JacobianFactor(wind_key, A, bias_key, np.eye(3), contact_key, np.eye(3), b, model)
    zero = gtsam.Values()
    for key in [wind_key, contact_key] + ([] if bias_key is None else [bias_key]):
        zero.insert(key, np.zeros(3))
    return gtsam.LinearContainerFactor(jf, zero)
