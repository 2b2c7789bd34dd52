"""The Matérn GMRF prior: its stationary σ and correlation against the lattice theory."""

import math

import gtsam
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import spsolve

from factorwind.mapping.gmrf import MaternPrior, lattice_variance, prior_factors
from factorwind.mapping.grid import Grid
from factorwind.mapping.solve import eliminate, marginal_covariances


def test_lattice_variance_matches_its_closed_forms():
    m = 0.01
    # 1-D: ∫ (m + 2 − 2cos θ)⁻² dθ/2π = (m + 2) / (m (m + 4))^{3/2}
    assert lattice_variance(m, (1.0,)) == pytest.approx((m + 2) / (m * (m + 4)) ** 1.5, rel=1e-9)
    # small m: 3-D → 1/(8π√m), 2-D → 1/(4π m)
    assert lattice_variance(1e-4, (1.0, 1.0, 1.0)) == pytest.approx(1 / (8 * math.pi * 1e-2), rel=0.02)
    assert lattice_variance(1e-4, (1.0, 1.0)) == pytest.approx(1 / (4 * math.pi * 1e-4), rel=0.02)


def _prior_graph(grid, prior):
    zeros = gtsam.Values()
    for i in range(grid.n_nodes):
        zeros.insert(i, np.zeros(3))
    graph = gtsam.GaussianFactorGraph()
    for f in prior_factors(grid, prior, np.array([1.0, -2.0, 0.5]), zeros):
        graph.push_back(f)
    return graph


def _covariance_column(grid, prior, node):
    """Column ``node`` of the prior covariance of the north component (the three are alike)."""
    i, j, v = _prior_graph(grid, prior).sparseJacobian_()
    keep = j <= 3 * grid.n_nodes  # the last column holds b
    A = coo_matrix((v[keep], (i[keep].astype(int) - 1, j[keep].astype(int) - 1))).tocsc()
    north = A[0::3, 0::3]
    e = np.zeros(grid.n_nodes)
    e[node] = 1.0
    return spsolve((north.T @ north).tocsc(), e)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("shape", "spacing"),
    [((81, 81, 1), (1.0, 1.0, 1.0)), ((31, 31, 16), (1.0, 1.0, 2.0))],
)
def test_far_from_data_the_marginal_sigma_is_the_prior_sigma(shape, spacing):
    grid = Grid(np.zeros(3), np.array(spacing), shape)
    prior = MaternPrior(1.0, 3.0, 1.7, grid.ndim, spacing[2])
    centre = grid.flat(shape[0] // 2, shape[1] // 2, shape[2] // 2)
    var = _covariance_column(grid, prior, centre)[centre]
    assert math.sqrt(var) == pytest.approx(1.7, rel=0.02)


@pytest.mark.slow
def test_three_d_correlation_is_exponential_in_metres():
    grid = Grid(np.zeros(3), np.array([1.0, 1.0, 1.0]), (23, 23, 23))
    prior = MaternPrior(1.0, 2.5, 1.0, 3)
    c = grid.flat(11, 11, 11)
    col = _covariance_column(grid, prior, c)
    corr = [col[grid.flat(11 + r, 11, 11)] / col[c] for r in (1, 3, 5)]
    np.testing.assert_allclose(corr, prior.correlation(np.array([1.0, 3.0, 5.0])), atol=0.03)


def test_bayes_tree_marginals_of_the_prior_match_the_sparse_solve():
    grid = Grid(np.zeros(3), np.array([1.0, 1.0, 2.0]), (9, 8, 5))
    prior = MaternPrior(1.0, 3.0, 1.2, 3, 2.0)
    cov = marginal_covariances(eliminate(_prior_graph(grid, prior)), grid.n_nodes)
    node = grid.flat(2, 3, 1)
    assert cov[node, 0, 0] == pytest.approx(_covariance_column(grid, prior, node)[node], rel=1e-9)
