"""The rotors left after an exclusion, referred to the estimate all rotors gave before it.

Each rotor's power model has its own error (its figure of merit, its motor model): at the wind
that all n rotors agree on, one rotor's power residuals have a non-zero mean and the others'
mean cancels it.  When a faulty rotor's samples are excluded (:mod:`.monitor`), the remaining
rotors' errors no longer cancel and the vertical wind moves by what the excluded rotor held, as
much with the rotor's samples dropped from a fault-free flight as with the fault
(docs/estimator.md measures it).  So the remaining rotors' measured power is referred to the all-rotor
estimate: over ``consistency.reference_seconds`` before the exclusion starts (intervals with no
rotor excluded), rotor i's ratio Σ g_i P_model,i / Σ P_meas,i at the estimate (the ratio that
makes its mean residual zero there) over the same ratio of all the rotors together, r_i, and
during the exclusion its P_meas (and its σ with it) is multiplied by r_i.  Dividing by the
rotors' common ratio keeps what they share (the estimate's own error over the reference: online,
the filtered wind lags, and a ratio taken against it would carry that lag through the whole
exclusion) and removes only their differences, so the remaining rotors keep the vertical wind
all of them gave.  This is the power-gain chain's correction (gain = FM_file / FM_true,
:func:`factors.power_factor.whitened_residual`) measured over a window instead of estimated, and
it holds while the rotors' relative errors stay what they were (the same operating range; a
hover's 20 s, not a climb after a hover).  Only the samples before the exclusion are used, so
it is causal.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from factors.momentum import NORMAL
from factorwind.estimation import power_at
from factorwind.estimation.consistency import Track, track_at
from factorwind.estimation.symbols import POWER_GAIN

if TYPE_CHECKING:
    from collections.abc import Callable

    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.inputs import GraphInputs


def _power_sums(builder: GraphBuilder, wind: np.ndarray, track: Track, intervals: np.ndarray):
    """Per interval of ``intervals`` and rotor: Σ g P_model and Σ P_meas (W) over the normal-state samples."""
    n = builder.n
    model, meas = np.zeros((len(intervals), n)), np.zeros((len(intervals), n))
    power = builder.inputs.power
    rows = [(row, int(k)) for row, k in enumerate(intervals) if power[k] is not None and power[k].rotor is not None]
    chunk = power_at.CHUNK
    for c in sorted({k // chunk for _, k in rows}):  # the model at each interval's estimate, a run per call
        at = power_at.power_at_estimates(builder.inputs, wind, c * chunk,
                                         min(builder.inputs.n_states, (c + 1) * chunk))
        assert at is not None and at.rotor is not None  # the intervals have power samples with rotors
        mine = [(row, k - at.start) for row, k in rows if k // chunk == c]
        # the samples of these intervals, in their order; each sample's row
        take = np.concatenate([np.arange(at.bounds[j], at.bounds[j + 1]) for _, j in mine])
        row_of = np.concatenate([np.full(at.bounds[j + 1] - at.bounds[j], row) for row, j in mine])
        p = at.ev.p[take]
        if builder.chains.power_gain:
            gain = np.ones((len(intervals), n))
            for row, j in mine:
                g = track_at(track, at.start + j).get(POWER_GAIN.key(int(builder.epoch[at.start + j])))
                if g is not None:
                    gain[row] = g
            p = p * gain[row_of, at.rotor[take]]
        use = at.ev.state[take] == NORMAL
        cell = (row_of * n + at.rotor[take])[use]
        meas_all = np.concatenate([power[at.start + j].p_meas for _, j in mine])
        # a bincount sums in sample order, as np.add.at does per interval (the same numbers); rows of other
        # runs are zero here
        size = len(intervals) * n
        model += np.bincount(cell, weights=p[use], minlength=size).reshape(len(intervals), n)
        meas += np.bincount(cell, weights=meas_all[use], minlength=size).reshape(len(intervals), n)
    return model, meas


def _runs(on: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def referred_power(builder: GraphBuilder, wind: np.ndarray, track: Track, excluded: np.ndarray,
                   seconds: float) -> np.ndarray:
    """(K, n) factors for the measured power of the rotors not ``excluded`` (K, n) where some rotor is: each
    rotor's Σ g P_model / Σ P_meas over ``seconds`` before the exclusion began, at the estimate ``wind`` (K,3)
    NED m/s, over the same ratio of all rotors; 1 elsewhere, where the reference holds no samples of the
    rotor, and with ``seconds`` 0."""
    if seconds <= 0 or not excluded.any() or not builder.inputs.has_power:
        return np.ones(excluded.shape)
    return referred_from_sums(lambda ref: _power_sums(builder, wind, track, ref), excluded,
                              max(1, int(round(seconds / builder.inputs.dt))))


def power_sums(builder: GraphBuilder, wind: np.ndarray, track: Track) -> tuple[np.ndarray, np.ndarray]:
    """(K, n) Σ g P_model and Σ P_meas (W) of every interval of ``builder``: a block's part of the reference."""
    return _power_sums(builder, wind, track, np.arange(builder.inputs.n_states))


def referred_from_sums(sums: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], excluded: np.ndarray,
                       width: int) -> np.ndarray:
    """:func:`referred_power` from ``sums`` (intervals → their (len, n) Σ g P_model and Σ P_meas) over ``width``
    intervals before each run of exclusions."""
    K, n = excluded.shape
    scale = np.ones((K, n))
    any_out = np.asarray(excluded.any(axis=1), dtype=bool)
    for a, b in _runs(any_out):
        ref = np.arange(max(0, a - width), a)
        ref = ref[~any_out[ref]]
        if len(ref) == 0:
            continue
        model, meas = sums(ref)
        m, p = model.sum(axis=0), meas.sum(axis=0)
        seen = p > 0
        if not seen.any():
            continue
        # relative to all rotors' ratio: the part common to the rotors is the estimate's own error over the
        # reference, which the all-rotor vertical wind carried and the remaining rotors must keep carrying
        ratio = np.where(seen, m / np.where(seen, p, 1.0), 1.0) / (m[seen].sum() / p[seen].sum())
        scale[a:b] = np.where(excluded[a:b], 1.0, ratio)
    return scale


def with_power_scaled(inputs: GraphInputs, scale: np.ndarray | None, sigma: np.ndarray | None = None
                      ) -> GraphInputs:
    """A copy of ``inputs`` whose measured power of rotor i in interval k is multiplied by ``scale`` (K, n), its σ
    by ``scale`` and ``sigma`` (K, n) (None: 1)."""
    if scale is None and sigma is None:
        return inputs
    scale = np.ones_like(sigma) if scale is None else scale
    sigma = np.ones_like(scale) if sigma is None else sigma
    power = list(inputs.power)
    for k in np.flatnonzero(((scale != 1.0) | (sigma != 1.0)).any(axis=1)):
        block = power[k]
        if block is None or block.rotor is None:
            continue
        s, w = scale[k][block.rotor], sigma[k][block.rotor]
        arrays = {name: getattr(block, name) * (s if name == "p_meas" else s * w)
                  for name in ("p_meas", "sigma", "sigma_rest", "speed_meas") if getattr(block, name) is not None}
        power[k] = replace(block, **arrays)
    return replace(inputs, power=power)
