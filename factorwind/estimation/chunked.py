"""The ``online`` method over a flight read in time windows: memory bounded by the window, not the flight.

    series = estimate_online_file("flight.mcap", vehicle, config)            # or
    series = estimate_online_chunks(iter_chunks(path, seconds=10), vehicle, config)

The same estimates as :func:`factorwind.estimation.estimate` with ``method="online"`` on the whole flight:
the wind-state grid starts where the whole flight's would (the later of the /pose and thrust starts) and
ends where it would (when the data end); blocks of ``block_seconds`` of intervals are built with
:func:`~factorwind.estimation.measurements.build_inputs` from the samples since ``history`` s before the
block, and go one state at a time into one persistent iSAM2 fixed-lag smoother.  The causal filters
(second-order Butterworth, decay rate 2π f_c / √2) start again at each window; ``history`` (default 8 / f_c
of the lowest cutoff, at least 1.5 s) is long enough for their start to decay below 1e-15 of the signal
before the block's first sample, and the samples are binned as the whole flight's grid bins them, which leaves the
estimates equal to the whole-flight run's to well below their printed precision
(``tests/factorwind/estimation/test_chunked.py``).  The force-bias gate needs the whole flight's heading
range: the file form reads /pose for it first (or is given it).  Only the samples since the oldest window
are held, plus the (K,3) winds and (K,3,3) covariances of the result.  With ``consistency.enabled`` the
tests judge block by block (:mod:`.block_judge`) and rotor exclusions are re-solved by reading the file again;
a contact's re-solve reads the flight whole.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np

from factors.power_factor import FactorHealth
from factorwind.errors import EstimationError
from factorwind.estimation.block_judge import BlockJudge, calibration_now, found, resolvable, solved_whole
from factorwind.estimation.graph import Chains, GraphBuilder
from factorwind.estimation.inputs import InputCounts
from factorwind.estimation.measurements import build_inputs, power_filter_delay
from factorwind.estimation.model_uncertainty import all_considers
from factorwind.estimation.monitor import Verdict
from factorwind.estimation.online import Progress, new_fixed_lag_smoother, online_step
from factorwind.estimation.power_at import power_counts
from factorwind.estimation.run import gate_force_bias
from factorwind.estimation.sample_window import SampleWindow
from factorwind.estimation.series import WindSeries
from factorwind.estimation.solver_errors import graph_error
from factorwind.estimation.summary import GraphSummary, PowerCounts, drag_counts
from factorwind.estimation.symbols import WIND
from factorwind.flightlog.flight import Flight

if TYPE_CHECKING:
    from collections.abc import Iterable
    from pathlib import Path

    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.vehicle import Vehicle

_MARGIN = 0.5  # s of data past a block's last need (filter delay) before it is built: interpolation brackets


def default_history(cfg: EstimatorConfig) -> float:
    """s of samples before a block: 8 / f_c of the lowest causal cutoff (its start decays below 1e-15)."""
    return max(1.5, 8.0 / min(cfg.power.esc_cutoff, cfg.power.rotor_accel_cutoff))


@dataclasses.dataclass
class _Result:
    """What the blocks produce, appended block by block."""

    t: list = dataclasses.field(default_factory=list)
    wind: list = dataclasses.field(default_factory=list)
    cov: list = dataclasses.field(default_factory=list)
    seconds: list = dataclasses.field(default_factory=list)
    counts: InputCounts = dataclasses.field(default_factory=InputCounts)
    power: PowerCounts | None = None
    considered: object = None
    model: object = None
    prepare: float = 0.0
    power_delay: float = 0.0


def _add_counts(total: InputCounts, part: InputCounts) -> None:
    for f in dataclasses.fields(InputCounts):
        v = getattr(part, f.name)
        if isinstance(v, int):
            old = getattr(total, f.name)
            setattr(total, f.name, v + (old or 0))
        elif v is not None:
            setattr(total, f.name, v)


def _add_power(total: PowerCounts | None, part: PowerCounts | None) -> PowerCounts | None:
    if part is None or total is None:
        return part or total
    return PowerCounts(*(a + b for a, b in zip(dataclasses.astuple(total), dataclasses.astuple(part), strict=True)))


class ChunkedOnline:
    """The online method fed a flight window by window; :meth:`add` each window, then :meth:`finish`."""

    def __init__(self, vehicle: Vehicle, cfg: EstimatorConfig, calibration: Calibration | None = None, *,
                 block_seconds: float = 10.0, history: float | None = None, path: Path | None = None,
                 progress: Progress | None = None, applied: Verdict | None = None,
                 frozen: dict[str, np.ndarray] | None = None) -> None:
        if not block_seconds > 0:
            raise EstimationError(f"block_seconds: expected a positive number of s, got {block_seconds!r}")
        self.vehicle = calibration.apply(vehicle) if calibration is not None else vehicle
        self.cfg, self.calibration, self.path, self.progress = cfg, calibration, path, progress
        self.dt = 1.0 / cfg.state_rate
        self.block = max(1, int(round(block_seconds * cfg.state_rate)))
        self.history = default_history(cfg) if history is None else float(history)
        self.window = SampleWindow()
        self.chains = Chains.for_config(cfg, has_power="power" in cfg.sources, has_drag="drag" in cfg.sources)
        self.health = FactorHealth()
        self.smoother = new_fixed_lag_smoother(cfg.solver)
        self.latest: dict = {}
        self.t0: float | None = None
        self.k = 0
        self.epoch = 0  # the calibration epoch of the newest state
        self.result, self.held = _Result(), None  # held: the considered covariance of the last interval
        # the consistency tests, judged block by block (block_judge.py)
        self.judge = BlockJudge(cfg, applied, frozen) if cfg.consistency.enabled else None
        self.track: dict[int, np.ndarray] = {}  # the calibration variables' latest estimates, as run_online's
        self.verdict: Verdict | None = None  # after finish(): the whole flight's, when judged

    def _thrust(self) -> str:
        return "esc" if "esc" in self.window.parts or "collective_thrust" not in self.window.parts \
            else "collective_thrust"

    def add(self, chunk: Flight) -> None:
        """Append a window's samples and estimate every block of intervals whose data are complete."""
        self.window.add(chunk)
        if self.judge is not None:
            self.judge.frozen.add(chunk.esc)
        if self.t0 is None and "pose" in self.window.parts and self._thrust() in self.window.parts:
            self.t0 = max(self.window.start("pose"), self.window.start(self._thrust()))
        if self.t0 is None:
            return
        delay = power_filter_delay(self.cfg.power.esc_cutoff, np.inf) if "power" in self.cfg.sources else 0.0
        while True:
            end = self.t0 + (self.k + self.block) * self.dt
            need = end + delay + _MARGIN
            streams = ["pose", self._thrust()] + [s for s in ("imu", "external_wrench") if s in self.window.parts]
            if min(self.window.end(s) for s in streams) <= need:
                return
            self._run_block(self.block, last=False)

    def finish(self) -> WindSeries:
        """Estimate the intervals left (up to where the data end) and return the whole series."""
        if self.t0 is None or "pose" not in self.window.parts:
            raise EstimationError(f"{self.path}: topic /pose and /esc (or /collective_thrust): no samples to "
                                  "estimate from")
        t1 = min(self.window.end("pose"), self.window.end(self._thrust()))
        n_states = int(np.floor((t1 - self.t0) / self.dt))
        if self.k == 0 and n_states < 1:
            raise EstimationError(f"{self.path}: the flight is shorter than one wind-state interval ({self.dt:g} s)")
        while self.k < n_states:
            m = min(self.block, n_states - self.k)
            self._run_block(m, last=self.k + m == n_states)
        return self._series()

    def _run_block(self, m: int, last: bool) -> None:
        assert self.t0 is not None
        cfg, k0 = self.cfg, self.k
        tic = time.perf_counter()
        inputs = build_inputs(self.window.flight(self.path), self.vehicle, cfg, causal=True,
                              calibration=self.calibration, block=(self.t0, k0, m, last))
        graph = inputs if self.judge is None else self.judge.graph_inputs(inputs, k0)  # a re-solve's: reweighted
        builder = GraphBuilder(graph, cfg, self.vehicle, k0=k0, t0=self.t0, chains=self.chains, health=self.health)
        r = self.result
        r.prepare += time.perf_counter() - tic
        wind, cov = np.zeros((m, 3)), np.zeros((m, 3, 3))
        tracks: list[dict[int, np.ndarray]] = []
        try:
            for j in range(m):
                tic = time.perf_counter()
                online_step(self.smoother, builder, j, self.latest, window=False)
                wind[j] = self.latest[WIND]
                cov[j] = self.smoother.marginalCovariance(WIND.key(k0 + j))
                if self.judge is not None:
                    tracks.append(calibration_now(self.smoother, int(builder.epoch[j]), self.track))
                r.seconds.append(time.perf_counter() - tic)
                if self.progress is not None:
                    self.progress.update(1)
            if self.judge is not None:  # the covariance scale of the tests, before the consider parameters
                cov = cov * self.judge.add(builder, inputs, wind, cov, tracks, self.t0)[:, None, None]
            full, r.considered, r.model = all_considers(wind, cov, inputs, cfg, self.vehicle,
                                                        calibrated=self.calibration is not None,
                                                        force_bias_estimated=self.chains.force_bias, held=self.held)
            cov, self.held = full, full[-1] - cov[-1]
        except RuntimeError as exc:  # GTSAM's C++ exceptions arrive as RuntimeError
            raise graph_error(exc) from None
        r.t.append(inputs.t_mid)
        r.wind.append(wind)
        r.cov.append(cov)
        r.power_delay = inputs.power_delay
        _add_counts(r.counts, inputs.counts)
        r.power = _add_power(r.power, power_counts(inputs, wind))
        self.k += m
        self.epoch = int(builder.epoch[-1])
        self.window.trim(self.t0 + self.k * self.dt - self.history)

    def _series(self) -> WindSeries:
        from factorwind.estimation.calibration_report import calibration_states

        r, cfg = self.result, self.cfg
        t, wind, cov = np.concatenate(r.t), np.concatenate(r.wind), np.concatenate(r.cov)
        summary = GraphSummary("online", len(t), float(len(t) * self.dt), r.prepare, float(np.sum(r.seconds)),
                               sources=tuple(cfg.sources))
        summary.latency_seconds = 0.5 * self.dt + r.power_delay
        est = self.smoother.calculateEstimate()
        summary.calibration = calibration_states(self.chains, cfg, self.vehicle, est.atVector,
                                                 self.smoother.marginalCovariance, self.epoch)
        summary.considered = r.considered  # type: ignore[assignment]
        summary.model = r.model  # type: ignore[assignment]
        summary.power, summary.drag = r.power, drag_counts(r.counts)
        summary.factor_failures = self.health.failures
        if not np.all(np.isfinite(wind)):
            raise EstimationError("the estimate contains non-finite values; the data do not determine the wind")
        series = WindSeries("online", t, wind, cov, summary, update_seconds=np.array(r.seconds))
        if self.judge is not None:  # the verdict's flags and /contact series, when it asks for no re-solve
            assert self.t0 is not None
            self.verdict = self.judge.finish(series, self.t0, r.power_delay)
        return series


def estimate_online_chunks(chunks: Iterable[Flight], vehicle: Vehicle, config: EstimatorConfig,
                           calibration: Calibration | None = None, *, block_seconds: float = 10.0,
                           history: float | None = None, path: Path | None = None,
                           progress: Progress | None = None) -> WindSeries:
    """The ``online`` method over ``chunks`` (a flight's windows in time order); ``config`` as given (the
    force-bias gate is the caller's: :func:`estimate_online_file` applies it).  With the consistency tests on,
    a flight whose verdict asks for re-solves (a sensor fault, a contact) gets the plain windowed estimate and a
    note saying so: :func:`estimate_online_file` solves such a flight whole instead."""
    run = ChunkedOnline(vehicle, config, calibration, block_seconds=block_seconds, history=history, path=path,
                        progress=progress)
    for chunk in chunks:
        run.add(chunk)
    series = run.finish()
    if run.verdict is not None and run.verdict.asks_more(None):
        assert isinstance(series.summary, GraphSummary)
        series.summary.notes.append(f"consistency: {found(run.verdict)}: not re-solved (that needs the whole "
                                    "flight); this windowed estimate is not judged")
    return series


def heading_range_chunks(chunks: Iterable[Flight]) -> float:
    """Range (deg) of the unwrapped heading over the /pose samples of ``chunks`` (what the gate judges)."""
    lo, hi, last = np.inf, -np.inf, None
    for chunk in chunks:
        if chunk.pose is None or len(chunk.pose.t) == 0:
            continue
        q = chunk.pose.orientation
        psi = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
        psi = np.unwrap(psi if last is None else np.r_[last, psi])
        lo, hi, last = min(lo, float(psi.min())), max(hi, float(psi.max())), float(psi[-1])
    return float(np.degrees(hi - lo)) if last is not None else 0.0


def estimate_online_file(path: str | Path, vehicle: Vehicle, config: EstimatorConfig,
                         calibration: Calibration | None = None, *, seconds: float = 10.0,
                         block_seconds: float = 60.0, topics: tuple[str, ...] = ("/pose", "/esc", "/imu"),
                         progress: Progress | None = None, heading_range: float | None = None) -> WindSeries:
    """The ``online`` method over the MCAP at ``path``, read in windows of ``seconds``, built in blocks of
    ``block_seconds`` of intervals: /pose first for the force-bias gate (unless ``heading_range``, deg,
    gives it: :func:`heading_range_chunks` of an earlier read), then ``topics`` together."""
    from pathlib import Path as _Path

    from factorwind.flightlog import iter_chunks

    path = _Path(path)
    cfg, note = config, None
    if "force_bias" in config.calibration.states and config.calibration.force_bias_min_heading_range:
        spread = heading_range if heading_range is not None else heading_range_chunks(
            iter_chunks(path, seconds=60.0, required=("/pose",), topics=("/pose",)))
        cfg, note = gate_force_bias(config, spread)
    applied, frozen, c = None, None, cfg.consistency
    for solve in range(c.max_passes if c.enabled else 1):  # the consistency tests' re-solves, as run.py's
        run = ChunkedOnline(vehicle, cfg, calibration, block_seconds=block_seconds, path=path, progress=progress,
                            applied=applied, frozen=frozen)
        for chunk in iter_chunks(path, seconds=seconds, required=("/pose",), topics=topics):
            run.add(chunk)
        series, verdict = run.finish(), run.verdict
        if verdict is None or not verdict.asks_more(applied, c.contact_state):
            break
        if not resolvable(verdict, solve + 1 < c.max_passes):
            return solved_whole(path, vehicle, config, calibration, topics, verdict)
        applied = verdict if applied is None else applied.merged(verdict)
        frozen = run.judge.frozen_masks if run.judge is not None else None
    assert isinstance(series.summary, GraphSummary)
    series.summary.notes = [note] if note else []
    return series
