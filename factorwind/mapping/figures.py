"""PNG slices of a wind map: arrows of the mean wind over a heat map of its σ.

``PREFIX_horizontal.png``: the (up to four) horizontal layers holding the most
estimates, top layer first, north up, east right, arrows (east, north), colour the
horizontal σ sqrt(σ_N² + σ_E²), m/s.  ``PREFIX_vertical.png``: for a 3-D map the
north–height slice through the east column holding the most estimates, arrows
(north, up), colour σ_D; for a one-layer (horizontal) map the vertical wind
(up = −down, m/s) of that layer, colour the mean, with σ_D in the title.  Every
panel has an arrow scale key (one arrow length in m/s); cells holding estimates
are ringed in red.  Saved atomically by :func:`factorwind.plots.save_figure`.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from factorwind.mapping.build import WindMap
from factorwind.plots import plt, save_figure

MAX_PANELS = 4
ARROWS_ACROSS = 30
"""At most this many arrows along a panel's longer side (every k-th node beyond)."""
VISITED = dict(marker="o", ls="none", mfc="none", mec="red", ms=5, mew=1.2)


def plot_paths(prefix: str) -> list[str]:
    """The two files ``write_plots`` writes for ``--plot PREFIX``."""
    return [f"{prefix}_horizontal.png", f"{prefix}_vertical.png"]


def _metres(v: float) -> str:
    """A grid coordinate as people write it: 9.99999 → '10', -0.0 → '0', 2.5 → '2.5'."""
    r = round(float(v), 2)
    return f"{r + 0.0:g}"


def _nice(speed: float) -> float:
    """A round arrow-key speed near ``speed`` (1, 2 or 5 × 10^k m/s)."""
    if not np.isfinite(speed) or speed <= 0:
        return 1.0
    e = 10 ** math.floor(math.log10(speed))
    return next(m * e for m in (1, 2, 5, 10) if m * e >= 0.7 * speed)


def _panel(ax, u_axis, v_axis, su, sv, colour, label, counts, vmin, vmax, cmap="viridis", ref=1.0):
    """Colour over the (u, v) plane, arrows (su, sv) (``ref`` m/s: one arrow spacing), visited cells ringed.

    Returns the quiver (for the scale key) or None without arrows.
    """
    mesh = ax.pcolormesh(u_axis, v_axis, colour.T, shading="nearest", cmap=cmap, vmin=vmin, vmax=vmax)
    U, V = np.meshgrid(u_axis, v_axis, indexing="ij")
    q = None
    if su is not None:
        step = max(1, int(np.ceil(max(len(u_axis), len(v_axis)) / ARROWS_ACROSS)))
        du = min(_spacing(u_axis), _spacing(v_axis)) * step
        q = ax.quiver(U[::step, ::step], V[::step, ::step], su[::step, ::step], sv[::step, ::step],
                      color="white", edgecolor="black", linewidth=0.5, units="dots", width=2.4, headwidth=3,
                      headlength=3, headaxislength=2.7,
                      angles="xy", scale_units="xy", scale=ref / du, zorder=3)
    hit = counts > 0
    ax.plot(U[hit], V[hit], zorder=4, **VISITED)
    ax.figure.colorbar(mesh, ax=ax, label=label, shrink=0.9)
    return q


def _panel_size(u_axis, v_axis, height=4.6) -> tuple[float, float]:
    """Width, height in inches of an equal-aspect panel (plus its colour bar) of the (u, v) extent."""
    du = max(float(np.ptp(u_axis)) + _spacing(u_axis), 1e-9)
    dv = max(float(np.ptp(v_axis)) + _spacing(v_axis), 1e-9)
    width = float(np.clip(height * du / dv, 2.2, 9.0))
    return width + 1.6, (width * dv / du if width >= 9.0 else height) + 1.6


def _key(fig, q, ref):
    """The arrow scale key, bottom right, on the legend's line."""
    if q is not None:
        fig.canvas.draw()  # constrained layout places the axes first: the key's arrow takes their scale
        q.axes.quiverkey(q, 0.92, 0.025, ref, f"{ref:g} m/s", labelpos="W", coordinates="figure",
                         color="black", fontproperties={"size": 8})


def _spacing(axis: np.ndarray) -> float:
    return float(abs(axis[1] - axis[0])) if len(axis) > 1 else 1.0


def _names(sources) -> str:
    names = [Path(str(s)).name for s in sources]
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def _title(fig, *parts: str) -> None:
    """A suptitle wrapped to the figure's width, so that no part is cut off."""
    chars = max(30, int(fig.get_figwidth() * 11))
    fig.suptitle("\n".join(textwrap.fill(p, chars) for p in parts), fontsize=10)


def _legend_below(fig):
    handle = plt.Line2D([], [], **VISITED)
    fig.legend([handle], ["cell holding estimates"], loc="outside lower left", fontsize=8, frameon=False)


def write_plots(paths, wmap: WindMap, time_bin: int = 0, sources=None) -> list[str]:
    """Write the horizontal and vertical figures of ``time_bin`` to ``paths`` (two); returns them.

    ``paths``: the two PNG paths (e.g. :func:`plot_paths`, or the temporaries standing
    for them) or a prefix; ``sources``: names of the inputs for the title (default: the map's).
    """
    if isinstance(paths, str | Path):
        paths = plot_paths(str(paths))
    paths = [str(p) for p in paths]
    horizontal, vertical = map_figures(wmap, time_bin, sources)
    save_figure(horizontal, paths[0])
    save_figure(vertical, paths[1])
    return paths


def map_figures(wmap: WindMap, time_bin: int = 0, sources=None):
    """The (horizontal, vertical) matplotlib figures of ``time_bin`` (see the module doc)."""
    g = wmap.grid
    x, y, z = g.axes
    mean, sig, counts = wmap.mean[time_bin], wmap.sigma[time_bin], wmap.samples[time_bin]
    vmax = math.sqrt(2.0) * wmap.prior.prior_sigma  # the prior's horizontal σ
    names = _names(sources if sources is not None else wmap.sources)
    span = ""
    if wmap.time_bins is not None:
        a, b = wmap.time_bins[time_bin]
        span = f", {a:g} to {b:g} s"
    per_layer = counts.sum(axis=(0, 1))
    order = [k for k in np.argsort(-per_layer, kind="stable")[:MAX_PANELS] if per_layer[k] > 0]
    layers = sorted(order or [g.shape[2] // 2], reverse=True)

    speed = np.hypot(mean[..., 0], mean[..., 1])
    ref = _nice(float(np.nanmax(speed)) if np.isfinite(speed).any() else 1.0)
    w, h = _panel_size(y, x)
    fig, axes = plt.subplots(1, len(layers), figsize=(max(4.8, w * len(layers)), h), squeeze=False,
                             layout="constrained")
    for ax, k in zip(axes[0], layers, strict=True):
        q = _panel(ax, y, x, mean[:, :, k, 1].T, mean[:, :, k, 0].T, np.hypot(sig[:, :, k, 0], sig[:, :, k, 1]).T,
                   "horizontal σ [m/s]", counts[:, :, k].T, 0, vmax, ref=ref)
        ax.set_title(f"height {_metres(-z[k])} m", fontsize=10)
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.set_aspect("equal")
    _title(fig, f"wind map of {names}{span}", "arrows: mean horizontal wind; colour: its σ")
    _legend_below(fig)
    _key(fig, q, ref)
    horizontal = fig

    if g.ndim == 3:
        j = int(np.argmax(counts.sum(axis=(0, 2))))
        speed = np.hypot(mean[:, j, :, 0], mean[:, j, :, 2])
        ref = _nice(float(np.nanmax(speed)) if np.isfinite(speed).any() else 1.0)
        w, h = _panel_size(x, -z, height=3.2)
        fig, ax = plt.subplots(figsize=(max(4.8, w), h), layout="constrained")
        q = _panel(ax, x, -z, mean[:, j, :, 0], -mean[:, j, :, 2], sig[:, j, :, 2], "σ down [m/s]",
                   counts[:, j, :], 0, wmap.prior.prior_sigma, ref=ref)
        ax.set_aspect("equal")  # arrows point the way the wind blows only on equal scales
        ax.set_xlabel("north [m]")
        ax.set_ylabel("height [m]")
        _title(fig, f"wind map of {names}{span}: vertical slice at east {_metres(y[j])} m",
               "arrows: mean wind (north, up); colour: σ of the vertical wind")
    else:
        up = -mean[:, :, 0, 2]
        lim = max(float(np.nanmax(np.abs(up))) if np.isfinite(up).any() else 0.0, 0.1)
        hit = counts[:, :, 0] > 0
        med = float(np.median(sig[:, :, 0, 2][hit])) if hit.any() else float(np.median(sig[:, :, 0, 2]))
        w, h = _panel_size(y, x)
        fig, ax = plt.subplots(figsize=(max(4.8, w), h), layout="constrained")
        q = _panel(ax, y, x, None, None, up.T, "vertical wind, up [m/s]", counts[:, :, 0].T, -lim, lim,
                   cmap="RdBu_r")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.set_aspect("equal")
        _title(fig, f"wind map of {names}{span}: vertical wind at height {_metres(-z[0])} m",
               f"(a one-layer map; median σ over visited cells {med:.2f} m/s)")
    _legend_below(fig)
    _key(fig, q, ref)
    return horizontal, fig
