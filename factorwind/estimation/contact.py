"""Contact force as a state of the wind graph: where it is held, what it is estimated to be, how likely it acts.

With ``consistency.contact_state`` (and ``consistency.enabled``), the intervals that the judge
(:mod:`.monitor`) takes for a contact — the drag failing where the rotors' power, which no
external force enters, disagrees with the wind the drag pulls to — get a contact force C(k)
(body FRD, N) in their drag factor instead of a down-weighted drag σ (:mod:`factors.contact`):
a zero-mean prior of σ ``consistency.contact_sigma`` and a random walk of
``consistency.contact_walk`` N/√s between consecutive contact intervals.  This is a switchable
constraint whose switch is the windowed χ² test: C is exactly zero, with no variable, wherever the
data do not demand it, so a contact-free flight's graph is the one without the state.

The ``/contact`` output (:class:`ContactSeries`) holds, per wind-state interval, the force and its
covariance (the graph's marginal; zeros where it held no contact), and the probability that a
contact acts: the posterior of "contact" against "none" from the interval's drag residual at the
final wind without the contact term, e = A W − b + β (body FRD, N) with variance v = σ_d² + diag(A P_W Aᵀ)
per axis (noise, and the wind's own uncertainty): under "none" e ~ N(0, v), under "contact"
e ~ N(0, v + σ_c²), with prior probability ``consistency.contact_prior`` per interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.consistency import Track, drag_residual_rows
from factorwind.estimation.monitor import CONTACT
from factorwind.estimation.summary import ContactEpisode
from factorwind.estimation.symbols import CONTACT as CONTACT_CHAIN

if TYPE_CHECKING:
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.inputs import GraphInputs
    from factorwind.estimation.monitor import Verdict


PROBABLE = 0.5
"""A contact episode (the summary's): where the graph held a contact force and its probability exceeds this."""


@dataclass
class ContactSeries:
    """``/contact``: ``t`` (K,) s since the flight's start; ``force`` (K,3) body FRD N; ``covariance`` (K,3,3) N²
    (zeros where the graph held no contact force); ``probability`` (K,) 0–1 that a contact acts."""

    t: np.ndarray
    force: np.ndarray
    covariance: np.ndarray
    probability: np.ndarray


def contact_mask(applied: Verdict | None, cfg: EstimatorConfig) -> np.ndarray | None:
    """(K,) bool: the intervals that hold a contact force (the judge's contacts), or None without the state."""
    if applied is None or not (cfg.consistency.enabled and cfg.consistency.contact_state):
        return None
    mask = np.array([CONTACT in row for row in applied.flags], dtype=bool)
    return mask if mask.any() else None


def with_contact(track: Track, estimated: dict[int, tuple[np.ndarray, np.ndarray]], builder: GraphBuilder) -> Track:
    """``track`` (calibration variables: one dict, or one per state) plus the graph's contact forces, so that the
    judge's drag residuals include them: a contact episode then grows only where its force does not explain the
    drag (a trailing window would otherwise carry the push's residuals a window past its end)."""
    if not estimated:
        return track
    forces = {CONTACT_CHAIN.key(builder.k0 + k): f for k, (f, _) in estimated.items()}
    if isinstance(track, list):
        return [{**row, **forces} for row in track]
    return {**track, **forces}


def drag_residuals(builder: GraphBuilder, wind: np.ndarray, track: Track) -> tuple[np.ndarray, np.ndarray]:
    """(K,3) the drag residual A W − b + β + q(v̄) (body FRD, N) at ``wind`` without any contact force, and (K,3)
    its noise σ (NaN where an interval has no drag factor, or the drag model is not a force model).
    ``track``: the calibration variables' estimates (force bias β, drag parameters)."""
    K = builder.inputs.n_states
    d = builder.inputs.drag
    if d is None or not builder.drag_model.force_model:
        return np.full((K, 3), np.nan), np.full((K, 3), np.nan)
    sigma = np.full((K, 3), np.nan)
    sigma[d.ok] = d.sigma[d.ok]
    return drag_residual_rows(builder, wind, track, contact=False), sigma


def probability(residual: np.ndarray, variance: np.ndarray, sigma_contact: float, prior: float) -> np.ndarray:
    """(K,) posterior probability of a contact from residuals (K,3) N and their variances (K,3) N² without one."""
    rho = sigma_contact**2 / variance
    log_bf = np.sum(-0.5 * np.log1p(rho) + 0.5 * residual**2 / variance * rho / (1.0 + rho), axis=1)
    if prior <= 0 or prior >= 1:  # a certainty the data cannot move
        return np.full(len(residual), float(prior >= 1))
    logit = np.log(prior) - np.log1p(-prior) + log_bf
    out = 1.0 / (1.0 + np.exp(-np.clip(logit, -700, 700)))
    return np.where(np.isfinite(log_bf), out, 0.0)


def contact_series(builder: GraphBuilder, wind: np.ndarray, wind_cov: np.ndarray, track: Track,
                   estimated: dict[int, tuple[np.ndarray, np.ndarray]], cfg: EstimatorConfig) -> ContactSeries:
    """The ``/contact`` series of a solution: ``builder`` without contact forces (the first one), the final
    ``wind`` (K,3) and ``wind_cov`` (K,3,3), and the graph's ``estimated`` contact forces (state → (force, cov))."""
    inputs = builder.inputs
    K = inputs.n_states
    force, cov = np.zeros((K, 3)), np.zeros((K, 3, 3))
    for k, (f, P) in estimated.items():
        force[k], cov[k] = f, P
    r, sigma = drag_residuals(builder, wind, track)
    variance = sigma**2
    if inputs.drag is not None:
        A = inputs.drag.A
        variance = variance + np.einsum("kij,kjl,kil->ki", A, np.nan_to_num(wind_cov), A)
    p = probability(np.nan_to_num(r), np.where(np.isfinite(variance), variance, 1.0), cfg.consistency.contact_sigma,
                    cfg.consistency.contact_prior)
    p[~np.all(np.isfinite(r), axis=1)] = 0.0
    return ContactSeries(inputs.t_mid.copy(), force, cov, p)


def contact_episodes(series: ContactSeries, dt: float) -> list[ContactEpisode]:
    """Runs of intervals where the graph held a contact force and a contact is probable (above ``PROBABLE``):
    start, end (s) and the force's mean (body FRD, N).  (The judge's trailing window keeps a contact state up to a
    window past a push's end; its force is then near zero, and so is the probability.)"""
    on = (np.einsum("kii->k", series.covariance) > 0) & (series.probability > PROBABLE)
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        mean = series.force[a:b].mean(axis=0)
        out.append(ContactEpisode(float(series.t[a] - 0.5 * dt), float(series.t[b - 1] + 0.5 * dt),
                                  [float(x) for x in mean]))
    return out


def widen_by_considers(series: ContactSeries, inputs: GraphInputs, added: np.ndarray) -> None:
    """Add to the held contact forces' covariance what the consider parameters ``added`` (K,3,3) (m/s)² to the
    wind's: a force read as C = b − A W − β errs by A δW where the wind errs by δW (the drag's linear model)."""
    if inputs.drag is None:
        return
    held = np.einsum("kii->k", series.covariance) > 0
    A = inputs.drag.A[held]
    series.covariance[held] += np.einsum("kij,kjl,kml->kim", A, np.nan_to_num(added[held]), A)
