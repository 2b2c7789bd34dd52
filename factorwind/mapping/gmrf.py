"""The spatial prior: a Matérn Gaussian Markov random field on the grid (SPDE, α = 2).

Each wind component (N, E, D, independently, same parameters) is a field
``x`` on the grid nodes with

    (κ² − Δ) (x − μ) = white noise,      κ = 1 / correlation_length,

discretised on the lattice of horizontal spacing h (Lindgren, Rue &
Lindström 2011): with ``m = (h κ)²`` and ``L = Σ_a c_a L_a`` the grid's
Laplacian, c_a = (h / h_a)² for an axis of spacing h_a (1 horizontally),
Neumann at the edges (a node's row holds the sum of its neighbours' c and
−c per neighbour),

    B = m I + L,      B (x − μ) ~ N(0, s² I),      precision Q = Bᵀ B / s².

One GTSAM factor per node holds row ``i`` of ``B``: the node and its 4 (2-D)
or 6 (3-D) neighbours.  On an infinite lattice the marginal variance of
every node is exactly

    Var x_i = s² G(m),   G(m) = ∫ dθ / (2π)^d (m + Σ_a 2 c_a (1 − cos θ_a))⁻²
                                = ∫₀^∞ t e^{−m t} Π_a e^{−2 c_a t} I₀(2 c_a t) dt,

(the lattice Green's function of ``B²``, a 1-D quadrature here), so
``s = prior_sigma / sqrt(G(m))`` makes the stationary marginal σ exactly
``prior_sigma``: far from any data the map reverts to ``μ`` with σ =
``prior_sigma``.  For h ≪ ℓ and equal spacings G → ℓ / (8π h) in 3-D and ℓ² / (4π h²) in 2-D, so the
same ℓ and σ give the same continuous field at any resolution (isotropic
in metres whatever the vertical spacing).  The
correlation at distance r is that of the Matérn field of smoothness
ν = 2 − d/2: ``exp(−r/ℓ)`` in 3-D, ``(r/ℓ) K₁(r/ℓ)`` in 2-D.

Why not the first-order field (neighbour differences ~ N(0, σ_d²) plus a node
prior, whose 1-D version gives σ_d = σ sqrt(2h/ℓ)): in 2-D and 3-D its
correlation is singular at r = 0 (K₀, e^{−r/ℓ}/r); on a 3-D lattice two
neighbours are only ~0.3 correlated whatever ℓ, so it does not carry data
between survey lines.  Near the grid's faces the Neumann rows raise the
prior variance (about ×2 on a face); the padding keeps that off the data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import gtsam
import numpy as np
from scipy import integrate, special

from factorwind.errors import FactorwindError
from factorwind.mapping.grid import Grid
from factorwind.mapping.jacobian import DIM, jacobian_factor

MIN_CELLS, MAX_CELLS = 0.5, 200.0
"""The correlation length must span this many cells: below, neighbours are independent; above,
the stencil's diagonal shift m = (h/ℓ)² is lost in round-off."""


@lru_cache(maxsize=64)
def lattice_variance(m: float, weights: tuple[float, ...]) -> float:
    """G(m): the marginal variance of the lattice field ``(m I + Σ_a c_a L_a) x = white noise``.

    ``weights`` c_a, one per grid axis (1 for an axis with the reference spacing).
    """
    if not (m > 0 and weights and min(weights) > 0):
        raise ValueError(f"lattice_variance needs m > 0 and positive weights, got {m}, {weights}")

    def f(t):
        return t * math.exp(-m * t) * math.prod(special.ive(0, 2.0 * c * t) for c in weights)

    scale = 1.0 / m
    parts = [(0.0, 1.0), (1.0, scale), (scale, math.inf)] if scale > 1 else [(0.0, math.inf)]
    return float(sum(integrate.quad(f, a, b, limit=400, epsabs=0, epsrel=1e-11)[0] for a, b in parts))


@dataclass(frozen=True)
class MaternPrior:
    """The GMRF's parameters: correlation_length ℓ m, prior_sigma σ m/s, on a grid.

    ``resolution`` h is the horizontal spacing, m; ``vertical_resolution``
    h_z (3-D grids, ``ndim`` 3) scales the vertical neighbours by c = (h/h_z)².
    """

    resolution: float
    correlation_length: float
    prior_sigma: float
    ndim: int
    vertical_resolution: float | None = None

    def __post_init__(self):
        if not (self.correlation_length > 0 and math.isfinite(self.correlation_length)):
            raise FactorwindError(
                f"--correlation-length: expected a positive number of metres, got {self.correlation_length!r}"
            )
        if not (self.prior_sigma > 0 and math.isfinite(self.prior_sigma)):
            raise FactorwindError(f"--prior-sigma: expected a positive speed in m/s, got {self.prior_sigma!r}")
        cells = self.correlation_length / self.resolution
        if not MIN_CELLS <= cells <= MAX_CELLS:
            raise FactorwindError(
                f"--correlation-length {self.correlation_length:g} m is {cells:.3g} cells of "
                f"{self.resolution:g} m; it must span {MIN_CELLS:g} to {MAX_CELLS:g} cells "
                "(change --resolution or --correlation-length)"
            )

    @property
    def m(self) -> float:
        """(h / ℓ)², the diagonal shift of the stencil."""
        return (self.resolution / self.correlation_length) ** 2

    @property
    def weights(self) -> tuple[float, ...]:
        """c_a per axis: 1 horizontally, (h / h_z)² vertically."""
        if self.ndim < 3:
            return (1.0,) * self.ndim
        h_z = self.vertical_resolution or self.resolution
        return (1.0, 1.0, (self.resolution / h_z) ** 2)

    @property
    def stencil_sigma(self) -> float:
        """s, m/s: the σ of one stencil row ``(m + Σ c) x_i − Σ_j c_j x_j``."""
        return self.prior_sigma / math.sqrt(lattice_variance(self.m, self.weights))

    def correlation(self, r) -> np.ndarray:
        """Correlation of the continuous Matérn field at distances ``r`` (m)."""
        u = np.asarray(r, dtype=float) / self.correlation_length
        if self.ndim == 3:
            return np.exp(-u)
        with np.errstate(invalid="ignore"):
            return np.where(u > 0, u * special.k1(np.maximum(u, 1e-300)), 1.0)


def stencil(grid: Grid) -> np.ndarray:
    """Neighbours of every node: (n_nodes, 2·ndim) flat indices, −1 past the grid's edge.

    Columns: −x, +x, −y, +y (, −z, +z).
    """
    idx = np.arange(grid.n_nodes).reshape(grid.shape)
    cols = []
    for axis in range(grid.ndim):
        for step in (-1, 1):
            shifted = np.full(grid.shape, -1, dtype=np.int64)
            src = [slice(None)] * 3
            dst = [slice(None)] * 3
            if step < 0:
                dst[axis], src[axis] = slice(1, None), slice(None, -1)
            else:
                dst[axis], src[axis] = slice(None, -1), slice(1, None)
            shifted[tuple(dst)] = idx[tuple(src)]
            cols.append(shifted.ravel())
    return np.stack(cols, axis=1)


def prior_factors(grid: Grid, prior: MaternPrior, mean: np.ndarray, zeros: gtsam.Values, progress=None,
                  centers: np.ndarray | None = None):
    """One whitened JacobianFactor per node: row i of B applied to (x − μ), σ = s.

    ``mean`` μ (3,) NED m/s; ``zeros`` holds a zero 3-vector per node key
    (keys are flat node indices).  ``progress``: a tqdm bar or None;
    ``centers``: the nodes whose rows to make, in increasing order (None: all).
    """
    nbrs = stencil(grid)
    c = np.repeat(prior.weights, 2)
    s, m = prior.stencil_sigma, prior.m
    eye = np.eye(DIM) / s
    b = m * np.asarray(mean, dtype=float) / s
    for i in range(grid.n_nodes) if centers is None else centers.tolist():
        has = nbrs[i] >= 0
        A = np.hstack([(m + c[has].sum()) * eye] + [-cj * eye for cj in c[has]])
        yield jacobian_factor([i, *nbrs[i][has].tolist()], A, b, zeros)
        if progress is not None:
            progress.update(1)
