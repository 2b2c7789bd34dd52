"""The online step and loop: one wind state at a time into an iSAM2 fixed-lag smoother.

:func:`online_step` adds one state's factors and variables and updates the
smoother; :func:`run_online` runs it over a recorded flight's inputs (the
``online`` and ``fixed-lag`` methods) and the streaming
:class:`~factorwind.estimation.stream.OnlineEstimator` calls it per interval.
Per-update cost and memory are bounded by the window (``solver.lag``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import gtsam
import numpy as np

from factorwind.estimation.calibration_report import CalibrationState, calibration_states
from factorwind.estimation.config import SolverSettings
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.symbols import CALIBRATION_CHAINS, CONTACT, WIND, Chain, chain_of


class Progress(Protocol):
    """A progress bar (tqdm's, for one): told of each step done."""

    def update(self, n: int = 1) -> object: ...


def new_fixed_lag_smoother(solver: SolverSettings) -> gtsam.IncrementalFixedLagSmoother:
    """The online estimators' ``IncrementalFixedLagSmoother`` (iSAM2 inside) with ``solver``'s settings."""
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(solver.relinearize_threshold)
    params.relinearizeSkip = solver.relinearize_skip
    # the window marginalises a state's factors out at every update; without reusing their slots iSAM2's
    # factor list grows with the flight (and its updates slow down with it)
    params.findUnusedFactorSlots = True
    return gtsam.IncrementalFixedLagSmoother(solver.lag, params)


def online_step(smoother: gtsam.IncrementalFixedLagSmoother, builder: GraphBuilder, k: int,
                latest: dict[Chain, np.ndarray], window: bool = True) -> tuple[gtsam.Values | None, list[int]]:
    """Add local state k of ``builder`` to ``smoother``; returns the estimate (gtsam.Values) and the new keys.

    ``latest`` maps each chain to its newest estimate: it starts the new variables and judges the
    power samples' operating states, and is updated here.  ``window`` False: only the new keys are
    estimated (the same numbers) and None is returned in place of the whole window's estimate.
    """
    state = builder.state(k, latest.get(WIND))
    graph = gtsam.NonlinearFactorGraph()
    for f in state.factors:
        graph.add(f)
    values = gtsam.Values()
    stamps = {}
    now = float(builder.inputs.t_start[k])
    for key in state.keys:
        values.insert(key, builder.initial(key, latest.get(chain_of(key))))
        stamps[key] = now
    stamps.update(_kept_in_window(smoother, builder, state.factors, now, stamps))
    smoother.update(graph, values, stamps)  # type: ignore[arg-type]  # the stub wants SupportsInt keys
    if not window:
        for key in state.keys:
            latest[chain_of(key)] = smoother.calculateEstimateVector(key)
        return None, state.keys
    est = smoother.calculateEstimate()
    for key in state.keys:
        latest[chain_of(key)] = est.atVector(key)
    return est, state.keys


def _kept_in_window(smoother: gtsam.IncrementalFixedLagSmoother, builder: GraphBuilder, factors: list,
                    now: float, new: dict[int, float]) -> dict[int, float]:
    """New stamps for the calibration variables that ``factors`` use and the window would drop now.

    A calibration epoch may be longer than the window; the smoother marginalises a variable once its
    stamp is ``lag`` old, which must not happen while new factors still reference it.  Those are
    re-stamped just inside the window, so they leave it one state after their last use; a variable
    whose epoch fits in the window keeps its own stamp (and the estimate stays what it was).
    """
    floor = now - builder.cfg.solver.lag + 0.5 / builder.cfg.state_rate
    # each key judged once: the wind keys recur in most of a state's factors
    used = {key for key in {key for f in factors for key in f.keys()}.difference(new) if chain_of(key) is not WIND}
    if not used:
        return {}
    stamps = smoother.timestamps()
    return {key: floor for key in used if stamps.get(key, floor) < floor}


@dataclass
class OnlineResult:
    """A causal run: ``now`` (K,3) NED m/s each state when it was added and ``now_cov`` (K,3,3) (m/s)²
    (zeros unless asked for); ``lagged`` / ``lagged_cov`` each state once ``lag`` s old (NaN unless
    asked for); ``update_seconds`` (K,) per update; the last epoch's calibration states; and the last
    estimate of every calibration variable (``calibration_track``, key → value)."""

    now: np.ndarray
    now_cov: np.ndarray
    lagged: np.ndarray
    lagged_cov: np.ndarray
    update_seconds: np.ndarray
    calibration: dict[str, CalibrationState]
    calibration_track: dict[int, np.ndarray]
    # per state, the current epoch's calibration variables as estimated at that state's update (causal)
    calibration_now: list[dict[int, np.ndarray]] = field(default_factory=list)
    # local state → (contact force (3,) body FRD N, its covariance (3,3) N²) at that state's update
    contact: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def run_online(builder: GraphBuilder, progress: Progress | None = None,
               want: tuple[str, ...] = ("now", "lagged")) -> OnlineResult:
    """Every state of ``builder``'s inputs through one fixed-lag smoother; ``want``: "now" and/or "lagged"."""
    inputs, cfg = builder.inputs, builder.cfg
    smoother = new_fixed_lag_smoother(cfg.solver)
    K = inputs.n_states
    lag_steps = int(round(cfg.solver.lag * cfg.state_rate)) - 1
    out = OnlineResult(np.zeros((K, 3)), np.zeros((K, 3, 3)), np.full((K, 3), np.nan), np.full((K, 3, 3), np.nan),
                       np.zeros(K), {}, {})
    latest: dict[Chain, np.ndarray] = {}
    for k in range(K):
        tic = time.perf_counter()
        est, _ = online_step(smoother, builder, k, latest)
        assert est is not None  # asked for the window's estimate
        j_cal = int(builder.epoch[k])
        for key in [c.key(j) for c in CALIBRATION_CHAINS for j in (j_cal - 1, j_cal) if j >= 0]:
            if est.exists(key):
                out.calibration_track[key] = est.atVector(key)
        out.calibration_now.append({key: out.calibration_track[key] for key in
                                    [c.key(j_cal) for c in CALIBRATION_CHAINS] if key in out.calibration_track})
        out.now[k] = latest[WIND]
        if "now" in want:
            out.now_cov[k] = smoother.marginalCovariance(WIND.key(k))
        if builder.has_contact(k):
            key = CONTACT.key(builder.k0 + k)
            out.contact[k] = (est.atVector(key), smoother.marginalCovariance(key))
        j = k - lag_steps
        if "lagged" in want and j >= 0 and est.exists(WIND.key(j)):
            out.lagged[j] = est.atVector(WIND.key(j))
            out.lagged_cov[j] = smoother.marginalCovariance(WIND.key(j))
        out.update_seconds[k] = time.perf_counter() - tic
        if progress is not None:
            progress.update(1)
    # the last window's states are smoothed by what data there is
    est = smoother.calculateEstimate()
    for j in range(max(0, K - lag_steps) if "lagged" in want else K, K):
        if est.exists(WIND.key(j)):
            out.lagged[j] = est.atVector(WIND.key(j))
            out.lagged_cov[j] = smoother.marginalCovariance(WIND.key(j))
    out.calibration = calibration_states(builder.chains, cfg, builder.vehicle, est.atVector,
                                         smoother.marginalCovariance, int(builder.epoch[-1]))
    return out
