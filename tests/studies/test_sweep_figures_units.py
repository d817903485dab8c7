"""The sweep figures (toolbox/studies/sweep_figures.py), read back from matplotlib's objects.

Each test builds a small summary by hand and checks what the figure shows: the layout, the
lines' and bands' data and styles, the legend, the heat map's panels, ticks, cells and colour
bar. Nothing is rendered to pixels; where a size is checked it is matplotlib's own
resolution of the font size asked for.
"""

import numpy as np
import pandas as pd
from matplotlib.font_manager import FontProperties
from matplotlib.layout_engine import ConstrainedLayoutEngine

from toolbox.studies.sweep_figures import plot_heatmap, plot_metric_sweep


def _points(size):
    """Points of the named font size ``size`` ("small", "medium") at matplotlib's default font size."""
    return FontProperties(size=size).get_size_in_points()


def _line_summary(xs, means, cis=None, by="A", key="h"):
    return pd.DataFrame({"scenario": "x", key: xs, "controller": by, "mae_mean": means,
                         "mae_ci": 0.5 if cis is None else cis})


def _grid_summary(names=("A", "B"), rows=(1, 2), cols=("p", "q"), start=0.0):
    out, k = [], start
    for name in names:
        for a in rows:
            for b in cols:
                out.append({"scenario": "x", "a": a, "b": b, "controller": name, "mae_mean": k})
                k += 1.0
    return pd.DataFrame(out)


def _panels(fig):
    return [ax for ax in fig.axes if ax.images]


# -- the line plot --------------------------------------------------------------------------------------------------

def test_a_sweep_line_figure_uses_the_constrained_layout():
    """The layout engine is matplotlib's constrained layout (labels and legend kept inside)."""
    fig = plot_metric_sweep(_line_summary([0.3, 0.6], [1.0, 2.0]), "h", "mae")
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)


def test_a_band_has_no_edge_and_the_legend_small_type():
    """The interval band is drawn without an edge line (line width 0); the legend's entries are
    in the "small" font size."""
    ax = plot_metric_sweep(_line_summary([0.3, 0.6], [1.0, 2.0]), "h", "mae").axes[0]
    np.testing.assert_array_equal(ax.collections[0].get_linewidths(), [0.0])
    texts = ax.get_legend().get_texts()
    assert [t.get_text() for t in texts] == ["A"] and texts[0].get_fontsize() == _points("small")


def test_tied_values_keep_their_row_order_on_a_long_sweep():
    """Twenty points at two values, alternating: the sort by value is stable, so the means at each
    value keep their rows' order (numpy's default sort reorders ties on arrays this long)."""
    xs = [1.0, 0.0] * 10
    means = np.arange(20.0)
    ax = plot_metric_sweep(_line_summary(xs, means, cis=np.zeros(20)), "h", "mae", logy=False).axes[0]
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), [0.0] * 10 + [1.0] * 10)
    np.testing.assert_array_equal(line.get_ydata(), [*range(1, 20, 2), *range(0, 20, 2)])


# -- the heat map ---------------------------------------------------------------------------------------------------

def test_a_heat_map_uses_the_constrained_layout_and_fills_its_cells():
    """Constrained layout; every image fills its axes (``aspect="auto"``), rows from the bottom."""
    fig = plot_heatmap(_grid_summary(), ("a", "b"), "mae")
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
    for ax in _panels(fig):
        assert ax.get_aspect() == "auto" and ax.images[0].origin == "lower"


def test_heat_map_panels_share_their_rows():
    """The panels share one vertical axis (the rows are the same grid values in every panel)."""
    a, b = _panels(plot_heatmap(_grid_summary(), ("a", "b"), "mae"))
    assert a.get_shared_y_axes().joined(a, b)
    assert not a.get_shared_x_axes().joined(a, b)


def test_a_heat_map_of_one_controller_has_one_panel():
    """A single group still gives one panel, its colour bar and its labels."""
    fig = plot_heatmap(_grid_summary(names=("A",)), ("a", "b"), "mae")
    (panel,) = _panels(fig)
    assert panel.get_title() == "A" and panel.get_ylabel() == "a" and panel.get_xlabel() == "b"
    np.testing.assert_array_equal(panel.images[0].get_array(), [[0.0, 1.0], [2.0, 3.0]])
    assert [ax.get_ylabel() for ax in fig.axes if not ax.images] == ["mae (mean)"]


def test_heat_map_ticks_and_titles_in_their_sizes_and_alignment():
    """Column labels turned 30° and right-aligned, column and row labels small, panel titles in
    the "medium" size."""
    for ax in _panels(plot_heatmap(_grid_summary(), ("a", "b"), "mae")):
        xt, yt = ax.get_xticklabels(), ax.get_yticklabels()
        assert all(t.get_horizontalalignment() == "right" and t.get_rotation() == 30 for t in xt)
        assert all(t.get_fontsize() == _points("small") for t in [*xt, *yt])
        assert ax.title.get_fontsize() == _points("medium")


def test_the_colour_bar_belongs_to_every_panel():
    """One colour bar, made from the panels together (it takes its room from all of them, not from
    the last one), on the shared colour scale."""
    fig = plot_heatmap(_grid_summary(), ("a", "b"), "mae")
    panels = _panels(fig)
    (bar,) = [ax for ax in fig.axes if not ax.images]
    assert set(bar._colorbar_info["parents"]) == set(panels)
    assert bar.get_ylabel() == "mae (mean)"
    assert panels[0].images[0].get_clim() == (0.0, 7.0)
    np.testing.assert_array_equal(bar.get_ylim(), [0.0, 7.0])



def test_the_heat_map_is_viridis_whatever_the_user_s_default_colour_map():
    """The cell text colours are chosen for viridis (dark text on its bright end), so the map is
    viridis even where matplotlib's default colour map is another."""
    import matplotlib

    with matplotlib.rc_context({"image.cmap": "gray"}):
        fig = plot_heatmap(_grid_summary(), ("a", "b"), "mae")
    assert {ax.images[0].get_cmap().name for ax in _panels(fig)} == {"viridis"}


def test_a_flat_heat_map_draws_its_light_labels_without_a_warning():
    """Every mean equal (no range): no cell is "bright" and no 0/0 is computed for it (no
    RuntimeWarning, so a run with warnings as errors draws it too)."""
    import warnings

    summary = _grid_summary()
    summary["mae_mean"] = 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = plot_heatmap(summary, ("a", "b"), "mae")
    assert [t.get_color() for ax in _panels(fig) for t in ax.texts] == ["w"] * 8
