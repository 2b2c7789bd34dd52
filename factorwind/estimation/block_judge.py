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
from factorwind.estimation.monitor import FROZEN_READINGS, Verdict, decide, frozen_masks
from factorwind.estimation.series import WindSeries
from factorwind.estimation.summary import GraphSummary
from factorwind.estimation.symbols import CALIBRATION_CHAINS

if TYPE_CHECKING:
    from pathlib import Path

    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.estimation.graph import GraphBuilder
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
    """The judge's statistics of a flight's blocks, their covariance scales and ``/contact`` probabilities."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        self.cfg = cfg
        self.frozen = FrozenReadings(cfg.consistency.frozen_seconds)
        self.width = max(1, int(round(cfg.consistency.window * cfg.state_rate)))
        self.sources: tuple[str, ...] | None = None
        self.rows: dict[str, list[np.ndarray]] = {name: [] for name in ("chi2", "dof", "sums", "counts", "t_start",
                                                                        "t_end", "probability")}

    def add(self, builder: GraphBuilder, wind: np.ndarray, cov: np.ndarray, track: list[dict[int, np.ndarray]],
            t0: float) -> np.ndarray:
        """Take a solved block (its graph, winds (m,3), covariances (m,3,3) and per-state calibration values; ``t0``
        the flight's first interval start, s); returns the covariance scale (m,) of its intervals."""
        stats, power = interval_statistics(builder, wind, track)
        if self.sources is None:
            self.sources = stats.sources
        inputs, m = builder.inputs, len(wind)
        for name, x in (("chi2", stats.chi2), ("dof", stats.dof), ("t_start", inputs.t_start),
                        ("t_end", inputs.t_end)):
            self.rows[name].append(x)
        if power is not None:
            self.rows["sums"].append(power.sums)
            self.rows["counts"].append(power.counts)
        stats_, power_, t_start, t_end = self._tail(m + self.width - 1)
        # the trailing windows reach width − 1 intervals back: the rows before this block decide as they will
        scale = decide(stats_, power_, t_start, t_end, self.cfg, True, {}, t_first=t0).scale[-m:]
        if self.cfg.consistency.contact_state:
            series = contact_series(builder, wind, cov * scale[:, None, None], track, {}, self.cfg)
            self.rows["probability"].append(series.probability)
        return scale

    def _tail(self, rows: int | None = None) -> tuple[IntervalStatistics, PowerSums | None, np.ndarray, np.ndarray]:
        """The statistics of the last ``rows`` intervals (all without), and their grid."""
        def cat(name: str) -> np.ndarray:
            parts, out, n = self.rows[name], [], 0
            for part in reversed(parts):
                if rows is not None and n >= rows:
                    break
                out.append(part)
                n += len(part)
            x = np.concatenate(out[::-1])
            return x if rows is None else x[-rows:]

        assert self.sources is not None
        power = PowerSums(cat("sums"), cat("counts")) if self.rows["sums"] else None
        return IntervalStatistics(self.sources, cat("chi2"), cat("dof")), power, cat("t_start"), cat("t_end")

    def finish(self, series: WindSeries, t0: float, power_delay: float) -> Verdict:
        """The verdict on the whole flight (its statistics and frozen readings on the grid of ``series``, first
        start ``t0``); when it asks for no re-solve, ``series`` gets its flags and ``/contact`` series."""
        has_power = "power" in self.cfg.sources and self.rows["sums"]
        frozen = self.frozen.masks(t0, 1.0 / self.cfg.state_rate, len(series.t), power_delay) if has_power else {}
        stats, power, t_start, t_end = self._tail()
        verdict = decide(stats, power, t_start, t_end, self.cfg, True, frozen)
        if verdict.asks_more(None):
            return verdict
        series.flags = verdict.flags
        if self.cfg.consistency.contact_state:  # the graph held no contact force: only the probability is not 0
            K = len(series.t)
            series.contact = ContactSeries(series.t.copy(), np.zeros((K, 3)), np.zeros((K, 3, 3)),
                                           np.concatenate(self.rows["probability"]))
            assert isinstance(series.summary, GraphSummary)
            series.summary.contact_episodes = contact_episodes(series.contact, 1.0 / self.cfg.state_rate)
        return verdict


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
