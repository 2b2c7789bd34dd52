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


def _save(fig, path):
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


def plot_wind(path, series: dict, truth=None, power=None, title=None):
    """Wind per axis with ±2σ bands, and the aerodynamic power per rotor.

    ``series``: topic → (t (K,), wind (K,3), covariance (K,3,3) or None);
    ``truth``: (t, wind) or None; ``power``: (t (N,), p (N, n), labels) or None.
    """
    rows = 3 + (power is not None)
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.3 * rows + 0.6), sharex=True)
    for i, ax in enumerate(axes[:3]):
        if truth is not None:
            ax.plot(truth[0], truth[1][:, i], color="k", lw=1.2, label="truth")
        for topic, (t, w, cov) in series.items():
            c = COLOURS.get(topic, None)
            ax.plot(t, w[:, i], lw=1.0, color=c, label=topic)
            if cov is not None:
                s = np.sqrt(np.clip(cov[:, i, i], 0, None))
                ax.fill_between(t, w[:, i] - 2 * s, w[:, i] + 2 * s, color=c, alpha=0.2, lw=0)
        ax.set_ylabel(f"wind {AXES[i]}\n[m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    if power is not None:
        t, p, labels = power
        ax = axes[3]
        for j in range(p.shape[1]):
            ax.plot(t, p[:, j], lw=0.6, label=labels[j] if labels else None)
        ax.set_ylabel("aero power\n[W]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(6, p.shape[1]))
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "wind estimate (bands: ±2σ)")
    fig.tight_layout()
    _save(fig, path)
