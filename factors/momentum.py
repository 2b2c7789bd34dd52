"""Rotor momentum theory (Tomić et al. 2016, eqs. 6–9), vectorised.

Symbols (``physics.md``): ``v_h`` hover induced velocity, ``v_xy`` in-plane
speed of the rotor relative to the air, ``v_c`` climb rate along the thrust
axis (positive when the rotor moves along its thrust direction, i.e. air
enters the disk from the thrust side), ``v_i`` induced velocity, all in m/s.
Every function broadcasts its arguments against each other.

The induced velocity is the positive root of eq. (7) squared,

    g(v) = v² (v_xy² + (v + v_c)²) − v_h⁴ = 0,

which in the normal working state is unique.  The solve is a safeguarded
Newton–Raphson on the bracket ``[0, hi]`` with ``g(hi) ≥ 0`` in normalised
units ``x = v / v_h``.  Each model is written once as a compiled scalar
kernel (numba) and exposed as a NumPy ufunc, so the same code broadcasts
over samples and rotors here and runs inside the factors' batched kernels.
The ufuncs are built at their first call (numba loads each from its cache
then), not at import: the estimator's factors call the scalar kernels only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import float64, int8, njit, vectorize

NORMAL = 0
VORTEX_RING = 1
WINDMILL = 2
STATE_NAMES = {NORMAL: "normal working state", VORTEX_RING: "vortex ring state", WINDMILL: "windmill state"}


class _LazyUfunc:
    """A ``numba.vectorize`` ufunc of ``func`` with ``signatures``, built at its first call."""

    def __init__(self, signatures: list, func) -> None:
        self.signatures, self.func, self.ufunc = signatures, func, None
        self.__doc__, self.__name__ = func.__doc__, func.__name__

    def __call__(self, *args):
        if self.ufunc is None:
            self.ufunc = vectorize(self.signatures, cache=True)(self.func)
        return self.ufunc(*args)


def _lazy_vectorize(signatures: list):
    return lambda func: _LazyUfunc(signatures, func)


_MAX_ITER = 60
_RTOL = 1e-14
_VRS_CENTRE, _VRS_AXIAL, _VRS_INPLANE = 1.2, 0.8, 0.9


def hover_thrust(rho: float, diameter: np.ndarray | float, c_t: np.ndarray | float, omega: np.ndarray) -> np.ndarray:
    """Static thrust T_h = ρ D⁴ C_T ϖ² (N), ϖ the rotor speed in rad/s."""
    return rho * diameter**4 * c_t * np.square(omega)


def hover_induced_velocity_from_thrust(rho: float, area: np.ndarray | float, thrust: np.ndarray) -> np.ndarray:
    """v_h = sqrt(T / (2 ρ A)) in m/s; ``thrust`` ≥ 0 in N, ``area`` in m²."""
    return np.sqrt(np.asarray(thrust, dtype=float) / (2.0 * rho * area))


def hover_induced_velocity(diameter: np.ndarray | float, c_t: np.ndarray | float, omega: np.ndarray) -> np.ndarray:
    """v_h from rotor speed: sqrt(ρD⁴C_Tϖ² / (2ρπD²/4)) = |ϖ| D sqrt(2 C_T / π), m/s.

    Independent of the air density.  d v_h / d ϖ = D sqrt(2 C_T / π) sign(ϖ).
    """
    return np.abs(omega) * diameter * np.sqrt(2.0 * c_t / np.pi)


@njit(cache=True)
def solve_scalar(v_h: float, v_xy: float, v_c: float, initial: float) -> float:
    """Scalar kernel of :func:`induced_velocity` (compiled; also called by the factors' kernels)."""
    if not v_h > 0.0:
        return 0.0
    a2 = (v_xy / v_h) ** 2
    c = v_c / v_h
    # g ≥ 0 for every x ≥ max(0, -c) + 1, and for every x ≥ 1/|a|: both are safe tops.
    hi = max(0.0, -c) + 1.0
    hi = min(hi, 1.0 / max(math.sqrt(a2), 1e-300))
    lo = 0.0
    guess = initial / v_h
    x = guess if (guess > 0.0 and guess < hi) else hi
    for _ in range(_MAX_ITER):
        s = a2 + (x + c) ** 2
        g = x * x * s - 1.0
        dg = 2.0 * x * s + 2.0 * x * x * (x + c)
        if g < 0.0:
            lo = x
        else:
            hi = x
        if dg > 0.0:
            step = g / dg
            x_new = x - step
            # bisect only when Newton leaves the bracket (a converged step stays on its edge)
            if x_new >= lo and x_new <= hi:
                if abs(step) <= _RTOL * x:
                    return x_new * v_h
                x = x_new
                continue
        x = 0.5 * (lo + hi)
    return x * v_h


@_lazy_vectorize([float64(float64, float64, float64, float64)])
def _induced_velocity_ufunc(v_h, v_xy, v_c, initial):
    return solve_scalar(v_h, v_xy, v_c, initial)


def induced_velocity(v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray,
                     initial: np.ndarray | None = None) -> np.ndarray:
    """Induced velocity v_i (m/s) of eq. (7); broadcasts over all arguments.

    ``v_h`` ≥ 0; where ``v_h`` is 0 (rotor stopped) ``v_i`` is 0.  In the normal
    working state (see :func:`operating_state`) the root is unique and is found
    to about 1e-14 relative.  Elsewhere eq. (7) may have several positive
    roots; the value returned is one of them (finite, never NaN), and the
    estimators exclude such samples.

    ``initial`` (optional, broadcastable) is a guess of v_i, e.g. the previous
    time step's solution: the same root is found in two or three iterations.
    """
    return _induced_velocity_ufunc(v_h, v_xy, v_c, 0.0 if initial is None else initial)


def slipstream_speed(v_xy: np.ndarray, v_c: np.ndarray, v_i: np.ndarray) -> np.ndarray:
    """U = sqrt(v_xy² + (v_i + v_c)²), m/s."""
    return np.sqrt(np.square(v_xy) + np.square(np.add(v_i, v_c)))


def thrust(rho: float, area: np.ndarray | float, v_xy: np.ndarray, v_c: np.ndarray, v_i: np.ndarray) -> np.ndarray:
    """T = 2 ρ A v_i U (eq. 6), N."""
    return 2.0 * rho * area * v_i * slipstream_speed(v_xy, v_c, v_i)


def aero_power(rho: float, area: np.ndarray | float, v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray,
               v_i: np.ndarray | None = None) -> np.ndarray:
    """Ideal aerodynamic power P_a = 2 ρ A v_i U (v_i + v_c) (eq. 8), W.

    On the solution of eq. (7) ``v_i U = v_h²``, so P_a = 2 ρ A v_h² (v_i + v_c),
    which is eq. (9): P_a / P_h = (v_i + v_c) / v_h.
    """
    if v_i is None:
        v_i = induced_velocity(v_h, v_xy, v_c)
    return 2.0 * rho * area * v_i * slipstream_speed(v_xy, v_c, v_i) * (v_i + v_c)


def hover_power(rho: float, area: np.ndarray | float, v_h: np.ndarray) -> np.ndarray:
    """P_h = 2 ρ A v_h³, W."""
    return 2.0 * rho * area * np.power(v_h, 3)


def power_ratio(v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray, v_i: np.ndarray | None = None) -> np.ndarray:
    """P_a / P_h = (v_i + v_c) / v_h (eq. 9), dimensionless."""
    if v_i is None:
        v_i = induced_velocity(v_h, v_xy, v_c)
    return (v_i + v_c) / v_h


class InducedVelocityDerivatives(NamedTuple):
    """Partial derivatives of v_i; ``d_vxy2`` is with respect to v_xy² (smooth at v_xy = 0)."""

    d_vxy: np.ndarray
    d_vxy2: np.ndarray
    d_vc: np.ndarray
    d_vh: np.ndarray


@njit(cache=True)
def derivatives_scalar(v_h: float, v_xy2: float, v_c: float, v: float) -> tuple[float, float, float]:
    """(∂v_i/∂v_xy², ∂v_i/∂v_c, ∂v_i/∂v_h) at the root v: scalar kernel, implicit differentiation.

    G = v²(v_xy² + (v+v_c)²) − v_h⁴ = 0,  G_v = 2v s + 2v²(v+v_c),  ∂v/∂X = −G_X / G_v.
    """
    s = v_xy2 + (v + v_c) ** 2
    g_v = 2.0 * v * s + 2.0 * v * v * (v + v_c)
    if g_v == 0.0:
        return 0.0, 0.0, 0.0
    return -(v * v) / g_v, -(2.0 * v * v * (v + v_c)) / g_v, 4.0 * v_h**3 / g_v


@_lazy_vectorize([float64(float64, float64, float64, float64)])
def _d_vxy2_ufunc(v_h, v_xy2, v_c, v):
    return derivatives_scalar(v_h, v_xy2, v_c, v)[0]


@_lazy_vectorize([float64(float64, float64, float64, float64)])
def _d_vc_ufunc(v_h, v_xy2, v_c, v):
    return derivatives_scalar(v_h, v_xy2, v_c, v)[1]


@_lazy_vectorize([float64(float64, float64, float64, float64)])
def _d_vh_ufunc(v_h, v_xy2, v_c, v):
    return derivatives_scalar(v_h, v_xy2, v_c, v)[2]


def induced_velocity_derivatives(v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray,
                                 v_i: np.ndarray | None = None) -> InducedVelocityDerivatives:
    """∂v_i/∂(v_xy, v_xy², v_c, v_h) by implicit differentiation of eq. (7) squared.

    Where v_h = 0 every derivative is 0.
    """
    if v_i is None:
        v_i = induced_velocity(v_h, v_xy, v_c)
    v_xy2 = np.square(v_xy)
    d_vxy2 = np.asarray(_d_vxy2_ufunc(v_h, v_xy2, v_c, v_i))
    return InducedVelocityDerivatives(
        d_vxy=2.0 * np.asarray(v_xy) * d_vxy2,
        d_vxy2=d_vxy2,
        d_vc=np.asarray(_d_vc_ufunc(v_h, v_xy2, v_c, v_i)),
        d_vh=np.asarray(_d_vh_ufunc(v_h, v_xy2, v_c, v_i)),
    )


class AeroPowerDerivatives(NamedTuple):
    """Partial derivatives of P_a (W per m/s, or per m²/s² for ``d_vxy2``)."""

    d_vxy: np.ndarray
    d_vxy2: np.ndarray
    d_vc: np.ndarray
    d_vh: np.ndarray


def aero_power_derivatives(rho: float, area: np.ndarray | float, v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray,
                           v_i: np.ndarray | None = None) -> AeroPowerDerivatives:
    """∂P_a/∂(v_xy, v_xy², v_c, v_h) along the solution of eq. (7).

    From P_a = 2ρA v_h² (v_i + v_c):  ∂P/∂X = 2ρA v_h² (∂v_i/∂X + ∂v_c/∂X), and
    ∂P/∂v_h adds 4ρA v_h (v_i + v_c).
    """
    if v_i is None:
        v_i = induced_velocity(v_h, v_xy, v_c)
    d = induced_velocity_derivatives(v_h, v_xy, v_c, v_i)
    k = 2.0 * rho * area * np.square(v_h)
    return AeroPowerDerivatives(
        d_vxy=k * d.d_vxy,
        d_vxy2=k * d.d_vxy2,
        d_vc=k * (d.d_vc + 1.0),
        d_vh=k * d.d_vh + 4.0 * rho * area * np.asarray(v_h) * (v_i + v_c),
    )


@njit(cache=True)
def state_scalar(v_h: float, v_xy: float, v_c: float, v_i: float) -> int:
    """Scalar kernel of :func:`operating_state`."""
    if not v_h > 0.0:
        return NORMAL
    # Outside the wedge 8 v_xy² < v_c² (descent) g is monotone; inside it, g has
    # one root while |v_c| < 0.95 v_h (the lower branch then stays below v_h²).
    wedge = v_c < -0.95 * v_h and 8.0 * v_xy * v_xy < v_c * v_c
    ellipse = ((v_c + _VRS_CENTRE * v_h) / (_VRS_AXIAL * v_h)) ** 2 + (v_xy / (_VRS_INPLANE * v_h)) ** 2 < 1.0
    if ellipse or (wedge and v_c > -2.0 * v_h):
        return VORTEX_RING
    if v_i + v_c < 0.0 or wedge:
        return WINDMILL
    return NORMAL


@_lazy_vectorize([int8(float64, float64, float64, float64)])
def _state_ufunc(v_h, v_xy, v_c, v_i):
    return state_scalar(v_h, v_xy, v_c, v_i)


def operating_state(v_h: np.ndarray, v_xy: np.ndarray, v_c: np.ndarray, v_i: np.ndarray | None = None) -> np.ndarray:
    """Classify each operating point: NORMAL (0), VORTEX_RING (1) or WINDMILL (2).

    Vortex ring state, where momentum theory is invalid (the paper's Fig. 4):
    descending along the thrust axis inside the ellipse
    ((v_c + 1.2 v_h) / 0.8 v_h)² + (v_xy / 0.9 v_h)² < 1, i.e. axial descent
    between 0.4 and 2 v_h, fading out by v_xy ≈ 0.9 v_h (an approximation of
    the boundaries in Leishman's and Johnson's VRS charts), and also every
    descent −2 v_h < v_c < −0.95 v_h with 8 v_xy² < v_c², where eq. (7) can
    have several roots.  Windmill state: the air passes the disk against the
    induced direction (v_i + v_c < 0), so the rotor extracts power, or a fast
    axial descent (v_c ≤ −2 v_h, 8 v_xy² < v_c²).  Everything else is the
    normal working state, where eq. (7) has exactly one positive root.
    """
    if v_i is None:
        v_i = induced_velocity(v_h, v_xy, v_c)
    return np.asarray(_state_ufunc(v_h, v_xy, v_c, v_i))
