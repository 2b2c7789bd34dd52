"""The consistency tests of :mod:`.monitor` on an online estimate made block by block (:mod:`.chunked`).

The judge's per-interval statistics (:func:`.consistency.interval_statistics`: the drag χ² and the rotors'
Σ e² per interval) depend only on each interval's own factors at the estimate and the calibration values
its update knew, so every block computes its own from its own graph, and they are concatenated (K × a few
numbers, like the winds).  Online the tests' windows trail: the covariance scale of a block's intervals is
known once the block is solved, from its statistics and the ``window`` s before it, and is applied before
the consider parameters are added, as the whole-flight run applies it (:func:`.run._consistent_solve`);
the ``/contact`` probability of each interval is computed there too.  Frozen ESC readings are found as
the /esc samples pass (:class:`FrozenReadings`, causal run lengths carried across windows).

At the end :meth:`BlockJudge.verdict` judges the whole flight's statistics.  When it asks for nothing
(no sensor fault, no contact: the usual clean flight), the windowed estimate with the scale applied is
the judged one, equal to the whole-flight run's; when it asks for re-solves (the faulty rotor excluded,
the contact down-weighted or held as a force), those need the whole flight, and the caller solves it
whole (:func:`.chunked.estimate_online_file`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import gtsam
import numpy as np

from factorwind.estimation.consistency import IntervalStatistics, PowerSums, interval_statistics
from factorwind.estimation.contact import ContactSeries, contact_episodes, contact_series
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.monitor import (
    AMBIGUOUS,
    CONTACT,
    FROZEN_READINGS,
    Verdict,
    decide,
    flag_runs,
    from_onset,
    frozen_masks,
    reweighted,
)
from factorwind.estimation.rotor_reference import power_sums, referred_from_sums
from factorwind.estimation.series import WindSeries
from factorwind.estimation.summary import FlagEpisode, GraphSummary
from factorwind.estimation.symbols import CALIBRATION_CHAINS

if TYPE_CHECKING:
    from pathlib import Path

    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.estimation.inputs import GraphInputs
    from factorwind.flightlog.flight import Esc
    from factorwind.vehicle import Vehicle


class FrozenReadings:
    """The /esc samples whose ``current`` or ``rotor_speed`` has repeated one value for ≥ ``seconds`` (causal),
    found window by window: only the frozen samples' times are kept."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.last: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # name → (last value, its run's start) per rotor
        self.times: dict[str, list[list[np.ndarray]]] = {}

    def add(self, esc: Esc | None) -> None:
        """Take the next window's /esc samples (in time order, after the ones added before)."""
        if esc is None or len(esc.t) == 0:
            return
        t = np.asarray(esc.t, dtype=float)
        for name in FROZEN_READINGS:
            x = np.asarray(getattr(esc, name), dtype=float)
            new = np.ones(x.shape, bool)
            new[1:] = x[1:] != x[:-1]
            before = self.last.get(name)
            if before is not None:
                new[0] = x[0] != before[0]
            first = np.maximum.accumulate(np.where(new, np.arange(len(t))[:, None], -1), axis=0)
            start = np.where(first >= 0, t[np.maximum(first, 0)], np.nan if before is None else before[1][None, :])
            frozen = t[:, None] - start >= self.seconds
            rotors = self.times.setdefault(name, [[] for _ in range(x.shape[1])])
            for i in range(x.shape[1]):
                rotors[i].append(t[frozen[:, i]])
            self.last[name] = (x[-1].copy(), start[-1].copy())

    def masks(self, t0: float, dt: float, n_states: int, power_delay: float) -> dict[str, np.ndarray]:
        """(K, n) bool per reading on the flight's interval grid (:func:`.monitor.frozen_masks`)."""
        times = {name: [np.concatenate(parts) for parts in rotors] for name, rotors in self.times.items()}
        return frozen_masks(times, t0, dt, n_states, power_delay)


def calibration_now(smoother: gtsam.IncrementalFixedLagSmoother, epoch: int,
                    track: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
    """The current ``epoch``'s calibration variables as estimated at this update, ``track`` (key → value) updated
    with the epoch's and the one before's that the window holds (what :func:`.online.run_online` records)."""
    stamps = smoother.timestamps()
    for key in [c.key(j) for c in CALIBRATION_CHAINS for j in (epoch - 1, epoch) if j >= 0]:
        if key in stamps:
            track[key] = smoother.calculateEstimateVector(key)
    return {key: track[key] for key in [c.key(epoch) for c in CALIBRATION_CHAINS] if key in track}


class BlockJudge:
    """The judge's statistics of a flight's blocks, their covariance scales and ``/contact`` probabilities.

    ``applied``: the verdict (K rows) a re-solve applies (faulty rotors' power excluded, the others' referred;
    no contact), with the ``frozen`` readings' masks (K, n) found by the first solve; None for the first solve.
    """

    def __init__(self, cfg: EstimatorConfig, applied: Verdict | None = None,
                 frozen: dict[str, np.ndarray] | None = None) -> None:
        self.cfg, self.applied, self.frozen_masks = cfg, applied, frozen
        self.frozen = FrozenReadings(cfg.consistency.frozen_seconds)
        self.width = max(1, int(round(cfg.consistency.window * cfg.state_rate)))
        self.sources: tuple[str, ...] | None = None
        self.rows: dict[str, list[np.ndarray]] = {}
        self.excluded_samples = 0
        self.frozen_excluded = None
        if frozen:
            onset = int(np.ceil(cfg.consistency.frozen_seconds * cfg.state_rate - 1e-9))
            self.frozen_excluded = np.any([from_onset(mask, onset) for mask in frozen.values()], axis=0)

    def graph_inputs(self, inputs: GraphInputs, k0: int) -> GraphInputs:
        """A block's inputs as the re-solve's graph takes them (:func:`.monitor.reweighted`)."""
        if self.applied is None:
            return inputs
        rows = _rows(self.applied, k0, k0 + inputs.n_states)
        assert rows is not None
        out = reweighted(inputs, rows)
        self.excluded_samples += _power_samples(inputs) - _power_samples(out)
        return out

    def add(self, builder: GraphBuilder, inputs: GraphInputs, wind: np.ndarray, cov: np.ndarray,
            track: list[dict[int, np.ndarray]], t0: float) -> np.ndarray:
        """Take a solved block (its graph, its unweighted ``inputs``, winds (m,3), covariances (m,3,3) and per-state
        calibration values; ``t0`` the flight's first interval start, s); returns the covariance scale (m,)."""
        m = len(wind)
        self._keep("", *interval_statistics(builder, wind, track))
        self._keep_rows(t_start=inputs.t_start, t_end=inputs.t_end)
        first = builder
        if self.applied is not None:  # the flags are the final solution's against the unweighted inputs
            first = GraphBuilder(inputs, self.cfg, builder.vehicle, k0=builder.k0, t0=t0, chains=builder.chains)
            self._keep("u_", *interval_statistics(first, wind, track))
        if inputs.has_power and self.cfg.consistency.reference_seconds > 0:
            self._keep_rows(**dict(zip(("ref_model", "ref_meas"), power_sums(builder, wind, track), strict=True)))
        stats, power, t_start, t_end = self._tail("", m + self.width - 1)
        # the trailing windows reach width − 1 intervals back: the rows before this block decide as they will
        frozen = None if self.frozen_excluded is None else self.frozen_excluded[builder.k0 + m - len(t_start):
                                                                                builder.k0 + m]
        scale = decide(stats, power, t_start, t_end, self.cfg, True, {}, _rows(self.applied, builder.k0 + m -
                       len(t_start), builder.k0 + m), t_first=t0, frozen_excluded=frozen).scale[-m:]
        if self.cfg.consistency.contact_state:
            self._keep_rows(probability=contact_series(first, wind, cov * scale[:, None, None], track, {},
                                                       self.cfg).probability)
        return scale

    def _keep(self, prefix: str, stats: IntervalStatistics, power: PowerSums | None) -> None:
        self.sources = stats.sources
        self._keep_rows(**{prefix + "chi2": stats.chi2, prefix + "dof": stats.dof})
        if power is not None:
            self._keep_rows(**{prefix + "sums": power.sums, prefix + "counts": power.counts})

    def _keep_rows(self, **rows: np.ndarray) -> None:
        for name, x in rows.items():
            self.rows.setdefault(name, []).append(x)

    def _cat(self, name: str, rows: int | None = None) -> np.ndarray:
        """The last ``rows`` rows of ``name`` (all without)."""
        parts, out, n = self.rows[name], [], 0
        for part in reversed(parts):
            if rows is not None and n >= rows:
                break
            out.append(part)
            n += len(part)
        x = np.concatenate(out[::-1])
        return x if rows is None else x[-rows:]

    def _tail(self, prefix: str, rows: int | None = None
              ) -> tuple[IntervalStatistics, PowerSums | None, np.ndarray, np.ndarray]:
        """The statistics of the last ``rows`` intervals (all without), and their grid."""
        assert self.sources is not None
        power = PowerSums(self._cat(prefix + "sums", rows), self._cat(prefix + "counts", rows)) \
            if prefix + "sums" in self.rows else None
        return (IntervalStatistics(self.sources, self._cat(prefix + "chi2", rows), self._cat(prefix + "dof", rows)),
                power, self._cat("t_start", rows), self._cat("t_end", rows))

    def finish(self, series: WindSeries, t0: float, power_delay: float) -> Verdict:
        """The verdict on the whole flight (its statistics and frozen readings on the grid of ``series``, first
        start ``t0``); ``series`` gets its flags, episodes and ``/contact`` series (the final solve's, when the
        verdict asks for no other)."""
        c = self.cfg.consistency
        if self.frozen_masks is None:
            has_power = "power" in self.cfg.sources and "sums" in self.rows
            self.frozen_masks = self.frozen.masks(t0, 1.0 / self.cfg.state_rate, len(series.t), power_delay) \
                if has_power else {}
        stats, power, t_start, t_end = self._tail("")
        verdict = decide(stats, power, t_start, t_end, self.cfg, True, self.frozen_masks, self.applied)
        if verdict.excluded.any() and "ref_model" in self.rows:
            model, meas = self._cat("ref_model"), self._cat("ref_meas")
            verdict.power_scale = referred_from_sums(lambda ref: (model[ref], meas[ref]), verdict.excluded,
                                                     max(1, int(round(c.reference_seconds * self.cfg.state_rate))))
        flags = verdict.flags
        if self.applied is not None:  # as run._consistent_solve merges them
            u_stats, u_power, _, _ = self._tail("u_")
            final = decide(u_stats, u_power, t_start, t_end, self.cfg, True, self.frozen_masks).flags
            flags = [sorted({f for f in a if f not in (CONTACT, AMBIGUOUS)} |
                            {f for f in b if f in (CONTACT, AMBIGUOUS)}) for a, b in zip(final, self.applied.flags,
                                                                                     strict=True)]
        series.flags = flags
        assert isinstance(series.summary, GraphSummary)
        series.summary.excluded_power_samples = self.excluded_samples
        series.summary.flag_episodes = [FlagEpisode(e.flag, e.start, e.end) for e in flag_runs(flags, t_start, t_end)]
        if c.contact_state:  # the graph held no contact force: only the probability is not 0
            K = len(series.t)
            series.contact = ContactSeries(series.t.copy(), np.zeros((K, 3)), np.zeros((K, 3, 3)),
                                           self._cat("probability"))
            series.summary.contact_episodes = contact_episodes(series.contact, 1.0 / self.cfg.state_rate)
        return verdict


def _rows(verdict: Verdict | None, a: int, b: int) -> Verdict | None:
    """Intervals a..b of ``verdict``."""
    if verdict is None:
        return None
    return Verdict(verdict.flags[a:b], verdict.scale[a:b], verdict.excluded[a:b], verdict.drag_scale[a:b],
                   power_scale=None if verdict.power_scale is None else verdict.power_scale[a:b])


def _power_samples(inputs: GraphInputs) -> int:
    return sum(len(b) for b in inputs.power if b is not None)


def resolvable(verdict: Verdict, again: bool) -> bool:
    """Whether the re-solve ``verdict`` asks for can run in windows: it excludes and refers rotors' power only (a
    contact's drag σ, its force state, and its episode dated back need the whole flight), and a solve may follow
    (``again``; the last one's verdict is the whole flight's)."""
    contact = any(f in (CONTACT, AMBIGUOUS) for row in verdict.flags for f in row)
    return again and not contact and not bool(np.any(verdict.drag_scale > 1.0))


def found(verdict: Verdict) -> str:
    """The flags of ``verdict``, one each (what a note names)."""
    return ", ".join(sorted({f for row in verdict.flags for f in row}))


def solved_whole(path: Path, vehicle: Vehicle, config: EstimatorConfig, calibration: Calibration | None,
                 topics: tuple[str, ...], verdict: Verdict) -> WindSeries:
    """The flight at ``path`` read whole and estimated online with the consistency tests' re-solves (:mod:`.run`):
    what a ``verdict`` that asks for them needs (memory then grows with the flight, on such flights only)."""
    from factorwind.estimation.run import estimate
    from factorwind.flightlog import read_flight

    series = estimate(read_flight(path, required=("/pose",), topics=topics), method="online", config=config,
                      vehicle=vehicle, calibration=calibration)
    assert isinstance(series.summary, GraphSummary)
    series.summary.notes.append(f"consistency: {found(verdict)}: re-solved on the whole flight read at once "
                                "(not in windows)")
    return series
