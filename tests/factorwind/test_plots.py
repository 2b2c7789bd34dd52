"""The wind plot people read: ±2σ visible at any scale and in the legend, no legend over data."""

from __future__ import annotations

import numpy as np

from factorwind.plots import plt, wind_figure


def _case(mean=8.0, sigma=0.05):
    t = np.linspace(0, 60, 601)
    truth_w = np.stack([mean * (t > 10), 0.2 * np.sin(t), 0.1 * np.cos(t)], axis=1)
    est = truth_w + 0.03 * np.random.default_rng(1).standard_normal(truth_w.shape)
    cov = np.tile(np.eye(3) * sigma**2, (len(t), 1, 1))
    power = (t, np.stack([20 + np.sin(t), 25 + np.cos(t)], axis=1), ["1u: front right, upper, ccw", "1l: x"])
    return {"/wind/smoothed": (t, est, cov)}, (t, truth_w), power


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_the_2sigma_band_is_visible_beside_a_large_mean_and_named_in_the_legend():
    series, truth, power = _case(mean=8.0, sigma=0.05)
    fig = wind_figure(series, truth=truth, power=power, title="flight.mcap: wind")
    error_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith("error")]
    assert len(error_axes) == 3
    for ax in error_axes:
        low, high = ax.get_ylim()
        assert 4 * 0.05 / (high - low) > 0.2, "the ±2σ band would be a hairline"
    north = next(ax for ax in fig.axes if ax.get_ylabel().startswith("wind north"))
    assert 4 * 0.05 / np.ptp(north.get_ylim()) < 0.05  # which is why the error panel is there
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "±2σ of /wind/smoothed" in labels and "truth" in labels
    plt.close(fig)


def test_no_legend_sits_over_data():
    series, truth, power = _case()
    fig = wind_figure(series, truth=truth, power=power)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            assert not _overlap(box, ax.get_window_extent(renderer)), ax.get_ylabel()
    plt.close(fig)


def test_without_truth_the_wind_panels_still_carry_bands():
    series, _, _ = _case()
    fig = wind_figure(series)
    assert len(fig.axes) == 3 and all(ax.collections for ax in fig.axes)
    plt.close(fig)
