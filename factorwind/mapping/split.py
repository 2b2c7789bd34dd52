"""One bin's map solved in two halves that can run in two processes, then joined on their separator.

The grid is cut across one horizontal axis between node planes ``cut − 1``
and ``cut``.  Every variable gets a side: nodes below the two planes A,
above them B, the two planes S (a prior row couples a node to its
neighbours, an estimate its cell's two planes); a flight's knot is A or B
when only estimates of that side read it, S when both do (and the later of
two linked knots on opposite sides).  Every factor then lies on A ∪ S or on
B ∪ S, so with p(A, B, S) = p(A | S) p(B | S) p(S):

1. each side builds its factors (:func:`~factorwind.mapping.graph.graph_of`)
   and eliminates its own variables (``eliminatePartialMultifrontal``, METIS
   order), leaving a Bayes tree of p(side | S) and factors on S alone;
2. the factors on S of both sides give S's information matrix; its
   Cholesky factor gives S's mean and joint covariance (dense, a few
   thousand unknowns);
3. each side walks its Bayes tree from the roots with S's joint covariance
   and mean as the roots' parent (:func:`~factorwind.mapping.solve.clique_joint`),
   giving its nodes' means by back-substitution and their exact marginals.

It is the same linear system as :func:`~factorwind.mapping.build.solve_bin`
solves in one elimination; only the elimination order and the floating-point
order differ (measured differences ~1e-13, ``docs/campaigns.md``).
:func:`solve_split` runs the three steps in this process;
:mod:`factorwind.campaign.mapsolve` runs steps 1 and 3 on two Dask workers.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from scipy.linalg import lapack

from factorwind.errors import FactorwindError
from factorwind.mapping.gmrf import MaternPrior
from factorwind.mapping.graph import Layout, Subset, graph_of
from factorwind.mapping.grid import Grid
from factorwind.mapping.jacobian import DIM
from factorwind.mapping.solve import clique_joint, single_threaded_blas
from factorwind.mapping.turbulence import Turbulence

A, B, S = 0, 1, 2
MIN_PLANES = 6
"""A cut needs at least this many node planes along its axis (each side then keeps two of its own)."""
CUT_RANGE = 4
"""Cuts tried: the middle plane of each horizontal axis ± this many planes."""
SEPARATOR_WEIGHT = 3.0
"""A separator key counts as this many side keys when cuts are compared."""


@dataclass
class Split:
    """Where a bin's graph is cut: ``axis`` (0 north, 1 east), ``cut``; ``side`` (n_keys,) A, B or S per key."""

    axis: int
    cut: int
    side: np.ndarray

    @property
    def separator(self) -> np.ndarray:
        """The keys of S, increasing."""
        return np.flatnonzero(self.side == S)


def _sides(grid: Grid, lay: Layout, axis: int, cut: int) -> tuple[np.ndarray, np.ndarray]:
    """(side per key (n_keys,), side of each estimate's factor (N,))."""
    plane = np.unravel_index(np.arange(grid.n_nodes), grid.shape)[axis]
    side = np.full(lay.n_keys, A, dtype=np.int8)
    side[: grid.n_nodes] = np.where(plane <= cut - 2, A, np.where(plane >= cut + 1, B, S))
    base = plane[lay.nodes[:, 0]]  # corner 0 is the cell's lowest corner
    own = np.where(base <= cut - 2, A, np.where(base >= cut, B, S))  # S: the cell between the two planes
    n_knots = lay.n_keys - grid.n_nodes
    if n_knots:
        seen = np.zeros((2, n_knots), dtype=bool)
        for col in (0, 1):
            for s in (A, B):
                np.logical_or.at(seen[s], lay.knot_key[own == s, col] - grid.n_nodes, True)
        knot = np.where(seen[A] & seen[B], S, np.where(seen[B], B, A)).astype(np.int8)
        linked = np.ones(n_knots, dtype=bool)  # knot k is linked to k + 1 unless it ends its chain
        linked[[first + n - 1 - grid.n_nodes for first, n in lay.chains]] = False
        opposite = linked[:-1] & (knot[:-1] != S) & (knot[1:] != S) & (knot[:-1] != knot[1:])
        knot[1:][opposite] = S
        side[grid.n_nodes :] = knot
    neutral = own == S
    if n_knots:  # an estimate in the middle cell goes with its knots' side
        own[neutral] = np.where((side[lay.knot_key[neutral]] == B).any(axis=1), B, A)
    else:
        own[neutral] = A
    return side, own


def plan_split(grid: Grid, lay: Layout) -> Split | None:
    """The cut, near the middle of either horizontal axis, that best balances the halves; None on a small grid.

    Score: the larger side's keys plus :data:`SEPARATOR_WEIGHT` per separator
    key (each half's top cliques and the dense separator solve grow with it).
    """
    best, score = None, np.inf
    for axis in (0, 1):
        n = grid.shape[axis]
        if n < MIN_PLANES:
            continue
        for cut in range(max(2, n // 2 - CUT_RANGE), min(n - 2, n // 2 + CUT_RANGE) + 1):
            side, _ = _sides(grid, lay, axis, cut)
            counts = np.bincount(side, minlength=3)
            this = max(counts[A], counts[B]) + SEPARATOR_WEIGHT * counts[S]
            if this < score:
                best, score = Split(axis, cut, side), this
    return best


def side_subset(grid: Grid, lay: Layout, split: Split, which: int) -> Subset:
    """The factors of side ``which`` (A or B)."""
    _, own = _sides(grid, lay, split.axis, split.cut)
    plane = np.unravel_index(np.arange(grid.n_nodes), grid.shape)[split.axis]
    centers = np.flatnonzero((plane <= split.cut - 1) == (which == A))
    knot = split.side[grid.n_nodes :]
    firsts = np.array([first - grid.n_nodes for first, _ in lay.chains], dtype=np.int64)
    starts = np.flatnonzero((knot[firsts] == B) == (which == B)) if len(firsts) else np.zeros(0, np.int64)
    linked = np.ones(len(knot), dtype=bool)
    linked[[first + n - 1 - grid.n_nodes for first, n in lay.chains]] = False
    pair_b = np.zeros(len(knot), dtype=bool)
    pair_b[:-1] = (knot[:-1] == B) | (knot[1:] == B)
    links = np.flatnonzero(linked & (pair_b == (which == B))) + grid.n_nodes
    return Subset(centers, np.flatnonzero(own == which), starts, links)


def eliminate_side(grid: Grid, prior: MaternPrior, turb: Turbulence, lay: Layout, split: Split, which: int):
    """Step 1 for side ``which`` → (Bayes tree of p(side | S), [(keys, augmented information)] on S)."""
    graph = graph_of(grid, prior, turb, lay, side_subset(grid, lay, split, which))
    metis = gtsam.Ordering.MetisGaussianFactorGraph(graph)
    own = split.side == which
    order = gtsam.Ordering()
    for j in range(metis.size()):
        if own[metis.at(j)]:
            order.push_back(metis.at(j))
    try:
        tree, rest = graph.eliminatePartialMultifrontal(order)
    except RuntimeError as exc:
        raise FactorwindError(f"the map's linear system is singular: {' '.join(str(exc).split())}") from None
    remainder = [(list(rest.at(i).keys()), np.array(rest.at(i).augmentedInformation())) for i in range(rest.size())
                 if rest.at(i) is not None]
    return tree, remainder


def solve_separator(split: Split, remainders) -> tuple[np.ndarray, np.ndarray]:
    """Step 2: S's mean (3n,) and joint covariance (3n, 3n), keys as :attr:`Split.separator`, from both sides'
    factors on S (``remainders``: lists of (keys, augmented information [A b]ᵀ[A b]))."""
    keys = split.separator
    where = np.full(len(split.side), -1, dtype=np.int64)
    where[keys] = np.arange(len(keys))
    n = DIM * len(keys)
    hessian, eta = np.zeros((n, n)), np.zeros(n)
    for keys_f, aug in (r for part in remainders for r in part):
        idx = (DIM * where[np.asarray(keys_f)][:, None] + np.arange(DIM)).ravel()
        hessian[np.ix_(idx, idx)] += aug[:-1, :-1]
        eta[idx] += aug[:-1, -1]
    with single_threaded_blas():  # OpenBLAS's threads: 10x the CPU on 2 shared cores (docs/campaigns.md)
        upper, status = lapack.dpotrf(hessian, lower=0)
        if status != 0:
            raise FactorwindError("the map's linear system is singular (its separator is not positive definite)")
        mean = lapack.dpotrs(upper, eta, lower=0)[0]
        cov, _ = lapack.dpotri(upper, lower=0)  # upper triangle of the inverse
    return mean, np.triu(cov) + np.triu(cov, 1).T


def walk_side(tree: gtsam.GaussianBayesTree, n_nodes: int, split: Split, mean_s: np.ndarray, cov_s: np.ndarray):
    """Step 3: (mean (n_nodes, 3), covariance (n_nodes, 3, 3)) of this side's nodes (NaN elsewhere)."""
    mean, cov = np.full((n_nodes, DIM), np.nan), np.full((n_nodes, DIM, DIM), np.nan)
    sep = split.separator.tolist()
    with single_threaded_blas():
        stack = [(root, sep, cov_s, mean_s) for root in tree.roots()]
        while stack:
            clique, parent_keys, parent_cov, parent_mean = stack.pop()
            keys, nf, joint, x = clique_joint(clique.conditional(), parent_keys, parent_cov, parent_mean)
            for i, k in enumerate(keys[: nf // DIM]):
                if k < n_nodes:
                    mean[k] = x[DIM * i : DIM * (i + 1)]
                    cov[k] = joint[DIM * i : DIM * (i + 1), DIM * i : DIM * (i + 1)]
            stack.extend((clique[j], keys, joint, x) for j in range(clique.nrChildren()))
    return mean, cov


def separator_nodes(split: Split, n_nodes: int, mean_s: np.ndarray, cov_s: np.ndarray, mean, cov) -> None:
    """Write S's node means and marginals (from step 2) into ``mean`` (n_nodes, 3) and ``cov`` (n_nodes, 3, 3)."""
    for i, k in enumerate(split.separator.tolist()):
        if k < n_nodes:
            mean[k] = mean_s[DIM * i : DIM * (i + 1)]
            cov[k] = cov_s[DIM * i : DIM * (i + 1), DIM * i : DIM * (i + 1)]


def solve_split(grid: Grid, prior: MaternPrior, turb: Turbulence, lay: Layout, split: Split):
    """Steps 1–3 in this process → (mean (n_nodes, 3), covariance (n_nodes, 3, 3))."""
    halves = [eliminate_side(grid, prior, turb, lay, split, which) for which in (A, B)]
    mean_s, cov_s = solve_separator(split, [rest for _, rest in halves])
    mean, cov = np.full((grid.n_nodes, DIM), np.nan), np.full((grid.n_nodes, DIM, DIM), np.nan)
    for tree, _ in halves:
        m, c = walk_side(tree, grid.n_nodes, split, mean_s, cov_s)
        own = ~np.isnan(m[:, 0])
        mean[own], cov[own] = m[own], c[own]
    separator_nodes(split, grid.n_nodes, mean_s, cov_s, mean, cov)
    return mean, cov
