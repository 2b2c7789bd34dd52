"""The smoother's Gauss–Newton loop: the steps it took, without an evaluation that goes unused."""

import gtsam
import numpy as np

from factorwind.estimation.smoothing import gauss_newton
from factorwind.estimation.symbols import WIND


def reference_gauss_newton(graph, values, K, max_iterations, tol, skip_last=False):
    """The loop as it was before: every trial's error evaluated (``skip_last``: but a step below ``tol``,
    which ends the solve)."""
    error = graph.error(values)
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        delta = graph.linearize(values).optimize()
        max_step = max(np.max(np.abs(delta.at(WIND.key(k)))) for k in range(K))
        step = 1.0
        while True:
            trial = values.retract(delta if step == 1.0 else delta.scale(step))
            if skip_last and step * max_step < tol:
                return trial, iterations
            trial_error = graph.error(trial)
            if trial_error <= error * (1 + 1e-12) or step < 1e-3:
                break
            step *= 0.5
        values, error = trial, trial_error
        max_step = max(np.max(np.abs(delta.at(WIND.key(k)))) for k in range(0, K, max(1, K // 200)))
        if step * max_step < tol:
            break
    return values, iterations


def chain(K: int, calls: list) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
    """K wind states on a robust random walk, each seen through atan (Gauss–Newton overshoots it, so the
    line search halves), the callbacks' evaluation points logged in ``calls``."""
    rng = np.random.default_rng(3)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    walk = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(1.0),
                                          gtsam.noiseModel.Isotropic.Sigma(3, 0.3))
    graph.add(gtsam.PriorFactorVector(WIND.key(0), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 10.0)))
    for k in range(K):
        key, target = WIND.key(k), rng.uniform(-1.4, 1.4, 3)

        def error(this, v, H, key=key, target=target):
            x = v.atVector(key)
            calls.append((key, x.tobytes()))
            if H is not None:
                H[0] = np.diag(1.0 / (1.0 + x * x)) / 0.1
            return (np.arctan(x) - target) / 0.1

        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(3), [key], error))
        if k:
            graph.add(gtsam.BetweenFactorVector(WIND.key(k - 1), key, np.zeros(3), walk))
        values.insert(key, rng.normal(0.0, 3.0, 3))
    return graph, values


def test_gauss_newton_takes_the_steps_it_took():
    ref_calls, calls = [], []
    graph, values = chain(40, ref_calls)
    expected, n_expected = reference_gauss_newton(graph, values, 40, 30, 1e-9, skip_last=True)
    graph, values = chain(40, calls)
    got, n = gauss_newton(graph, values, 40, 30, 1e-9)
    assert n == n_expected > 2
    for k in range(40):  # bit for bit
        assert got.atVector(WIND.key(k)).tobytes() == expected.atVector(WIND.key(k)).tobytes()
    assert calls == ref_calls  # the factors are evaluated at the same points in the same order


def test_a_last_step_below_the_tolerance_is_taken_without_its_error():
    """A step below the tolerance ends the solve and is taken whatever its error, unevaluated (the caller
    re-freezes the factors): here the first step (16 m/s, evaluated and refused: the error only grows
    along it) halved once to 8 m/s, below the 10 m/s asked."""
    calls = []
    graph, values = chain(5, calls)
    # a direction along which the error only grows: the Jacobian's sign is wrong
    graph.add(gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(3), [WIND.key(0)],
                                 lambda this, v, H: _wrong_sign(v, H)))
    delta = graph.linearize(values).optimize()
    assert 10.0 < max(np.max(np.abs(delta.at(WIND.key(k)))) for k in range(5)) < 20.0
    expected = values.retract(delta.scale(0.5))
    calls.clear()
    got, n = gauss_newton(graph, values, 5, 30, 10.0)
    assert n == 1
    for k in range(5):
        assert got.atVector(WIND.key(k)).tobytes() == expected.atVector(WIND.key(k)).tobytes()
    # the start's error and linearisation, the full step's error; not the half step's
    assert len(calls) == 15 and len({x for _, x in calls}) == 10
    assert graph.error(got) > graph.error(values)


def _wrong_sign(v, H):
    x = v.atVector(WIND.key(0))
    if H is not None:
        H[0] = -1e3 * np.eye(3)
    return 1e3 * (x - 5.0)
