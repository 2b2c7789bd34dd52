"""``factorwind map``: an uncertainty-aware wind map from estimates or flights."""

from __future__ import annotations

import sys
from pathlib import Path

from factorwind.errors import FactorwindError

NAME = "map"
HELP = "fuse wind estimates of one or more flights into a wind map with σ per grid node"
DESCRIPTION = (
    "Grid-node wind (NED, m/s) in a GTSAM graph: a Matérn GMRF prior, every estimate tied to its "
    "cell's corners with its 3x3 covariance, and a shared turbulence error per flight. Inputs are "
    "estimate files (/wind/smoothed or /wind/estimate; positions from their /pose or flight) "
    "or raw flights (estimated first with method smooth). Writes MAP.npz, MAP.mcap (Foxglove) and "
    "optionally PNG slices. See docs/mapping.md."
)


def _floats(text: str, what: str, counts: tuple[int, ...]) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise FactorwindError(f"{what}: expected numbers separated by commas, got {text!r}") from None
    if len(values) not in counts:
        raise FactorwindError(f"{what}: expected {' or '.join(map(str, counts))} numbers, got {text!r}")
    return values


def add_arguments(p):
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="FLIGHT_OR_ESTIMATE.mcap",
        help="estimate files or raw flight logs (several are fused into one map)",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="MAP",
        help="output prefix: writes MAP.npz and MAP.mcap",
    )
    p.add_argument(
        "--resolution",
        metavar="H[,V]",
        help="node spacing in m, horizontal[,vertical] (default: ~40 cells across, V = 2 H)",
    )
    p.add_argument(
        "--bounds",
        metavar="XMIN,XMAX,YMIN,YMAX[,ZMIN,ZMAX]",
        help="map box in m NED (z = -height; write --bounds=-5,... when it starts negative; "
        "default: the data's box plus 1.5 cells)",
    )
    p.add_argument(
        "--correlation-length",
        type=float,
        default=None,
        help="GMRF correlation length in m (default 20)",
    )
    p.add_argument(
        "--prior-sigma",
        type=float,
        default=None,
        help="prior σ of the wind about its mean, m/s (default 2)",
    )
    p.add_argument("--time-window", type=float, help="one map per window of S seconds (default: one map)")
    p.add_argument("--turbulence-sigma", help="shared error σ, m/s: H[,V] (default: Dryden model; 0 = off)")
    p.add_argument("--turbulence-time", help="shared error correlation time, s: H[,V] (default: Dryden L/V)")
    p.add_argument("--thin", type=float, help="keep one estimate per S seconds (default: 2 estimate periods)")
    p.add_argument(
        "--flight",
        action="append",
        default=[],
        metavar="ESTIMATE=FLIGHT",
        help="take the positions of ESTIMATE from FLIGHT (repeatable)",
    )
    p.add_argument("--vehicle", help="vehicle file or bundled name for raw flights (replaces their attachment)")
    p.add_argument("--max-memory", type=float, default=None, help="refuse grids needing more GiB (default 6)")
    p.add_argument("--plot", metavar="PREFIX", help="write PREFIX_horizontal.png and PREFIX_vertical.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def config_from_args(args):
    from factorwind.mapping import MapConfig, Turbulence
    from factorwind.mapping.build import CORRELATION_LENGTH, MEMORY_LIMIT, PRIOR_SIGMA

    bounds = _floats(args.bounds, "--bounds", (4, 6)) if args.bounds else None
    turbulence = None
    if args.turbulence_sigma is not None or args.turbulence_time is not None:
        if args.turbulence_sigma is None:
            raise FactorwindError("--turbulence-time needs --turbulence-sigma too")
        sig = _floats(args.turbulence_sigma, "--turbulence-sigma", (1, 2))
        tau = _floats(args.turbulence_time, "--turbulence-time", (1, 2)) if args.turbulence_time else (20.0,)
        if min(sig) < 0 or min(tau) <= 0:
            raise FactorwindError("--turbulence-sigma must be >= 0 and --turbulence-time > 0")
        turbulence = Turbulence(sig[0], sig[-1], tau[0], tau[-1])
    res = _floats(args.resolution, "--resolution", (1, 2)) if args.resolution else (None,)
    if args.resolution and min(res) <= 0:
        raise FactorwindError(f"--resolution: expected positive metres, got {args.resolution!r}")
    return MapConfig(
        resolution=res[0],
        vertical_resolution=res[1] if len(res) == 2 else None,
        bounds=bounds,
        correlation_length=CORRELATION_LENGTH if args.correlation_length is None else args.correlation_length,
        prior_sigma=PRIOR_SIGMA if args.prior_sigma is None else args.prior_sigma,
        time_window=args.time_window,
        turbulence=turbulence,
        memory_limit=MEMORY_LIMIT if args.max_memory is None else args.max_memory * 2**30,
    )


def _pairs(items):
    out = {}
    for item in items:
        est, sep, flight = item.partition("=")
        if not sep or not est or not flight:
            raise FactorwindError(f"--flight: expected ESTIMATE=FLIGHT, got {item!r}")
        out[est] = flight
    return out


def make_map(args, read_samples, solver=None):
    """Build the map of ``args`` (the map verb's namespace) and write its files; returns (map, samples).

    ``read_samples(show)`` returns the :class:`~factorwind.mapping.MapSamples`
    (``show``: progress on a terminal); ``solver``: as
    :func:`~factorwind.mapping.build_map` takes it.  Every output is written
    beside its target and renamed together at the end.
    """
    from factorwind.mapping import build_map, write_mcap, write_npz
    from factorwind.mapping.figures import plot_paths, write_plots
    from factorwind.outputs import OutputSet

    config = config_from_args(args)
    out = Path(args.output)
    npz, mcap = out.with_name(out.name + ".npz"), out.with_name(out.name + ".mcap")
    show = not args.quiet and sys.stderr.isatty()
    with OutputSet() as outs:  # every output checked before the map is built, renamed together after
        tmp_npz, tmp_mcap = outs.add(npz, "-o"), outs.add(mcap, "-o")
        pngs = [outs.add(p, "--plot") for p in plot_paths(args.plot)] if args.plot else []
        samples = read_samples(show)
        wmap = build_map(samples, config, progress=show, solver=solver)
        write_npz(tmp_npz, wmap)
        write_mcap(tmp_mcap, wmap)
        if pngs:
            write_plots(pngs, wmap)
    return wmap, samples


def run(args):
    from factorwind.mapping import load_samples
    from factorwind.mapping.figures import plot_paths
    from factorwind.vehicle import resolve_vehicle

    config_from_args(args)  # a bad option fails before any input is read
    out = Path(args.output)
    npz, mcap = out.with_name(out.name + ".npz"), out.with_name(out.name + ".mcap")
    inputs = {Path(p).resolve() for p in args.inputs}
    if npz.resolve() in inputs or mcap.resolve() in inputs:
        raise FactorwindError(f"{args.output}: the output would overwrite an input")
    vehicle = resolve_vehicle(args.vehicle) if args.vehicle else None
    wmap, samples = make_map(
        args, lambda show: load_samples(args.inputs, _pairs(args.flight), vehicle, args.thin, progress=show)
    )
    if not args.quiet:
        _summary(wmap, samples, npz, mcap, plot_paths(args.plot) if args.plot else [])
    return 0


def _summary(wmap, samples, npz, mcap, plots) -> None:
    import numpy as np

    g, t = wmap.grid, wmap.turbulence
    visited = wmap.samples.sum(axis=0) > 0
    s = wmap.seconds
    print(
        f"map: {g.shape[0]} x {g.shape[1]} x {g.shape[2]} nodes at {g.resolution:g} m "
        f"(vertical {g.vertical_resolution:g} m), "
        f"{len(samples)} estimates from {len(samples.sources)} input(s), "
        f"{int(visited.sum())} visited cells, {wmap.mean.shape[0]} time bin(s)",
        file=sys.stderr,
    )
    print(
        f"  prior: correlation length {wmap.prior.correlation_length:g} m, "
        f"σ {wmap.prior.prior_sigma:g} m/s; "
        f"turbulence σ {t.sigma_horizontal:.2f}/{t.sigma_vertical:.2f} m/s, "
        f"τ {t.time_horizontal:.1f}/{t.time_vertical:.1f} s (horizontal/vertical)",
        file=sys.stderr,
    )
    sig = wmap.sigma[:, visited].reshape(-1, 3)
    if len(sig):
        med = np.nanmedian(sig, axis=0)
        print(
            f"  median σ over visited cells N/E/D: {med[0]:.2f} / {med[1]:.2f} / {med[2]:.2f} m/s",
            file=sys.stderr,
        )
    print(
        f"  build {s['build']:.1f} s, solve {s['solve']:.1f} s, marginals {s['marginals']:.1f} s",
        file=sys.stderr,
    )
    print(f"wrote {npz}, {mcap}" + "".join(f", {p}" for p in plots), file=sys.stderr)
