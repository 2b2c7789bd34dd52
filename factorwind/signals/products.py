"""Per-sample 3×3 products of the input building, as elementwise numpy (about twice as fast as ``np.einsum``).

Each sum over the shared index j = 0, 1, 2 is taken as (x₀ + x₂) + x₁, the order in which ``np.einsum``'s
length-3 contractions add their products, so that these give einsum's numbers (the estimator's inputs stay
what they were, bit for bit on the numpy this was measured with; ``tests/factorwind/signals`` holds them
to einsum's).
"""

from __future__ import annotations

import numpy as np


def _sum3(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    out = np.add(x0, x2, out=x0)
    return np.add(out, x1, out=out)


def rotated_frames(A: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N, n, 3, 3) A_k R_nᵀ for every sample n of ``R`` (N,3,3) and matrix k of ``A`` (n,3,3):
    ``einsum("kij,nlj->nkil", A, R)`` (world → rotor frames from body → rotor ``A`` and body → NED ``R``)."""
    A, R = np.asarray(A, dtype=float), np.asarray(R, dtype=float)
    return _sum3(*(A[None, :, :, None, j] * R[:, None, None, :, j] for j in range(3)))


def times_transposed(D: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N,3,3) D R_nᵀ for one matrix ``D`` (3,3) and every sample of ``R`` (N,3,3): ``einsum("ij,nkj->nik", D, R)``."""
    D, R = np.asarray(D, dtype=float), np.asarray(R, dtype=float)
    return _sum3(*(D[None, :, None, j] * R[:, None, :, j] for j in range(3)))


def matvec(K: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,3) K_n v_n for ``K`` (N,3,3) and ``v`` (N,3): ``einsum("nij,nj->ni", K, v)``."""
    K, v = np.asarray(K, dtype=float), np.asarray(v, dtype=float)
    return _sum3(*(K[:, :, j] * v[:, None, j] for j in range(3)))
