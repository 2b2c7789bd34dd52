"""Per-sample 3×3 products of the input building, as elementwise numpy or compiled loops (faster than ``np.einsum``).

Each sum over the shared index j = 0, 1, 2 is taken as (x₀ + x₂) + x₁, the order in which ``np.einsum``'s
length-3 contractions add their products, so that these give einsum's numbers (the estimator's inputs stay
what they were, bit for bit on the numpy this was measured with; ``tests/factorwind/signals`` holds them
to einsum's).  The compiled loops (no fast-math: no reordering, no fused multiply-adds) write each
product once instead of making an (N, ...) temporary per term.
"""
from __future__ import annotations

import numpy as np
from numba import njit


def _sum3(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    out = np.add(x0, x2, out=x0)
    return np.add(out, x1, out=out)


def rotated_frames(A: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N, n, 3, 3) A_k R_nᵀ for every sample n of ``R`` (N,3,3) and matrix k of ``A`` (n,3,3):
    ``einsum("kij,nlj->nkil", A, R)`` (world → rotor frames from body → rotor ``A`` and body → NED ``R``)."""
    A, R = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(R, dtype=float)
    out = np.empty((len(R), len(A), 3, 3))
    _rotated_frames_kernel(A, R, out)
    return out


@njit(cache=True)
def _rotated_frames_kernel(A, R, out):  # pragma: no cover - compiled
    """The (N, n, 3, 3) products of rotated_frames without its four (N, n, 3, 3) temporaries, in its order."""
    for n in range(R.shape[0]):
        for k in range(A.shape[0]):
            for i in range(3):
                for m in range(3):
                    out[n, k, i, m] = (A[k, i, 0] * R[n, m, 0] + A[k, i, 2] * R[n, m, 2]) + A[k, i, 1] * R[n, m, 1]


def times_transposed(D: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(N,3,3) D R_nᵀ for one matrix ``D`` (3,3) and every sample of ``R`` (N,3,3): ``einsum("ij,nkj->nik", D, R)``."""
    D, R = np.asarray(D, dtype=float), np.asarray(R, dtype=float)
    return _sum3(*(D[None, :, None, j] * R[:, None, :, j] for j in range(3)))


def matvec(K: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,3) K_n v_n for ``K`` (N,3,3) and ``v`` (N,3): ``einsum("nij,nj->ni", K, v)``."""
    K, v = np.asarray(K, dtype=float), np.asarray(v, dtype=float)
    return _sum3(*(K[:, :, j] * v[:, None, j] for j in range(3)))


@njit(cache=True)
def _drag_sums_kernel(D, R, w_sum, velocity, force, ok, k, sum_force, sum_K, sum_c):  # pragma: no cover - compiled
    for n in range(R.shape[0]):
        if not ok[n]:
            continue
        s = k[n]
        for a in range(3):
            # times_transposed's (x₀ + x₂) + x₁, then the Σϖ factor, as the elementwise form computes them
            r0 = w_sum[n] * ((D[a, 0] * R[n, 0, 0] + D[a, 2] * R[n, 0, 2]) + D[a, 1] * R[n, 0, 1])
            r1 = w_sum[n] * ((D[a, 0] * R[n, 1, 0] + D[a, 2] * R[n, 1, 2]) + D[a, 1] * R[n, 1, 1])
            r2 = w_sum[n] * ((D[a, 0] * R[n, 2, 0] + D[a, 2] * R[n, 2, 2]) + D[a, 1] * R[n, 2, 1])
            sum_K[s, a, 0] += r0
            sum_K[s, a, 1] += r1
            sum_K[s, a, 2] += r2
            sum_c[s, a] += (r0 * velocity[n, 0] + r2 * velocity[n, 2]) + r1 * velocity[n, 1]
            sum_force[s, a] += force[n, a]


def drag_model_sums(D: np.ndarray, R: np.ndarray, w_sum: np.ndarray, velocity: np.ndarray, force: np.ndarray,
                    ok: np.ndarray, k: np.ndarray, n_states: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-interval sums over the samples where ``ok`` (N,) of the observed ``force`` (N,3), K = Σϖ D Rᵀ and
    c = K v: ((K,3), (K,3,3), (K,3)), in one compiled pass over the samples.

    ``D`` (3,3) the linear drag matrix, ``R`` (N,3,3) body → NED, ``w_sum`` (N,) Σϖ rad/s, ``velocity`` (N,3)
    NED m/s, ``k`` (N,) each sample's interval in [0, ``n_states``) (read only where ``ok``).  The products are
    :func:`times_transposed`'s and :func:`matvec`'s and each sum adds the samples in their order from zero, as
    ``np.bincount`` does, so the numbers are those of the elementwise products summed per column by bincount.
    """
    sums = np.zeros((n_states, 3)), np.zeros((n_states, 3, 3)), np.zeros((n_states, 3))
    D, R, w_sum, velocity, force = (np.ascontiguousarray(x, dtype=float) for x in (D, R, w_sum, velocity, force))
    _drag_sums_kernel(D, R, w_sum, velocity, force, np.ascontiguousarray(ok, dtype=np.bool_),
                      np.ascontiguousarray(k, dtype=np.int64), sums[0], sums[1], sums[2])
    return sums
