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

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import gtsam
import numpy as np

from factors.power_factor import whitened_residual
from factorwind.estimation.symbols import POWER_GAIN, WIND

if TYPE_CHECKING:
    from factorwind.estimation.graph import GraphBuilder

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
    K = builder.inputs.n_states
    sums, counts = np.zeros((K, n)), np.zeros((K, n))
    for k, block in enumerate(builder.inputs.power):
        if block is None:
            continue
        gain = track_at(track, k).get(POWER_GAIN.key(int(builder.epoch[k]))) if builder.chains.power_gain else None
        operating = builder.operating_point(k, wind[k])
        e, _, _ = whitened_residual(replace(block, huber_k=None), wind[k], gain, operating)
        rotor = np.zeros(len(block), dtype=int) if block.rotor is None else block.rotor
        use = operating.active if operating is not None else np.ones(len(block), bool)
        np.add.at(sums[k], rotor[use], e[use] ** 2)
        np.add.at(counts[k], rotor[use], 1.0)
    return sums, counts


def _drag_rows(builder: GraphBuilder, wind: np.ndarray, track: Track):
    K = builder.inputs.n_states
    out, dof = np.zeros(K), np.zeros(K)
    for k in range(K):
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
    from scipy.stats import chi2  # here: scipy.stats takes a second to import and most runs never test

    chi, dof = window_sum(stats.chi2, width, causal), window_sum(stats.dof, width, causal)
    with np.errstate(invalid="ignore", divide="ignore"):
        gate = np.where(dof > 0, chi2.isf(false_alarm, np.maximum(dof, 1)), np.nan)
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
