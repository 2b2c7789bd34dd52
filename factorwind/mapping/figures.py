"""PNG slices of a wind map: quiver of the mean wind over a heat map of its σ.

``PREFIX_horizontal.png``: the (up to four) horizontal layers holding the most
estimates, top layer first, north up, east right, arrows (east, north), colour the
horizontal σ sqrt(σ_N² + σ_E²).  ``PREFIX_vertical.png`` (3-D maps): the
north–height slice through the east column holding the most estimates,
arrows (north, up), colour σ_D.  Cells that hold estimates are marked by
dots.  Saved atomically by :func:`factorwind.plots.save_figure`.
"""

from __future__ import annotations

import math

import numpy as np

from factorwind.mapping.build import WindMap
from factorwind.plots import plt, save_figure

MAX_PANELS = 4


def _panel(ax, u_axis, v_axis, su, sv, colour, label, counts, vmax):
    mesh = ax.pcolormesh(u_axis, v_axis, colour.T, shading="nearest", cmap="viridis", vmin=0, vmax=vmax)
    step = max(1, int(np.ceil(max(len(u_axis), len(v_axis)) / 30)))
    U, V = np.meshgrid(u_axis, v_axis, indexing="ij")
    ax.quiver(
        U[::step, ::step],
        V[::step, ::step],
        su[::step, ::step],
        sv[::step, ::step],
        color="white",
        width=0.003,
    )
    hit = counts > 0
    ax.plot(U[hit], V[hit], ".", color="tab:red", ms=1.5, alpha=0.6)
    ax.set_aspect("equal")
    ax.figure.colorbar(mesh, ax=ax, label=label, shrink=0.8)


def write_plots(prefix: str, wmap: WindMap, time_bin: int = 0) -> list[str]:
    """Write the slice figures of ``time_bin``; returns the paths written."""
    g = wmap.grid
    x, y, z = g.axes
    mean, sig, counts = wmap.mean[time_bin], wmap.sigma[time_bin], wmap.samples[time_bin]
    vmax = math.sqrt(2.0) * wmap.prior.prior_sigma  # the prior's horizontal σ
    per_layer = counts.sum(axis=(0, 1))
    order = [k for k in np.argsort(-per_layer, kind="stable")[:MAX_PANELS] if per_layer[k] > 0]
    layers = sorted(order or [g.shape[2] // 2], reverse=True)
    fig, axes = plt.subplots(1, len(layers), figsize=(5.2 * len(layers), 4.8), squeeze=False)
    for ax, k in zip(axes[0], layers, strict=True):
        _panel(
            ax,
            y,
            x,
            mean[:, :, k, 1].T,
            mean[:, :, k, 0].T,
            np.hypot(sig[:, :, k, 0], sig[:, :, k, 1]).T,
            "horizontal σ [m/s]",
            counts[:, :, k].T,
            vmax,
        )
        ax.set_title(f"height {-z[k]:g} m")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
    fig.suptitle("wind map: mean (arrows) over its σ (colour); dots: cells with estimates")
    fig.tight_layout()
    paths = [f"{prefix}_horizontal.png"]
    save_figure(fig, paths[0])
    if g.ndim == 3:
        j = int(np.argmax(counts.sum(axis=(0, 2))))
        fig, ax = plt.subplots(figsize=(9, 4.5))
        _panel(
            ax,
            x,
            -z,
            mean[:, j, :, 0],
            -mean[:, j, :, 2],
            sig[:, j, :, 2],
            "σ down [m/s]",
            counts[:, j, :],
            wmap.prior.prior_sigma,
        )
        ax.set_aspect("auto")
        ax.set_xlabel("north [m]")
        ax.set_ylabel("height [m]")
        ax.set_title(f"vertical slice at east {y[j]:g} m: arrows (north, up)")
        fig.tight_layout()
        paths.append(f"{prefix}_vertical.png")
        save_figure(fig, paths[1])
    return paths
