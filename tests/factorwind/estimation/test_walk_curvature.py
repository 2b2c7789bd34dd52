"""The Huber walk factors' exact curvature in the smoother's Gauss–Newton steps (:mod:`.walk_curvature`)."""

import gtsam
import numpy as np

from factors.wind_process import robust_random_walk_factors
from factorwind.estimation import walk_curvature
from factorwind.estimation.smoothing import gauss_newton
from factorwind.estimation.symbols import WIND
from factorwind.estimation.walk_curvature import WalkCurvature


def gust_chain(K: int = 30, data_sigma: float = 1.0):
    """K wind states (NED m/s) seen directly with σ ``data_sigma``, a 3 m/s gust front in the middle, on the
    smoother's robust walk (0.1 s steps): the walk factors across the front are in their linear part."""
    graph, values, curvature = gtsam.NonlinearFactorGraph(), gtsam.Values(), WalkCurvature()
    rng = np.random.default_rng(5)
    for k in range(K):
        target = np.array([3.0, -1.0, 0.5]) * (k >= K // 2) + rng.normal(0.0, 0.05, 3)
        graph.add(gtsam.PriorFactorVector(WIND.key(k), target, gtsam.noiseModel.Isotropic.Sigma(3, data_sigma)))
        values.insert(WIND.key(k), np.zeros(3))
        if k:
            for f in robust_random_walk_factors(WIND.key(k - 1), WIND.key(k), 0.1, 0.2, 0.4, 1.0):
                graph.add(f)
                curvature.add(f, k - 1, k)
    return graph, values, curvature


def wind_of(values, K):
    return np.array([values.atVector(WIND.key(k)) for k in range(K)])


def test_only_the_huber_walk_factors_are_recorded():
    graph, _, curvature = gust_chain(5)
    assert len(curvature) == 8  # a horizontal and a vertical step factor per pair of states
    other = WalkCurvature()
    for i in range(graph.size()):
        other.add(graph.at(i), 0, 1)  # the priors, and walk factors whose keys are not W(0), W(1)
    assert len(other) == 2


def test_the_completed_system_is_newtons_for_the_huber_loss():
    """Away from the threshold the loss is smooth: the completed Hessian is the error's own (finite
    differences), up to the share β of the reweighted curvature kept; the reweighted one is not."""
    K = 6
    graph, values, curvature = gust_chain(K, data_sigma=0.3)
    values, _ = gauss_newton(graph, values, K, 50, 1e-10, curvature=curvature)  # near the solution
    x0 = wind_of(values, K).ravel()

    def error(x):
        v = gtsam.Values()
        for k in range(K):
            v.insert(WIND.key(k), x[3 * k:3 * k + 3])
        return graph.error(v)

    h, n = 1e-4, 3 * K
    fd = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.eye(n)[i] * h, np.eye(n)[j] * h
            fd[i, j] = (error(x0 + ei + ej) - error(x0 + ei - ej) - error(x0 - ei + ej)
                        + error(x0 - ei - ej)) / (4 * h * h)
    ordering = gtsam.Ordering()
    for k in range(K):
        ordering.push_back(WIND.key(k))
    linear = graph.linearize(values)
    completed = gtsam.GaussianFactorGraph()
    completed.push_back(linear)
    extra = curvature.corrections(wind_of(values, K))
    assert extra  # the front's steps are in the loss's linear part
    for f in extra:
        completed.push_back(f)
    newton, _ = completed.hessian(ordering)
    reweighted, _ = linear.hessian(ordering)
    missing = np.abs(reweighted - fd).max()  # the reweighted curvature along the front's steps
    assert missing > 1e-3 * np.abs(fd).max()
    assert np.abs(newton - fd).max() < 2 * walk_curvature.BETA * missing + 1e-6 * np.abs(fd).max()


def test_gauss_newton_converges_in_a_handful_of_steps_to_the_same_solution():
    K = 30
    graph, values, curvature = gust_chain(K)
    reference, n_ref = gauss_newton(graph, values, K, 3000, 1e-9)
    graph, values, curvature = gust_chain(K)
    got, n = gauss_newton(graph, values, K, 3000, 1e-9, curvature=curvature)
    assert n <= 12 and 3 * n < n_ref  # linear convergence without the exact curvature
    np.testing.assert_allclose(wind_of(got, K), wind_of(reference, K), atol=1e-6)
    assert graph.error(got) <= graph.error(reference) + 1e-9


def test_the_corrections_are_the_per_factor_formula_bit_for_bit():
    """The vectorised corrections hold −(1 − β) (k / r) v vᵀ, v = e / (r σ), for each walk factor beyond its
    threshold, on its two wind keys, with the signs [G, −G; −G, G]; the others give none."""
    K = 30
    graph, values, curvature = gust_chain(K)
    wind = wind_of(values, K) + np.array([3.0, -1.0, 0.5]) * (np.arange(K) >= K // 2)[:, None]
    got = curvature.corrections(wind)
    expected = []
    for i in range(graph.size()):
        f = graph.at(i)
        if not isinstance(f, gtsam.BetweenFactorVector):
            continue
        noise = f.noiseModel()
        sigma, k = noise.noise().sigmas(), noise.robust().weight(1e6) * 1e6
        a, b = f.keys()
        e = (wind[gtsam.Symbol(b).index()] - wind[gtsam.Symbol(a).index()]) / sigma
        r = np.linalg.norm(e)
        if r > k:
            v = e / (r * sigma)
            expected.append(([a, b], -(1.0 - walk_curvature.BETA) * (k / r) * np.outer(v, v)))
    assert len(got) == len(expected) > 0
    for factor, (keys, G) in zip(got, expected, strict=True):
        assert list(factor.keys()) == keys
        info = factor.information()
        assert np.array_equal(info, np.block([[G, -G], [-G, G]]))
        assert not np.any(factor.linearTerm())
