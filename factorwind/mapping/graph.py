"""The map's linear graph of one time bin, whole or one side of a split (:mod:`~factorwind.mapping.split`).

Keys: the grid nodes' flat indices, then the knots of every flight's shared
error (:mod:`~factorwind.mapping.turbulence`), flight after flight.  The
factors, in this order: the GMRF prior row of every node
(:func:`~factorwind.mapping.gmrf.prior_factors`), one factor per estimate
(its cell's corners and its two knots), then per flight the first knot's
prior and the Gauss–Markov link of every knot to the next.  A subset of the
factors (``Subset``) is built in the same order with the same arithmetic,
so a side of a split holds exactly the whole graph's factors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from factorwind.errors import FactorwindError
from factorwind.mapping.gmrf import MaternPrior, prior_factors
from factorwind.mapping.grid import Grid
from factorwind.mapping.jacobian import DIM, jacobian_factor
from factorwind.mapping.samples import MapSamples
from factorwind.mapping.turbulence import Turbulence


@dataclass
class Layout:
    """Where every factor of a bin's graph sits: the samples inside the grid and the keys they touch.

    ``s``: the samples inside the grid; ``nodes``, ``weights`` (N, C): their
    cell's corner keys and interpolation weights; ``knot_key`` (N, 2),
    ``frac`` (N,): their two knots and the second one's weight (zeros
    without turbulence); ``chains``: (first key, knot count) per flight;
    ``n_keys``: nodes + knots; ``mu`` (3,) m/s: the prior mean (mean estimate).
    """

    s: MapSamples
    nodes: np.ndarray
    weights: np.ndarray
    knot_key: np.ndarray
    frac: np.ndarray
    chains: list[tuple[int, int]]
    n_keys: int
    mu: np.ndarray


@dataclass
class Subset:
    """Which factors to build: node prior rows ``centers`` (node indices), estimates ``samples`` (indices
    into the layout's samples), chain ``starts`` (indices into its chains) and ``links`` (knot keys k whose
    link k → k+1 is wanted).  None for any of them: all."""

    centers: np.ndarray | None = None
    samples: np.ndarray | None = None
    starts: np.ndarray | None = None
    links: np.ndarray | None = None


def whitening(cov: np.ndarray) -> np.ndarray:
    """(N, 3, 3) W with W P Wᵀ = I for covariances P (N, 3, 3); a bad P raises FactorwindError."""
    sym = 0.5 * (cov + np.transpose(cov, (0, 2, 1)))
    try:
        chol = np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        bad = int(np.flatnonzero(np.linalg.eigvalsh(sym)[:, 0] <= 0)[0])
        raise FactorwindError(f"estimate {bad}: its covariance is not positive definite") from None
    return np.linalg.inv(chol)


def _knots(t: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Knot j (N,) and fraction (N,) of times t (N,) on knots every ``step`` s; knot count."""
    u = (t - t[0]) / step
    n = int(math.floor(u[-1])) + 2
    j = np.minimum(np.floor(u).astype(np.int64), n - 2)
    return j, u - j, n


def layout(grid: Grid, turb: Turbulence, s: MapSamples) -> Layout:
    """The keys of samples ``s`` on ``grid`` (samples outside the grid are dropped)."""
    inside, nodes, weights = grid.interpolation(s.position)
    s = s.select(inside)
    knot_key = np.zeros((len(s), 2), dtype=np.int64)
    frac = np.zeros(len(s))
    chains = []
    next_key = grid.n_nodes
    if turb.enabled:
        for f in np.unique(s.flight):
            m = np.flatnonzero(s.flight == f)
            j, fr, n = _knots(s.t[m], turb.step)
            knot_key[m, 0], knot_key[m, 1], frac[m] = next_key + j, next_key + j + 1, fr
            chains.append((next_key, n))
            next_key += n
    return Layout(s, nodes, weights, knot_key, frac, chains, next_key, s.wind.mean(axis=0))


def _chain_factors(graph: gtsam.GaussianFactorGraph, turb: Turbulence, lay: Layout, subset: Subset) -> None:
    unit = gtsam.noiseModel.Unit.Create(DIM)
    sig = np.maximum(turb.sigma, 1e-6)
    phi = np.exp(-turb.step / np.maximum(turb.time, 1e-9))
    q = sig * np.sqrt(1.0 - phi**2)
    starts = None if subset.starts is None else set(subset.starts.tolist())
    links = None if subset.links is None else set(subset.links.tolist())
    for c, (first, n) in enumerate(lay.chains):
        if starts is None or c in starts:
            graph.add(first, np.diag(1.0 / sig), np.zeros(DIM), unit)
        for k in range(first, first + n - 1):
            if links is None or k in links:
                graph.add(k, np.diag(-phi / q), k + 1, np.diag(1.0 / q), np.zeros(DIM), unit)


def graph_of(grid: Grid, prior: MaternPrior, turb: Turbulence, lay: Layout, subset: Subset | None = None,
             bar=None) -> gtsam.GaussianFactorGraph:
    """The factors of ``subset`` (None: all) of the bin laid out in ``lay``.  ``bar``: a tqdm bar or None."""
    subset = subset or Subset()
    s = lay.s
    whiten = whitening(s.covariance)
    zeros = gtsam.Values()
    for k in range(lay.n_keys):
        zeros.insert(k, np.zeros(DIM))
    graph = gtsam.GaussianFactorGraph()
    for factor in prior_factors(grid, prior, lay.mu, zeros, bar, subset.centers):
        graph.push_back(factor)
    for i in range(len(s)) if subset.samples is None else subset.samples.tolist():
        w = whiten[i]
        blocks = [c * w for c in lay.weights[i]]
        keys = lay.nodes[i].tolist()
        if turb.enabled:
            keys += lay.knot_key[i].tolist()
            blocks += [(1.0 - lay.frac[i]) * w, lay.frac[i] * w]
        graph.push_back(jacobian_factor(keys, np.hstack(blocks), w @ s.wind[i], zeros))
        if bar is not None:
            bar.update(1)
    if turb.enabled:
        _chain_factors(graph, turb, lay, subset)
    return graph


def build_graph(grid: Grid, prior: MaternPrior, turb: Turbulence, s: MapSamples, bar=None):
    """The linear graph of samples ``s`` → graph, prior mean μ (3,) m/s, chains.

    Samples outside ``grid`` are dropped.  ``chains`` lists (first key, knot
    count) per flight.  ``bar``: a tqdm bar updated per factor, or None.
    """
    lay = layout(grid, turb, s)
    return graph_of(grid, prior, turb, lay, None, bar), lay.mu, lay.chains
