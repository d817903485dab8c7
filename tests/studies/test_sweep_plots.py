"""Sweep figures: the data drawn is the summary's, in grid order."""

import numpy as np
import pandas as pd
import pytest

from toolbox.errors import ParameterError
from toolbox.studies.sweep_figures import plot_heatmap, plot_metric_sweep


def summary_2d():
    rows = []
    for c, ctrl in enumerate(("A", "B")):
        for i, h in enumerate((0.9, 0.3, 0.6)):  # grid order, not sorted
            for j, s in enumerate(("1/t", "const")):
                rows.append({"scenario": "x", "h": h, "sched": s, "controller": ctrl,
                             "mae_mean": 100 * c + 10 * i + j, "mae_ci": 0.5})
    return pd.DataFrame(rows)


def test_line_plot_draws_means_and_bands_sorted_by_value():
    summary = summary_2d()
    one = summary[summary["sched"] == "1/t"]
    fig = plot_metric_sweep(one, "h", "mae", logy=False)
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["A", "B"]
    np.testing.assert_array_equal(lines[0].get_xdata(), [0.3, 0.6, 0.9])
    np.testing.assert_array_equal(lines[0].get_ydata(), [10, 20, 0])  # means follow their h
    band = ax.collections[0].get_paths()[0].vertices
    assert band[:, 1].min() == pytest.approx(-0.5) and band[:, 1].max() == pytest.approx(20.5)
    assert ax.get_yscale() == "linear"


def test_categorical_axis_keeps_grid_order_and_log_scale_is_automatic():
    summary = summary_2d()
    summary["mae_mean"] = 10.0 ** np.arange(len(summary))  # spans many decades, all positive
    one = summary[summary["h"] == 0.9]
    fig = plot_metric_sweep(one, "sched", "mae", numeric=False)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1/t", "const"]
    assert ax.get_yscale() == "log"


def test_heatmap_cells_hold_the_means_of_their_grid_point():
    fig = plot_heatmap(summary_2d(), ("h", "sched"), "mae")
    images = [ax.images[0] for ax in fig.axes if ax.images]
    assert len(images) == 2
    for c, image in enumerate(images):
        expected = 100 * c + 10 * np.arange(3)[:, None] + np.arange(2)[None, :]
        np.testing.assert_array_equal(image.get_array(), expected)
        assert image.get_clim() == (0, 121)  # one colour scale for every panel


def test_missing_columns_are_named():
    with pytest.raises(ParameterError, match="rmse_mean"):
        plot_metric_sweep(summary_2d(), "h", "rmse")
