"""How often an estimator whose σ is honest by construction meets a per-flight consistency criterion.

    python scripts/bench_flight_criterion.py mc                                   # Gaussian errors, a grid
    python scripts/bench_flight_criterion.py mc --foreign DIR0 DIR2 DIR3          # ... as measured on flights
    python scripts/bench_flight_criterion.py own --seeds 2-22 --cache DIR         # the project's simulator

The criterion is issue 15's foreign one, judged on one flight: per-axis 2σ coverage of N and E
within [0.90, 0.99] and horizontal NEES (mean eᵀP⁻¹e on the N, E block, 2 ideal) within [1, 3].
Over a 60 s flight at 5 Hz the errors are few independent draws when they are correlated in
time, so even an honest σ fails it often; two ways to measure how often:

* ``mc``: a Monte Carlo of errors drawn with exactly the reported covariance P (so honest by
  construction: E[eᵀP⁻¹e] = 2), each whitened axis the sum of a per-flight constant (variance
  share ``c``) and an AR(1) with lag-1 correlation ρ at the state rate (share 1 − c).  Prints the
  probability that one flight meets the criterion and that all of ``--flights`` (5) independent
  flights do, on a grid of (c, ρ), with P's axes uncorrelated.  With ``--foreign DIR ...`` (folders
  of ``scripts/bench_foreign.py``, holding ``test-*.mcap`` and their ``test-*.estimate.mcap``) it
  first measures c and ρ on those estimates (per flight and method: the whitened error's mean and
  the lag-1 correlation about it; c pooled over flights, the mean's own sampling spread taken out),
  then draws each flight with its own ρ, the pooled c and its reported P (N–E correlation kept).
* ``own``: the project's simulator, calibrated (``paper-training`` seed 7, 600 s, as
  ``scripts/bench_estimator_seeds.py``), ``paper-validation`` 160 s flights estimated online and
  smoothed (power + drag, defaults): the criterion on each whole flight (first 5 s left out) and on
  its 60 s windows [5, 65) and [65, 125) s, with the pooled NEES that says the σ is honest on
  average.  ``--cache DIR`` keeps each seed's errors and covariances (``seed-N.npz``) for re-runs.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

COVER = (0.90, 0.99)
NEES_H = (1.0, 3.0)
OWN_SKIP, OWN_WINDOWS = 5.0, ((5.0, 65.0), (65.0, 125.0))
FOREIGN_SKIP = 2.0


# ------------------------------------------------------------------------------------------ the criterion


def judge(e: np.ndarray, P: np.ndarray) -> dict:
    """Horizontal errors ``e`` (..., K, 2) m/s and covariances ``P`` (..., K, 2, 2) (m/s)²: 2σ coverage of N
    and E (..., 2), horizontal NEES (...) and whether the criterion is met (...)."""
    sig = np.sqrt(np.stack([P[..., 0, 0], P[..., 1, 1]], axis=-1))
    cover = np.mean(np.abs(e) < 2 * sig, axis=-2)
    nees = np.mean(np.einsum("...i,...i->...", e, np.linalg.solve(P, e[..., None])[..., 0]), axis=-1)
    ok = np.all((cover >= COVER[0]) & (cover <= COVER[1]), axis=-1) & (nees >= NEES_H[0]) & (nees <= NEES_H[1])
    return {"cover": cover, "nees": nees, "ok": ok}


# ------------------------------------------------------------------------------------------ Monte Carlo


def correlated_draws(rng: np.random.Generator, trials: int, n: int, const: float, rho: float) -> np.ndarray:
    """(trials, n, 2) unit-variance draws per axis: √c · (one constant per trial) + √(1 − c) · AR(1)(ρ)."""
    if not (0.0 <= const <= 1.0 and -1.0 < rho < 1.0):
        raise ValueError(f"expected 0 <= const <= 1 and -1 < rho < 1, got {const}, {rho}")
    shocks = rng.standard_normal((trials, n, 2))
    ar = np.empty_like(shocks)
    ar[:, 0] = shocks[:, 0]
    gain = np.sqrt(1.0 - rho**2)
    for k in range(1, n):
        ar[:, k] = rho * ar[:, k - 1] + gain * shocks[:, k]
    return np.sqrt(const) * rng.standard_normal((trials, 1, 2)) + np.sqrt(1.0 - const) * ar


def honest_errors(rng: np.random.Generator, P: np.ndarray, trials: int, const: float, rho: float) -> np.ndarray:
    """(trials, K, 2) errors of covariance exactly ``P`` (K, 2, 2) at every sample, correlated in time as
    :func:`correlated_draws`."""
    z = correlated_draws(rng, trials, len(P), const, rho)
    L = np.linalg.cholesky(P)
    return np.einsum("kij,tkj->tki", L, z)


def pass_rate(rng: np.random.Generator, P: np.ndarray, trials: int, const: float, rho: float) -> dict:
    """Fraction of honest flights (covariance ``P``) meeting each part of the criterion and all of it."""
    j = judge(honest_errors(rng, P, trials, const, rho), np.broadcast_to(P, (trials,) + P.shape))
    cov_ok = np.all((j["cover"] >= COVER[0]) & (j["cover"] <= COVER[1]), axis=-1)
    nees_ok = (j["nees"] >= NEES_H[0]) & (j["nees"] <= NEES_H[1])
    return {"cover": float(cov_ok.mean()), "nees": float(nees_ok.mean()), "ok": float(j["ok"].mean()),
            "over99": float(np.mean(np.any(j["cover"] > COVER[1], axis=-1)))}


def autocorrelation(x: np.ndarray, lag: int = 1) -> float:
    """Autocorrelation of ``x`` about its mean at ``lag`` samples."""
    x = x - x.mean()
    return float(np.sum(x[lag:] * x[:-lag]) / np.sum(x * x))


def whitened(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(K, 2) errors whitened by the Cholesky factor of each P: unit variance, uncorrelated if P is honest."""
    L = np.linalg.cholesky(P)
    return np.linalg.solve(L, e[..., None])[..., 0]


def measure(z: np.ndarray, lag: int) -> dict:
    """Per-flight figures of the whitened errors ``z`` (K, 2): mean², variance about it and lag-1 ρ per axis, and
    the lag-1 ρ of an AR(1) with the autocorrelation found at ``lag`` samples (longer memory shows there)."""
    at_lag = np.array([autocorrelation(z[:, i], lag) for i in range(2)])
    return {"mean2": np.mean(z, axis=0) ** 2, "var": np.var(z, axis=0),
            "rho": np.array([autocorrelation(z[:, i]) for i in range(2)]),
            "rho_lag": np.clip(at_lag, 0.0, 1.0) ** (1.0 / lag), "n": len(z)}


def pooled_constant_share(figures: list[dict]) -> float:
    """The per-flight constant's share of the error variance over flights: E[m²] = c + a (1+ρ)/((1−ρ) n) for a
    constant of variance c plus an AR(1) of variance a; c / (c + a), in [0, 1]."""
    m2 = np.mean([f["mean2"] for f in figures])
    rho = np.clip(np.array([f["rho"] for f in figures]), -0.99, 0.99)
    a = np.mean([f["var"] * (1 + r) / ((1 - r) * f["n"]) for f, r in zip(figures, rho, strict=True)])
    var = np.mean([f["var"] for f in figures])
    c = max(0.0, float(m2 - a))
    return c / (c + float(var))


def foreign_series(workdir: Path, method_topic: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{flight: (horizontal error (K,2), covariance (K,2,2))} of every test flight estimated in ``workdir``."""
    from factorwind.commands.evaluate import evaluate_files
    from factorwind.evaluation import truth_at

    out = {}
    for est_path in sorted(workdir.glob("test-*.estimate.mcap")):
        log = workdir / (est_path.name.split(".estimate")[0] + ".mcap")
        est, truth, shift, _ = evaluate_files(est_path, log, skip=FOREIGN_SKIP)
        s = est.estimates[method_topic]
        t = s.t + shift
        keep = t >= t[0] + FOREIGN_SKIP
        e = (s.wind - truth_at(truth.wind_truth.t, truth.wind_truth.wind, t))[keep, :2]
        out[log.stem] = (e, s.covariance[keep][:, :2, :2])
    return out


def run_mc(args) -> None:
    rng = np.random.default_rng(args.seed)
    n = int(round((args.duration - FOREIGN_SKIP) * args.rate))
    P = np.broadcast_to(np.eye(2), (n, 2, 2))
    print(f"honest by construction: {n} samples ({args.duration:g} s at {args.rate:g} Hz, first {FOREIGN_SKIP:g} s "
          f"out), {args.trials} trials per row; criterion: 2σ cover N and E in {list(COVER)}, NEES h in "
          f"{list(NEES_H)}\n")
    print(f"| constant share c | lag-1 ρ | P(cover ok) | P(an axis > 0.99) | P(NEES ok) | P(flight meets) | "
          f"P(all {args.flights} meet) |\n|---|---|---|---|---|---|---|")
    for c in args.const:
        for rho in args.rho:
            r = pass_rate(rng, P, args.trials, c, rho)
            print(f"| {c:g} | {rho:g} | {r['cover']:.2f} | {r['over99']:.2f} | {r['nees']:.2f} | {r['ok']:.2f} | "
                  f"{r['ok'] ** args.flights:.3f} |")
    pooled: dict[str, list[dict]] = {}
    for d in args.foreign:
        for label, judged in run_mc_foreign(rng, Path(d), args).items():
            pooled.setdefault(label, []).extend(judged)
    for label, judged in pooled.items():
        cover = np.mean([j["cover"] for j in judged], axis=0)
        print(f"\npooled over the {len(judged)} flights, {label}: NEES h {np.mean([j['nees'] for j in judged]):.2f}, "
              f"2σ cover N/E {cover[0]:.3f}/{cover[1]:.3f}; met on {sum(bool(j['ok']) for j in judged)}")


def run_mc_foreign(rng: np.random.Generator, workdir: Path, args) -> dict[str, list[dict]]:
    """Print the measured and the honest-σ tables of one bench_foreign.py folder; {method: [judge() per flight]}."""
    out: dict[str, list[dict]] = {}
    for label, topic in (("online", "/wind/estimate"), ("smoothed", "/wind/smoothed")):
        series = foreign_series(workdir, topic)
        if not series:
            raise SystemExit(f"{workdir}: no test-*.estimate.mcap (run scripts/bench_foreign.py --workdir there)")
        lag = max(1, int(round(args.rate)))
        figures = {name: measure(whitened(e, P), lag) for name, (e, P) in series.items()}
        c = pooled_constant_share(list(figures.values()))
        print(f"\n{workdir}, {label}: pooled constant share c = {c:.2f} (whitened errors); ρ₁: lag-1 "
              f"correlation, ρ₁ₛ: the lag-1 ρ of an AR(1) with the 1 s autocorrelation found\n")
        print("| flight | measured NEES h | measured cover N/E | ρ₁ / ρ₁ₛ | honest, AR(ρ₁): P(cover ok) | P(NEES ok) | "
              "P(meets) | honest, AR(ρ₁ₛ): P(meets) |\n|---|---|---|---|---|---|---|---|")
        p_all, met, expected = np.ones(2), 0, np.zeros(2)
        for name, (e, P) in series.items():
            j = judge(e, P)
            met += bool(j["ok"])
            out.setdefault(label, []).append(j)
            rhos = [float(np.clip(np.mean(figures[name][k]), 0.0, 0.99)) for k in ("rho", "rho_lag")]
            r, r_lag = (pass_rate(rng, P, args.trials, c, rho) for rho in rhos)
            p_all *= [r["ok"], r_lag["ok"]]
            expected += [r["ok"], r_lag["ok"]]
            print(f"| {name} | {float(j['nees']):.2f} | {'/'.join(f'{x:.3f}' for x in j['cover'])}"
                  f"{'' if j['ok'] else ' ✗'} | "
                  f"{rhos[0]:.2f} / {rhos[1]:.2f} | {r['cover']:.2f} | {r['nees']:.2f} | {r['ok']:.2f} | "
                  f"{r_lag['ok']:.2f} |")
        print(f"\nmet now by {met} of {len(series)} flights; an honest σ: {expected[0]:.1f} / {expected[1]:.1f} "
              f"flights on average, P(all {len(series)} meet) {p_all[0]:.3f} / {p_all[1]:.3f} (AR(ρ₁) / AR(ρ₁ₛ))")
    return out


# ------------------------------------------------------------------------------------------ own simulator


def _own_seed(job) -> dict:
    seed, cal_path, cache = job
    path = None if cache is None else Path(cache) / f"seed-{seed}.npz"
    if path is not None and path.exists():
        with np.load(path) as z:
            return {k: z[k] for k in z.files} | {"seed": seed}
    from factorwind.calibration import load_calibration
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import truth_at
    from factorwind.sim import simulate

    flight = simulate("paper-validation", seed=seed).flight()
    cal = load_calibration(cal_path)
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))).with_settings(
        cal.config_changes())
    out = {}
    for method in ("online", "smooth"):
        s = estimate(flight, method=method, config=cfg, calibration=cal)
        out[f"{method}.t"] = s.t
        out[f"{method}.e"] = s.wind - truth_at(flight.wind_truth.t, flight.wind_truth.wind, s.t)
        out[f"{method}.P"] = s.covariance
    if path is not None:
        tmp = path.with_name(f".{path.stem}.tmp.npz")
        np.savez(tmp, **out)
        tmp.replace(path)
    return out | {"seed": seed}


def own_rows(r: dict, method: str) -> list[tuple[str, dict]]:
    """[(span, judge())] for the whole flight and each 60 s window of one seed's ``method``."""
    t, e, P = r[f"{method}.t"], r[f"{method}.e"][:, :2], r[f"{method}.P"][:, :2, :2]
    ok = np.all(np.isfinite(e), axis=1) & np.all(np.isfinite(P.reshape(len(P), -1)), axis=1)
    t0 = t[0]
    spans = [("whole", t >= t0 + OWN_SKIP)] + [(f"{a:g}-{b:g} s", (t >= t0 + a) & (t < t0 + b))
                                              for a, b in OWN_WINDOWS]
    return [(label, judge(e[m & ok], P[m & ok])) for label, m in spans]


def run_own(args) -> None:
    import tempfile

    from factorwind.calibration import calibrate
    from factorwind.sim import simulate

    cache = None if args.cache is None else Path(args.cache)
    tmp = Path(tempfile.mkdtemp(prefix="fw-criterion-"))
    cal_path = tmp / "cal.toml" if cache is None else cache / "cal.toml"
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    if not cal_path.exists():
        cal, _ = calibrate([simulate("paper-training", seed=7, duration=600.0).flight()])
        cal.write(cal_path)
    jobs = [(s, str(cal_path), None if cache is None else str(cache)) for s in args.seeds]
    with mp.get_context("spawn").Pool(max(1, args.workers)) as pool:
        results = sorted(pool.map(_own_seed, jobs), key=lambda r: r["seed"])
    print_own(results)


def print_own(results: list[dict]) -> None:
    print("paper-validation 160 s, calibrated on paper-training seed 7 (600 s), power + drag, defaults; criterion: "
          f"2σ cover N and E in {list(COVER)}, NEES h in {list(NEES_H)}\n")
    print("| seed | method | whole: NEES h (cover N/E) | 5-65 s | 65-125 s |\n|---|---|---|---|---|")
    tally: dict[tuple[str, str], list[bool]] = {}
    nees: dict[str, list[float]] = {}
    for r in results:
        for method in ("online", "smooth"):
            rows = own_rows(r, method)
            cells = []
            for label, j in rows:
                tally.setdefault((method, "whole" if label == "whole" else "60 s"), []).append(bool(j["ok"]))
                mark = "" if j["ok"] else " ✗"
                cells.append(f"{float(j['nees']):.2f} ({'/'.join(f'{x:.2f}' for x in j['cover'])}){mark}")
            nees.setdefault(method, []).append(float(rows[0][1]["nees"]))
            print(f"| {r['seed']} | {method} | " + " | ".join(cells) + " |")
    print()
    for method in ("online", "smooth"):
        whole, win = tally[(method, "whole")], tally[(method, "60 s")]
        print(f"* {method}: pooled NEES h over {len(whole)} flights {np.mean(nees[method]):.2f} (2 ideal); "
              f"criterion met on {sum(whole)}/{len(whole)} whole flights, {sum(win)}/{len(win)} 60 s windows "
              f"(fraction {np.mean(win):.2f}; all 5 of 5 such windows: {np.mean(win) ** 5:.3f} if independent)")


def main(argv=None) -> int:
    from bench_estimator_seeds import seed_list

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n")[1],
                                formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    mc = sub.add_parser("mc", help="Monte Carlo of honest Gaussian errors")
    mc.add_argument("--const", type=float, nargs="+", default=[0.0, 0.2, 0.5], help="constant shares c to grid")
    mc.add_argument("--rho", type=float, nargs="+", default=[0.0, 0.46, 0.7, 0.9], help="lag-1 ρ to grid")
    mc.add_argument("--duration", type=float, default=60.0, help="flight length, s (default 60)")
    mc.add_argument("--rate", type=float, default=5.0, help="estimate rate, Hz (default 5)")
    mc.add_argument("--flights", type=int, default=5, help="flights per seed (default 5)")
    mc.add_argument("--trials", type=int, default=20000, help="draws per row (default 20000)")
    mc.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    mc.add_argument("--foreign", nargs="*", default=[], help="scripts/bench_foreign.py folders to measure on")
    own = sub.add_parser("own", help="the project's simulator, calibrated: whole flights and 60 s windows")
    own.add_argument("--seeds", type=seed_list, default="2-22", help="validation seeds (default 2-22)")
    own.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    own.add_argument("--cache", help="folder keeping the calibration and each seed's errors for re-runs")
    args = p.parse_args(argv)
    if args.what == "mc":
        bad = [c for c in args.const if not 0 <= c <= 1] + [r for r in args.rho if not -1 < r < 1]
        if bad or args.trials < 1 or args.duration <= FOREIGN_SKIP or args.rate <= 0:
            p.error(f"mc: expected 0 <= const <= 1, -1 < rho < 1, trials >= 1, duration > {FOREIGN_SKIP:g} s, "
                    f"rate > 0; got {bad or (args.trials, args.duration, args.rate)}")
        run_mc(args)
    else:
        run_own(args)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
