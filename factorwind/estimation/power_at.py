"""The power model of every interval's samples at that interval's estimated wind, in one compiled call.

What the passes after a solve ask of each interval (the considers' slopes, the rotors' reference sums):
:func:`factors.power_factor.power_model` per interval, here over all of an input's samples at once (the
stacked samples of :func:`.consistency.stacked_power`) with each interval's wind folded into its samples'
rotor motion, v = motion − R W summed as the kernel sums it, and the model run at zero wind, which gives the
per-interval calls' numbers bit for bit.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from factors.momentum import NORMAL, VORTEX_RING, WINDMILL
from factors.power_factor import PowerEvaluation, evaluate_power
from factorwind.estimation.consistency import stacked_power
from factorwind.estimation.inputs import GraphInputs

if TYPE_CHECKING:
    from factorwind.estimation.summary import PowerCounts


class PowerAtEstimates(NamedTuple):
    """``ev``: the evaluations of all samples (full Jacobian ∂P/∂W, W/(m/s), horizontal columns too), the
    intervals' one after the other; ``bounds`` (K + 1,): interval k's samples are ev[bounds[k]:bounds[k+1]]
    (none where it has no power block); ``rotor`` (m,) each sample's rotor."""

    ev: PowerEvaluation
    bounds: np.ndarray
    rotor: np.ndarray | None
    interval: np.ndarray  # (m,) each sample's interval


# the last evaluation: the considers and the judge's reference sums ask for the same block at the same winds
_LAST: list = [None, None, None]


def power_at_estimates(inputs: GraphInputs, wind: np.ndarray) -> PowerAtEstimates | None:
    """The power model at ``wind`` (K,3) NED m/s of every interval of ``inputs``; None without power samples."""
    wind = np.asarray(wind, dtype=float)
    ref, last_wind, last = _LAST
    if ref is not None and ref() is inputs and last_wind.shape == wind.shape and np.array_equal(
            last_wind, wind, equal_nan=True):
        return last
    out = _evaluated(inputs, wind)
    _LAST[:] = [weakref.ref(inputs), wind.copy(), out]
    return out


def _evaluated(inputs: GraphInputs, wind: np.ndarray) -> PowerAtEstimates | None:
    stacked = stacked_power(inputs)
    if stacked is None:
        return None
    block, k = stacked
    w = np.asarray(wind, dtype=float)[k]
    W2R = block.world_to_rotor
    turned = (W2R[:, :, 0] * w[:, None, 0] + W2R[:, :, 1] * w[:, None, 1]) + W2R[:, :, 2] * w[:, None, 2]
    moved = block.__class__(W2R, block.rotor_motion - turned, block.v_h, block.p_meas, block.sigma, block.area,
                            block.rho)
    bounds = np.searchsorted(k, np.arange(inputs.n_states + 1))
    return PowerAtEstimates(evaluate_power(moved, np.zeros(3)), bounds, block.rotor, k)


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
    at = power_at_estimates(inputs, judged)
    st = np.zeros(0, dtype=np.int8) if at is None else at.ev.state
    return PowerCounts(inputs.counts.power_samples, inputs.counts.power_invalid or 0, int(np.sum(st == NORMAL)),
                       int(np.sum(st == VORTEX_RING)), int(np.sum(st == WINDMILL)))
