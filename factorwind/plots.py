"""Figures: wind estimate against truth with ±2σ bands (like the paper's Fig. 11).

Every function writes a PNG atomically (temporary file, then rename) and
uses matplotlib's non-interactive Agg backend.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from factorwind.errors import FactorwindError  # noqa: E402

AXES = ("north", "east", "down")
COLOURS = {"/wind/estimate": "tab:blue", "/wind/smoothed": "tab:orange", "/wind/reference": "tab:green"}


def save_figure(fig, path) -> None:
    """Save ``fig`` as a PNG at ``path`` atomically (a temporary beside it, renamed); one-line errors."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FactorwindError(f"{path}: cannot write the plot: folder {path.parent} does not exist")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    except OSError as exc:
        from factorwind.outputs import reason

        raise FactorwindError(f"{path}: cannot write the plot: {reason(exc)}") from None
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)


def _band_patch(colour, label):
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, alpha=0.3, lw=0, label=label)


def _zoom(ax, values) -> None:
    """y-limits holding 99.5 % of ``values`` (errors and ±2σ): a band stays visible beside a large mean."""
    v = np.concatenate([np.ravel(a) for a in values]) if values else np.zeros(0)
    v = v[np.isfinite(v)]
    if len(v):
        lim = max(float(np.quantile(np.abs(v), 0.995)) * 1.15, 1e-3)
        ax.set_ylim(-lim, lim)


def plot_wind(path, series: dict, truth=None, power=None, title=None) -> None:
    """Write :func:`wind_figure` to the PNG ``path`` (atomically)."""
    save_figure(wind_figure(series, truth=truth, power=power, title=title), path)


def wind_figure(series: dict, truth=None, power=None, title=None):
    """Wind per axis with ±2σ bands; with a truth, the error estimate − truth per axis with its ±2σ band.

    ``series``: topic → (t (K,), wind (K,3) NED m/s, covariance (K,3,3) (m/s)² or None);
    ``truth``: (t, wind) or None, on the series' clock; ``power``: (t (N,), aerodynamic
    power (N, n) W, labels) or None.  The error panels carry their own scale, so the
    ±2σ bands show however large the mean wind is; legends sit outside the axes.
    """
    from factorwind.evaluation import truth_at

    cols = 2 if truth is not None else 1
    rows = 3 + (power is not None)
    fig = plt.figure(figsize=(7.5 + 4.5 * (cols - 1), 2.2 * rows + 1.2), layout="constrained")
    grid = fig.add_gridspec(rows, cols, width_ratios=[3, 2] if cols == 2 else [1])
    first = fig.add_subplot(grid[0, 0])
    wind_axes = [first] + [fig.add_subplot(grid[i, 0], sharex=first) for i in (1, 2)]
    err_axes = [fig.add_subplot(grid[i, 1], sharex=first) for i in range(3)] if cols == 2 else []
    handles = []
    if truth is not None:
        handles.append(plt.Line2D([], [], color="k", lw=1.2, label="truth"))
    span = []
    for topic, (t, w, cov) in series.items():
        c = COLOURS.get(topic, None)
        line = None
        sig = np.sqrt(np.clip(np.einsum("kii->ki", cov), 0, None)) if cov is not None else None
        err = w - truth_at(truth[0], truth[1], t) if truth is not None else None
        if len(t):
            span += [t[0], t[-1]]
        for i, ax in enumerate(wind_axes):
            (line,) = ax.plot(t, w[:, i], lw=1.0, color=c, zorder=2)
            c = line.get_color()
            if sig is not None:
                ax.fill_between(t, w[:, i] - 2 * sig[:, i], w[:, i] + 2 * sig[:, i], color=c, alpha=0.25, lw=0)
            if err_axes:
                err_axes[i].plot(t, err[:, i], lw=0.9, color=c, zorder=2)
                if sig is not None:
                    err_axes[i].fill_between(t, -2 * sig[:, i], 2 * sig[:, i], color=c, alpha=0.25, lw=0)
        handles.append(plt.Line2D([], [], color=c, lw=1.0, label=topic))
        if sig is not None:
            handles.append(_band_patch(c, f"±2σ of {topic}"))
    for i, ax in enumerate(wind_axes):
        if truth is not None:
            ax.plot(truth[0], truth[1][:, i], color="k", lw=1.2, zorder=3)
        ax.set_ylabel(f"wind {AXES[i]}\n[m/s]")
        ax.grid(alpha=0.3)
    for i, ax in enumerate(err_axes):
        ax.axhline(0, color="k", lw=0.8)
        parts = []
        for t, w, cov in series.values():
            e = w - truth_at(truth[0], truth[1], t)
            parts.append(e[:, i])
            if cov is not None:
                parts.append(2 * np.sqrt(np.clip(cov[:, i, i], 0, None)))
        _zoom(ax, parts)
        ax.set_ylabel(f"error {AXES[i]}\n[m/s]")
        ax.grid(alpha=0.3)
    if err_axes:
        err_axes[0].set_title("estimate − truth, with ±2σ", fontsize=9)
        wind_axes[0].set_title("estimate and truth, with ±2σ", fontsize=9)
    if span:
        first.set_xlim(min(span), max(span))
    if power is not None:
        t, p, labels = power
        ax = fig.add_subplot(grid[3, :], sharex=first)
        for j in range(p.shape[1]):
            ax.plot(t, p[:, j], lw=0.6, label=labels[j] if labels else None)
        ax.set_ylabel("aero power\n[W]")
        ax.grid(alpha=0.3)
        if labels:
            ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, title="rotor", title_fontsize=7,
                      frameon=False)
        axes_bottom = [ax]
    else:
        axes_bottom = [wind_axes[-1], *err_axes[-1:]]
    for ax in axes_bottom:
        ax.set_xlabel("time [s]")
    fig.legend(handles=handles, loc="outside lower center", ncol=min(6, len(handles)), fontsize=8, frameon=False)
    fig.suptitle(title or "wind estimate (bands: ±2σ)", fontsize=11)
    return fig
