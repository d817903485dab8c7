"""Figures a reader can read: distinct styles for up to 16 controllers, panels by family,
diverging lines off scale instead of flattening the rest, arrivals as a rate."""

import dataclasses
import warnings

import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, LQI, MFAC, NMPC, PID, QDDMFAPC, DeePC
from toolbox.plotting import controller_styles, family_of, new_figure, plot_arrivals, plot_signal_comparison


def test_sixteen_controllers_get_sixteen_different_styles():
    styles = controller_styles(16)
    assert len({(s["color"], s["linestyle"]) for s in styles}) == 16
    assert len({s["color"] for s in styles[:8]}) == 8  # the first eight differ in colour alone


@pytest.fixture(scope="module")
def short_runs():
    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=60)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrls = [IMFAPC.paper(), QDDMFAPC.paper(), MFAC.paper(), MFAC.paper(label="MFAC 2"),
                 MFAC.paper(label="MFAC 3"), IMFAPC.paper(label="IMFAPC 2", lam=1e-3), NMPC.nominal(N=3),
                 PID.paper(), LQI.paper(), DeePC.paper(N=3)]
        return [toolbox.simulate(sc, c, seeds=[0]) for c in ctrls]


def test_each_result_knows_its_family(short_runs):
    assert [family_of(r) for r in short_runs][::3] == ["MFAC family", "MFAC family", "model-based (NMPC)", "DeePC"]
    assert family_of(short_runs[7]) == "classic (PID, LQI)"


def test_many_controllers_are_drawn_one_panel_per_family(short_runs):
    fig = plot_signal_comparison(short_runs, "y", reference=True)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles == ["MFAC family", "model-based (NMPC)", "classic (PID, LQI)", "DeePC"]
    few = plot_signal_comparison(short_runs[:3], "u")
    assert len(few.axes) == 1 and few.axes[0].get_ylabel() == "input u"


def test_a_diverging_line_is_marked_off_scale_and_does_not_set_the_axis(short_runs):
    runs = short_runs[:3]
    blown = runs[0]
    blown.signals["y"] = blown.signals["y"].copy()
    blown.signals["y"][0, -5:] = 1e6
    fig = plot_signal_comparison(runs, "y")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"{blown.controller} (off scale)" in labels
    assert ax.get_ylim()[1] < 1e3


def test_the_arrival_rate_is_a_sliding_mean_of_the_flags():
    h = np.random.default_rng(0).random(300) < 0.6
    t = np.arange(300)
    fig, (ax,) = new_figure(1)
    plot_arrivals(ax, t, h, window=20)
    rate = ax.get_lines()[0].get_ydata()
    expected = [h[max(0, k - 19):k + 1].mean() for k in range(300)]
    np.testing.assert_allclose(rate, expected, rtol=0, atol=1e-12)
    assert ax.get_lines()[1].get_ydata()[0] == pytest.approx(h.mean())


def test_a_run_with_channels_gets_a_panel_per_channel():
    from channel_parts import Integral, mimo_scenario

    controllers = {"k=0.3": toolbox.controllers.Controller(Integral()),
                   "k=0.2": toolbox.controllers.Controller(Integral(k=0.2))}
    cmp = toolbox.compare(mimo_scenario(), controllers, seeds=2)
    fig = cmp.results["k=0.3"].plot()
    assert [ax.get_ylabel() for ax in fig.axes] == ["output y[0]", "output y[1]", "input u[0]", "input u[1]"]
    np.testing.assert_array_equal(fig.axes[1].lines[1].get_ydata(), cmp.results["k=0.3"].y[0, :, 1])
    fig = cmp.plot("u")
    assert [ax.get_ylabel() for ax in fig.axes] == ["input u[0]", "input u[1]"]
    assert [line.get_label() for line in fig.axes[1].lines] == ["k=0.3", "k=0.2"]
