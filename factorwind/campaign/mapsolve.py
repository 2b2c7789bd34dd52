"""The campaign's map solved on two Dask workers: each eliminates and walks one half of the grid.

After the last flight the workers are idle and the map is one solve
(:mod:`factorwind.mapping.split`): the client plans the cut, each of two
workers builds and eliminates its half's factors and keeps its Bayes tree
(step 1), the client solves the separator from the two halves' remaining
factors (step 2), and the same two workers walk their trees with the
separator's mean and covariance (step 3), returning their nodes' means and
marginals.  The tasks of step 3 are pinned to the worker that holds the
tree; if anything goes wrong between the steps (a worker died, a tree is
gone), the bin is solved in the client as ``factorwind map`` solves it, so
the map is always made.
"""

from __future__ import annotations

import time
import uuid

import gtsam
import numpy as np

from factorwind.mapping.build import solve_bin
from factorwind.mapping.graph import layout
from factorwind.mapping.jacobian import DIM
from factorwind.mapping.split import A, B, eliminate_side, plan_split, separator_nodes, solve_separator, walk_side

MIN_NODES = 2000
"""Grids with fewer nodes are solved in the client: below this the round trips cost more than the halving saves."""

_HELD: dict[tuple[str, int], gtsam.GaussianBayesTree] = {}
"""This worker's Bayes trees between steps 1 and 3, by (job, side); a new job drops older ones."""


def eliminate_task(grid, prior, turb, lay, split, which: int, job: str):
    """Step 1 on a worker: eliminate side ``which``, keep its Bayes tree, return its factors on the separator."""
    for held in [k for k in _HELD if k[0] != job]:
        del _HELD[held]
    tree, remainder = eliminate_side(grid, prior, turb, lay, split, which)
    _HELD[(job, which)] = tree
    return remainder


def walk_task(n_nodes: int, split, separator, which: int, job: str):
    """Step 3 on the worker that ran step 1 for ``which``: its nodes' means and marginals."""
    tree = _HELD.pop((job, which))  # KeyError: this worker is not the one that eliminated (it restarted)
    mean_s, cov_s = separator
    return walk_side(tree, n_nodes, split, mean_s, cov_s)


def two_worker_solver(client, workers: list[str]):
    """A ``solver`` for :func:`~factorwind.mapping.build_map` running each bin's halves on ``workers[:2]``."""

    def solve(grid, prior, turb, s, bar=None):
        tic = time.perf_counter()
        lay = layout(grid, turb, s)
        split = plan_split(grid, lay) if grid.n_nodes >= MIN_NODES and len(workers) >= 2 else None
        if split is None:
            return solve_bin(grid, prior, turb, s, bar)
        try:
            return _solve_on(client, workers[:2], grid, prior, turb, lay, split, tic)
        except Exception:  # noqa: BLE001 - a lost worker or tree: solve here, as the map verb would
            return solve_bin(grid, prior, turb, s, bar)

    return solve


def _solve_on(client, workers, grid, prior, turb, lay, split, tic):
    job = uuid.uuid4().hex
    pin = {"allow_other_workers": False, "pure": False}
    [shared] = client.scatter([lay], workers=workers, broadcast=True)
    planned = time.perf_counter()
    pairs = list(zip((A, B), workers, strict=True))
    firsts = [client.submit(eliminate_task, grid, prior, turb, shared, split, which, job, workers=[w],
                            key=f"map-eliminate-{which}-{job}", **pin) for which, w in pairs]
    remainders = client.gather(firsts)
    mean_s, cov_s = solve_separator(split, remainders)
    [separator] = client.scatter([(mean_s, cov_s)], workers=workers, broadcast=True)
    solved = time.perf_counter()
    walks = [client.submit(walk_task, grid.n_nodes, split, separator, which, job, workers=[w],
                           key=f"map-walk-{which}-{job}", **pin) for which, w in pairs]
    halves = client.gather(walks)
    mean, cov = np.full((grid.n_nodes, DIM), np.nan), np.full((grid.n_nodes, DIM, DIM), np.nan)
    for m, c in halves:
        own = ~np.isnan(m[:, 0])
        mean[own], cov[own] = m[own], c[own]
    separator_nodes(split, grid.n_nodes, mean_s, cov_s, mean, cov)
    done = time.perf_counter()
    return mean, cov, lay.mu, {"build": planned - tic, "solve": solved - planned, "marginals": done - solved}
