"""``estimate()``: one flight through one method, from its inputs to the wind series and its summary.

* ``online``: one update of an iSAM2 fixed-lag smoother per wind-state interval (:mod:`.online`);
  the current wind and its 3×3 marginal covariance after every update.
* ``fixed-lag``: the same run, reporting each state once it is ``solver.lag`` s old.
* ``smooth``: the whole flight in one graph (:mod:`.smoothing`), with every marginal covariance.

The graph is built by :mod:`.graph`; consider parameters are added by :mod:`.consider`.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from factors.momentum import NORMAL, VORTEX_RING, WINDMILL
from factors.power_factor import operating_states
from factorwind.errors import EstimationError
from factorwind.estimation.calibration_bounds import (
    held_drag_covariance,
    hold_note,
    refused_drag,
    undetermined_covariance,
)
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.contact import (
    contact_episodes,
    contact_mask,
    contact_series,
    widen_by_considers,
    with_contact,
)
from factorwind.estimation.graph import GraphBuilder
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.measurements import build_inputs
from factorwind.estimation.model_uncertainty import all_considers
from factorwind.estimation.monitor import AMBIGUOUS, CONTACT, cover_both, episodes, frozen_rotors, judge, reweighted
from factorwind.estimation.online import run_online
from factorwind.estimation.process_intensity import LearnedIntensity, learn_horizontal
from factorwind.estimation.series import WindSeries
from factorwind.estimation.smoothing import smooth_in_passes
from factorwind.estimation.solver_errors import graph_error
from factorwind.estimation.summary import FlagEpisode, GainPass, GraphSummary, PowerCounts, drag_counts

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.flightlog.flight import Flight, Pose
    from factorwind.vehicle import Vehicle

METHODS = ("online", "fixed-lag", "smooth")


def heading_range_deg(pose: Pose) -> float:
    """Range (max − min) of the unwrapped heading ψ over the pose samples, degrees."""
    q = np.asarray(pose.orientation, dtype=float)
    if len(q) == 0:
        return 0.0
    psi = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    return float(np.degrees(np.ptp(np.unwrap(psi))))


def _gate_force_bias(flight: Flight, cfg: EstimatorConfig) -> tuple[EstimatorConfig, str | None]:
    """Drop ``force_bias`` when the heading spans less than ``calibration.force_bias_min_heading_range``."""
    c = cfg.calibration
    if "force_bias" not in c.states or not c.force_bias_min_heading_range or flight.pose is None:
        return cfg, None
    return gate_force_bias(cfg, heading_range_deg(flight.pose))


def gate_force_bias(cfg: EstimatorConfig, spread: float) -> tuple[EstimatorConfig, str | None]:
    """``cfg`` without ``force_bias`` (and the note saying why) when the heading range ``spread`` (deg) is
    below ``calibration.force_bias_min_heading_range``; else ``cfg`` and None."""
    c = cfg.calibration
    if "force_bias" not in c.states or not c.force_bias_min_heading_range or spread >= c.force_bias_min_heading_range:
        return cfg, None
    # a body-fixed force and a steady wind look alike unless the body turns; estimated anyway,
    # the bias is pushed around by model errors
    cfg = cfg.with_(calibration={"states": tuple(s for s in c.states if s != "force_bias")})
    return cfg, (f"force bias not estimated: the heading spans only {spread:.0f} deg "
                 f"(< {c.force_bias_min_heading_range:.0f}); without turning, a body-fixed force looks like the wind")


def power_counts(inputs: GraphInputs, wind: np.ndarray) -> PowerCounts | None:
    """Power samples per operating state at the estimate ``wind`` (K,3)."""
    if inputs.counts.power_samples is None:
        return None
    states = [operating_states(b, wind[k]) for k, b in enumerate(inputs.power) if b is not None]
    st = np.concatenate(states) if states else np.zeros(0, dtype=np.int8)
    return PowerCounts(inputs.counts.power_samples, inputs.counts.power_invalid or 0, int(np.sum(st == NORMAL)),
                       int(np.sum(st == VORTEX_RING)), int(np.sum(st == WINDMILL)))


def _progress(method: str, inputs: GraphInputs, show: bool):
    if not show:
        return None
    from tqdm import tqdm

    total = inputs.n_states if method != "smooth" else None
    return tqdm(total=total, desc=f"estimate ({method})", unit=" states" if total else " iter", leave=False,
                dynamic_ncols=True)


def _solve(method, flight, vehicle, cfg, calibration, builder, bar, summary: GraphSummary):
    """(wind, covariance, update seconds or None, calibration states, calibration variables, contact forces
    (state → (force, covariance))) of ``method``."""
    inputs = builder.inputs
    if method == "smooth":
        passed = smooth_in_passes(flight, vehicle, cfg, calibration, builder, bar)
        summary.iterations = passed.result.iterations
        if passed.gain_pass is not None:
            summary.gain_pass = GainPass(*passed.gain_pass)
        s = passed.result
        return s.wind, s.covariance, None, s.calibration, s.track, s.contact
    r = run_online(builder, bar, ("now",) if method == "online" else ("lagged",))
    if method == "online":
        # stamped at the time the state stands for (its interval's middle, like PX4's timestamp_sample);
        # it exists `latency_seconds` later
        summary.latency_seconds = 0.5 * inputs.dt + inputs.power_delay
        # judged at what each update knew, so that no flag depends on later data
        return r.now, r.now_cov, r.update_seconds, r.calibration, r.calibration_now, r.contact
    return r.lagged, r.lagged_cov, r.update_seconds, r.calibration, r.calibration_track, r.contact


def _reweighting_passes(method, flight, vehicle, cfg, calibration, builder, summary: GraphSummary, solved, frozen):
    """Solves without the faulty rotors' power samples and with the failing drag down-weighted
    (:mod:`.monitor`), each judged, until a verdict asks for nothing new (at most ``consistency.max_passes``
    solves in all).  Returns (what was applied or None, the last solution, its builder, its verdict)."""
    causal, inputs = method != "smooth", builder.inputs
    verdict = judge(builder, solved[0], solved[4], cfg, causal, frozen)
    applied = None
    for _ in range(cfg.consistency.max_passes - 1):
        if not verdict.asks_more(applied, cfg.consistency.contact_state):
            break
        applied = verdict if applied is None else applied.merged(verdict)
        builder = _judged_builder(inputs, applied, cfg, vehicle)
        solved = _solve(method, flight, vehicle, cfg, calibration, builder, None, summary)
        verdict = judge(builder, solved[0], with_contact(solved[4], solved[5], builder), cfg, causal, frozen, applied)
    return applied, solved, builder, verdict


def _consistent_solve(method, flight, vehicle, cfg, calibration, builder, bar, summary: GraphSummary):
    """:func:`_solve`, judged with ``consistency.enabled``: returns (solution with the widened covariance,
    builder, flags per interval or None).

    Online the passes run on the method itself.  When the smoothed solution fails a test, smoothing
    takes what to exclude and down-weight from the same passes run causally (a whole-flight solve
    spreads a contact over the wind before a centred test sees all of it), then smooths again with
    that applied.  The flags are the final solution's
    verdict against the unweighted inputs.

    Drag alone cannot tell a contact from a wind change: the estimate is then the drag's reading (a drag
    change in free flight is far more often wind than a contact), and where an interval is flagged
    ambiguous its covariance gains d dᵀ, d the difference to the solution that took the contact, so one σ
    reaches that reading too; ``/contact`` is that solution's.
    """
    if not cfg.consistency.enabled:
        return (*_solve(method, flight, vehicle, cfg, calibration, builder, bar, summary)[:5], None), builder, None
    causal, first_builder = method != "smooth", builder
    frozen = frozen_rotors(flight, builder.inputs, cfg.consistency.frozen_seconds, causal)
    if causal:
        solved = first = _solve(method, flight, vehicle, cfg, calibration, builder, bar, summary)
        first_wind = solved[0]
        applied, solved, builder, verdict = _reweighting_passes(method, flight, vehicle, cfg, calibration, builder,
                                                                summary, solved, frozen)
    else:
        solved = first = _solve(method, flight, vehicle, cfg, calibration, builder, bar, summary)
        first_wind, applied = solved[0], None
        verdict = judge(builder, solved[0], solved[4], cfg, causal, frozen)
        if verdict.asks_more(None):
            online = GraphBuilder(build_inputs(flight, vehicle, cfg, causal=True, calibration=calibration), cfg,
                                  vehicle)
            scratch = GraphSummary("online", 0, 0.0, 0.0, 0.0)
            applied, *_ = _reweighting_passes(
                "online", flight, vehicle, cfg, calibration, online, scratch,
                _solve("online", flight, vehicle, cfg, calibration, online, None, scratch),
                frozen_rotors(flight, online.inputs, cfg.consistency.frozen_seconds, True))
        if applied is not None:
            builder = _judged_builder(builder.inputs, applied, cfg, vehicle)
            solved = _solve(method, flight, vehicle, cfg, calibration, builder, None, summary)
            verdict = judge(builder, solved[0], with_contact(solved[4], solved[5], builder), cfg, causal, frozen)
    flags = verdict.flags
    if applied is not None:  # the final solution's rotor flags against the unweighted inputs, and the contacts taken
        final = judge(first_builder, solved[0], solved[4], cfg, causal, frozen).flags
        flags = [sorted({f for f in a if f not in (CONTACT, AMBIGUOUS)} | {f for f in b if f in (CONTACT, AMBIGUOUS)})
                 for a, b in zip(final, applied.flags, strict=True)]
    summary.excluded_power_samples = _power_samples(first_builder.inputs) - _power_samples(builder.inputs)
    summary.flag_episodes = [FlagEpisode(e.flag, e.start, e.end) for e in episodes(flags, first_builder.inputs)]
    wind, cov, *rest = solved
    cov = cover_both(cov * verdict.scale[:, None, None], flags, first_wind, wind)
    if cfg.consistency.contact_state:  # the /contact series in place of the graph's contact forces
        rest[-1] = contact_series(first_builder, wind, cov, rest[-2], rest[-1], cfg)
        summary.contact_episodes = contact_episodes(rest[-1], first_builder.inputs.dt)
    else:
        rest[-1] = None
    if applied is not None and not first_builder.inputs.has_power:
        scale = judge(first_builder, first[0], first[4], cfg, causal, frozen).scale
        wind, cov, rest = first[0], cover_both(first[1] * scale[:, None, None], flags, wind, first[0]), \
            [*first[2:5], rest[-1]]
    return (wind, cov, *rest), builder, flags


def _judged_builder(inputs: GraphInputs, applied, cfg: EstimatorConfig, vehicle) -> GraphBuilder:
    """The graph after a verdict: faulty rotors excluded, contacts down-weighted or held as a contact force."""
    contact = contact_mask(applied, cfg)
    return GraphBuilder(reweighted(inputs, applied, scale_drag=contact is None), cfg, vehicle, contact=contact)


def _power_samples(inputs: GraphInputs) -> int:
    return sum(len(b) for b in inputs.power if b is not None)


def _learned_walk(cfg: EstimatorConfig, inputs: GraphInputs, vehicle: Vehicle
                  ) -> tuple[EstimatorConfig, LearnedIntensity | None]:
    """With ``wind.learn_intensity``: the walk density learned from the whole flight in place of the set one
    (kept when the maximum is at the upper end of the searched range)."""
    if not cfg.wind.learn_intensity:
        return cfg, None
    learned = learn_horizontal(inputs, vehicle)
    if learned is None or learned.bound == "upper":
        return cfg, learned
    return cfg.with_(wind={"q_horizontal": learned.q}), learned


def _solve_bounded(method, flight, vehicle, cfg, calibration, inputs, bar, summary: GraphSummary):
    """:func:`_solve`, then (:mod:`.calibration_bounds`) solved again with the drag parameters held at the
    prior when their estimate is out of bounds, and (smoothing) the prior σ of undetermined states added to
    the covariance: (wind, covariance, update seconds or None, builder, notes, flags per interval or None)."""
    builder = GraphBuilder(inputs, cfg, vehicle)
    solved, builder, flags = _consistent_solve(method, flight, vehicle, cfg, calibration, builder, bar, summary)
    wind, cov, timings, summary.calibration, _, contact = solved
    notes = []
    reasons = refused_drag(summary.calibration, vehicle)
    if reasons:
        held, refused = cfg.with_(calibration={"states": tuple(s for s in cfg.calibration.states if s != "drag")}), \
            summary.calibration
        builder = GraphBuilder(inputs, held, vehicle)
        solved, builder, flags = _consistent_solve(method, flight, vehicle, held, calibration, builder, bar, summary)
        wind, cov, timings, summary.calibration, _, contact = solved
        cov = cov + held_drag_covariance(wind, inputs, vehicle, refused)
        notes.append(hold_note(reasons))
    # the smoother's states are the whole flight's; online, each estimate's marginal holds the states'
    # uncertainty as it was then, and the last epoch's verdict says nothing about the earlier ones
    extra, names = undetermined_covariance(wind, inputs, vehicle, summary.calibration) if method == "smooth" else \
        (None, [])
    if names:
        cov = cov + extra
        notes.append(f"self-calibration: {', '.join(names)} not determined by the data (σ above half the prior "
                     "σ): the prior σ is included in the wind's")
    return wind, cov, timings, builder, notes, flags, contact


def estimate(flight: Flight, *, method: str = "online", config: EstimatorConfig | None = None,
             vehicle: Vehicle | None = None, calibration: Calibration | None = None,
             progress: bool = False) -> WindSeries:
    """Estimate the wind of ``flight`` with ``method`` (one of :data:`METHODS`); returns its series.

    The flight's vehicle attachment is used unless ``vehicle`` is given; ``calibration`` is applied to
    it.  Raises :class:`EstimationError` (one line naming the flight and topic) when the data cannot
    serve the sources.
    """
    if method not in METHODS:
        raise EstimationError(f"method: expected one of {list(METHODS)}, got {method!r}")
    cfg, note = _gate_force_bias(flight, config or EstimatorConfig())
    vehicle = vehicle or flight.vehicle
    if vehicle is None:
        raise EstimationError(f"{flight.path}: no vehicle.toml attachment; pass a vehicle file (--vehicle)")
    if calibration is not None:
        vehicle = calibration.apply(vehicle)
    tic, flags = time.perf_counter(), None
    inputs = build_inputs(flight, vehicle, cfg, causal=(method != "smooth"), calibration=calibration)
    cfg, learned = _learned_walk(cfg, inputs, vehicle)
    summary = GraphSummary(method, inputs.n_states, float(inputs.t_end[-1] - inputs.t_start[0]),
                           time.perf_counter() - tic, 0.0, sources=tuple(cfg.sources))
    bar = _progress(method, inputs, progress)
    try:
        tic = time.perf_counter()
        wind, cov, timings, builder, notes, flags, contact = _solve_bounded(method, flight, vehicle, cfg, calibration,
                                                                            inputs, bar, summary)
        summary.solve_seconds = time.perf_counter() - tic
        solved_cov = cov
        cov, summary.considered, summary.model = all_considers(
            wind, cov, inputs, cfg, vehicle, calibrated=calibration is not None,
            force_bias_estimated=builder.chains.force_bias, causal=method != "smooth")
        if contact is not None:
            widen_by_considers(contact, inputs, cov - solved_cov)
    except RuntimeError as exc:  # GTSAM's C++ exceptions arrive as RuntimeError; the considers are numpy only
        raise graph_error(exc) from None
    finally:
        if bar is not None:
            bar.close()
    summary.power, summary.drag = power_counts(inputs, wind), drag_counts(inputs.counts)
    summary.factor_failures = builder.health.failures
    summary.notes = ([note] if note else []) + notes
    summary.learned_walk = learned
    if not np.all(np.isfinite(wind)):
        raise EstimationError("the estimate contains non-finite values; the data do not determine the wind")
    return WindSeries(method, inputs.t_mid, wind, cov, summary, update_seconds=timings, flags=flags, contact=contact)
