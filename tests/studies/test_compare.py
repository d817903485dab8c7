"""toolbox.compare: one call for a paired comparison (its paired differences: tests/studies/test_paired.py)."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC, PID
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.metrics import METRICS
from toolbox.studies.compare import Comparison
from toolbox.studies.paired import PAIRED_COLUMNS


@pytest.fixture(scope="module")
def comparison():
    scenario = toolbox.scenarios.paper()
    scenario = dataclasses.replace(scenario, steps=200)
    controllers = {"IMFAPC": IMFAPC.paper(), "PID_tuned": PID.paper(), "MFAC": MFAC.paper()}
    return toolbox.compare(scenario, controllers, seeds=range(8), baseline="IMFAPC")


def test_compare_runs_everyone_on_the_same_realizations(comparison):
    assert isinstance(comparison, Comparison) and comparison.labels == ["IMFAPC", "PID_tuned", "MFAC"]
    assert len(comparison.rows) == 3 * 8
    h = [r.h for r in comparison.results.values()]
    assert all(np.array_equal(h[0], x) for x in h[1:]) and 0 < h[0].mean() < 1
    assert comparison.results["PID_tuned"].controller == "PID_tuned"  # the key is the label
    # the paired table is the seed-by-seed difference of the rows
    rows = comparison.rows.set_index(["controller", "seed"])
    d = rows.loc["PID_tuned", "mae"] - rows.loc["IMFAPC", "mae"]
    got = comparison.paired.query("controller == 'PID_tuned' and metric == 'mae'").iloc[0]
    assert got["difference"] == pytest.approx(d.mean(), rel=1e-12) and got["pairs"] == 8
    assert set(comparison.paired["controller"]) == {"PID_tuned", "MFAC"}


def test_compare_writes_markdown_latex_csv_and_plots(comparison, tmp_path):
    md = comparison.to_markdown()
    assert "PID_tuned - IMFAPC" in md and "p (paired t)" in md and "| MFAC |" in md
    tex = comparison.to_latex()
    assert r"PID\_tuned" in tex and "PID_tuned" not in tex and r"$\pm$" in tex
    paths = comparison.write(tmp_path, stem="cmp")
    assert {p.name for p in paths.values()} == {"cmp.md", "cmp.tex", "cmp_summary.csv", "cmp_paired.csv",
                                                "cmp_runs.csv"}
    back = pd.read_csv(paths["paired.csv"])
    assert list(back.columns) == list(PAIRED_COLUMNS) and len(back) == 2 * len(comparison.metrics)
    fig = comparison.plot("y")
    assert len(fig.axes[0].lines) == 4  # y* and three controllers
    fig = comparison.plot_differences("mae")
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["PID_tuned", "MFAC"]
    with pytest.raises(ConfigurationError):
        comparison.write(tmp_path, formats=("xlsx",))


def test_compare_checks_its_arguments(short_paper):
    with pytest.raises(ConfigurationError, match="baseline"):
        toolbox.compare(short_paper, {"a": MFAC.paper()}, seeds=1, baseline="b")
    with pytest.raises(ConfigurationError, match="twice"):
        toolbox.compare(short_paper, [MFAC.paper(), MFAC.paper()], seeds=1)
    with pytest.raises(ParameterError):
        toolbox.compare(short_paper, {"a": "MFAC"}, seeds=1)
    with pytest.raises(ConfigurationError, match="metric"):
        toolbox.compare(short_paper, {"a": MFAC.paper()}, seeds=1, metrics=("accuracy",))
    with pytest.raises(ConfigurationError, match="no controllers"):
        toolbox.compare(short_paper, {}, seeds=1)


def test_no_metric_is_refused_listing_the_metrics(short_paper):
    from toolbox.metrics import METRICS

    for empty in ([], ()):
        with pytest.raises(ConfigurationError) as err:
            toolbox.compare(short_paper, {"a": MFAC.paper()}, seeds=1, metrics=empty)
        assert str(err.value) == (f"compare: metrics=[] names no metric; give at least one of {', '.join(METRICS)} "
                                  "(or leave metrics out for all)")


def test_a_controller_against_itself_differs_by_nothing(short_paper):
    cmp = toolbox.compare(short_paper, {"a": MFAC.paper(), "b": MFAC.paper()}, seeds=range(4), keep_results=False)
    assert cmp.baseline == "a" and not cmp.results
    assert np.all(cmp.paired["difference"] == 0.0) and cmp.paired["p_t"].isna().all()
    with pytest.raises(ConfigurationError, match="kept no results"):
        cmp.plot()


def test_toolbox_compare_loads_lazily():
    code = ("import sys, toolbox; assert 'toolbox.studies.compare' not in sys.modules; "
            "f = toolbox.compare; assert 'toolbox.studies.compare' in sys.modules; print(f.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "toolbox.studies.compare"


def test_a_comparison_on_a_plant_with_channels_has_a_table_per_channel_and_one_for_all():
    from channel_parts import Integral, mimo_scenario

    cmp = toolbox.compare(mimo_scenario(), {"a": toolbox.controllers.Controller(Integral()),
                                            "b": toolbox.controllers.Controller(Integral(k=0.2))}, seeds=4)
    assert cmp.channels == ("channel",)
    assert cmp.summary[["controller", "channel"]].values.tolist() == [
        ["a", "0"], ["a", "1"], ["a", "all"], ["b", "0"], ["b", "1"], ["b", "all"]]
    assert set(cmp.paired["channel"]) == {"0", "1", "all"} and (cmp.paired["pairs"] == 4).all()
    each = cmp.rows[(cmp.rows["channel"] == "1")]
    diff = each[each["controller"] == "b"]["mae"].to_numpy() - each[each["controller"] == "a"]["mae"].to_numpy()
    row = cmp.paired[(cmp.paired["channel"] == "1") & (cmp.paired["metric"] == "mae")]
    np.testing.assert_allclose(row["difference"], diff.mean(), rtol=1e-12)
    assert "| a | 1 |" in cmp.to_markdown() and cmp.paired_table().columns[0] == "channel"
def _hand_made(confidence=0.9):
    """A Comparison of two controllers on 5 seeds, its tables written by hand (no closed loop)."""
    summary = pd.DataFrame({"controller": ["A", "B"], "mae_mean": [1.25, 0.75], "mae_ci": [0.125, 0.0625],
                            "runs": [5, 5], "diverged": [0, 1]})
    paired = pd.DataFrame({
        "controller": ["B", "B"], "baseline": ["A", "A"], "metric": ["mae", "rmse"], "pairs": [4, 4],
        "excluded": [1, 1], "baseline_mean": [1.25, 2.0], "difference": [-0.5, np.nan], "ci": [0.125, np.nan],
        "ci_low": [-0.625, np.nan], "ci_high": [-0.375, np.nan], "relative": [-0.4, np.nan],
        "p_t": [3e-5, 0.0412], "p_wilcoxon": [np.nan, 0.125]})
    return Comparison(toolbox.scenarios.paper(), "A", np.arange(5), {}, pd.DataFrame(), summary, paired,
                      ("mae",), confidence)


def test_the_display_tables_by_hand():
    cmp = _hand_made()
    assert cmp.labels == ["A", "B"]
    table = cmp.paired_table()
    assert list(table.columns) == ["controller - baseline", "metric", "difference", "relative", "p (paired t)",
                                   "p (Wilcoxon)", "pairs"]
    assert list(table["controller - baseline"]) == ["B - A", "B - A"]
    assert list(table["difference"]) == ["-0.5 ± 0.12", "n/a"]
    assert list(table["relative"]) == ["-40.0%", "n/a"]
    assert list(table["p (paired t)"]) == ["< 1e-4", "0.041"]
    assert list(table["p (Wilcoxon)"]) == ["n/a", "0.12"]
    assert list(table["pairs"]) == [4, 4]
    assert list(cmp.paired_table(digits=1)["difference"]) == ["-0.5 ± 0.12", "n/a"]
    summary = cmp.summary_table()
    assert list(summary.columns) == ["controller", "mae", "runs", "diverged"]
    assert list(summary["mae"]) == ["1.250 ± 0.125", "0.750 ± 0.062"]


def test_an_interval_without_a_half_width_is_the_signed_mean():
    from toolbox.studies.compare import _interval, _p

    assert _interval(0.123456, math.nan, 3) == "+0.123"
    assert _interval(-2.0, 0.5, 4) == "-2 ± 0.5"
    assert _interval(math.nan, 0.5, 3) == "n/a"
    assert (_p(1e-4), _p(0.99e-4), _p(math.inf)) == ("0.0001", "< 1e-4", "n/a")


@pytest.mark.parametrize("confidence, level", [(0.9, "90%"), (0.95, "95%")])
def test_the_caption_says_the_level_and_the_baseline(confidence, level):
    cmp = _hand_made(confidence)
    caption = (f"5 seeds (the same realizations for every controller); mean ± {level} interval; differences "
               "paired by seed against A")
    assert cmp.caption() == caption
    md = cmp.to_markdown()
    assert md.startswith(caption + "\n\n| controller | mae | runs | diverged |\n")
    assert "\npaired differences against A\n\n| controller - baseline |" in md
    tex = cmp.to_latex()
    assert tex.count(r"\begin{table}") == 2
    assert r"\caption{Paired differences against A}" in tex
    assert rf"\caption{{5 seeds (the same realizations for every controller); mean $\pm$ {level[:-1]}\% interval" in tex


def test_write_makes_each_format_asked_for(tmp_path):
    cmp = _hand_made()
    paths = cmp.write(tmp_path / "out", stem="c", formats=("md",))
    assert list(paths) == ["md"] and (tmp_path / "out" / "c.md").read_text(encoding="utf-8") == cmp.to_markdown()
    paths = cmp.write(tmp_path / "out", stem="c", formats=("tex", "csv"))
    assert sorted(paths) == ["paired.csv", "runs.csv", "summary.csv", "tex"]
    assert paths["tex"].read_text(encoding="utf-8") == cmp.to_latex()
    assert list(pd.read_csv(paths["summary.csv"])["mae_mean"]) == [1.25, 0.75]
    assert list(pd.read_csv(paths["paired.csv"])["metric"]) == ["mae", "rmse"]
    with pytest.raises(ConfigurationError, match=r"^unknown table format 'xlsx'; allowed: md, tex, csv$"):
        cmp.write(tmp_path, formats=("xlsx",))


def test_a_comparison_without_results_says_so():
    cmp = _hand_made()
    with pytest.raises(ConfigurationError, match=r"^this comparison kept no results \(keep_results=False\): "
                                                 "nothing to plot$"):
        cmp.plot()
    with pytest.raises(ConfigurationError, match=r"^no paired differences of metric 'itae'; metrics: mae$"):
        cmp.plot_differences("itae")
    fig = cmp.plot_differences("mae")
    assert fig.axes[0].get_xlabel() == "mae: controller - A (mean, 90% interval)"


def test_compare_refuses_with_the_whole_message(short_paper):
    cases = [
        (lambda: toolbox.compare("paper", {"a": MFAC.paper()}, seeds=1), ParameterError,
         "invalid scenario='str': expected a toolbox Scenario"),
        (lambda: toolbox.compare(short_paper, {"a": "MFAC"}, seeds=1), ParameterError,
         "invalid controllers['a']='str': expected a toolbox Controller"),
        (lambda: toolbox.compare(short_paper, {"": MFAC.paper()}, seeds=1), ConfigurationError,
         "compare: labels must be non-empty strings, got ''"),
        (lambda: toolbox.compare(short_paper, [MFAC.paper(), MFAC.paper()], seeds=1), ConfigurationError,
         "compare: the label 'MFAC' is given twice"),
        (lambda: toolbox.compare(short_paper, {"a": MFAC.paper(), "b": PID.paper()}, seeds=1, baseline="c"),
         ConfigurationError, "compare: baseline 'c' is not one of a, b"),
        (lambda: toolbox.compare(short_paper, {"a": MFAC.paper()}, seeds=1, metrics=("accuracy", "mae")),
         ConfigurationError, "compare: unknown metric(s) ['accuracy']; allowed: " + ", ".join(METRICS)),
    ]
    for make, error, message in cases:
        with pytest.raises(error, match="^" + re.escape(message) + "$"):
            make()


def test_compare_labels_the_controllers_and_keeps_the_level(short_paper):
    """Each controller's rows carry its key (a controller whose own label differs gets the key);
    the tables hold the metrics asked for at the confidence asked for."""
    cmp = toolbox.compare(dataclasses.replace(short_paper, steps=30), [MFAC.paper(label="first"), PID.paper()],
                          seeds=range(3), metrics=["rmse"], confidence=0.8)
    assert cmp.labels == ["first", "PID"] and cmp.baseline == "first" and cmp.metrics == ("rmse",)
    assert cmp.confidence == 0.8 and list(cmp.results) == ["first", "PID"]
    assert [c for c in cmp.summary.columns if c.endswith("_mean")] == ["rmse_mean"]
    assert list(cmp.paired["metric"]) == ["rmse"]
    assert list(cmp.rows.index) == list(range(6))  # one row per controller and seed, numbered through
    d = cmp.rows.set_index(["controller", "seed"])["rmse"]
    diff = (d.loc["PID"] - d.loc["first"]).to_numpy()
    from scipy import stats

    t = stats.t.ppf(0.9, 2)
    assert cmp.paired["ci"].iloc[0] == pytest.approx(t * diff.std(ddof=1) / np.sqrt(3), rel=1e-12)
    pid = d.loc["PID"].to_numpy()
    assert cmp.summary["rmse_ci"].iloc[1] == pytest.approx(t * pid.std(ddof=1) / np.sqrt(3), rel=1e-12)
    keyed = toolbox.compare(dataclasses.replace(short_paper, steps=30), {"x": MFAC.paper(label="other")}, seeds=1)
    assert keyed.results["x"].controller == "x"


def test_compare_shows_its_progress_in_steps(short_paper, capsys):
    toolbox.compare(dataclasses.replace(short_paper, steps=20), {"a": MFAC.paper()}, seeds=1, progress="lines")
    err = capsys.readouterr().err
    assert err.splitlines()[-1].startswith("compare: 100 % (20/20 steps, ")


def test_the_summary_without_intervals_uses_the_digits_asked_for():
    cmp = _hand_made()
    cmp.summary["mae_ci"] = np.nan
    assert list(cmp.summary_table(digits=2)["mae"]) == ["1.2", "0.75"]


def test_write_makes_the_folders_it_needs(tmp_path):
    paths = _hand_made().write(tmp_path / "a" / "b", formats=("md",))
    assert paths["md"].parent == tmp_path / "a" / "b" and paths["md"].is_file()


def test_the_differences_figure_draws_each_interval_and_the_zero_line():
    fig = _hand_made().plot_differences("mae")
    ax = fig.axes[0]
    bars = ax.containers[0]
    assert bars.has_xerr and not bars.has_yerr
    assert [cap.get_markersize() for cap in bars[1]] == [6.0, 6.0]  # capsize 3
    zero = [line for line in ax.lines if list(line.get_xdata()) == [0.0, 0.0]]
    assert len(zero) == 1 and zero[0].get_linestyle() == "--"


def test_the_display_defaults():
    """Four significant digits in the summary and three in the differences where no row has an
    interval; the summary shows the comparison's metrics only; files named ``comparison.*``."""
    cmp = _hand_made()
    cmp.summary["mae_mean"] = [1.23456, 0.5]
    cmp.summary["mae_ci"] = np.nan
    cmp.summary["rmse_mean"], cmp.summary["rmse_ci"] = [2.0, 1.0], [0.1, 0.1]  # not among cmp.metrics
    table = cmp.summary_table()
    assert list(table.columns) == ["controller", "mae", "runs", "diverged"]
    assert list(table["mae"]) == ["1.235", "0.5"]
    cmp.paired["difference"], cmp.paired["ci"] = [-0.123456, np.nan], np.nan
    assert list(cmp.paired_table()["difference"]) == ["-0.123", "n/a"]


def test_write_by_default_writes_every_format_under_the_stem_comparison(tmp_path):
    paths = _hand_made().write(tmp_path)
    assert sorted(p.name for p in paths.values()) == ["comparison.md", "comparison.tex", "comparison_paired.csv",
                                                      "comparison_runs.csv", "comparison_summary.csv"]
    assert list(pd.read_csv(paths["summary.csv"]).columns) == ["controller", "mae_mean", "mae_ci", "runs",
                                                               "diverged"]  # no index column


def test_the_differences_figure_by_default_and_its_size():
    cmp = _hand_made()
    cmp.metrics = ("mae", "rmse")
    with pytest.raises(ConfigurationError, match=r"^no paired differences of metric 'itae'; metrics: mae, rmse$"):
        cmp.plot_differences("itae")
    fig = cmp.plot_differences()  # mae, one row
    assert fig.get_size_inches()[1] == pytest.approx(0.45 * 1 + 1.2)
    two = _hand_made()
    two.paired = pd.concat([two.paired.iloc[:1], two.paired.iloc[:1].assign(controller="C")], ignore_index=True)
    assert two.plot_differences().get_size_inches()[1] == pytest.approx(0.45 * 2 + 1.2)  # 0.45 in per row
    ax = fig.axes[0]
    bars = ax.containers[0]
    assert bars[0].get_marker() == "o" and bars[0].get_linestyle() == "None"
    assert list(bars[2][0].get_linewidths()) == [1.0]
    zero = next(line for line in ax.lines if list(line.get_xdata()) == [0.0, 0.0])
    assert zero.get_color() == "k" and zero.get_linewidth() == 0.8


def test_plot_draws_the_signal_of_the_realization_asked_for(comparison):
    fig = comparison.plot(title="T")
    assert fig.get_suptitle() == "T"
    res = comparison.results["IMFAPC"]
    drawn = [line.get_ydata() for line in fig.axes[0].lines]
    assert any(np.array_equal(d, res.y[0], equal_nan=True) for d in drawn)  # y of realization 0 by default
    second = comparison.plot("u", realization=2)
    assert any(np.array_equal(line.get_ydata(), res.u[2], equal_nan=True) for line in second.axes[0].lines)


def test_compare_is_quiet_by_default_and_names_what_is_not_a_controller(short_paper, capsys):
    cmp = toolbox.compare(dataclasses.replace(short_paper, steps=10), {"a": MFAC.paper()}, seeds=[3, 5])
    assert capsys.readouterr().err == ""
    assert cmp.scenario == dataclasses.replace(short_paper, steps=10) and list(cmp.seeds) == [3, 5]
    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid controllers[None]='str': expected a toolbox Controller") + "$"):
        toolbox.compare(short_paper, [MFAC.paper(), "x"], seeds=1)
    with pytest.raises(ConfigurationError, match="^compare: no controllers$"):
        toolbox.compare(short_paper, [], seeds=1)
