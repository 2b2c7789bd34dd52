"""Build and solve a wind map: grid, GMRF prior, estimates tied to the grid, shared errors.

    from factorwind.mapping import MapConfig, build_map, load_samples
    samples = load_samples(["est.mcap"])
    wmap = build_map(samples, MapConfig(correlation_length=20.0))
    wmap.mean, wmap.sigma      # (T, nx, ny, nz, 3) NED m/s

One ``gtsam.GaussianFactorGraph`` per time bin (the whole flight when
``time_window`` is None) holds, all linear and whitened:

* the Matérn GMRF prior of :mod:`~factorwind.mapping.gmrf` (one factor per
  node, mean μ = the bin's mean estimate);
* per estimate, ``Σ_c w_c W_c + e(t) − wind_est ~ N(0, P_est)``: the
  (bi/tri)linear interpolation of the 4 or 8 corner nodes W_c of its cell,
  plus the flight's shared error e(t) (:mod:`~factorwind.mapping.turbulence`,
  two knots), with the estimate's full 3×3 covariance;
* the Gauss–Markov factors of every flight's e(t).

GTSAM eliminates it once (mean), and :mod:`~factorwind.mapping.solve`
walks the Bayes tree for every node's exact 3×3 marginal covariance.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.mapping.gmrf import MaternPrior
from factorwind.mapping.graph import build_graph
from factorwind.mapping.grid import Grid, grid_around
from factorwind.mapping.jacobian import DIM
from factorwind.mapping.samples import MapSamples
from factorwind.mapping.solve import eliminate, marginal_covariances, mean_vector
from factorwind.mapping.turbulence import Turbulence, dryden_defaults

CORRELATION_LENGTH = 20.0
"""m: default ℓ, about two survey-line spacings (finer features are not mapped)."""
PRIOR_SIGMA = 2.0
"""m/s: default σ of the mean wind about its survey-wide mean, per axis."""
MEMORY_LIMIT = 6 * 2**30
"""bytes: the largest estimated working memory :func:`build_map` accepts (``--max-memory``)."""


@dataclass(frozen=True)
class MapConfig:
    """How a map is made.  Units m, m/s, s; every field has a documented default.

    * ``resolution``: horizontal node spacing (None: a round value giving
      ~40 cells along the longest horizontal side of the data);
    * ``vertical_resolution``: vertical node spacing (None: 2 × resolution);
    * ``bounds``: (xmin, xmax, ymin, ymax[, zmin, zmax]) m NED, or None for
      the data's box plus two cells;
    * ``correlation_length``, ``prior_sigma``: the GMRF's ℓ and σ;
    * ``time_window``: None for one map, else one map per window of that many s;
    * ``turbulence``: the shared error per flight; None for the Dryden
      defaults, ``Turbulence(0, 0, 1, 1)`` to treat estimates as independent;
    * ``memory_limit``: refuse grids whose estimated memory exceeds it, bytes.
    """

    resolution: float | None = None
    vertical_resolution: float | None = None
    bounds: tuple[float, ...] | None = None
    correlation_length: float = CORRELATION_LENGTH
    prior_sigma: float = PRIOR_SIGMA
    time_window: float | None = None
    turbulence: Turbulence | None = None
    memory_limit: float = MEMORY_LIMIT


@dataclass
class WindMap:
    """A solved map on ``grid``; T time bins (T = 1 without a time window).

    ``mean`` (T, nx, ny, nz, 3) NED m/s; ``sigma`` (T, nx, ny, nz, 3) m/s,
    the square roots of the marginal covariance's diagonal; ``covariance``
    (T, nx, ny, nz, 3, 3) (m/s)²; ``samples`` (T, nx, ny, nz) int, estimates
    nearest to each node; ``time_bins`` (T, 2) s since ``t0_ns`` or None;
    ``prior_mean`` (T, 3) m/s; ``seconds``: wall time per phase.
    """

    grid: Grid
    prior: MaternPrior
    turbulence: Turbulence
    mean: np.ndarray
    sigma: np.ndarray
    covariance: np.ndarray
    samples: np.ndarray
    prior_mean: np.ndarray
    time_bins: np.ndarray | None
    t0_ns: int
    sources: list[str]
    seconds: dict[str, float] = field(default_factory=dict)


def estimate_memory(grid: Grid) -> float:
    """Bytes the graph, the elimination and the marginals need on ``grid`` (nested-dissection model).

    With n₁ ≥ n₂ ≥ n₃ nodes per axis, the widest separator of the GMRF's
    two-node-thick stencil has s = 3 · 2 n₂ n₃ unknowns (3 · 2 n₂ in 2-D):
    8 bytes × (1.2 · 3N · s + 8 s²) for the Bayes tree and the dense clique
    blocks, plus 4 KiB per node for the factors.  Within ±20 % of the peak
    memory measured on 30 × 30 × 5 and 50 × 50 × 5 survey maps.
    """
    n = sorted(grid.shape, reverse=True)
    s = DIM * 2 * n[1] * n[2]
    return 8.0 * (1.2 * DIM * grid.n_nodes * s + 8.0 * s * s) + 4096.0 * grid.n_nodes


def _check_memory(grid: Grid, limit: float) -> None:
    need = estimate_memory(grid)
    if need > limit:
        nx, ny, nz = grid.shape
        raise FactorwindError(
            f"a {nx} x {ny} x {nz} grid at {grid.resolution:g} m would need about "
            f"{need / 2**30:.1f} GiB "
            f"(limit {limit / 2**30:.1f} GiB): choose a coarser --resolution, smaller --bounds, or "
            "raise --max-memory"
        )


def _velocity(samples: MapSamples) -> np.ndarray:
    """(N, 3) NED m/s: the vehicle's velocity by finite differences of the positions per flight."""
    v = np.zeros_like(samples.position)
    for f in np.unique(samples.flight):
        m = samples.flight == f
        if m.sum() > 1:
            v[m] = np.gradient(samples.position[m], samples.t[m], axis=0)
    return v


BinSolver = Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float]]]
"""``solver(grid, prior, turb, samples, bar)`` → mean (n, 3), covariance (n, 3, 3), prior mean (3,), seconds."""


def solve_bin(grid: Grid, prior: MaternPrior, turb: Turbulence, s: MapSamples, bar=None):
    """Solve samples ``s`` → mean (n, 3), covariance (n, 3, 3), prior mean (3,), seconds per phase."""
    tic = time.perf_counter()
    graph, mu, _ = build_graph(grid, prior, turb, s, bar)
    built = time.perf_counter()
    bayes_tree = eliminate(graph)
    mean = mean_vector(bayes_tree, grid.n_nodes)
    solved = time.perf_counter()
    if bar is None:
        cov = marginal_covariances(bayes_tree, grid.n_nodes)
    else:
        from tqdm import tqdm

        with tqdm(desc="map marginals", unit="clique", leave=False) as cliques:
            cov = marginal_covariances(bayes_tree, grid.n_nodes, cliques)
    done = time.perf_counter()
    return mean, cov, mu, {"build": built - tic, "solve": solved - built, "marginals": done - solved}


def _bins(t: np.ndarray, window: float | None) -> np.ndarray:
    if window is None:
        return np.array([[t.min(), t.max()]])
    if not (window > 0 and math.isfinite(window)):
        raise FactorwindError(f"--time-window: expected a positive number of seconds, got {window!r}")
    edges = np.arange(t.min(), t.max() + window, window)
    return np.stack([edges[:-1], edges[1:]], axis=1) if len(edges) > 1 else np.array([[t.min(), t.max()]])


def build_map(samples: MapSamples, config: MapConfig | None = None, progress: bool = False,
              solver: BinSolver | None = None) -> WindMap:
    """Solve the map of ``samples`` under ``config``; raises FactorwindError on unusable inputs.

    ``progress`` shows a tqdm bar on stderr (factors built, cliques walked).
    ``solver`` solves one time bin (default: in this process, :func:`solve_bin`).
    """
    solver = solver or solve_bin
    config = config or MapConfig()
    if len(samples) == 0:
        raise FactorwindError("no wind estimates to map")
    grid = grid_around(
        samples.position,
        config.resolution,
        config.bounds,
        vertical_resolution=config.vertical_resolution,
    )
    _check_memory(grid, config.memory_limit)
    prior = MaternPrior(
        grid.resolution,
        config.correlation_length,
        config.prior_sigma,
        grid.ndim,
        grid.vertical_resolution,
    )
    inside, _, _ = grid.interpolation(samples.position)
    if not inside.any():
        raise FactorwindError(
            f"--bounds {','.join(f'{b:g}' for b in config.bounds or ())} exclude every estimate: "
            "the data "
            f"span x {samples.position[:, 0].min():.1f}..{samples.position[:, 0].max():.1f} m, "
            f"y {samples.position[:, 1].min():.1f}..{samples.position[:, 1].max():.1f} m, "
            f"z {samples.position[:, 2].min():.1f}..{samples.position[:, 2].max():.1f} m (NED)"
        )
    turb = config.turbulence or dryden_defaults(samples.position, samples.wind, _velocity(samples))
    bins = _bins(samples.t, config.time_window)
    T = len(bins)
    shape = (T, *grid.shape)
    mean, cov = np.zeros((*shape, DIM)), np.zeros((*shape, DIM, DIM))
    counts = np.zeros(shape, dtype=np.int64)
    prior_mean = np.zeros((T, DIM))
    seconds = {"build": 0.0, "solve": 0.0, "marginals": 0.0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=T * grid.n_nodes + int(inside.sum()),
            desc="map factors",
            unit="factor",
            leave=False,
        )
    with bar if bar is not None else contextlib.nullcontext():
        for b, (lo, hi) in enumerate(bins):
            last = b == T - 1
            sel = (samples.t >= lo) & ((samples.t <= hi) if last else (samples.t < hi)) & inside
            part = samples.select(sel)
            if len(part) == 0:
                mean[b], cov[b] = np.nan, np.nan
                continue
            m, c, mu, sec = solver(grid, prior, turb, part, bar)
            mean[b] = m.reshape(*grid.shape, DIM)
            cov[b] = c.reshape(*grid.shape, DIM, DIM)
            counts[b] = grid.cell_counts(part.position)
            prior_mean[b] = mu
            for k, v in sec.items():
                seconds[k] += v
    sigma = np.sqrt(np.clip(np.einsum("...ii->...i", cov), 0.0, None))
    return WindMap(
        grid,
        prior,
        turb,
        mean,
        sigma,
        cov,
        counts,
        prior_mean,
        None if config.time_window is None else bins,
        samples.t0_ns,
        samples.sources,
        seconds,
    )
