"""toolbox.compare: one call for a paired comparison (its paired differences: tests/studies/test_paired.py)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC, PID
from toolbox.errors import ConfigurationError, ParameterError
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
