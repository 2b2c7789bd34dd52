"""The power model of every interval's samples at that interval's estimated wind, in one compiled call.

What the passes after a solve ask of each interval (the considers' slopes, the rotors' reference sums, the
operating-state counts): :func:`factors.power_factor.power_model` per interval, here over a run of
intervals' samples at once (the stacked samples of :func:`.consistency.stacked_power`) with each interval's
wind folded into its samples' rotor motion, v = motion − R W summed as the kernel sums it, and the model run
at zero wind, which gives the per-interval calls' numbers bit for bit.  Runs of at most :data:`CHUNK`
intervals: a windowed block is one run, a whole flight several (their memory stays a run's).
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from factors.momentum import NORMAL, VORTEX_RING, WINDMILL
from factors.power_factor import PowerEvaluation, evaluate_power
from factorwind.estimation.consistency import stacked_power
from factorwind.estimation.inputs import GraphInputs

if TYPE_CHECKING:
    from factorwind.estimation.summary import PowerCounts

CHUNK = 1200  # intervals per evaluation: a 60 s block up to 20 wind states per second is one
"""The most intervals one evaluation covers."""


class PowerAtEstimates(NamedTuple):
    """Intervals ``start`` .. ``start + len(bounds) − 2`` evaluated: ``ev`` of their samples one after the other
    (full Jacobian ∂P/∂W, W/(m/s), horizontal columns too); interval k's samples are
    ev[bounds[k − start]:bounds[k − start + 1]] (none where it has no power block); ``rotor`` (m,) each
    sample's rotor (None when the blocks carry none) and ``interval`` (m,) its interval."""

    start: int
    ev: PowerEvaluation
    bounds: np.ndarray
    rotor: np.ndarray | None
    interval: np.ndarray


# the last evaluation: the considers and the judge's reference sums ask for the same block at the same winds
_LAST: list = [None, None, None]


def power_at_estimates(inputs: GraphInputs, wind: np.ndarray, start: int = 0, stop: int | None = None
                       ) -> PowerAtEstimates | None:
    """The power model at ``wind`` (K,3) NED m/s of intervals ``start`` .. ``stop`` − 1 of ``inputs`` (default:
    to the end, at most :data:`CHUNK` of them); None without power samples."""
    stop = inputs.n_states if stop is None else stop
    if stop - start > CHUNK:
        raise ValueError(f"power_at_estimates: {stop - start} intervals, at most {CHUNK} at a time")
    part = np.array(wind[start:stop], dtype=float)
    ref, key, last = _LAST
    if ref is not None and ref() is inputs and key[0] == start and key[1].shape == part.shape and np.array_equal(
            key[1], part, equal_nan=True):
        return last
    out = _evaluated(inputs, part, start, stop)
    _LAST[:] = [weakref.ref(inputs), (start, part), out]
    return out


def _evaluated(inputs: GraphInputs, part: np.ndarray, start: int, stop: int) -> PowerAtEstimates | None:
    stacked = stacked_power(inputs)
    if stacked is None:
        return None
    block, k_all = stacked
    edges = np.searchsorted(k_all, np.arange(start, stop + 1))
    run = slice(int(edges[0]), int(edges[-1]))
    k = k_all[run]
    w = part[k - start]
    W2R = block.world_to_rotor[run]
    turned = (W2R[:, :, 0] * w[:, None, 0] + W2R[:, :, 1] * w[:, None, 1]) + W2R[:, :, 2] * w[:, None, 2]
    moved = block.__class__(W2R, block.rotor_motion[run] - turned, block.v_h[run], block.p_meas[run],
                            block.sigma[run], block.area[run], block.rho)
    return PowerAtEstimates(start, evaluate_power(moved, np.zeros(3)), edges - edges[0],
                            None if block.rotor is None else block.rotor[run], k)


def runs(inputs: GraphInputs, wind: np.ndarray) -> Iterator[PowerAtEstimates]:
    """:func:`power_at_estimates` of every interval of ``inputs``, :data:`CHUNK` at a time."""
    for a in range(0, inputs.n_states, CHUNK):
        at = power_at_estimates(inputs, wind, a, min(inputs.n_states, a + CHUNK))
        if at is not None:
            yield at


def power_counts(inputs: GraphInputs, wind: np.ndarray) -> PowerCounts | None:
    """:func:`.run.power_counts` (power samples per operating state at the estimate ``wind`` (K,3)) from one
    evaluation: a vertical-only block's states are judged with the horizontal wind zero, as
    :func:`factors.power_factor.operating_states` judges them."""
    from factorwind.estimation.summary import PowerCounts  # summary imports the considers, which import this

    if inputs.counts.power_samples is None:
        return None
    vertical_only = np.array([b is not None and not b.horizontal for b in inputs.power])
    judged = np.array(wind, dtype=float)
    judged[vertical_only, :2] = 0.0
    counts = np.zeros(3, dtype=int)
    for at in runs(inputs, judged):
        counts += [int(np.sum(at.ev.state == s)) for s in (NORMAL, VORTEX_RING, WINDMILL)]
    return PowerCounts(inputs.counts.power_samples, inputs.counts.power_invalid or 0, *(int(c) for c in counts))
