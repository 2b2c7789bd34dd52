"""Solve the map's linear Gaussian graph: the mean, and every variable's exact 3×3 marginal.

GTSAM eliminates the ``GaussianFactorGraph`` once (multifrontal, METIS
ordering) into a Bayes tree; ``optimize`` gives the mean.  The marginal
covariances come from the same Bayes tree by the clique recursion of the
selected inverse (Takahashi et al. 1973; Kaess & Dellaert 2009): a clique is
the Gaussian conditional ``R x_F = d − S x_S`` of its frontal variables F on
its separator S, so with ``K = R⁻¹ S``

    Σ_FS = −K Σ_SS,      Σ_FF = R⁻¹ R⁻ᵀ − Σ_FS Kᵀ,

where Σ_SS, the joint covariance of the separator, is a block of the
parent clique's joint covariance (a separator always lies inside its
parent's variables).  Going from the roots to the leaves gives every
variable's marginal exactly, at about the cost of the elimination, with
dense BLAS on each clique.  ``gtsam.Marginals`` gives the same numbers
but one key at a time, much slower for a whole map (``scripts/bench_map.py``
measures both).
"""

from __future__ import annotations

import contextlib

import gtsam
import numpy as np
from scipy.linalg import blas, lapack

from factorwind.errors import FactorwindError
from factorwind.mapping.jacobian import DIM


def eliminate(graph: gtsam.GaussianFactorGraph) -> gtsam.GaussianBayesTree:
    """The Bayes tree of ``graph`` (METIS nested-dissection ordering)."""
    ordering = gtsam.Ordering.MetisGaussianFactorGraph(graph)
    try:
        return graph.eliminateMultifrontal(ordering)
    except RuntimeError as exc:  # an unconstrained variable: cannot happen with the GMRF prior
        detail = " ".join(str(exc).split())
        raise FactorwindError(f"the map's linear system is singular: {detail}") from None


def mean_vector(bayes_tree: gtsam.GaussianBayesTree, n_keys: int) -> np.ndarray:
    """(n_keys, 3): the solution of variables 0..n_keys−1."""
    values = bayes_tree.optimize()
    return np.array([values.at(k) for k in range(n_keys)]).reshape(n_keys, DIM)


def marginal_covariances(bayes_tree: gtsam.GaussianBayesTree, n_keys: int, progress=None) -> np.ndarray:
    """(n_keys, 3, 3): the exact marginal covariance of every variable 0..n_keys−1.

    ``progress``: a tqdm bar updated per clique, or None.
    """
    with single_threaded_blas():
        return _walk(bayes_tree, n_keys, progress)


def single_threaded_blas():
    """Limit BLAS to one thread for the recursion's many small products.

    Measured on 2 shared cores: 0.6 s single-threaded against 14 s with
    OpenBLAS's threads (20 × 20 × 5 grid), which spin against each other on
    small matrices.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _walk(bayes_tree: gtsam.GaussianBayesTree, n_keys: int, progress) -> np.ndarray:
    out = np.full((n_keys, DIM, DIM), np.nan)
    stack = [(root, None, None) for root in bayes_tree.roots()]
    while stack:
        clique, parent_keys, parent_cov = stack.pop()
        keys, nf, joint, _ = clique_joint(clique.conditional(), parent_keys, parent_cov)
        _store(out, keys, nf, joint, n_keys)
        stack.extend((clique[j], keys, joint) for j in range(clique.nrChildren()))
        if progress is not None:
            progress.update(1)
    return out


def _store(out: np.ndarray, keys: list[int], nf: int, joint: np.ndarray, n_keys: int) -> None:
    for i, k in enumerate(keys[: nf // DIM]):
        if k < n_keys:
            out[k] = joint[DIM * i : DIM * (i + 1), DIM * i : DIM * (i + 1)]


def clique_joint(cond: gtsam.GaussianConditional, parent_keys, parent_cov, parent_mean=None):
    """One step of the walk: the joint covariance of a clique's frontal and separator variables.

    ``cond``: the clique's conditional ``R x_F = d − S x_S``; ``parent_keys``
    (list of keys) and ``parent_cov`` (3K, 3K): the joint covariance of
    variables that hold the separator (None for a root).  Returns (keys,
    frontal dimension nf, joint (nf+ns, nf+ns), mean (nf+ns,) or None): the
    mean of the clique's variables when ``parent_mean`` (3K,), the parent
    variables' mean, is given (x_F = R⁻¹ d − K x_S).
    """
    keys = list(cond.keys())
    R, S = np.array(cond.R(), order="F"), np.array(cond.S(), order="F")
    d = np.array(cond.d()) if parent_mean is not None else None
    model = cond.get_model()
    if model is not None:
        w = 1.0 / model.sigmas()
        R, S = R * w[:, None], S * w[:, None]
        d = None if d is None else d * w
    nf, ns = R.shape[0], S.shape[1]
    r_inv, info = lapack.dtrtri(R, lower=0)
    if info != 0:
        raise FactorwindError("the map's linear system is singular (a zero pivot)")
    cov_ff, _ = lapack.dlauum(r_inv, lower=0)  # upper triangle of R⁻¹ R⁻ᵀ
    cov_ff = np.triu(cov_ff) + np.triu(cov_ff, 1).T
    joint = np.empty((nf + ns, nf + ns))
    mean = None if d is None else np.empty(nf + ns)
    if mean is not None:
        mean[:nf] = r_inv @ d
    if ns:
        where = {k: i for i, k in enumerate(parent_keys)}
        blocks = np.array([where[k] for k in keys[nf // DIM :]])
        idx = (DIM * blocks[:, None] + np.arange(DIM)).ravel()
        cov_ss = np.take(np.take(parent_cov, idx, axis=0), idx, axis=1)
        gain = blas.dtrmm(1.0, r_inv, S)  # R⁻¹ S
        cov_fs = -(gain @ cov_ss)
        cov_ff -= cov_fs @ gain.T
        joint[nf:, nf:] = cov_ss
        joint[:nf, nf:] = cov_fs
        joint[nf:, :nf] = cov_fs.T
        if mean is not None:
            mean[nf:] = parent_mean[idx]
            mean[:nf] -= gain @ mean[nf:]
    joint[:nf, :nf] = cov_ff
    return keys, nf, joint, mean
