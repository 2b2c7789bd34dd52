"""The estimate's judge: sensor faults, inconsistent sources, contact flags, and what they do to the estimate.

After a solve (:mod:`.run`), :func:`judge` takes the windowed tests of :mod:`.consistency` and the
frozen-telemetry test of :func:`frozen_rotors` and decides per wind-state interval k:

* a rotor whose raw ESC current or speed repeats one value for ``consistency.frozen_seconds``
  (a stuck or zero-filled channel), or whose power test fails while the other rotors' pass
  (its mean e² above ``consistency.rotor_outlier`` × their median), has a sensor fault: flagged
  ``"rotor i current frozen"`` / ``"rotor i inconsistent"`` and its power samples excluded in a
  second solve (``excluded``; a frozen reading from its onset, known once it is found), the other
  rotors' power referred to the estimate all rotors gave before (:mod:`.rotor_reference`);
* drag failing together with most rotors, or within one window before they fail:
  ``"contact"`` (the power factors do not depend on an external force, the drag factors do: the
  wind the drag pulls the estimate to is not the power's);
  drag failing while the power agrees is the estimate lagging a wind change: wind, not flagged;
* drag failing without power: ``"ambiguous: contact or wind"``; the estimate stays the drag's
  reading and its covariance also covers the reading that takes the contact (:func:`cover_both`);
* a contact's drag is down-weighted in the next solve: its σ in the interval times
  √(observed variance ratio), so that a contact force does not become wind (nor a force bias or
  power gain through it); the wind there then rests on the power factors and the wind process,
  and its covariance says so;
* every other failing source that stays in the graph widens the interval's covariance by its
  observed variance ratio.

Online the tests use trailing windows and the calibration values each update knew; every decision
at k uses data up to k, except that a contact episode is dated back to where the drag began
failing, at most one window before the power's verdict (those estimates are then not what a live
estimator would have given at the time).  The first ``solver.lag`` s are not judged (the wind
state is still converging from its prior).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.consistency import (
    DRAG,
    IntervalStatistics,
    PowerSums,
    Track,
    interval_statistics,
    rotor_source,
    window_sum,
    windowed_test,
)
from factorwind.estimation.inputs import GraphInputs, state_index
from factorwind.estimation.rotor_reference import referred_power, with_power_scaled

if TYPE_CHECKING:
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.flightlog.flight import Flight

CONTACT = "contact"
AMBIGUOUS = "ambiguous: contact or wind"


@dataclass(frozen=True)
class Episode:
    """A run of intervals carrying one flag: from ``start`` to ``end`` (s since the flight's start)."""

    flag: str
    start: float
    end: float


@dataclass
class Verdict:
    """Per interval: ``flags`` (K lists of strings), the covariance ``scale`` (K,) to apply, the rotors
    ``excluded`` (K, n) bool from the power factors, the drag σ's ``drag_scale`` (K,) for a second solve;
    and the flags' ``episodes``."""

    flags: list[list[str]]
    scale: np.ndarray
    excluded: np.ndarray
    drag_scale: np.ndarray
    episodes: list[Episode] = field(default_factory=list)
    # (K, n) factors on the remaining rotors' measured power while a rotor is excluded (:mod:`.rotor_reference`)
    power_scale: np.ndarray | None = None

    def asks_more(self, applied: Verdict | None, contact_state: bool = False) -> bool:
        """Whether this verdict excludes power samples ``applied`` does not, or down-weights drag again (with
        ``contact_state``: takes an interval for a contact that ``applied`` did not)."""
        new = self.excluded if applied is None else self.excluded & ~applied.excluded
        contact = self.drag_scale > 1.0
        if contact_state and applied is not None:
            contact &= ~(applied.drag_scale > 1.0)
        return bool(new.any() or contact.any())

    def merged(self, later: Verdict) -> Verdict:
        """What to apply after ``later``'s solve: both verdicts' exclusions, each drag σ scaled by both."""
        flags = [sorted(set(a) | set(b)) for a, b in zip(self.flags, later.flags, strict=True)]
        power_scale = later.power_scale if self.power_scale is None else self.power_scale
        if self.power_scale is not None and later.power_scale is not None:  # the later reference where it has one
            power_scale = np.where(later.power_scale != 1.0, later.power_scale, self.power_scale)
        return Verdict(flags, later.scale, self.excluded | later.excluded, self.drag_scale * later.drag_scale,
                       power_scale=power_scale)


def _run_lengths(x: np.ndarray, t: np.ndarray, causal: bool) -> np.ndarray:
    """Per sample of ``x`` (N,), how long (s) its value has repeated (causal) or its run of equal values lasts."""
    new = np.r_[True, x[1:] != x[:-1]]
    run = np.cumsum(new) - 1
    start = t[np.flatnonzero(new)][run]
    if causal:
        return t - start
    last = np.r_[np.flatnonzero(new)[1:] - 1, len(x) - 1]
    return t[last][run] - start


def frozen_rotors(flight: Flight, inputs: GraphInputs, seconds: float, causal: bool) -> dict[str, np.ndarray]:
    """Intervals (K, n) bool where a rotor's raw ESC ``current`` or ``rotor_speed`` has been frozen ≥ ``seconds``."""
    esc = flight.esc
    if esc is None or not inputs.has_power:
        return {}
    times = {name: [esc.t[_run_lengths(x[:, i], esc.t, causal) >= seconds] for i in range(x.shape[1])]
             for name, x in ((n, np.asarray(getattr(esc, n), dtype=float)) for n in FROZEN_READINGS)}
    return frozen_masks(times, inputs.t_start[0], inputs.dt, inputs.n_states, inputs.power_delay)


FROZEN_READINGS = ("current", "rotor_speed")


def frozen_masks(times: dict[str, list[np.ndarray]], t0: float, dt: float, n_states: int,
                 power_delay: float) -> dict[str, np.ndarray]:
    """(K, n) bool per reading: the intervals of the grid (first start ``t0``, ``dt``, ``n_states``) that hold
    a frozen sample, from each rotor's frozen sample times ``times[name][i]`` (s, ESC clock: ``power_delay``
    before the interval the sample's power belongs to)."""
    out = {}
    for name, rotors in times.items():
        mask = np.zeros((n_states, len(rotors)), bool)
        for i, t in enumerate(rotors):
            mask[state_index(t - power_delay, t0, dt, n_states), i] = True
        out[name] = mask
    return out


def reweighted(inputs: GraphInputs, verdict: Verdict, scale_drag: bool = True) -> GraphInputs:
    """A copy of ``inputs`` without the excluded rotors' power samples and with the drag σ scaled per interval
    (not with ``scale_drag`` False: a contact-force state takes the contact instead, :mod:`.contact`)."""
    out = without_rotors(inputs, verdict.excluded)
    if verdict.power_scale is not None:
        out = with_power_scaled(out, verdict.power_scale)
    d = inputs.drag
    if scale_drag and d is not None and np.any(verdict.drag_scale > 1.0):
        s = verdict.drag_scale
        out = replace(out, drag=replace(d, sigma=d.sigma * s[:, None], accel_sigma=d.accel_sigma * s[:, None]))
    return out


def without_rotors(inputs: GraphInputs, excluded: np.ndarray) -> GraphInputs:
    """A copy of ``inputs`` whose power blocks drop the samples of the rotors ``excluded`` (K, n) per interval."""
    power = list(inputs.power)
    for k in np.flatnonzero(excluded.any(axis=1)):
        block = power[k]
        if block is None or block.rotor is None:
            continue
        keep = ~excluded[k][block.rotor]
        if keep.all():
            continue
        arrays = {name: getattr(block, name)[keep] for name in ("world_to_rotor", "rotor_motion", "v_h", "p_meas",
                                                                "sigma", "area", "rotor", "sigma_rest", "speed_meas",
                                                                "vh_speed") if getattr(block, name) is not None}
        power[k] = replace(block, **arrays) if keep.any() else None
    return replace(inputs, power=power)


def from_onset(mask: np.ndarray, width: int) -> np.ndarray:
    """``mask`` (K, n) with each run of True extended ``width`` intervals back: a frozen reading found once it
    has repeated for ``width`` intervals began that long before (its onset is known in hindsight)."""
    out = mask.copy()
    for s in range(1, min(width, len(mask)) + 1):
        out[:-s] |= mask[s:]
    return out


def cover_both(covariance: np.ndarray, flags: list[list[str]], drag_wind: np.ndarray,
               wind: np.ndarray) -> np.ndarray:
    """``covariance`` (K,3,3) plus d dᵀ, d = ``drag_wind`` − ``wind`` (K,3) NED m/s, where an interval is flagged
    ambiguous: one σ then reaches from the estimate (a contact) to the wind that the drag alone reads."""
    out = covariance.copy()
    amb = np.array([AMBIGUOUS in row for row in flags], dtype=bool)
    d = drag_wind[amb] - wind[amb]
    out[amb] += d[:, :, None] * d[:, None, :]
    return out


def episodes(flags: list[list[str]], inputs: GraphInputs) -> list[Episode]:
    """The runs of consecutive intervals carrying each flag, in order of their start."""
    return flag_runs(flags, inputs.t_start, inputs.t_end)


def flag_runs(flags: list[list[str]], t_start: np.ndarray, t_end: np.ndarray) -> list[Episode]:
    """:func:`episodes` on the grid ``t_start``, ``t_end`` (K,) s."""
    out = []
    for flag in sorted({f for row in flags for f in row}):
        on = np.array([flag in row for row in flags])
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            out.append(Episode(flag, float(t_start[a]), float(t_end[b - 1])))
    return sorted(out, key=lambda e: (e.start, e.flag))


def _rotor_decisions(test, n: int, outlier: float) -> np.ndarray:
    """(K, n) bool: rotors whose power test fails while they stand out from the others."""
    if n == 0:
        return np.zeros((len(test.ratio), 0), bool)
    v = test.variance_ratio[:, :n]
    seen = np.isfinite(v)
    typical = np.full((len(v), 1), np.inf)
    rows = seen.any(axis=1)
    typical[rows, 0] = np.nanmedian(v[rows], axis=1)
    return test.fails[:, :n] & (np.nan_to_num(v) > outlier * typical)


def _contact(fails: np.ndarray, excluded: np.ndarray, present: np.ndarray, d: int, n: int,
             applied: Verdict | None, width: int) -> np.ndarray:
    """(K,) bool: intervals whose failing drag is taken for a contact (and down-weighted).

    An episode starts where the drag fails and most rotors with data fail too: the wind that
    follows the drag is not the one the power (independent of contacts) sees.  Where the power
    agrees with the drag-following wind, the drag fails only because the estimate lags a wind
    change: that is wind.  Without power the two cannot be told apart (ambiguous) and every failing
    interval counts.  An episode goes on while the drag fails next to where it was down-weighted.
    """
    drag = fails[:, d]
    if n:
        failing = (fails[:, :n] & ~excluded).sum(axis=1)
        power_fails = failing * 2 > (present & ~excluded).sum(axis=1)
        # a push is taken up by the wind estimate within a few updates; the power fails once it has
        # been (a wind change it would agree with): the episode starts where the drag began failing,
        # at most one window before the power did
        recent = window_sum(drag.astype(float)[:, None], width, True)[:, 0] > 0
        onset = (drag | recent) & power_fails
        soon = window_sum(onset[::-1].astype(float)[:, None], width, True)[::-1, 0] > 0
        onset |= drag & soon
    else:
        onset = drag
    if applied is None:
        return onset
    before = applied.drag_scale > 1.0
    near = before | np.r_[False, before[:-1]]
    return onset | (drag & near)


def judge(builder: GraphBuilder, wind: np.ndarray, track: Track, cfg: EstimatorConfig,
          causal: bool, frozen: dict[str, np.ndarray], applied: Verdict | None = None) -> Verdict:
    """The verdict on the estimate ``wind`` (K,3) NED m/s of ``builder``'s graph (see the module docstring);
    ``applied``: what the solve had excluded and down-weighted (contact episodes go on next to it)."""
    stats, power = interval_statistics(builder, wind, track)
    verdict = decide(stats, power, builder.inputs.t_start, builder.inputs.t_end, cfg, causal, frozen, applied)
    if verdict.excluded.any():
        verdict.power_scale = referred_power(builder, wind, track, verdict.excluded, cfg.consistency.reference_seconds)
    return verdict


def decide(stats: IntervalStatistics, power: PowerSums | None, t_start: np.ndarray, t_end: np.ndarray,
           cfg: EstimatorConfig, causal: bool, frozen: dict[str, np.ndarray], applied: Verdict | None = None,
           t_first: float | None = None, frozen_excluded: np.ndarray | None = None) -> Verdict:
    """The verdict from the per-interval statistics (:func:`.consistency.interval_statistics`, K rows, which may
    be concatenated block by block) on the interval grid ``t_start``, ``t_end`` (K,) s, without the other rotors'
    power reference (:func:`judge` adds it where a rotor is excluded).  ``t_first``: the flight's first interval
    start (default ``t_start[0]``), from which the first ``solver.lag`` s are not judged; ``frozen_excluded``
    (K, n): the frozen readings' exclusion when found beforehand (a block of a flight whose readings are known)."""
    c, K = cfg.consistency, len(t_start)
    width = max(1, int(round(c.window * cfg.state_rate)))
    test = windowed_test(stats, power, width, causal, c.false_alarm, c.power_gate)
    n = 0 if power is None else power.sums.shape[1]
    judged = t_start - (t_start[0] if t_first is None else t_first) >= cfg.solver.lag
    fails = test.fails & judged[:, None]
    outlier = _rotor_decisions(test, n, c.rotor_outlier) & judged[:, None]
    excluded = outlier.copy()
    onset = int(np.ceil(c.frozen_seconds * cfg.state_rate - 1e-9)) if causal else 0
    for mask in frozen.values():
        excluded |= from_onset(mask, onset)
    if frozen_excluded is not None:
        excluded |= frozen_excluded
    flags: list[list[str]] = [[] for _ in range(K)]
    for name, mask in frozen.items():
        for k, i in zip(*np.nonzero(mask), strict=True):
            flags[k].append(f"{rotor_source(i)} {name.replace('_', ' ')} frozen")
    for k, i in zip(*np.nonzero(outlier & ~excluded_by(frozen, outlier.shape)), strict=True):
        flags[k].append(f"{rotor_source(i)} inconsistent")
    d, drag_scale = test.column(DRAG), np.ones(K)
    widened = fails.copy()
    widened[:, :n] &= ~excluded
    if d is not None:
        contact = _contact(fails, excluded, np.isfinite(test.ratio[:, :n]), d, n, applied, width)
        for k in np.flatnonzero(contact):
            flags[k].append(CONTACT if n else AMBIGUOUS)
        drag_scale = np.where(contact, np.sqrt(np.nan_to_num(test.variance_ratio[:, d], nan=1.0)), 1.0)
        widened[contact, d] = False  # down-weighted instead
    scale = np.where(widened, np.nan_to_num(test.variance_ratio, nan=1.0), 1.0).max(axis=1, initial=1.0)
    return Verdict(flags, scale, excluded, np.maximum(drag_scale, 1.0), flag_runs(flags, t_start, t_end))


def excluded_by(frozen: dict[str, np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """(K, n) bool: where any frozen-telemetry mask is set."""
    out = np.zeros(shape, bool)
    for mask in frozen.values():
        out |= mask
    return out
