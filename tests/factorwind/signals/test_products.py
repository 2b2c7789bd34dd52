"""The per-sample 3×3 products against np.einsum (the numbers the estimator's inputs were built with)."""

import numpy as np

from factorwind.signals.products import matvec, rotated_frames, times_transposed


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
