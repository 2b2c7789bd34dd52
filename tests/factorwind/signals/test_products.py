"""The per-sample 3×3 products against np.einsum (the numbers the estimator's inputs were built with)."""

import numpy as np

from factorwind.signals.products import drag_model_sums, matvec, rotated_frames, times_transposed


def test_the_products_are_einsums_in_its_summation_order():
    rng = np.random.default_rng(3)
    for n in (1, 7, 1001):
        R, A, D, v = rng.normal(size=(n, 3, 3)), rng.normal(size=(6, 3, 3)), rng.normal(size=(3, 3)), rng.normal(
            size=(n, 3))
        pairs = [(rotated_frames(A, R), np.einsum("kij,nlj->nkil", A, R)),
                 (times_transposed(D, R), np.einsum("ij,nkj->nik", D, R)),
                 (matvec(R, v), np.einsum("nij,nj->ni", R, v))]
        for ours, theirs in pairs:
            assert ours.shape == theirs.shape
            np.testing.assert_allclose(ours, theirs, rtol=1e-14, atol=1e-15)
            # bit for bit: einsum adds a length-3 contraction as (x0 + x2) + x1 (numpy 2.4); should a numpy
            # add in another order, the estimator's inputs would move by an ulp, which this says
            assert np.array_equal(ours, theirs)


def test_the_drag_sums_are_the_elementwise_products_summed_by_bincount():
    rng = np.random.default_rng(4)
    n, n_states = 2000, 7
    D, R = rng.normal(size=(3, 3)), rng.normal(size=(n, 3, 3))
    w_sum, v, f = rng.uniform(1e3, 4e3, n), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    k = np.sort(rng.integers(0, n_states - 1, n))  # the last interval gets no sample
    ok = rng.random(n) > 0.2
    K = w_sum[:, None, None] * times_transposed(D, R)
    c = matvec(K, v)
    sums = drag_model_sums(D, R, w_sum, v, f, ok, np.where(ok, k, -1), n_states)  # k unread where not ok
    for ours, x in zip(sums, (f, K, c), strict=True):
        flat = x[ok].reshape(int(ok.sum()), -1)
        want = np.stack([np.bincount(k[ok], weights=flat[:, j], minlength=n_states) for j in range(flat.shape[1])],
                        axis=1).reshape((n_states,) + x.shape[1:])
        assert np.array_equal(ours, want)  # bit for bit: the same products added in the same order
    assert not sums[1][-1].any()
