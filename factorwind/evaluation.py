"""Accuracy and consistency of wind estimates against the true wind.

For each estimate series (t, wind, covariance) the truth is interpolated
linearly to the estimate times.  Metrics, all in m/s unless said:

* ``rmse``: per axis N, E, D; ``rmse_horizontal``: of the horizontal error vector;
* ``speed_rmse``: of |w_h,est| − |w_h,true| (horizontal speed);
* ``direction_rmse_deg``: of the horizontal direction error, where the true
  horizontal wind exceeds 0.5 m/s;
* ``vertical_rmse``: the D axis;
* ``nees``: mean of eᵀ P⁻¹ e over samples with the full 3×3 P (3 for a
  consistent estimator) and ``nees_horizontal`` on N, E alone with their 2×2
  block (2 ideal).  Unlike per-axis coverage, both see the correlations: a
  combination of axes reported as better known than it is shows here;
* ``nees_vertical``: e_D² / P_DD (1 ideal);
* ``coverage_1sigma`` / ``coverage_2sigma``: per axis, the fraction of errors
  inside ±1σ / ±2σ (0.683 / 0.954 for a Gaussian).

The first ``skip`` seconds (the estimator's convergence from its prior) are
left out; the default is 2 s.

:func:`check_covariance` refuses a covariance that is not positive definite
(NEES and σ would be meaningless), and :func:`truth_mismatch` says when the
truth flight does not cover the estimate's time span or looks like another
flight than the one estimated.
"""

from __future__ import annotations

import numpy as np

from factorwind.errors import EstimationError

DIRECTION_MIN_SPEED = 0.5
IDENTITY_KEYS = ("scenario", "seed", "source")
"""Flight-log metadata keys that tell one flight from another (simulator scenario and seed, imported log)."""
COVERAGE_MIN = 0.9
"""Warn when the truth covers less than this fraction of the estimate's time span."""
NEES_HUGE = 30.0
"""A NEES ten times the ideal 3: the estimate is badly inconsistent, or the truth is not this flight's."""


def check_covariance(t, covariance, where: str) -> None:
    """Raise EstimationError naming the first sample whose finite covariance (K,3,3) is not positive definite."""
    cov = np.asarray(covariance, dtype=float)
    finite = np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1)
    if not finite.any():
        return
    sym = 0.5 * (cov[finite] + np.swapaxes(cov[finite], 1, 2))
    low = np.linalg.eigvalsh(sym)[:, 0]
    bad = np.flatnonzero(low <= 0)
    if len(bad):
        k = int(np.flatnonzero(finite)[bad[0]])
        diag = np.diagonal(cov[k])
        raise EstimationError(
            f"{where}: covariance at t = {t[k]:.3f} s (sample {k}) is not positive definite (smallest eigenvalue "
            f"{low[bad[0]]:.3g} (m/s)², variances N/E/D {diag[0]:.3g} / {diag[1]:.3g} / {diag[2]:.3g}); "
            f"{len(bad)} of {int(finite.sum())} samples are; expected symmetric positive-definite 3x3 in (m/s)²")


def truth_mismatch(estimate_meta: dict, truth_meta: dict, span: tuple[float, float],
                   truth_span: tuple[float, float], nees: float | None = None) -> list[str]:
    """Reasons to doubt that the truth belongs to the estimated flight (empty: none).

    ``estimate_meta``: the estimate file's metadata (``source_identity``, written by
    :func:`factorwind.estimation.output.write_estimates`); ``truth_meta``: the truth
    flight's; ``span`` / ``truth_span``: (first, last) s of the estimate and of the
    truth on one clock; ``nees``: the largest NEES found, or None.
    """
    import json

    reasons = []
    try:
        identity = json.loads(estimate_meta.get("source_identity", "{}"))
    except ValueError:
        identity = {}
    differ = [f"{k} {identity[k]!r} in the estimated flight but {truth_meta[k]!r} in the truth"
              for k in IDENTITY_KEYS if k in identity and k in truth_meta and str(identity[k]) != str(truth_meta[k])]
    if differ:
        reasons.append("it looks like another flight: " + "; ".join(differ))
    length = span[1] - span[0]
    covered = max(0.0, min(span[1], truth_span[1]) - max(span[0], truth_span[0]))
    if length > 0 and covered < COVERAGE_MIN * length:
        reasons.append(f"it covers {covered:.1f} s of the estimate's {length:.1f} s "
                       f"(estimate {span[0]:.1f} to {span[1]:.1f} s, truth {truth_span[0]:.1f} to "
                       f"{truth_span[1]:.1f} s on the truth's clock)")
    if nees is not None and nees > NEES_HUGE and reasons:
        reasons.append(f"NEES {nees:.0f} (3 ideal) agrees")
    elif nees is not None and nees > NEES_HUGE:
        reasons.append(f"NEES {nees:.0f} against 3 ideal: is the truth from the estimated flight?")
    return reasons


def truth_at(truth_t, truth_wind, t):
    """True wind (N,3) interpolated to times ``t``; NaN outside the truth's time span."""
    out = np.stack([np.interp(t, truth_t, truth_wind[:, j]) for j in range(3)], axis=1)
    out[(t < truth_t[0]) | (t > truth_t[-1])] = np.nan
    return out


def metrics(t, wind, covariance, truth_t, truth_wind, *, skip: float = 2.0) -> dict:
    """The metrics above for one series; raises EstimationError when nothing overlaps."""
    true = truth_at(truth_t, truth_wind, t)
    keep = np.all(np.isfinite(wind), axis=1) & np.all(np.isfinite(true), axis=1) & (t >= t[0] + skip)
    cov_ok = np.all(np.isfinite(covariance.reshape(len(t), -1)), axis=1)
    if keep.sum() < 2:
        raise EstimationError("the estimate and the true wind share fewer than two samples in time")
    e = wind[keep] - true[keep]
    h_est, h_true = wind[keep, :2], true[keep, :2]
    speed_err = np.linalg.norm(h_est, axis=1) - np.linalg.norm(h_true, axis=1)
    strong = np.linalg.norm(h_true, axis=1) > DIRECTION_MIN_SPEED
    ang = np.arctan2(h_est[:, 1], h_est[:, 0]) - np.arctan2(h_true[:, 1], h_true[:, 0])
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    out = {
        "samples": int(keep.sum()),
        "rmse": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "rmse_horizontal": float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1)))),
        "speed_rmse": float(np.sqrt(np.mean(speed_err**2))),
        "direction_rmse_deg": float(np.degrees(np.sqrt(np.mean(ang[strong] ** 2)))) if strong.any() else None,
        "vertical_rmse": float(np.sqrt(np.mean(e[:, 2] ** 2))),
        "bias": np.mean(e, axis=0).tolist(),
    }
    good = cov_ok[keep]
    if good.sum() >= 2:
        P = covariance[keep][good]
        eg = e[good]
        sig = np.sqrt(np.einsum("kii->ki", P))
        out["nees"] = float(np.mean(np.einsum("ki,ki->k", eg, np.linalg.solve(P, eg[..., None])[..., 0])))
        Ph = P[:, :2, :2]
        out["nees_horizontal"] = float(
            np.mean(np.einsum("ki,ki->k", eg[:, :2], np.linalg.solve(Ph, eg[:, :2, None])[..., 0])))
        out["nees_vertical"] = float(np.mean(eg[:, 2] ** 2 / P[:, 2, 2]))
        out["coverage_1sigma"] = np.mean(np.abs(eg) < sig, axis=0).tolist()
        out["coverage_2sigma"] = np.mean(np.abs(eg) < 2 * sig, axis=0).tolist()
        out["sigma_median"] = np.median(sig, axis=0).tolist()
    return out


def message_flag_episodes(t, flags) -> list[dict]:
    """Episodes ``{"flag", "start", "end"}`` (s, in ``t``'s clock) of the per-message flags (K sequences of strings).

    An episode is a run of consecutive estimates carrying the same flag, from the first one's time to the last's;
    episodes are ordered by start, then flag.
    """
    t = np.asarray(t, dtype=float)
    names = sorted({f for row in flags for f in row})
    out = []
    for name in names:
        on = np.array([name in row for row in flags], dtype=bool)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
        out += [{"flag": name, "start": float(t[a]), "end": float(t[b - 1])} for a, b in zip(edges[::2], edges[1::2],
                                                                                              strict=True)]
    return sorted(out, key=lambda e: (e["start"], e["flag"]))


def format_table(results: dict[str, dict]) -> str:
    """A plain-text table, one row per topic: NEES horizontal (2 ideal) and 3-D (3 ideal) beside the per-axis
    2σ coverage (0.954 ideal)."""
    head = (f"{'topic':<28}{'N':>6} {'RMSE N':>7}{'E':>7}{'D':>7} {'horiz':>6} {'speed':>6} "
            f"{'dir°':>6} {'NEES h':>7}{'3-D':>7}  {'2σ cover N/E/D':>16}")
    lines = [head, "-" * len(head)]
    for topic, m in results.items():
        cov = m.get("coverage_2sigma")
        cov_s = "/".join(f"{c:.2f}" for c in cov) if cov else "—"
        nees_h = f"{m['nees_horizontal']:.2f}" if "nees_horizontal" in m else "—"
        nees = f"{m['nees']:.2f}" if "nees" in m else "—"
        d = m["direction_rmse_deg"]
        lines.append(
            f"{topic:<28}{m['samples']:>6} {m['rmse'][0]:>7.3f}{m['rmse'][1]:>7.3f}{m['rmse'][2]:>7.3f} "
            f"{m['rmse_horizontal']:>6.3f} {m['speed_rmse']:>6.3f} {(f'{d:.1f}' if d is not None else '—'):>6} "
            f"{nees_h:>7}{nees:>7}  {cov_s:>16}"
        )
    lines.append("NEES: mean eᵀP⁻¹e with the full covariance, 2 ideal horizontal (N, E), 3 ideal 3-D; "
                 "2σ cover: 0.95 ideal per axis")
    return "\n".join(lines)
