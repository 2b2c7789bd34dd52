"""Map figures people can read: full title, round heights, an arrow scale key, visible visited cells."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.quiver import Quiver, QuiverKey

from factorwind.mapping import MapConfig, build_map
from factorwind.mapping.figures import _metres, map_figures, write_plots
from factorwind.mapping.synthetic import survey_samples
from factorwind.plots import plt


@pytest.fixture(scope="module")
def samples():
    return survey_samples(seed=3, duration=60.0, turbulence=False)


def _inside(fig, artist) -> bool:
    fig.canvas.draw()
    box, page = artist.get_window_extent(), fig.bbox
    return box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1 and box.y0 >= page.y0 - 1 and box.y1 <= page.y1 + 1


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(plt.Text) if t.get_text()]


def _check(fig, visited: int):
    assert fig._suptitle is not None and _inside(fig, fig._suptitle), "the title is cut off"
    assert "wind map of" in fig._suptitle.get_text()
    arrows = any(isinstance(c, Quiver) for ax in fig.axes for c in ax.collections)
    key = any(isinstance(a, QuiverKey) for ax in fig.axes for a in ax.get_children())
    assert key == arrows, "arrows without a scale key"
    rings = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert sum(len(ln.get_xdata()) for ln in rings) == visited
    assert all(ln.get_markeredgecolor() == "red" and ln.get_markersize() >= 4 for ln in rings)
    assert any("cell holding estimates" in t for t in _texts(fig))


def test_a_one_layer_map_has_both_figures_readable(samples, tmp_path):
    wmap = build_map(samples, MapConfig(resolution=2.5))
    assert wmap.grid.ndim == 2
    horizontal, vertical = map_figures(wmap)
    visited = int((wmap.samples[0] > 0).sum())
    _check(horizontal, visited)
    _check(vertical, visited)
    assert any(isinstance(c, Quiver) for ax in horizontal.axes for c in ax.collections)
    heights = [t for t in _texts(horizontal) if t.startswith("height")]
    assert heights and all(re.fullmatch(r"height -?\d+(\.\d{1,2})? m", t) for t in heights), heights
    assert any("m/s" in t for t in _texts(horizontal))  # the key's label
    plt.close("all")
    paths = write_plots(str(tmp_path / "m"), wmap)
    assert [p.rsplit("/", 1)[1] for p in paths] == ["m_horizontal.png", "m_vertical.png"]
    assert all((tmp_path / p.rsplit("/", 1)[1]).stat().st_size > 10_000 for p in paths)


def test_a_3d_map_has_a_vertical_slice(samples):
    p = samples.position
    bounds = (p[:, 0].min() - 5, p[:, 0].max() + 5, p[:, 1].min() - 5, p[:, 1].max() + 5,
              p[:, 2].min() - 6, p[:, 2].max() + 6)
    wmap = build_map(samples, MapConfig(resolution=5.0, vertical_resolution=3.0, bounds=bounds))
    assert wmap.grid.ndim == 3
    horizontal, vertical = map_figures(wmap)
    assert "vertical slice at east" in vertical._suptitle.get_text()
    assert _inside(vertical, vertical._suptitle) and _inside(horizontal, horizontal._suptitle)
    assert any(isinstance(a, QuiverKey) for ax in vertical.axes for a in ax.get_children())
    assert all(re.fullmatch(r"height -?\d+(\.\d{1,2})? m", t) for t in _texts(horizontal) if t.startswith("height"))
    plt.close("all")


@pytest.mark.parametrize(("value", "text"), [(9.99999, "10"), (-0.0, "0"), (2.5, "2.5"), (-12.004, "-12")])
def test_heights_read_as_people_write_them(value, text):
    assert _metres(value) == text


def test_arrow_key_speed_is_round():
    from factorwind.mapping.figures import _nice

    for v in (0.03, 0.3, 1.4, 3.0, 7.0, 42.0):
        k = _nice(v)
        assert 0.7 * v <= k < 2.5 * v and re.fullmatch(r"[125]0*(\.0)?|0\.0*[125]", f"{k:g}"), (v, k)
    assert _nice(np.nan) == 1.0
