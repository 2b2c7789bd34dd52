"""Rotor power factor: measured aerodynamic power against momentum theory.

One factor holds a block of m rotor-power measurements (all rotors of one or
more ESC samples) that share one wind variable W (NED, m/s, a 3-vector).
Measurement j predicts

    v_j   = rotor_motion_j − world_to_rotor_j · W          (eq. 5, rotor frame)
    P_j   = 2 ρ A_j v_h,j² (v_i,j + V_c,j)                  (eqs. 7–9)

with ``rotor_motion_j = R_pb (Rᵀ ṙ + ω × r_k)`` and ``world_to_rotor_j =
R_pb Rᵀ`` fixed by the known pose, and v_i solved inside the factor.  The
residual is (P_j − P_meas,j) / σ_j; its Jacobian is analytic:
∂P/∂W = −(2 v_x ∂P/∂V_xy², 2 v_y ∂P/∂V_xy², ∂P/∂V_c) · world_to_rotor.

Samples whose operating point is not the normal working state are
down-weighted by ``vrs_weight`` (0 excludes them), judged at a reference
wind fixed while the optimiser iterates (:func:`freeze_states`); an optional Huber loss
(threshold ``huber_k`` in σ) acts **per rotor** by iteratively reweighting
inside the factor, not on the whole block.  The callback never raises: a
failure returns a zero residual and is counted in a :class:`FactorHealth`.
The blocks and operating points are immutable: one block can serve several
graphs (a causal pass, a gain pass, the final smoothing) in any order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import gtsam
import numpy as np
from numba import njit

from factors.momentum import NORMAL, derivatives_scalar, solve_scalar, state_scalar


@dataclass(frozen=True)
class PowerBlock:
    """m rotor-power measurements sharing one wind variable; all arrays float64, never changed after building.

    world_to_rotor (m,3,3); rotor_motion (m,3) m/s; v_h (m,) m/s; p_meas (m,) W;
    sigma (m,) W; area (m,) m²; rho kg/m³; rotor (m,) int, the rotor index of
    each measurement (used with a power-scale variable).  ``horizontal`` False:
    the block informs the vertical wind only (see :func:`power_model`).
    """

    world_to_rotor: np.ndarray
    rotor_motion: np.ndarray
    v_h: np.ndarray
    p_meas: np.ndarray
    sigma: np.ndarray
    area: np.ndarray
    rho: float
    vrs_weight: float = 0.0
    huber_k: float | None = None
    rotor: np.ndarray | None = None
    # split of σ: σ² = sigma_rest² + (speed_meas − g ∂P/∂v_h · vh_speed)², the rotor-speed
    # noise reaching the measurement and the model (see whitened_residual)
    sigma_rest: np.ndarray | None = None
    speed_meas: np.ndarray | None = None
    vh_speed: np.ndarray | None = None
    horizontal: bool = True

    def __len__(self) -> int:
        return len(self.p_meas)


@dataclass(frozen=True)
class OperatingPoint:
    """Where a block's measurements are judged while an optimiser iterates (see :func:`freeze_states`).

    ``active`` (m,) bool: the normal-working-state mask; ``horizontal_ref`` (2,) NED m/s: the
    horizontal wind a vertical-only block uses, or None; ``v_i`` (m,) m/s: the induced velocities
    at the reference wind, a warm start for the factor's Newton solves.
    """

    active: np.ndarray
    horizontal_ref: np.ndarray | None
    v_i: np.ndarray


class PowerEvaluation(NamedTuple):
    """The power model at one wind: ``p`` (m,) W, ``J`` = ∂P/∂W (m,3) W/(m/s), ``state`` (m,) int8
    operating states, ``dp_dvh`` (m,) ∂P/∂v_h W/(m/s), ``v_i`` (m,) induced velocities m/s."""

    p: np.ndarray
    J: np.ndarray
    state: np.ndarray
    dp_dvh: np.ndarray
    v_i: np.ndarray


class FactorHealth:
    """Counts the factor evaluations that failed (and were zeroed) in one graph; the callbacks never raise."""

    def __init__(self) -> None:
        self.failures = 0


@njit(cache=True, inline="always")
def _power_at(j, W2R, motion, v_h, area, rho, v_i, wind, p, J, state, dp_dvh, with_state):
    """Measurement j of :func:`_power_kernel` (also the factor kernel's first half; its state only
    ``with_state``: a frozen operating point does not need it)."""
    v0 = motion[j, 0] - (W2R[j, 0, 0] * wind[0] + W2R[j, 0, 1] * wind[1] + W2R[j, 0, 2] * wind[2])
    v1 = motion[j, 1] - (W2R[j, 1, 0] * wind[0] + W2R[j, 1, 1] * wind[1] + W2R[j, 1, 2] * wind[2])
    vc = motion[j, 2] - (W2R[j, 2, 0] * wind[0] + W2R[j, 2, 1] * wind[1] + W2R[j, 2, 2] * wind[2])
    vxy2 = v0 * v0 + v1 * v1
    vxy = math.sqrt(vxy2)
    vi = solve_scalar(v_h[j], vxy, vc, v_i[j])
    v_i[j] = vi
    k = 2.0 * rho * area[j] * v_h[j] * v_h[j]
    p[j] = k * (vi + vc)
    d_vxy2, d_vc, d_vh = derivatives_scalar(v_h[j], vxy2, vc, vi)
    dp_dvh[j] = k * d_vh + 4.0 * rho * area[j] * v_h[j] * (vi + vc)
    g0 = k * 2.0 * v0 * d_vxy2
    g1 = k * 2.0 * v1 * d_vxy2
    g2 = k * (d_vc + 1.0)
    for i in range(3):
        J[j, i] = -(g0 * W2R[j, 0, i] + g1 * W2R[j, 1, i] + g2 * W2R[j, 2, i])
    if with_state:
        state[j] = state_scalar(v_h[j], vxy, vc, vi)


@njit(cache=True)
def _power_kernel(W2R, motion, v_h, area, rho, v_i, wind, p, J, state, dp_dvh):
    """Modelled power, its wind Jacobian, ∂P/∂v_h and operating state per measurement (in place)."""
    for j in range(len(v_h)):
        _power_at(j, W2R, motion, v_h, area, rho, v_i, wind, p, J, state, dp_dvh, True)


def evaluate_power(block: PowerBlock, wind: np.ndarray, *, horizontal_ref: np.ndarray | None = None,
                   v_i: np.ndarray | None = None) -> PowerEvaluation:
    """The power model of every measurement of ``block`` at ``wind`` (3,) NED m/s; pure.

    With ``block.horizontal`` False the horizontal wind is ``horizontal_ref`` (2,) (zero if None),
    not ``wind``'s, and the Jacobian's horizontal columns are zero: the block then informs only the
    vertical wind, exactly.  ``v_i`` (m,): a warm start for the induced velocities (not changed).
    """
    m = len(block)
    wind = np.asarray(wind, dtype=float)
    if not block.horizontal:
        ref = np.zeros(2) if horizontal_ref is None else horizontal_ref
        wind = np.array([ref[0], ref[1], wind[2]])
    v_i = np.zeros(m) if v_i is None else np.array(v_i, dtype=float)
    p, J, state, dp_dvh = np.empty(m), np.empty((m, 3)), np.empty(m, dtype=np.int8), np.empty(m)
    _power_kernel(block.world_to_rotor, block.rotor_motion, block.v_h, block.area, block.rho, v_i,
                  wind, p, J, state, dp_dvh)
    if not block.horizontal:
        J[:, :2] = 0.0
    return PowerEvaluation(p, J, state, dp_dvh, v_i)


def power_model(block: PowerBlock, wind: np.ndarray, *, horizontal_ref: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Modelled power (m,) W, its Jacobian ∂P/∂W (m,3) W/(m/s) and operating states (m,); pure.

    See :func:`evaluate_power` for vertical-only blocks.
    """
    ev = evaluate_power(block, wind, horizontal_ref=horizontal_ref)
    return ev.p, ev.J, ev.state


def whitened_residual(block: PowerBlock, wind: np.ndarray, gain: np.ndarray | None = None,
                      operating: OperatingPoint | None = None, v_i: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Whitened, weighted residual (m,), Jacobians ∂/∂W (m,3) and ∂/∂gain (m, n) or None; pure.

    With ``gain`` (n,) the measured power of rotor k is modelled as
    gain_k P_model (gain = FM_file / FM_true corrects the figure of merit).
    The gain multiplies the model, not the measurement, so that it cannot
    shrink the measurement noise.  Rotor-speed noise reaches both sides
    (P_meas ∝ ϖ, and the model through v_h ∝ ϖ, by an amount that depends on
    the operating point), so the optimiser could lower the cost by moving the
    gain or the wind to cancel it; when the block carries the split of σ, σ is
    evaluated at the current gain and wind (the effective-variance treatment
    of errors in variables), which keeps the expected cost flat along them.
    ``operating``: the frozen operating point (else the states at ``wind`` decide);
    ``v_i``: a warm start for the induced velocities.
    """
    e, H, Hg, _ = _whitened(block, wind, gain, operating, v_i)
    return e, H, Hg


def _whitened(block, wind, gain, operating, v_i):
    ref = None if operating is None else operating.horizontal_ref
    ev = evaluate_power(block, wind, horizontal_ref=ref, v_i=v_i)
    m = len(block)
    n = 0 if gain is None else len(gain)
    if n and (block.rotor is None or (m and block.rotor.max() >= n)):
        raise ValueError("the power-gain vector is shorter than the block's rotor indices")
    g = np.ones(m) if gain is None else np.asarray(gain, dtype=float)[block.rotor]
    split = block.sigma_rest is not None
    active = (ev.state == NORMAL) if operating is None else operating.active
    e, H = np.empty(m), np.empty((m, 3))
    Hg = np.zeros((m, n))
    _whiten_kernel(ev.p, ev.J, ev.dp_dvh, block.p_meas, block.sigma,
                   block.sigma_rest if split else block.sigma, block.speed_meas if split else block.sigma,
                   block.vh_speed if split else block.sigma, split, g, active, block.vrs_weight,
                   -1.0 if block.huber_k is None else block.huber_k,
                   np.zeros(m, dtype=np.int64) if block.rotor is None else block.rotor, e, H, Hg)
    return e, H, (Hg if gain is not None else None), ev.v_i


@njit(cache=True, inline="always")
def _whiten_at(j, p, J, dp_dvh, p_meas, sigma_fixed, sigma_rest, speed_meas, vh_speed, split, g, active,
               vrs_weight, huber_k, rotor, e, H, Hg, raw, sig, op_w):
    """Measurement j of :func:`_whiten_kernel` (also the factor kernel's second half); ``raw``, ``sig`` and
    ``op_w`` receive g P − P_meas, σ and the operating state's weight (before the Huber weight)."""
    sigma = sigma_fixed[j]
    if split:
        d = speed_meas[j] - g[j] * dp_dvh[j] * vh_speed[j]
        sigma = math.sqrt(sigma_rest[j] ** 2 + d * d)
    ej = (g[j] * p[j] - p_meas[j]) / sigma
    w = 1.0 if active[j] else vrs_weight
    if huber_k > 0.0 and abs(ej) > huber_k:
        w *= huber_k / abs(ej)
    s = math.sqrt(w)
    raw[j], sig[j], op_w[j] = g[j] * p[j] - p_meas[j], sigma, 1.0 if active[j] else vrs_weight
    e[j] = ej * s
    for i in range(3):
        H[j, i] = g[j] * J[j, i] / sigma * s
    if Hg.shape[1] > 0:  # with a gain variable (rotor indices index its columns)
        Hg[j, rotor[j]] = p[j] / sigma * s


@njit(cache=True)
def _whiten_kernel(p, J, dp_dvh, p_meas, sigma_fixed, sigma_rest, speed_meas, vh_speed, split, g, active,
                   vrs_weight, huber_k, rotor, e, H, Hg):
    """Residual (g P − P_meas)/σ with per-rotor weights (operating state, Huber), in place."""
    raw, sig, op_w = np.empty(len(p)), np.empty(len(p)), np.empty(len(p))
    for j in range(len(p)):
        _whiten_at(j, p, J, dp_dvh, p_meas, sigma_fixed, sigma_rest, speed_meas, vh_speed, split, g, active,
                   vrs_weight, huber_k, rotor, e, H, Hg, raw, sig, op_w)


NEWTON_KEPT = 1e-3  # share of the reweighted curvature a Newton correction keeps (see AnchoredMerit)


class AnchoredMerit:
    """What the smoother's Gauss–Newton loop shares with the factors built with ``anchored_error``.

    ``difference``: the sum, over the error evaluations since :meth:`reset`, of (merit anchored at the point
    itself − merit anchored at the last linearisation), so that one pass gives both (whitened, 1).
    ``corrections``: per factor linearised since :meth:`reset_corrections`, (keys, G) with G the curvature
    the per-rotor Huber reweighting adds where a residual is beyond the threshold, times −(1 − NEWTON_KEPT):
    added to the linearisation (zero gradient) it makes the step Newton's for the Huber loss, whose
    curvature there is none.
    """

    def __init__(self) -> None:
        self.difference = 0.0
        self.corrections: list[tuple[list[int], np.ndarray]] = []

    def reset(self) -> None:
        """Start a new error pass."""
        self.difference = 0.0

    def reset_corrections(self) -> None:
        """Start a new linearisation."""
        self.corrections = []


@njit(cache=True, inline="always")
def _merit_at(raw, sig, op_w, huber_k):
    """√w_op ψ(raw / σ), ψ(e) = sign(e) √(2ρ(e)) with ρ the Huber loss at ``huber_k`` (none if ≤ 0)."""
    e = raw / sig
    if huber_k > 0.0 and abs(e) > huber_k:
        e = math.copysign(math.sqrt(2.0 * huber_k * abs(e) - huber_k * huber_k), e)
    return e * math.sqrt(op_w)


@njit(cache=True)
def _merits(raw, sig, sig_anchor, op_w, huber_k, out):
    """The merit residuals with σ = ``sig_anchor`` in ``out``; returns ½ Σ (with ``sig``)² − ½ Σ out², the
    merit anchored at the point itself less the one anchored at the last linearisation."""
    difference = 0.0
    for j in range(len(raw)):
        out[j] = _merit_at(raw[j], sig_anchor[j], op_w[j], huber_k)
        own = _merit_at(raw[j], sig[j], op_w[j], huber_k)
        difference += 0.5 * (own * own - out[j] * out[j])
    return difference


def power_factor(key: int, block: PowerBlock, operating: OperatingPoint | None = None, *,
                 gain_key: int | None = None, n_rotors: int = 0, health: FactorHealth | None = None,
                 anchored_error: AnchoredMerit | None = None) -> gtsam.CustomFactor:
    """A GTSAM factor on wind variable ``key`` (a 3-vector) for one block.

    With ``gain_key`` it also acts on an n_rotors-vector of power gains
    (see :func:`whitened_residual`); the block's ``rotor`` indices pick them.
    ``operating`` fixes the operating states (:func:`freeze_states`); the factor keeps its own warm
    start for the induced velocities.  A failed evaluation is zeroed and counted in ``health``.

    ``anchored_error``: an error asked for without Jacobians is the merit of the smoother's steps: the
    Huber loss of (g P − P_meas) / σ per rotor (weighted by the operating state), with σ (its split, which
    depends on the wind and the gain) taken at the factor's last linearisation.  The linearisation holds σ
    constant (the effective variance), so its step lowers this merit, not the error with σ re-evaluated at
    the trial point; the per-rotor Huber weights are the loss's own (``AnchoredMerit.corrections`` give its
    curvature).  The linearisation is the same as without.
    """
    m = len(block)
    keys = [key] if gain_key is None else [key, gain_key]
    evaluate = _FactorEvaluation(block, operating)
    # GTSAM asks for the error and then the linearisation at the same values (a Gauss–Newton step's line
    # search, then its next linearisation): the evaluation of the last values is kept for that
    last: list = [None, None]
    anchor: list = [None]  # σ of the last linearisation, with anchored_error
    huber = -1.0 if block.huber_k is None else float(block.huber_k)

    def error(this, values, jacobians):
        wind = values.atVector(key)
        gain = None if gain_key is None else values.atVector(gain_key)
        point = wind.tobytes() if gain is None else wind.tobytes() + gain.tobytes()
        if point != last[0]:
            last[0], last[1] = point, evaluate(wind, gain)
        out = last[1]
        if out is None:  # a callback must never raise (gtsam-notes.md)
            if health is not None:
                health.failures += 1
            out = np.zeros(m), np.zeros((m, 3)), np.zeros((m, n_rotors))
        if jacobians is not None:
            jacobians[0] = out[1]
            if gain_key is not None:
                jacobians[1] = out[2]
            if anchored_error is not None and len(out) > 3:
                anchor[0] = out[4]
                _huber_correction(anchored_error, keys, out, huber)
        elif anchored_error is not None and len(out) > 3:
            e = np.empty(m)
            anchored_error.difference += _merits(out[3], out[4], out[4] if anchor[0] is None else anchor[0], out[5],
                                                 huber, e)
            return e
        return out[0]

    return gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(m), keys, error)


def _huber_correction(merit: AnchoredMerit, keys: list[int], out: tuple, huber: float) -> None:
    """Record −(1 − NEWTON_KEPT) RᵀR, R the whitened Jacobian rows ([H | Hg]) of the residuals beyond the
    Huber threshold in the evaluation ``out``, in ``merit.corrections``."""
    if huber <= 0.0:
        return
    n = 3 + (0 if out[2] is None else out[2].shape[1])
    G = np.empty((n, n))
    if _beyond_curvature(out[1], _NO_ROWS if out[2] is None else out[2], out[3], out[4], huber,
                         -(1.0 - NEWTON_KEPT), G):
        merit.corrections.append((keys, G))


_NO_ROWS = np.zeros((0, 0))


@njit(cache=True)
def _beyond_curvature(H, Hg, raw, sig, huber_k, scale, G):
    """G = scale Σ r_jᵀ r_j over the rows r_j = [H_j | Hg_j] whose |raw / σ| exceeds ``huber_k``, in place;
    returns how many rows there were."""
    n3 = 3
    n = G.shape[0]
    G[:, :] = 0.0
    count = 0
    for j in range(len(raw)):
        if abs(raw[j]) > huber_k * sig[j]:
            count += 1
            for a in range(n):
                ra = H[j, a] if a < n3 else Hg[j, a - n3]
                for b in range(n):
                    rb = H[j, b] if b < n3 else Hg[j, b - n3]
                    G[a, b] += ra * rb
    for a in range(n):
        for b in range(n):
            G[a, b] *= scale
    return count


_NO_GAIN = np.ones(0)


class _FactorEvaluation:
    """:func:`_whitened` for one factor in one compiled call: the block's arrays bound once, the warm start
    of the induced velocities kept in place (the same numbers, bit for bit, at a fraction of the calls)."""

    def __init__(self, block: PowerBlock, operating: OperatingPoint | None) -> None:
        m = len(block)
        split = block.sigma_rest is not None
        b = block
        self.rotor_max = -1 if b.rotor is None or not m else int(b.rotor.max())
        self.has_rotor = b.rotor is not None
        ref = None if operating is None else operating.horizontal_ref
        self.args = (b.world_to_rotor, b.rotor_motion, b.v_h, b.area, b.rho,
                     np.zeros(m) if operating is None else np.array(operating.v_i, dtype=float),
                     b.horizontal, np.zeros(2) if ref is None else np.asarray(ref, dtype=float), b.p_meas, b.sigma,
                     b.sigma_rest if split else b.sigma, b.speed_meas if split else b.sigma,
                     b.vh_speed if split else b.sigma, split)
        self.tail = (np.zeros(m, dtype=np.int64) if b.rotor is None else b.rotor,
                     np.zeros(m, dtype=np.bool_) if operating is None else operating.active, operating is not None,
                     b.vrs_weight, -1.0 if b.huber_k is None else b.huber_k)
        self.m = m

    def __call__(self, wind: np.ndarray, gain: np.ndarray | None):
        """(e (m,), H (m,3), Hg (m,n) or None, g P − P_meas (m,) W, σ (m,) W, operating weight (m,)) at
        ``wind`` (3,) and ``gain`` (n,) or None, float64 arrays (as ``Values.atVector`` gives them); None where
        the evaluation fails."""
        n = 0 if gain is None else len(gain)
        if n and (not self.has_rotor or self.rotor_max >= n):
            return None  # the power-gain vector is shorter than the block's rotor indices
        m = self.m
        e, H, Hg = np.empty(m), np.empty((m, 3)), np.zeros((m, n))
        raw, sig, op_w = np.empty(m), np.empty(m), np.empty(m)
        total = _factor_kernel(*self.args, wind, _NO_GAIN if gain is None else gain, n > 0, *self.tail, e, H, Hg,
                               raw, sig, op_w)
        if not math.isfinite(total):
            return None
        return e, H, (Hg if gain is not None else None), raw, sig, op_w


@njit(cache=True)
def _factor_kernel(W2R, motion, v_h, area, rho, v_i, horizontal, href, p_meas, sigma_fixed, sigma_rest, speed_meas,
                   vh_speed, split, wind, gain, has_gain, rotor, active_in, frozen, vrs_weight, huber_k, e, H, Hg,
                   raw, sig, op_w):
    """:func:`evaluate_power` then :func:`_whiten_kernel`, per measurement; returns Σ e + Σ H (finite or not)."""
    m = len(v_h)
    w = np.empty(3)
    w[0], w[1], w[2] = (wind[0], wind[1], wind[2]) if horizontal else (href[0], href[1], wind[2])
    p, J, dp_dvh = np.empty(m), np.empty((m, 3)), np.empty(m)
    state = np.empty(m, dtype=np.int8)
    g, active = np.ones(m), np.empty(m, dtype=np.bool_)
    total = 0.0
    for j in range(m):
        _power_at(j, W2R, motion, v_h, area, rho, v_i, w, p, J, state, dp_dvh, not frozen)
        if not horizontal:
            J[j, 0] = 0.0
            J[j, 1] = 0.0
        if has_gain:
            g[j] = gain[rotor[j]]
        active[j] = active_in[j] if frozen else state[j] == NORMAL
        _whiten_at(j, p, J, dp_dvh, p_meas, sigma_fixed, sigma_rest, speed_meas, vh_speed, split, g, active,
                   vrs_weight, huber_k, rotor, e, H, Hg, raw, sig, op_w)
        total += e[j] + H[j, 0] + H[j, 1] + H[j, 2]
    return total


def freeze_states(block: PowerBlock, wind: np.ndarray) -> OperatingPoint:
    """The operating point of ``block`` judged at ``wind`` (3,) NED m/s; pure.

    For a vertical-only block this also fixes the horizontal wind it uses.

    Deciding it afresh at every iterate would let the optimiser lower the cost
    by walking into the vortex ring state, where the factor switches itself
    off; the estimators judge it at a reference estimate (the previous state
    online, the previous solution offline) and keep it while they iterate.
    """
    # evaluate_power's numbers with a vertical-only block's horizontal reference its own wind's, without the
    # Jacobian's masking and the wind's rebuilding that the operating point does not need (once per state online)
    wind = np.array(wind, dtype=float)
    m = len(block)
    v_i, p, J, state, dp_dvh = np.zeros(m), np.empty(m), np.empty((m, 3)), np.empty(m, dtype=np.int8), np.empty(m)
    _power_kernel(block.world_to_rotor, block.rotor_motion, block.v_h, block.area, block.rho, v_i, wind, p, J, state,
                  dp_dvh)
    return OperatingPoint(state == NORMAL, None if block.horizontal else wind[:2].copy(), v_i)


def operating_states(block: PowerBlock, wind: np.ndarray) -> np.ndarray:
    """Operating state (m,) of every measurement of a block at ``wind`` (for the summary)."""
    return power_model(block, np.asarray(wind, dtype=float))[2]
