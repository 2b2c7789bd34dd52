"""Whole-flight smoothing: Gauss–Newton around ``graph.linearize``, re-freezing, the gain pass.

GTSAM's own optimisers would copy all values into Python on every factor
call (``gtsam-notes.md``); a Gauss–Newton loop written around
``graph.linearize`` → ``optimize`` → ``retract`` stays linear in the
flight's length.  The power samples' operating states are judged at the
start and again at each solution until they no longer change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import gtsam
import numpy as np

from factors.power_factor import AnchoredMerit, OperatingPoint
from factorwind.estimation.calibration_report import CalibrationState, calibration_states
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.online import Progress, run_online
from factorwind.estimation.symbols import CONTACT, POWER_GAIN, WIND, chain_of
from factorwind.estimation.walk_curvature import WalkCurvature

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Flight
    from factorwind.vehicle import Vehicle


@dataclass
class SmoothResult:
    """A whole-flight solution: ``wind`` (K,3) NED m/s, ``covariance`` (K,3,3) (m/s)², Gauss–Newton
    ``iterations``, the last epoch's calibration states, and every calibration variable's value
    (``track``, key → value)."""

    wind: np.ndarray
    covariance: np.ndarray
    iterations: int
    calibration: dict[str, CalibrationState]
    track: dict[int, np.ndarray]
    # state → (contact force (3,) body FRD N, its covariance (3,3) N²) where the graph held one
    contact: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


# the walk factors' exact curvature (:mod:`.walk_curvature`) once the previous step was below this (m/s):
# from the causal pass's start, the first step is the reweighted one (the safer far from the solution)
NEWTON_FROM = 1.0


def gauss_newton(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, K: int, max_iterations: int, tol: float,
                 progress: Progress | None = None, curvature: WalkCurvature | None = None,
                 merit: AnchoredMerit | None = None, newton_first: bool = False) -> tuple[gtsam.Values, int]:
    """Gauss–Newton with a halving line search; stops when the largest wind step is below ``tol`` (m/s).

    The line search is :func:`_line_search`'s (a last step below ``tol`` is taken unevaluated).
    ``curvature``: the Huber walk factors' exact curvature added to each linearisation
    (:mod:`.walk_curvature`).  ``merit``: the power factors' errors
    are anchored at their last linearisation (``anchored_error``); a step is taken on that merit, and the
    next step's starts from the usual error at the point taken, which ``merit`` gathers in the same pass.
    ``newton_first``: Newton's step from the first iteration (``values`` near the solution already).
    Returns the solution (gtsam.Values) and the iterations taken.
    """
    error = graph.error(values)
    iterations, last_step, radius = 0, 0.0 if newton_first else np.inf, np.inf
    winds = wind_keys(K)
    while iterations < max_iterations:
        iterations += 1
        delta = _step(graph, values, K, curvature, merit, newton=last_step < NEWTON_FROM)
        max_step = float(np.max(np.abs(delta.vector(winds))))  # the winds' steps in one call, not K
        # after a step the line search had to halve, at most twice that step (m/s): where the walk's loss is
        # linear on both sides of an interval with little data, Newton's step runs far past the next threshold,
        # and halving it from 1 again costs passes
        step = 1.0 if max_step <= radius else 0.5 ** math.ceil(math.log2(max_step / radius))
        first = step
        trial, trial_error, step = _line_search(graph, values, delta, step, max_step, error, tol, merit)
        values, last_step = trial, step * max_step
        if progress is not None:
            progress.update(1)
        if trial_error is None or last_step < tol:
            break
        error = trial_error
        if step < first:
            radius = 2.0 * last_step
    return values, iterations


def _line_search(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, delta: gtsam.VectorValues, step: float,
                 max_step: float, error: float, tol: float, merit: AnchoredMerit | None
                 ) -> tuple[gtsam.Values, float | None, float]:
    """The step ``delta`` × ``step``, halved until its error is at most ``error`` or it is below 1e-3 (then
    taken whatever its error): (values, their usual error, step).  A step below ``tol`` (m/s) ends the solve:
    it is taken without its error (None), a pass over the flight that would go unused (the callers replace
    every power factor after the solve, so no factor's warm start misses it)."""
    while True:
        trial = values.retract(delta if step == 1.0 else delta.scale(step))
        if step * max_step < tol:
            return trial, None, step
        if merit is not None:
            merit.reset()
        trial_error = graph.error(trial)
        if trial_error <= error * (1 + 1e-12) or step < 1e-3:
            break
        step *= 0.5
    if merit is not None:  # the usual error at the point taken: the next linearisation's anchored error there
        trial_error += merit.difference
    return trial, trial_error, step


def _step(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, K: int, curvature: WalkCurvature | None,
          merit: AnchoredMerit | None, newton: bool) -> gtsam.VectorValues:
    """The Gauss–Newton step at ``values``; with ``newton``, Newton's for the Huber losses: the walk factors'
    (``curvature``) and the power factors' per-rotor ones (``merit.corrections``) curvature completed.  The
    reweighted step where that system cannot be solved (the fallback, never the answer's definition)."""
    if merit is not None:
        merit.reset_corrections()
    linear = graph.linearize(values)
    if not newton:
        return linear.optimize()
    extra = [] if curvature is None else curvature.corrections(wind_values(values, K))
    if merit is not None:
        extra += [_hessian_factor(keys, G) for keys, G in merit.corrections]
    if not extra:
        return linear.optimize()
    completed = gtsam.GaussianFactorGraph()
    completed.push_back(linear)
    for f in extra:
        completed.push_back(f)
    try:
        delta = completed.optimize()
    except RuntimeError:  # an indefinite system: GTSAM's Cholesky refuses it
        return linear.optimize()
    if not np.isfinite(delta.vector()).all():
        return linear.optimize()
    return delta


def wind_keys(K: int) -> list[int]:
    """The keys of wind states 0 … K−1."""
    return [WIND.key(k) for k in range(K)]


def wind_values(values: gtsam.Values, K: int) -> np.ndarray:
    """The winds of states 0 … K−1 in ``values`` (K, 3) NED m/s, in one call (``values`` holds no other
    wind keys: the whole-flight graph's)."""
    wind = gtsam.utilities.extractVectors(values, WIND.char)
    if wind.shape != (K, 3):
        raise ValueError(f"expected the winds of {K} states, got an array of shape {wind.shape}")
    return wind


def _hessian_factor(keys: list[int], G: np.ndarray) -> gtsam.HessianFactor:
    """A zero-gradient Hessian factor of curvature ``G`` on a 3-vector and, with two keys, the rest."""
    if len(keys) == 1:
        return gtsam.HessianFactor(keys[0], G, np.zeros(len(G)), 0.0)
    n = len(G) - 3
    return gtsam.HessianFactor(keys[0], keys[1], G[:3, :3], G[:3, 3:], np.zeros(3), G[3:, 3:], np.zeros(n), 0.0)


class _FlightGraph:
    """The whole flight's graph and initial values, with the power factors' places for re-freezing."""

    def __init__(self, builder: GraphBuilder, held: dict | None, start: np.ndarray | None):
        self.builder = builder
        K = builder.inputs.n_states
        self.graph = gtsam.NonlinearFactorGraph()
        self.values = gtsam.Values()
        self.power_slots: dict[int, int] = {}  # state → factor index
        self.operating: list[OperatingPoint | None] = [None] * K
        self.curvature, self.merit = WalkCurvature(), AnchoredMerit()
        for k in range(K):
            state = builder.state(k, None if start is None else start[k], anchored_error=self.merit)
            for i, f in enumerate(state.factors):
                if i == state.power:
                    self.power_slots[k] = self.graph.size()
                    self.operating[k] = state.operating
                elif k:
                    self.curvature.add(f, k - 1, k)
                self.graph.add(f)
            for key in state.keys:
                value = None if held is None else held.get(key)
                if key == WIND.key(k) and start is not None:
                    value = start[k]
                self.values.insert(key, builder.initial(key, value))

    def refreeze(self, values, graphs) -> tuple[int, float]:
        """Judge every power block again at ``values``' wind and replace its factor in ``graphs``.

        Returns how many samples changed state and how far (m/s) a vertical-only block's horizontal
        reference moved.
        """
        changed, moved = 0, 0.0
        wind = wind_values(values, len(self.operating))
        for k, slot in self.power_slots.items():
            old = self.operating[k]
            new = self.builder.operating_point(k, wind[k])
            assert old is not None and new is not None  # every slot holds a power block
            changed += int(np.count_nonzero(old.active != new.active))
            if old.horizontal_ref is not None:
                moved = max(moved, float(np.abs(new.horizontal_ref - old.horizontal_ref).max()))
            self.operating[k] = new
            factor = self.builder.power_factor(k, new, anchored_error=self.merit)
            for g in graphs:
                g.replace(slot, factor)
        return changed, moved


def smooth(builder: GraphBuilder, progress: Progress | None = None, held: dict | None = None,
           start: np.ndarray | None = None,
           pin_gains: bool = False) -> SmoothResult:
    """Gauss–Newton over the whole flight, then every marginal.

    ``held`` maps calibration keys to earlier estimates, which start the solve; with ``pin_gains``
    the power gains are held there while solving (``calibration.hold_power_gains``); the marginals
    still let them vary within their prior, so the covariance includes their uncertainty.  A
    whole-flight solve with free gains drifts along the nearly flat gain–vertical-wind direction,
    where a little unmodelled noise decides.  ``start`` (K, 3): winds to start from and to judge the
    first operating states at (the online pass's estimates), which saves most Gauss–Newton rounds.
    """
    solver, K = builder.cfg.solver, builder.inputs.n_states
    flight = _FlightGraph(builder, held, start)
    graph, values = flight.graph, flight.values
    solve_graph = graph
    if held and pin_gains:
        solve_graph = gtsam.NonlinearFactorGraph(graph)
        for key, value in held.items():
            if chain_of(key) is POWER_GAIN and values.exists(key):
                solve_graph.add(gtsam.PriorFactorVector(key, value, gtsam.noiseModel.Isotropic.Sigma(len(value), 1e-6)))
    graphs = [graph] if solve_graph is graph else [graph, solve_graph]
    iterations = 0
    for round_ in range(solver.max_rounds):
        # after a re-freezing the solution moves little: Newton's step at once
        values, n = gauss_newton(solve_graph, values, K, solver.max_iterations, solver.tolerance, progress,
                                 flight.curvature, flight.merit, newton_first=round_ > 0)
        iterations += n
        changed, moved = flight.refreeze(values, graphs)
        if changed == 0 and moved < 0.01:
            break
    wind = wind_values(values, K)
    marginals = gtsam.Marginals(graph.linearize(values), values)
    cov = np.array([marginals.marginalCovariance(WIND.key(k)) for k in range(K)])
    calib = calibration_states(builder.chains, builder.cfg, builder.vehicle, values.atVector,
                               marginals.marginalCovariance, int(builder.epoch[-1]))
    track = {key: values.atVector(key) for key in values.keys() if chain_of(key) not in (WIND, CONTACT)}
    contact = {k: (values.atVector(CONTACT.key(k)), marginals.marginalCovariance(CONTACT.key(k)))
               for k in range(K) if builder.has_contact(k)}
    return SmoothResult(wind, cov, iterations, calib, track, contact)


@dataclass
class PassedSmoothing:
    """:func:`smooth_in_passes`' result: the final solution and, with a gain pass, its settings."""

    result: SmoothResult
    gain_pass: tuple[float, int] | None  # (ESC low-pass Hz, iterations) of the gain pass


def smooth_in_passes(flight: Flight, vehicle: Vehicle, cfg: EstimatorConfig, calibration: Calibration | None,
                     builder: GraphBuilder, progress: Progress | None = None) -> PassedSmoothing:
    """The ``smooth`` method: a causal pass, with held power gains a gain pass, then the final smoothing.

    The causal (online) pass's estimates start the smoother and hold the power gains.  With
    ``calibration.gain_pass_cutoff`` the gains come instead from a whole-flight pass at that narrower
    ESC low-pass (free gains are biased by the rotor-speed noise the filter passes) and are held there
    in the final smoothing, where the wind has the full bandwidth.
    """
    # every pass bins the same samples on the same grid: the drag inputs (independent of the ESC
    # low-pass and of causality) are built once, by the final pass's inputs
    final = builder.inputs
    causal = run_online(GraphBuilder(build_inputs(flight, vehicle, cfg, causal=True, calibration=calibration,
                                                  drag_from=final), cfg, vehicle), want=())
    start = causal.now if np.all(np.isfinite(causal.now)) else None
    held, gain_pass = causal.calibration_track, None
    pin = builder.chains.power_gain and cfg.calibration.hold_power_gains
    if pin and cfg.calibration.gain_pass_cutoff is not None:
        cfg1 = cfg.with_(power={"esc_cutoff": cfg.calibration.gain_pass_cutoff},
                         calibration={"hold_power_gains": False})
        inputs1 = build_inputs(flight, vehicle, cfg1, causal=False, calibration=calibration, drag_from=final)
        first = smooth(GraphBuilder(inputs1, cfg1, vehicle), progress, held=held, start=start)
        held = {**held, **first.track}
        gain_pass = (cfg1.power.esc_cutoff, first.iterations)
    result = smooth(builder, progress, held=held, start=start, pin_gains=pin)
    if gain_pass is not None:
        result.calibration["power_gain"] = first.calibration["power_gain"]  # the values held, with their pass's σ
    return PassedSmoothing(result, gain_pass)
