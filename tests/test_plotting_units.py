"""The figures' data, not their pixels (toolbox/plotting.py): which lines each panel holds with
their values, labels and styles, the axis labels, titles and limits, the panels by channel and by
family, the robust y-range, the arrival timeline, and the saved file. Every result is written by
hand (no simulation).
"""

from __future__ import annotations

import warnings

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_hex

import toolbox.registry
from toolbox.plotting import (
    controller_styles,
    family_of,
    legend_outside,
    new_figure,
    plot_arrivals,
    plot_results,
    plot_signal_comparison,
    save_figure,
)
from toolbox.results import Results

matplotlib.use("Agg")

T1 = 6  # steps + 1


def _result(controller="A", y=None, dt=1.0, kind=None, seeds=(4, 9), **signals):
    """Two realizations: y = k (+ 10 in the second), u = -k / 2, y* = 1, h lost at k = 2."""
    k = np.arange(T1, dtype=float)
    y = np.stack([k, k + 10.0]) if y is None else np.asarray(y, dtype=float)
    base = {"y": y, "u": np.stack([-k / 2, -k]), "y_star": np.ones(T1), "y_compensated": y + 0.5,
            "h": np.stack([k != 2, k != 3]), "d": np.zeros((2, T1))}
    meta = {} if kind is None else {"controller": {"law": {"kind": kind}}}
    return Results(controller, list(seeds), base | signals, [8.0, 8.0], [-1, -1], meta, dt=dt)


def _lines(ax):
    return [(line.get_label(), line.get_ydata().tolist()) for line in ax.get_lines()]


def test_styles_repeat_the_eight_colours_dashed_then_dotted():
    styles = controller_styles(17)
    assert styles[0] == {"color": "#1f77b4", "linestyle": "-"} and styles[7] == {"color": "#17becf", "linestyle": "-"}
    assert styles[8] == {"color": "#1f77b4", "linestyle": "--"} and styles[15]["linestyle"] == "--"
    assert styles[16] == {"color": "#1f77b4", "linestyle": ":"}
    assert controller_styles(0) == []


def test_the_family_comes_from_the_module_of_the_laws_kind(monkeypatch):
    """``toolbox.controllers.<family>...``: the family's panel title; a kind in another
    sub-package of the controllers, a user's module, an unknown kind or no configuration: other."""
    fakes = {name: type(name, (), {"__module__": module}) for name, module in [
        ("M", "toolbox.controllers.mfac.compact"), ("N", "toolbox.controllers.nmpc.law"),
        ("D", "toolbox.controllers.deepc.law"), ("C", "toolbox.controllers.classic.pid"),
        ("O", "toolbox.controllers.operating_point"), ("U", "mine.laws"), ("P", "toolbox.plants.mfac"),
        ("F", "toolbox.controllers.mfac"), ("S", "mine.controllers")]}
    monkeypatch.setattr(toolbox.registry, "kinds", lambda slot: fakes if slot == "law" else {})
    families = {kind: family_of(_result(kind=kind)) for kind in [*fakes, "missing"]}
    assert families == {"M": "MFAC family", "N": "model-based (NMPC)", "D": "DeePC", "C": "classic (PID, LQI)",
                        "O": "other", "U": "other", "P": "other", "F": "MFAC family", "S": "other",
                        "missing": "other"}
    res = _result()
    for meta in ({}, {"controller": None}, {"controller": {"law": None}}, {"controller": {}}):
        res.metadata = meta
        assert family_of(res) == "other"


def test_new_figure_stacks_axes_of_a_shared_time_axis():
    fig, axes = new_figure(3, height=2.0)
    assert axes.shape == (3,) and list(fig.get_size_inches()) == [7.5, 6.0]
    assert fig.get_layout_engine().__class__.__name__ == "ConstrainedLayoutEngine"
    assert axes[2].get_shared_x_axes().joined(axes[0], axes[2])
    fig, axes = new_figure()
    assert axes.shape == (1,) and list(fig.get_size_inches()) == [7.5, 3.0]


def test_the_legend_sits_outside_right_without_a_frame():
    fig, (ax,) = new_figure()
    ax.plot([0, 1], label="a")
    legend_outside(ax, title="kw")
    legend = ax.get_legend()
    assert legend._loc == 2 and not legend.get_frame_on()  # 2: "upper left"
    box = legend.get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    assert (box.x0, box.y0) == pytest.approx((1.01, 1.0))
    assert legend.borderaxespad == 0.0 and legend.get_title().get_text() == "kw"  # extra keywords passed on
    assert legend.get_texts()[0].get_fontsize() == matplotlib.font_manager.FontProperties(size="small").get_size()


def test_one_realizations_signals_outputs_on_top_others_below():
    res = _result(dt=0.5)
    fig = plot_results(res, realization=1, signals=("y_star", "y", "u", "h"))
    top, u_ax, h_ax = fig.axes
    assert _lines(top) == [("y*", [1.0] * T1), ("output y", (np.arange(T1) + 10.0).tolist())]
    reference = top.get_lines()[0]
    assert to_hex(reference.get_color()) == "#000000" and reference.get_linestyle() == "--"
    assert reference.get_linewidth() == 1.0 and top.get_lines()[1].get_linewidth() == 1.0
    assert top.get_lines()[1].get_xdata().tolist() == (0.5 * np.arange(T1)).tolist()
    assert [t.get_text() for t in top.get_legend().get_texts()] == ["y*", "output y"]
    assert u_ax.get_lines()[0].get_ydata().tolist() == (-np.arange(T1)).tolist()
    assert u_ax.get_lines()[0].get_linewidth() == 1.0 and u_ax.get_legend() is None
    assert u_ax.get_lines()[0].get_xdata().tolist() == (0.5 * np.arange(T1)).tolist()
    flags = h_ax.get_lines()[0]
    assert flags.get_drawstyle() == "steps-post" and flags.get_linewidth() == 0.8
    assert flags.get_ydata().tolist() == [1, 1, 1, 0, 1, 1]
    assert [ax.get_ylabel() for ax in fig.axes] == ["output y", "input u", "h (1 = arrived)"]
    assert h_ax.get_xlabel() == "time t (plant time unit)" and top.get_xlabel() == ""
    assert top.get_title() == "A, seed 9"
    assert list(fig.get_size_inches()) == [7.5, 3 * 2.2]


def test_the_default_signals_and_the_height_of_a_short_figure():
    fig = plot_results(_result())
    top, bottom = fig.axes
    assert [label for label, _ in _lines(top)] == ["y*", "output y", "y_c (compensated)"]
    assert _lines(top)[2][1] == (np.arange(T1) + 0.5).tolist()
    assert bottom.get_ylabel() == "input u" and bottom.get_xlabel() == "time step t"
    assert top.get_title() == "A, seed 4" and list(fig.get_size_inches()) == [7.5, 2 * 3.0]
    only = plot_results(_result(), signals=("u", "d"))  # no output signal: no output panel
    assert [ax.get_ylabel() for ax in only.axes] == ["input u", "d"]


def test_plot_results_draws_into_the_axes_given():
    fig, axes = new_figure(2)
    assert plot_results(_result(), signals=("y", "u"), axes=axes) is fig
    assert len(axes[0].get_lines()) == 1 and len(axes[1].get_lines()) == 1
    fig, (ax,) = new_figure(1)
    assert plot_results(_result(), signals=("u",), axes=ax) is fig and len(ax.get_lines()) == 1


def test_a_record_of_its_own_is_labelled_by_its_name_and_channels_by_index():
    res = _result(rec=np.arange(2 * T1 * 2, dtype=float).reshape(2, T1, 2))
    fig = plot_results(res, signals=("y", "rec"))
    assert [ax.get_ylabel() for ax in fig.axes] == ["output y", "rec[0]", "rec[1]"]
    assert fig.axes[2].get_lines()[0].get_ydata().tolist() == res.signals["rec"][0, :, 1].tolist()


def test_a_comparison_plots_each_controller_with_its_style_and_the_reference():
    runs = [_result("A", dt=0.5), _result("B", y=np.full((2, T1), 2.0), y_star=np.full(T1, 3.0), dt=0.5)]
    fig = plot_signal_comparison(runs, "error", realization=1, title="errors", reference=True, ylabel="e")
    (ax,) = fig.axes
    # the reference is the first result's
    assert _lines(ax) == [("y*", [1.0] * T1), ("A", (1.0 - np.arange(T1) - 10.0).tolist()), ("B", [1.0] * T1)]
    reference, first, second = ax.get_lines()
    assert to_hex(reference.get_color()) == "#000000" and reference.get_linewidth() == 1.0
    assert reference.get_xdata().tolist() == (0.5 * np.arange(T1)).tolist()
    assert to_hex(first.get_color()) == "#1f77b4" and to_hex(second.get_color()) == "#ff7f0e"
    assert first.get_xdata().tolist() == (0.5 * np.arange(T1)).tolist()
    assert first.get_linewidth() == 0.9 and reference.get_linestyle() == "--"
    assert ax.get_ylabel() == "e" and ax.get_xlabel() == "time t (plant time unit)" and ax.get_title(loc="left") == ""
    assert fig._suptitle.get_text() == "errors" and list(fig.get_size_inches()) == [7.5, 3.2]
    plain = plot_signal_comparison(runs, "u")
    assert plain._suptitle is None and [label for label, _ in _lines(plain.axes[0])] == ["A", "B"]
    assert plain.axes[0].get_ylabel() == "input u"


def test_a_comparison_of_channels_gets_a_panel_per_channel():
    y = np.arange(2 * T1 * 2, dtype=float).reshape(2, T1, 2)
    runs = [_result("A", y=y, y_star=np.ones((T1, 2))), _result("B", y=-y, y_star=np.ones((T1, 2)))]
    fig = plot_signal_comparison(runs, "y", reference=True)
    assert [ax.get_ylabel() for ax in fig.axes] == ["output y[0]", "output y[1]"]
    assert _lines(fig.axes[1])[1] == ("A", y[0, :, 1].tolist())
    assert list(fig.get_size_inches()) == [7.5, 2 * 2.4]


def test_more_than_eight_controllers_get_a_panel_per_family_in_order_of_appearance(monkeypatch):
    fakes = {"M": type("M", (), {"__module__": "toolbox.controllers.mfac.x"}),
             "C": type("C", (), {"__module__": "toolbox.controllers.classic.x"})}
    monkeypatch.setattr(toolbox.registry, "kinds", lambda slot: fakes)
    runs = [_result(f"c{i}", kind="C" if i in (1, 4) else "M") for i in range(9)]
    fig = plot_signal_comparison(runs, "y")
    assert [ax.get_title(loc="left") for ax in fig.axes] == ["MFAC family", "classic (PID, LQI)"]
    assert [label for label, _ in _lines(fig.axes[1])] == ["c1", "c4"]
    styles = controller_styles(9)
    assert to_hex(fig.axes[1].get_lines()[1].get_color()) == styles[4]["color"]  # the style of its place in all nine
    assert len(plot_signal_comparison(runs[:8], "y").axes) == 1  # eight share one panel


def test_a_diverging_line_is_marked_and_the_axis_kept_to_three_times_the_median_peak():
    """Peaks 1, 2, 2 and 1000: the scale is 3 × 2 = 6, the diverging line is marked off scale
    and the y-axis is cut to ±6 (within what matplotlib chose)."""
    runs = [_result(f"c{i}", y=np.full((2, T1), peak)) for i, peak in enumerate((1.0, 2.0, -2.0, 1000.0))]
    (ax,) = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(ax)] == ["c0", "c1", "c2", "c3 (off scale)"]
    assert ax.get_ylim() == (-6.0, 6.0)


@pytest.mark.parametrize("peaks", [(1.0, 2.0, 3.0), (1.0, 1.0, 3.0), (0.0, 0.0, 5.0), (np.nan, np.nan, np.nan),
                                   (np.inf, -np.inf, np.inf)])
def test_without_a_line_past_the_scale_the_axis_is_matplotlibs(peaks):
    """No line beyond 3 × the median peak (one exactly at it: matplotlib's margin stays), a
    median peak of 0, or no finite peak: no cut, no mark."""
    runs = [_result(f"c{i}", y=np.full((2, T1), peak)) for i, peak in enumerate(peaks)]
    (ax,) = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(ax)] == ["c0", "c1", "c2"]
    if np.isfinite(peaks[0]):
        fig, (free,) = new_figure()
        for peak in peaks:
            free.plot(np.arange(T1), np.full(T1, peak))
        assert ax.get_ylim() == free.get_ylim()


def test_a_line_at_exactly_the_scale_is_on_scale():
    """Peaks 1, 2, 2, 6, 100: the scale is 6; the line at 6 is on it, the one at 100 off it."""
    runs = [_result(f"c{i}", y=np.full((2, T1), peak)) for i, peak in enumerate((1.0, 2.0, 2.0, 6.0, 100.0))]
    (ax,) = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(ax)][-2:] == ["c3", "c4 (off scale)"]


def test_small_lines_are_marked_by_their_own_peaks():
    """Peaks 0.1, 0.2, 0.2, 0.7: the scale is 0.6 and only the last line is past it."""
    runs = [_result(f"c{i}", y=np.full((2, T1), peak)) for i, peak in enumerate((0.1, 0.2, -0.2, 0.7))]
    (ax,) = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(ax)] == ["c0", "c1", "c2", "c3 (off scale)"]
    assert ax.get_ylim()[1] == pytest.approx(0.6)


def test_a_line_of_nan_only_counts_as_a_peak_of_zero():
    """Two runs that recorded NaN only, and peaks 1 and 10: the median peak is 0.5, the scale 1.5."""
    runs = [_result(f"c{i}", y=np.full((2, T1), peak)) for i, peak in enumerate((np.nan, np.nan, 1.0, 10.0))]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "All-NaN slice" warning from the peaks of the NaN lines
        (ax,) = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(ax)] == ["c0", "c1", "c2", "c3 (off scale)"]
    assert ax.get_ylim()[1] == pytest.approx(1.5)


def test_a_record_of_its_own_is_the_comparisons_label_and_family_titles_are_medium(monkeypatch):
    runs = [_result("A", rec=np.ones((2, T1))), _result("B", rec=np.zeros((2, T1)))]
    assert plot_signal_comparison(runs, "rec").axes[0].get_ylabel() == "rec"
    fakes = {"M": type("M", (), {"__module__": "toolbox.controllers.mfac.x"})}
    monkeypatch.setattr(toolbox.registry, "kinds", lambda slot: fakes)
    (ax,) = plot_signal_comparison([_result(f"c{i}", kind="M") for i in range(9)], "y").axes
    title = ax._left_title
    assert title.get_text() == "MFAC family"
    assert title.get_fontsize() == matplotlib.font_manager.FontProperties(size="medium").get_size()


def test_the_arrival_timeline_by_value():
    """The sliding rate over the default 50 steps (the first steps average what there is), the
    mean as a dotted line, a tick under the axis per lost packet, the limits and the labels."""
    h = np.ones(60)
    h[[0, 10, 55]] = 0
    t = 2.0 * np.arange(60)
    fig, (ax,) = new_figure()
    plot_arrivals(ax, t, h, label="rate")
    rate, mean = ax.get_lines()
    assert rate.get_label() == "rate (50 steps)" and rate.get_linewidth() == 1.0
    expected = [h[max(0, k - 49):k + 1].mean() for k in range(60)]
    np.testing.assert_allclose(rate.get_ydata(), expected, rtol=0, atol=1e-15)
    assert rate.get_ydata()[0] == 0.0 and rate.get_ydata()[1] == 0.5
    assert rate.get_xdata().tolist() == t.tolist()
    assert mean.get_label() == "mean 0.95" and mean.get_ydata()[0] == pytest.approx(57 / 60)
    assert mean.get_linestyle() == ":" and to_hex(mean.get_color()) == "#000000" and mean.get_linewidth() == 0.8
    (ticks,) = ax.collections
    assert ticks.get_label() == "lost packet"
    assert list(ticks.get_positions()) == [0.0, 20.0, 110.0]
    assert ticks.get_lineoffset() == -0.08 and ticks.get_linelength() == 0.1
    assert list(ticks.get_linewidths()) == [0.5] and to_hex(np.atleast_2d(ticks.get_color())[0]) == to_hex("C3")
    assert ax.get_ylim() == (-0.15, 1.05) and ax.get_ylabel() == "packets arrived"
    assert [x.get_text() for x in ax.get_legend().get_texts()] == ["rate (50 steps)", "mean 0.95", "lost packet"]


def test_the_arrival_rate_with_a_short_window_and_the_default_label():
    h = np.array([1, 0, 1, 1, 0, 1], dtype=bool)
    fig, (ax,) = new_figure()
    plot_arrivals(ax, np.arange(6), h, window=2)
    rate = ax.get_lines()[0]
    assert rate.get_label() == "arrival rate (2 steps)"
    assert rate.get_ydata().tolist() == [1.0, 0.5, 0.5, 1.0, 0.5, 0.5]


def test_save_figure_makes_the_folders_and_writes_at_the_resolution(tmp_path):
    fig, (ax,) = new_figure()
    ax.plot([0, 1])
    path = save_figure(fig, tmp_path / "a" / "b" / "f.png", dpi=10)
    assert path == tmp_path / "a" / "b" / "f.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(path.read_bytes()[16:20], "big"), int.from_bytes(path.read_bytes()[20:24], "big")
    assert (width, height) == (75, 30)
    default = save_figure(fig, str(tmp_path / "g.png"))
    assert int.from_bytes(default.read_bytes()[16:20], "big") == 975  # 7.5 in at 130 dpi


def test_each_channels_panel_has_its_own_robust_scale():
    """Channel 0's peaks 1, 2, 2, 7 mark the last line off scale there; channel 1's lines (all
    at 10) decide nothing about channel 0, and are not marked."""
    runs = [_result(f"c{i}", y=np.stack([np.full((2, T1), p0), np.full((2, T1), 10.0)], axis=-1),
                    y_star=np.ones((T1, 2))) for i, p0 in enumerate((1.0, 2.0, -2.0, 7.0))]
    first, second = plot_signal_comparison(runs, "y").axes
    assert [label for label, _ in _lines(first)] == ["c0", "c1", "c2", "c3 (off scale)"]
    assert first.get_ylim()[1] == 6.0
    assert [label for label, _ in _lines(second)] == ["c0", "c1", "c2", "c3"]
