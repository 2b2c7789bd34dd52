"""Benchmark and accuracy table of ``factorwind map`` on the simulator's survey.

    python scripts/bench_map.py speed                 # grid size / flight length scaling
    python scripts/bench_map.py marginals             # Bayes-tree recursion vs gtsam.Marginals
    python scripts/bench_map.py accuracy --seeds 3 4  # RMSE and 2σ coverage against the true field
    python scripts/bench_map.py pipeline --seeds 3 4 5  # the same through calibrate → estimate → map
    python scripts/bench_map.py halves --campaign OUT  # one elimination against two halves (CPU s per phase)

``speed``: the survey's estimates (kinematic reference, 10 Hz, thinned to
5 Hz) mapped on N × N × 5 grids over the survey box and for several flight
lengths; prints grid size, estimates, build s, solve s, marginals s, total
and the estimated memory.  ``marginals``: seconds for every node's 3×3
marginal by the Bayes-tree recursion and by ``gtsam.Marginals`` one key at a
time and by SuperLU with three solves per node (both extrapolated from a
sample of keys), and the largest difference to gtsam.Marginals.
``accuracy``: per seed, the map of the full survey with its turbulence
(defaults) and of its steady field alone (shared error off) against the
field's mean; with ``--simulate`` the positions and wind come from the full
6-DoF simulation instead of the kinematic reference.  ``pipeline``: the real
chain (:mod:`factorwind.mapping.pipeline`): calibrate on a simulated
``paper-training`` flight of generic-quad-x, simulate the survey per seed,
estimate it (``--methods``, with the calibration), map the estimates with the
defaults and score them; for comparison the maps of the wind the vehicle felt
(noiseless: what turbulence and the map model alone leave) with the default
and with the simulator's own turbulence σ, τ, and of the mean field at the
vehicle (shared error off: the map model alone); then each pair of
consecutive seeds' estimates (the first method) fused in one map: two passes
over the same field in independent turbulence.  ``halves``: a campaign's
map (its ``OUT/flights/*.map-part.npz``, default map options) solved by one
elimination and by the two halves of :mod:`factorwind.mapping.split`, both
in this process: CPU seconds per phase (a half's figures are what each
worker spends in a campaign) and the largest differences.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from factorwind.mapping import MapConfig, Turbulence, build_map, estimate_memory
from factorwind.mapping.build import build_graph
from factorwind.mapping.evaluate import map_metrics
from factorwind.mapping.gmrf import MaternPrior
from factorwind.mapping.grid import grid_around
from factorwind.mapping.solve import eliminate, marginal_covariances
from factorwind.mapping.synthetic import survey_mean_field, survey_samples

SURVEY_BOX = (-5.0, 105.0, -5.0, 85.0, -25.0, -5.0)  # m NED around the lawn-mower pattern
OFF = Turbulence(0.0, 0.0, 1.0, 1.0)


def _config(n: int, nz: int = 5) -> MapConfig:
    x0, x1, y0, y1, z0, z1 = SURVEY_BOX
    res = max(x1 - x0, y1 - y0) / (n - 1)
    x0, y0 = res * math.floor(x0 / res), res * math.floor(y0 / res)  # nodes on multiples of res
    span = res * (n - 1) * (1 - 1e-9)
    return MapConfig(
        resolution=res, vertical_resolution=(z1 - z0) / (nz - 1), bounds=(x0, x0 + span, y0, y0 + span, z0, z1)
    )


def speed(args) -> None:
    rows = []
    full = survey_samples(seed=1)
    for n in args.sizes:
        rows.append((n, full))
    for minutes in args.minutes:
        rows.append((args.sizes[-1], survey_samples(seed=1, duration=60.0 * minutes)))
    print(
        f"{'grid':>14} {'nodes':>7} {'estimates':>9} {'build s':>8} {'solve s':>8} "
        f"{'marginals s':>11} {'total s':>8} {'memory est.':>11}"
    )
    for n, samples in rows:
        wmap = build_map(samples, _config(n))
        s = wmap.seconds
        total = s["build"] + s["solve"] + s["marginals"]
        g = wmap.grid
        print(
            f"{'x'.join(map(str, g.shape)):>14} {g.n_nodes:>7} {len(samples):>9} {s['build']:>8.2f} "
            f"{s['solve']:>8.2f} {s['marginals']:>11.2f} {total:>8.2f} "
            f"{estimate_memory(g) / 2**20:>8.0f} MiB"
        )


def marginals(args) -> None:
    import gtsam

    samples = survey_samples(seed=1)
    for n in args.sizes:
        config = _config(n)
        grid = grid_around(
            samples.position, config.resolution, config.bounds, vertical_resolution=config.vertical_resolution
        )
        prior = MaternPrior(
            grid.resolution, config.correlation_length, config.prior_sigma, grid.ndim, grid.vertical_resolution
        )
        graph, _, _ = build_graph(grid, prior, OFF, samples)
        tree = eliminate(graph)
        tic = time.perf_counter()
        cov = marginal_covariances(tree, grid.n_nodes)
        ours = time.perf_counter() - tic
        rng = np.random.default_rng(0)
        keys = rng.choice(grid.n_nodes, size=min(args.keys, grid.n_nodes), replace=False)
        tic = time.perf_counter()
        m = gtsam.Marginals(graph, tree.optimize())
        diff = max(float(np.abs(m.marginalCovariance(int(k)) - cov[k]).max()) for k in keys)
        per_key = (time.perf_counter() - tic) / len(keys)
        lu_key = _splu_per_key(graph, grid.n_nodes, keys)
        print(
            f"{'x'.join(map(str, grid.shape)):>12}: Bayes-tree recursion {ours:.2f} s for all "
            f"{grid.n_nodes} nodes; gtsam.Marginals {per_key * 1e3:.0f} ms/key -> "
            f"{per_key * grid.n_nodes:.0f} s for all; scipy splu, 3 solves per key "
            f"{lu_key * 1e3:.0f} ms/key -> {lu_key * grid.n_nodes:.0f} s (from {len(keys)} keys); "
            f"max diff {diff:.1e}"
        )


def _splu_per_key(graph, n_keys: int, keys) -> float:
    """Seconds per key for its 3×3 block of H⁻¹ by SuperLU (factorisation time shared out)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import splu

    tic = time.perf_counter()
    i, j, v = graph.sparseJacobian_()
    keep = j <= 3 * n_keys  # the last column holds b
    A = coo_matrix((v[keep], (i[keep].astype(int) - 1, j[keep].astype(int) - 1))).tocsc()
    lu = splu((A.T @ A).tocsc(), permc_spec="MMD_AT_PLUS_A")
    factor = time.perf_counter() - tic
    tic = time.perf_counter()
    for k in keys:
        rhs = np.zeros((3 * n_keys, 3))
        rhs[3 * k : 3 * k + 3] = np.eye(3)
        lu.solve(rhs)
    return factor / n_keys + (time.perf_counter() - tic) / len(keys)


def accuracy(args) -> None:
    truth = survey_mean_field()
    print(
        f"{'seed':>4} {'input':>24} {'RMSE N':>7} {'E':>6} {'D':>6} {'2σ cov':>7} "
        f"{'σ at data':>9} {'σ 2-5 m':>9} {'σ 5-10 m':>9}"
    )
    for seed in args.seeds:
        result = None
        if args.simulate:
            from factorwind.sim import simulate

            result = simulate("survey", seed=seed)
        for label, turbulent, config in (
            ("survey, defaults", True, MapConfig()),
            ("steady field, shared off", False, MapConfig(turbulence=OFF)),
        ):
            if result is not None and not turbulent:
                continue
            samples = survey_samples(seed, result=result, turbulence=turbulent)
            m = map_metrics(build_map(samples, config), truth, samples.position)
            sig = {b[0]: np.mean(b[3][:2]) for b in m["sigma_by_distance"]}
            print(
                f"{seed:>4} {label:>24} {m['rmse'][0]:>7.3f} {m['rmse'][1]:>6.3f} {m['rmse'][2]:>6.3f} "
                f"{m['coverage_2sigma']:>7.3f} {sig.get(0.0, np.nan):>9.2f} {sig.get(2.0, np.nan):>9.2f} "
                f"{sig.get(5.0, np.nan):>9.2f}"
            )


def _sigma_columns(m) -> str:
    sig = {b[0]: np.mean(b[3][:2]) for b in m["sigma_by_distance"]}
    return " / ".join(f"{sig.get(d, np.nan):.2f}" for d in (0.0, 2.0, 5.0))


def _simulator_turbulence() -> Turbulence:
    """The survey scenario's own Dryden σ, τ (factorwind.sim.scenarios.survey_wind): an oracle."""
    from factorwind.sim.scenarios import SURVEY_SPEED
    from factorwind.sim.wind import dryden_low_altitude

    sigma, length = dryden_low_altitude(15.0, 2.0)
    return Turbulence(float(sigma[0]), float(sigma[2]), length[0] / SURVEY_SPEED, length[2] / SURVEY_SPEED)


def pipeline(args) -> None:
    from factorwind.mapping.pipeline import calibrate_vehicle, estimate_survey, fuse, score
    from factorwind.sim import simulate

    tic = time.perf_counter()
    cal = calibrate_vehicle(args.train_seed, args.train_duration)
    print(
        f"calibration: paper-training, generic-quad-x, seed {args.train_seed}, {args.train_duration:g} s "
        f"({time.perf_counter() - tic:.0f} s)\n"
    )
    print(
        "| seed | input | map RMSE N / E / D m/s | 2σ coverage (N / E / D) | σ_N,E at data / 2–5 / 5–10 m | "
        "estimate RMSE N / E / D vs felt, coverage |\n|---|---|---|---|---|---|"
    )

    def row(seed, label, m, est=""):
        axes = " / ".join(f"{c:.2f}" for c in m["coverage_2sigma_axes"])
        rmse = " / ".join(f"{r:.3f}" for r in m["rmse"])
        print(f"| {seed} | {label} | {rmse} | {m['coverage_2sigma']:.3f} ({axes}) | {_sigma_columns(m)} | {est} |",
              flush=True)

    first = {}
    for seed in args.seeds:
        flight = simulate("survey", seed=seed, duration=args.duration).flight()
        run = None
        for method in args.methods:
            run = estimate_survey(seed, cal, method, flight=flight)
            first.setdefault(seed, run)
            e = run.estimator
            est = (" / ".join(f"{r:.2f}" for r in e["rmse"]) + ", "
                   + " / ".join(f"{c:.2f}" for c in e["coverage_2sigma"]))
            row(seed, f"estimate ({method}), defaults", score(run.samples)[1], est)
        row(seed, "felt wind, defaults", score(run.felt)[1])
        row(seed, "felt wind, simulator's σ, τ", score(run.felt, MapConfig(turbulence=_simulator_turbulence()))[1])
        row(seed, "mean field at the vehicle, shared error off", score(run.steady, MapConfig(turbulence=OFF))[1])
    for a, b in zip(args.seeds, args.seeds[1:], strict=False):
        runs = first[a], first[b]
        row(f"{a}+{b}", f"two surveys fused, estimate ({runs[0].method}), defaults",
            score(fuse(runs[0].samples, runs[1].samples))[1])


def _cpu(fn, *a):
    start = time.process_time()
    out = fn(*a)
    return out, time.process_time() - start


def halves(args) -> None:
    import json
    from pathlib import Path

    from factorwind.campaign.parts import current_part
    from factorwind.mapping.build import _velocity, dryden_defaults, solve_bin
    from factorwind.mapping.graph import layout
    from factorwind.mapping.samples import samples_from_tracks
    from factorwind.mapping.split import A, B, eliminate_side, plan_split, solve_separator, walk_side

    out = Path(args.campaign)
    report = json.loads((out / "campaign.json").read_text())
    good = [r for r in report["flights"] if r["status"] in ("done", "skipped")]
    s, read = _cpu(lambda: samples_from_tracks([current_part(out, r) for r in good]))
    grid = grid_around(s.position, None, None)
    prior = MaternPrior(grid.resolution, 20.0, 2.0, grid.ndim, grid.vertical_resolution)
    turb = dryden_defaults(s.position, s.wind, _velocity(s))
    (mean, cov, _, _), whole = _cpu(solve_bin, grid, prior, turb, s)
    lay = layout(grid, turb, s)
    split, plan = _cpu(plan_split, grid, lay)
    counts = np.bincount(split.side, minlength=3)
    print(f"{len(good)} flights, {len(s)} estimates, grid {grid.shape}, {lay.n_keys} keys; read parts {read:.2f} s")
    print(f"one elimination (build, METIS, eliminate, walk): {whole:.1f} s CPU")
    print(f"cut: axis {split.axis} at plane {split.cut}, keys A {counts[A]}, B {counts[B]}, separator {counts[2]} "
          f"(planned in {plan:.2f} s)")
    sides = [_cpu(eliminate_side, grid, prior, turb, lay, split, w) for w in (A, B)]
    (mean_s, cov_s), sep = _cpu(solve_separator, split, [r for (_, r), _ in sides])
    walks = [_cpu(walk_side, t, grid.n_nodes, split, mean_s, cov_s) for (t, _), _ in sides]
    print(f"halves: build+METIS+eliminate {sides[0][1]:.1f} / {sides[1][1]:.1f} s, separator {sep:.2f} s, "
          f"walk {walks[0][1]:.1f} / {walks[1][1]:.1f} s; critical path "
          f"{max(sides[0][1], sides[1][1]) + sep + max(walks[0][1], walks[1][1]):.1f} s CPU")
    own = [~np.isnan(m[:, 0]) for (m, _), _ in walks]
    d_mean = max(float(np.abs(m[o] - mean[o]).max()) for ((m, _), _), o in zip(walks, own, strict=True))
    d_cov = max(float(np.abs(c[o] - cov[o]).max()) for ((_, c), _), o in zip(walks, own, strict=True))
    print(f"largest difference to the one elimination (the halves' own nodes): mean {d_mean:.2g} m/s, "
          f"covariance {d_cov:.2g} (m/s)²")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("speed", help="seconds per phase against grid size and flight length")
    p.add_argument("--sizes", type=int, nargs="+", default=[20, 30, 40, 50])
    p.add_argument("--minutes", type=float, nargs="+", default=[2.5, 5.0])
    p = sub.add_parser("marginals", help="Bayes-tree marginals against gtsam.Marginals")
    p.add_argument("--sizes", type=int, nargs="+", default=[20, 30])
    p.add_argument("--keys", type=int, default=20, help="keys timed with gtsam.Marginals")
    p = sub.add_parser("accuracy", help="RMSE and 2σ coverage against the survey's field")
    p.add_argument("--seeds", type=int, nargs="+", default=[3, 4])
    p.add_argument("--simulate", action="store_true", help="fly the full 6-DoF simulation (~1 min)")
    p = sub.add_parser("pipeline", help="calibrate, simulate, estimate, map and score (the real chain)")
    p.add_argument("--seeds", type=int, nargs="+", default=[3, 4, 5], help="survey seeds (1-2 were tuned on)")
    p.add_argument("--methods", nargs="+", default=["online", "smooth"], help="estimator methods")
    p.add_argument("--train-seed", type=int, default=7)
    p.add_argument("--train-duration", type=float, default=300.0, help="calibration flight, s")
    p.add_argument("--duration", type=float, default=None, help="survey length, s (default: the whole 600 s)")
    p = sub.add_parser("halves", help="a campaign's map: one elimination against two halves, CPU s per phase")
    p.add_argument("--campaign", required=True, help="a campaign's OUT folder (with its map parts)")
    args = parser.parse_args()
    verbs = {"speed": speed, "marginals": marginals, "accuracy": accuracy, "pipeline": pipeline, "halves": halves}
    verbs[args.what](args)


if __name__ == "__main__":
    main()
