"""Consistency of each source with its noise model: windowed χ² tests of the whitened residuals at the estimate.

Per wind-state interval k and source s (the power of rotor i, the drag force) the residuals of
the graph's own factors are taken at the estimate, whitened by the σ the factors carry:

* drag: the interval's residual r_k (3 body FRD axes, N) is the mean over its IMU samples,
  whose noise is independent between intervals (:mod:`.measurements`), so r_kᵀ Σ⁻¹ r_k ~ χ²(3);
* power, rotor i: the whitened samples e_j = (P_j − P_meas,j) / σ_j of the rotor's normal-state
  samples, without the Huber weights, and their mean e² over the window.  The noise model
  predicts at most 1 (the ESC low-pass leaves less than the raw σ² per sample), but the motor
  and momentum models' per-rotor errors are not in σ: on a fault-free simulated flight single
  rotors show up to ~13 (docs/estimator.md).  Power is therefore gated at ``consistency.power_gate``
  σ² per sample, not at a χ² quantile.

Over a window of ``consistency.window`` s (trailing online, so that the test at k uses no later
data; centred when smoothing) the drag's test ratio is χ² / gate, gate the χ² quantile of the
window's degrees of freedom at the false-alarm probability ``consistency.false_alarm`` (PX4's
innovation test ratios are the same idea, per sample); a rotor's is its mean e² / power_gate.
A ratio above 1 fails the test: the interval is flagged and its wind covariance is widened by
the observed variance ratio (the variance the residuals show against what the noise predicts).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import gtsam
import numpy as np

from factors.momentum import NORMAL
from factors.power_factor import PowerBlock, whitened_residual
from factorwind.estimation.symbols import CONTACT, DRAG_PARAMETERS, FORCE_BIAS, POWER_GAIN, WIND

if TYPE_CHECKING:
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.inputs import GraphInputs

DRAG = "drag"


def rotor_source(i: int) -> str:
    """The name of rotor i's power source (1-based in messages, like the vehicle files' motor numbers)."""
    return f"rotor {i + 1}"


@dataclass(frozen=True)
class IntervalStatistics:
    """Per interval k and source s: ``chi2`` (K, S) Σ of squared whitened residuals and ``dof`` (K, S) its
    degrees of freedom (0 where the source has no data); ``sources`` (S,) the names."""

    sources: tuple[str, ...]
    chi2: np.ndarray
    dof: np.ndarray


Track = dict[int, np.ndarray] | list[dict[int, np.ndarray]]
"""Calibration variables' estimates (key → value): one for every state, or one per state."""


def track_at(track: Track, k: int) -> dict[int, np.ndarray]:
    """The calibration variables' estimates that state k used."""
    return track[k] if isinstance(track, list) else track


def _power_rows(builder: GraphBuilder, wind: np.ndarray, track: Track, n: int):
    """Σ e² and counts (K, n) of the rotors' whitened power residuals at ``wind``, without Huber weights, over the
    samples in the normal working state there: the power model from :func:`.power_at.runs`, the evaluation the
    considers and the rotors' reference sums share (each interval's wind folded in as the factor's kernel sums it,
    so the residuals are the factors' own)."""
    from factorwind.estimation.power_at import runs  # power_at imports stacked_power from here

    K = builder.inputs.n_states
    sums, counts = np.zeros((K, n)), np.zeros((K, n))
    stacked = stacked_power(builder.inputs)
    if stacked is None:
        return sums, counts
    if builder.chains.power_gain:  # per-epoch gains from the track: the blocks one by one
        return _power_rows_with_gain(builder, wind, track, sums, counts)
    block, k_all = stacked
    for at in runs(builder.inputs, wind):
        first = int(np.searchsorted(k_all, at.start))
        run = slice(first, first + len(at.interval))
        sigma = block.sigma[run]
        if block.sigma_rest is not None:  # the split σ at unit gain, as the factor evaluates it
            assert block.speed_meas is not None and block.vh_speed is not None
            sigma = np.hypot(block.sigma_rest[run], block.speed_meas[run] - at.ev.dp_dvh * block.vh_speed[run])
        e2 = ((at.ev.p - block.p_meas[run]) / sigma) ** 2
        use = at.ev.state == NORMAL
        rotor = np.zeros(len(e2), dtype=int) if at.rotor is None else at.rotor
        cell = (at.interval * n + rotor)[use]
        sums += np.bincount(cell, weights=e2[use], minlength=K * n).reshape(K, n)
        counts += np.bincount(cell, minlength=K * n).reshape(K, n)
    return sums, counts


def _power_rows_with_gain(builder: GraphBuilder, wind: np.ndarray, track: Track, sums: np.ndarray,
                          counts: np.ndarray):
    for k, block in enumerate(builder.inputs.power):
        if block is None:
            continue
        gain = track_at(track, k).get(POWER_GAIN.key(int(builder.epoch[k])))
        operating = builder.operating_point(k, wind[k])
        e, _, _ = whitened_residual(replace(block, huber_k=None), wind[k], gain, operating)
        rotor = np.zeros(len(block), dtype=int) if block.rotor is None else block.rotor
        use = operating.active if operating is not None else np.ones(len(block), bool)
        np.add.at(sums[k], rotor[use], e[use] ** 2)
        np.add.at(counts[k], rotor[use], 1.0)
    return sums, counts


_STACKED: dict[int, tuple[weakref.ref, tuple[PowerBlock, np.ndarray] | None]] = {}

_SAMPLE_FIELDS = ("world_to_rotor", "rotor_motion", "v_h", "p_meas", "sigma", "area", "rotor", "sigma_rest",
                  "speed_meas", "vh_speed")


def stacked_power(inputs: GraphInputs) -> tuple[PowerBlock, np.ndarray] | None:
    """Every interval's power samples as one block, and each sample's interval (m,), or None without power;
    kept per ``inputs`` (which never change once built)."""
    hit = _STACKED.get(id(inputs))
    if hit is not None and hit[0]() is inputs:
        return hit[1]
    blocks = [(k, b) for k, b in enumerate(inputs.power) if b is not None and len(b)]
    out = None
    if blocks:
        first = blocks[0][1]
        arrays: dict[str, np.ndarray | None] = {
            name: np.concatenate([getattr(b, name) for _, b in blocks])
            for name in _SAMPLE_FIELDS if all(getattr(b, name) is not None for _, b in blocks)}
        if "rotor" not in arrays:
            arrays["rotor"] = None
        for name in ("sigma_rest", "speed_meas", "vh_speed"):
            arrays.setdefault(name, None)
        block = replace(first, **arrays)
        out = block, np.concatenate([np.full(len(b), k) for k, b in blocks])
    key = id(inputs)
    _STACKED[key] = (weakref.ref(inputs, lambda _, key=key: _STACKED.pop(key, None)), out)  # type: ignore[misc]
    return out


def drag_residual_rows(builder: GraphBuilder, wind: np.ndarray, track: Track, contact: bool = True) -> np.ndarray:
    """(K,3) the force drag models' residual s ⊙ (A W − b + f) − f + β + q(v̄; c) + C (body FRD, N) at ``wind``
    (:func:`factors.drag_factor.drag_residual_with_parameters`, with the contact force C from ``track`` where the
    graph holds one, unless ``contact`` is False), NaN where an interval has no drag factor; vectorised over the
    intervals."""
    d, K = builder.inputs.drag, builder.inputs.n_states
    r = np.full((K, 3), np.nan)
    if d is None:
        return r
    ok = np.flatnonzero(d.ok)
    extra = np.zeros((len(ok), 12))  # β, s, c, C per interval
    extra[:, 3:9] = builder.initial(DRAG_PARAMETERS.key(0))[None, :] if builder.chains.drag_parameters else \
        np.r_[np.ones(3), builder.quad][None, :]
    for row, k in enumerate(ok):
        at, j = track_at(track, int(k)), int(builder.epoch[k])
        if builder.chains.force_bias and FORCE_BIAS.key(j) in at:
            extra[row, :3] = at[FORCE_BIAS.key(j)]
        if builder.chains.drag_parameters and DRAG_PARAMETERS.key(j) in at:
            extra[row, 3:9] = at[DRAG_PARAMETERS.key(j)]
        if contact and builder.has_contact(int(k)) and CONTACT.key(builder.k0 + int(k)) in at:
            extra[row, 9:] = at[CONTACT.key(builder.k0 + int(k))]
    w, f = wind[ok], (np.zeros((len(ok), 3)) if d.force is None else d.force[ok])
    lin = np.einsum("kij,kj->ki", d.A[ok], w) - d.b[ok] + f
    v = np.einsum("kji,kj->ki", d.R_bn[ok], d.velocity[ok] - w)  # body-frame air-relative velocity
    quad = -extra[:, 6:9] * v * np.linalg.norm(v, axis=1, keepdims=True)
    r[ok] = extra[:, 3:6] * lin - f + extra[:, :3] + quad + extra[:, 9:]
    return r


def _drag_rows(builder: GraphBuilder, wind: np.ndarray, track: Track):
    K = builder.inputs.n_states
    d = builder.inputs.drag
    if d is not None and builder.drag_model.force_model:
        r = drag_residual_rows(builder, wind, track)
        ok = np.asarray(d.ok, bool)
        chi = np.where(ok, np.sum((np.nan_to_num(r) / np.where(ok[:, None], d.sigma, 1.0)) ** 2, axis=1), 0.0)
        return chi, np.where(ok, 3.0, 0.0)
    out, dof = np.zeros(K), np.zeros(K)
    for k in range(K):  # other drag models: their factors' own errors
        factor = builder.drag_factor(k)
        if factor is None:
            continue
        values = gtsam.Values()
        for key in factor.keys():
            if key == WIND.key(builder.k0 + k):
                values.insert(key, wind[k])
            elif key in track_at(track, k):
                values.insert(key, track_at(track, k)[key])
            else:
                values.insert(key, builder.initial(key))
        out[k], dof[k] = 2.0 * factor.error(values), factor.dim()
    return out, dof


@dataclass(frozen=True)
class PowerSums:
    """Per interval and rotor: Σ e_j² of the whitened power residuals and the sample count m."""

    sums: np.ndarray
    counts: np.ndarray


def interval_statistics(builder: GraphBuilder, wind: np.ndarray,
                        track: Track) -> tuple[IntervalStatistics, PowerSums | None]:
    """The drag χ² per interval and the power sums per rotor at the estimate ``wind`` (K,3) NED m/s.

    ``track``: the calibration variables' estimates (key → value); missing ones take the chain's prior mean.
    """
    names: list[str] = []
    columns, dofs = [], []
    power = None
    if builder.inputs.has_power:
        sums, counts = _power_rows(builder, wind, track, builder.n)
        power = PowerSums(sums, counts)
    if builder.inputs.drag is not None:
        c, d = _drag_rows(builder, wind, track)
        names.append(DRAG)
        columns.append(c)
        dofs.append(d)
    K = builder.inputs.n_states
    stats = IntervalStatistics(tuple(names), np.column_stack(columns) if columns else np.zeros((K, 0)),
                               np.column_stack(dofs) if dofs else np.zeros((K, 0)))
    return stats, power


def window_sum(x: np.ndarray, width: int, causal: bool) -> np.ndarray:
    """Σ of ``x`` (K, ...) over a window of ``width`` intervals: trailing (causal) or centred, cut at the ends."""
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    k = np.arange(len(x))
    first = k - (width - 1) if causal else k - (width - 1) // 2
    return c[np.minimum(first + width, len(x))] - c[np.maximum(first, 0)]


@dataclass(frozen=True)
class ConsistencyTest:
    """Windowed test ratios per interval: ``ratio`` (K, S) χ²/gate (NaN without data), ``variance_ratio``
    (K, S) χ²/dof, ``sources`` (S,) names; ``fails`` (K, S) where ratio > 1."""

    sources: tuple[str, ...]
    ratio: np.ndarray
    variance_ratio: np.ndarray

    @property
    def fails(self) -> np.ndarray:
        return np.nan_to_num(self.ratio, nan=0.0) > 1.0

    def column(self, name: str) -> int | None:
        """The index of source ``name``, or None."""
        return self.sources.index(name) if name in self.sources else None


def windowed_test(stats: IntervalStatistics, power: PowerSums | None, width: int, causal: bool,
                  false_alarm: float, power_gate: float) -> ConsistencyTest:
    """The test ratios of every source over windows of ``width`` intervals.

    Drag: χ² / its quantile at ``false_alarm``.  Power, per rotor: the mean e² over the window /
    ``power_gate`` (σ² per sample; see the module's docstring for why not a χ² quantile).
    """
    from scipy.special import chdtri  # the χ² quantile (scipy.stats would take 0.7 s to import)

    chi, dof = window_sum(stats.chi2, width, causal), window_sum(stats.dof, width, causal)
    with np.errstate(invalid="ignore", divide="ignore"):
        gate = np.where(dof > 0, chdtri(np.maximum(dof, 1), false_alarm), np.nan)
        ratio = np.where(dof > 0, chi / gate, np.nan)
        variance = np.where(dof > 0, chi / np.maximum(dof, 1), np.nan)
    names = list(stats.sources)
    if power is not None:
        s, m = window_sum(power.sums, width, causal), window_sum(power.counts, width, causal)
        with np.errstate(invalid="ignore", divide="ignore"):
            pv = np.where(m > 0, s / np.maximum(m, 1.0), np.nan)
        names = [rotor_source(i) for i in range(s.shape[1])] + names
        ratio, variance = np.hstack([pv / power_gate, ratio]), np.hstack([pv, variance])
    return ConsistencyTest(tuple(names), ratio, variance)


def widen(covariance: np.ndarray, test: ConsistencyTest) -> tuple[np.ndarray, np.ndarray]:
    """``covariance`` (K,3,3) scaled per interval by the largest χ²/dof of the sources failing there (≥ 1).

    Returns the widened covariance and the factor (K,).
    """
    scale = np.where(test.fails, np.nan_to_num(test.variance_ratio, nan=1.0), 1.0).max(axis=1, initial=1.0)
    return covariance * scale[:, None, None], scale


def interval_flags(test: ConsistencyTest) -> list[list[str]]:
    """Per interval the flags of the sources failing there (``"rotor 3 inconsistent"``)."""
    fails = test.fails
    return [[f"{test.sources[s]} inconsistent" for s in np.flatnonzero(row)] for row in fails]
