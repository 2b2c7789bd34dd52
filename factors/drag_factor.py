"""Drag force factors: the observed external force against a drag model.

Wind variable W (NED, m/s).  The airspeed in the body frame is
v_r,B = Rᵀ (ṙ − W); Rᵀ and ṙ come from the known pose.

* Linear model (eq. 15): f = D_l Σϖ v_r,B is linear in W, so the factor is
  a GTSAM ``JacobianFactor`` (C++) wrapped as a ``LinearContainerFactor``:
  residual = D_l Σϖ Rᵀ (ṙ − W) − f_obs.
* RBF inverse model (eqs. 17–20): the residual is taken in airspeed,
  v_r,B(W) − RBF(f_obs), again linear in W.
* PX4 EKF2 model (ballistic + momentum drag): nonlinear, a CustomFactor on
  the horizontal body axes.
* Linear + quadratic airframe drag, f = D_l Σϖ v_r,B − ½ρ C_D S ⊙ v_r,B‖v_r,B‖:
  a CustomFactor (the quadratic term at the interval's mean airspeed).
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from numba import njit

from factors.drag import px4_drag_specific_force, px4_drag_specific_force_jacobian


def linear_factor(key: int, A: np.ndarray, b: np.ndarray, sigmas: np.ndarray) -> gtsam.LinearContainerFactor:
    """Nonlinear-graph factor ½‖(A W − b)/σ‖² for a vector variable (linearised at W = 0)."""
    jf = gtsam.JacobianFactor(key, A, b, gtsam.noiseModel.Diagonal.Sigmas(sigmas))
    zero = gtsam.Values()
    zero.insert(key, np.zeros(A.shape[1]))
    return gtsam.LinearContainerFactor(jf, zero)


_EYE3 = np.eye(3)  # the force bias's block of every drag factor (GTSAM copies it)


def linear_factor_with_bias(key: int, bias_key: int, A: np.ndarray, b: np.ndarray,
                            sigmas: np.ndarray) -> gtsam.LinearContainerFactor:
    """Factor ½‖(A W + B − b)/σ‖² on a wind and a force-bias variable (3-vectors; linear, C++)."""
    jf = gtsam.JacobianFactor(key, np.asarray(A, float), bias_key, _EYE3, np.asarray(b, float),
                              gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float)))
    zero = gtsam.Values()
    zero.insert(key, np.zeros(3))
    zero.insert(bias_key, np.zeros(3))
    return gtsam.LinearContainerFactor(jf, zero)


def linear_drag_factor(key: int, R_bn: np.ndarray, velocity_ned: np.ndarray, omega_sum: np.ndarray,
                       force_obs: np.ndarray, D_l: np.ndarray,
                       sigmas: np.ndarray) -> tuple[gtsam.LinearContainerFactor, np.ndarray, np.ndarray]:
    """Factor for f_obs ≈ D_l Σϖ Rᵀ(ṙ − W); ``sigmas`` (3,) N.  Returns (factor, A, b)."""
    K = omega_sum * (np.asarray(D_l) @ R_bn.T)  # ∂f/∂(ṙ − W)
    A = -K
    b = force_obs - K @ velocity_ned
    return linear_factor(key, A, b, np.asarray(sigmas, dtype=float)), A, b


def airspeed_factor(key: int, R_bn: np.ndarray, velocity_ned: np.ndarray, airspeed_obs: np.ndarray,
                    sigmas: np.ndarray) -> tuple[gtsam.LinearContainerFactor, np.ndarray, np.ndarray]:
    """Factor for an airspeed measurement v_r,B ≈ Rᵀ(ṙ − W) (the RBF inverse drag model)."""
    A = -R_bn.T
    b = airspeed_obs - R_bn.T @ velocity_ned
    return linear_factor(key, A, b, np.asarray(sigmas, dtype=float)), A, b


def px4_drag_residual(wind: np.ndarray, R_bn: np.ndarray, velocity_ned: np.ndarray, accel_obs_xy: np.ndarray,
                      bcoef: np.ndarray | float, mcoef: np.ndarray | float,
                      rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Residual (2,) m/s² and Jacobian (2,3) of PX4's drag model against the accelerometer."""
    v_body = R_bn.T @ (velocity_ned - wind)
    pred = px4_drag_specific_force(v_body, bcoef, mcoef, rho)
    J = px4_drag_specific_force_jacobian(v_body, bcoef, mcoef, rho) @ (-R_bn.T)
    return pred - accel_obs_xy, J


def px4_drag_factor(key: int, R_bn: np.ndarray, velocity_ned: np.ndarray, accel_obs_xy: np.ndarray,
                    bcoef: np.ndarray | float, mcoef: np.ndarray | float, rho: float,
                    sigmas: np.ndarray) -> gtsam.CustomFactor:
    """CustomFactor on W for PX4's drag model; ``sigmas`` (2,) m/s²; never raises."""
    R_bn, velocity_ned = np.asarray(R_bn, float), np.asarray(velocity_ned, float)
    accel_obs_xy, bcoef = np.asarray(accel_obs_xy, float), np.asarray(bcoef, float)

    def error(this, values, jacobians):
        try:
            e, J = px4_drag_residual(values.atVector(key), R_bn, velocity_ned, accel_obs_xy, bcoef, mcoef, rho)
        except Exception:
            e, J = np.zeros(2), np.zeros((2, 3))
        if jacobians is not None:
            jacobians[0] = J
        return e

    return gtsam.CustomFactor(gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float)), [key], error)


def quadratic_drag(airspeed_body: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Airframe (bluff-body) drag −c ⊙ v‖v‖, N, with c = ½ ρ C_D S per body axis (N s²/m²)."""
    v = np.asarray(airspeed_body, dtype=float)
    return -np.asarray(coef) * v * np.linalg.norm(v, axis=-1, keepdims=True)


def quadratic_drag_jacobian(airspeed_body: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """∂/∂v of :func:`quadratic_drag` for one airspeed (3,): −diag(c)(‖v‖ I + v vᵀ/‖v‖), (3, 3)."""
    v = np.asarray(airspeed_body, dtype=float)
    n = np.linalg.norm(v)
    inner = n * np.eye(3) + (np.outer(v, v) / n if n > 1e-9 else 0.0)
    return -np.asarray(coef)[:, None] * inner


def drag_residual(wind: np.ndarray, bias: np.ndarray, A: np.ndarray, b: np.ndarray, R_bn: np.ndarray,
                  velocity_ned: np.ndarray, quad_coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residual (3,) N of linear + quadratic drag, and ∂/∂wind (3,3).

    r = A W − b + β + q(v̄),  v̄ = Rᵀ(ṙ − W) at the interval's midpoint, where
    A W − b is the interval mean of the linear model (eq. 15) minus the observed
    force, β the body-frame force bias (zeros when not estimated).
    """
    r, J, _ = drag_residual_with_parameters(wind, bias, np.ones(3), quad_coef, A, b, np.zeros(3), R_bn, velocity_ned)
    return r, J


def drag_residual_with_parameters(wind: np.ndarray, bias: np.ndarray, scale: np.ndarray, quad_coef: np.ndarray,
                                  A: np.ndarray, b: np.ndarray, force_obs: np.ndarray, R_bn: np.ndarray,
                                  velocity_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual (3,) N with drag parameters, ∂/∂wind (3,3) and ∂/∂[scale, quad_coef] (3,6).

    r = s ⊙ (A W − b + f_obs) − f_obs + β + q(v̄; c):  the linear model
    A W − b + f_obs (eq. 15, interval mean) scaled per body axis by s, the
    airframe drag q = −c ⊙ v̄‖v̄‖ with c = ½ ρ C_D S (N s²/m²) per body axis.
    With s = 1 this is :func:`drag_residual` (``force_obs`` then drops out).
    """
    r, J, Jp = np.empty(3), np.empty((3, 3)), np.zeros((3, 6))
    _drag_kernel(np.asarray(wind, float), np.asarray(bias, float), np.asarray(scale, float),
                 np.asarray(quad_coef, float), np.asarray(A, float), np.asarray(b, float),
                 np.asarray(force_obs, float), np.asarray(R_bn, float), np.asarray(velocity_ned, float), r, J, Jp)
    return r, J, Jp


def drag_jacobians(wind: np.ndarray, scale: np.ndarray, quad_coef: np.ndarray, A: np.ndarray, b: np.ndarray,
                   force_obs: np.ndarray, R_bn: np.ndarray, velocity_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """∂r/∂wind (n,3,3) and ∂r/∂[scale, quad_coef] (n,3,6) of :func:`drag_residual_with_parameters` (zero bias)
    for n intervals at once: ``wind``, ``b``, ``force_obs``, ``velocity_ned`` (n,3), ``A``, ``R_bn`` (n,3,3);
    the same compiled arithmetic as the per-interval call, so the same numbers."""
    n = len(wind)
    J, Jp = np.empty((n, 3, 3)), np.zeros((n, 3, 6))
    _drag_jacobians_kernel(np.asarray(wind, float), np.asarray(scale, float), np.asarray(quad_coef, float),
                           np.asarray(A, float), np.asarray(b, float), np.asarray(force_obs, float),
                           np.asarray(R_bn, float), np.asarray(velocity_ned, float), J, Jp)
    return J, Jp


@njit(cache=True)
def _drag_jacobians_kernel(wind, s, c, A, b, u, R, vel, J, Jp):
    bias, r = np.zeros(3), np.empty(3)
    for k in range(wind.shape[0]):
        _drag_kernel(wind[k], bias, s, c, A[k], b[k], u[k], R[k], vel[k], r, J[k], Jp[k])


@njit(cache=True)
def _drag_kernel(wind, bias, s, c, A, b, u, R, vel, r, J, Jp):
    # the same model as quadratic_drag / quadratic_drag_jacobian, compiled for the factor's hot path
    v = np.empty(3)
    for i in range(3):
        v[i] = R[0, i] * (vel[0] - wind[0]) + R[1, i] * (vel[1] - wind[1]) + R[2, i] * (vel[2] - wind[2])
    n = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    dq = np.zeros((3, 3))  # ∂q/∂v = −diag(c)(‖v‖ I + v vᵀ/‖v‖)
    for i in range(3):
        lin = A[i, 0] * wind[0] + A[i, 1] * wind[1] + A[i, 2] * wind[2] - b[i] + u[i]
        r[i] = s[i] * lin - u[i] + bias[i] - c[i] * v[i] * n
        Jp[i, i] = lin
        Jp[i, 3 + i] = -v[i] * n
        for k in range(3):
            dq[i, k] = -c[i] * ((n if i == k else 0.0) + (v[i] * v[k] / n if n > 1e-9 else 0.0))
    for i in range(3):
        for k in range(3):
            # ∂v/∂W = −Rᵀ, so ∂q/∂W = −dq Rᵀ
            J[i, k] = s[i] * A[i, k] - (dq[i, 0] * R[k, 0] + dq[i, 1] * R[k, 1] + dq[i, 2] * R[k, 2])


def drag_force_factor(wind_key: int, A: np.ndarray, b: np.ndarray, R_bn: np.ndarray, velocity_ned: np.ndarray,
                      quad_coef: np.ndarray, sigmas: np.ndarray, bias_key: int | None = None,
                      params_key: int | None = None, force_obs: np.ndarray | None = None,
                      contact_key: int | None = None) -> gtsam.CustomFactor:
    """CustomFactor for linear + quadratic drag on W, a force bias and drag parameters; never raises.

    ``contact_key``: a contact force C (body FRD, N, :mod:`factors.contact`) added to the residual.

    ``params_key``: a 6-vector [s_x, s_y, s_z, c_x, c_y, c_z] (per-axis scale of
    the linear model, quadratic coefficients N s²/m²) estimated with the wind;
    it replaces ``quad_coef`` and needs ``force_obs`` (3,) N, the observed force.
    """
    A, b, R_bn = np.asarray(A, float), np.asarray(b, float), np.asarray(R_bn, float)
    velocity_ned, quad_coef = np.asarray(velocity_ned, float), np.asarray(quad_coef, float)
    force_obs = np.zeros(3) if force_obs is None else np.asarray(force_obs, float)
    keys = [wind_key] + ([] if bias_key is None else [bias_key]) + ([] if params_key is None else [params_key])
    keys += [] if contact_key is None else [contact_key]
    zero, one = np.zeros(3), np.ones(3)

    def error(this, values, jacobians):
        try:
            bias = zero if bias_key is None else values.atVector(bias_key)
            if params_key is None:
                scale, coef = one, quad_coef
            else:
                p = values.atVector(params_key)
                scale, coef = p[:3], p[3:]
            e, J, Jp = drag_residual_with_parameters(values.atVector(wind_key), bias, scale, coef, A, b, force_obs,
                                                     R_bn, velocity_ned)
            if contact_key is not None:
                e = e + values.atVector(contact_key)
            if not math.isfinite(e.sum() + J.sum() + Jp.sum()):
                raise FloatingPointError
        except Exception:
            e, J, Jp = np.zeros(3), np.zeros((3, 3)), np.zeros((3, 6))
        if jacobians is not None:
            jacobians[0] = J
            i = 1
            if bias_key is not None:
                jacobians[i] = np.eye(3)
                i += 1
            if params_key is not None:
                jacobians[i] = Jp
                i += 1
            if contact_key is not None:
                jacobians[i] = np.eye(3)
        return e

    return gtsam.CustomFactor(gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float)), keys, error)
