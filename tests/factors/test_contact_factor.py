"""The contact force in the drag factors: residual A W − b + β + C and its Jacobians against finite differences."""

import gtsam
import numpy as np

from factors.contact import contact_prior, contact_walk, linear_drag_contact_factor
from factors.drag_factor import drag_force_factor

W, B, C = gtsam.symbol("w", 0), gtsam.symbol("b", 0), gtsam.symbol("c", 0)
RNG = np.random.default_rng(3)
A = RNG.normal(size=(3, 3))
b = RNG.normal(size=3)
SIG = np.array([0.5, 0.6, 0.8])


def _values(**vectors):
    v = gtsam.Values()
    for key, x in vectors.items():
        v.insert({"w": W, "b": B, "c": C}[key], np.asarray(x, float))
    return v


def _whitened(factor, values):
    return -factor.linearize(values).jacobian()[1]  # GTSAM linearises to A δ − b with b = −(whitened error)


def _finite_differences(factor, values, keys, h=1e-6):
    base = _whitened(factor, values)
    cols = []
    for key in keys:
        x = values.atVector(key)
        for i in range(3):
            moved = gtsam.Values(values)
            step = np.zeros(3)
            step[i] = h
            moved.update(key, x + step)
            cols.append((_whitened(factor, moved) - base) / h)
    return np.column_stack(cols)


def test_linear_contact_factor_adds_the_force_to_the_drag_residual():
    w, beta, c = RNG.normal(size=3), RNG.normal(size=3), np.array([15.0, -2.0, 1.0])
    for bias in (False, True):
        f = linear_drag_contact_factor(W, C, A, b, SIG, bias_key=B if bias else None)
        values = _values(w=w, c=c, **({"b": beta} if bias else {}))
        expected = (A @ w + (beta if bias else 0) + c - b) / SIG
        np.testing.assert_allclose(_whitened(f, values), expected, atol=1e-10)
        assert np.isclose(2 * f.error(values), np.sum(expected**2))


def test_nonlinear_drag_factor_with_contact_matches_finite_differences():
    R = gtsam.Rot3.RzRyRx(0.1, -0.2, 0.7).matrix()
    vel, quad = np.array([3.0, -1.0, 0.2]), np.array([0.05, 0.05, 0.1])
    f = drag_force_factor(W, A, b, R, vel, quad, SIG, bias_key=B, contact_key=C)
    plain = drag_force_factor(W, A, b, R, vel, quad, SIG, bias_key=B)
    w, beta, c = np.array([1.0, 2.0, -0.5]), np.array([0.3, -0.1, 0.2]), np.array([12.0, 3.0, -1.0])
    values = _values(w=w, b=beta, c=c)
    without = _values(w=w, b=beta)
    np.testing.assert_allclose(_whitened(f, values), _whitened(plain, without) + c / SIG, atol=1e-9)
    J = f.linearize(values).jacobian()[0]
    order = [W, B, C]
    np.testing.assert_allclose(J, _finite_differences(f, values, order), atol=1e-5)


def test_contact_prior_and_walk():
    p = contact_prior(C, 20.0)
    assert np.isclose(2 * p.error(_values(c=[20.0, 0, 0])), 1.0)
    c2 = gtsam.symbol("c", 1)
    walk = contact_walk(C, c2, 5.0, 0.2)
    v = _values(c=[1.0, 0, 0])
    v.insert(c2, np.array([1.0 + 5.0 * np.sqrt(0.2), 0, 0]))
    assert np.isclose(2 * walk.error(v), 1.0)
