"""toolbox.compare: one call for a paired comparison; paired_differences against hand-made rows."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import toolbox
from toolbox.controllers import IMFAPC, MFAC, PID
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.studies.compare import PAIRED_COLUMNS, Comparison, paired_differences


def _rows():
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 2.0, 12)
    other = base - 0.3 + 0.1 * rng.standard_normal(12)
    rows = pd.DataFrame({"controller": ["A"] * 12 + ["B"] * 12, "seed": list(range(12)) * 2,
                         "mae": np.r_[base, other], "rmse": np.r_[2 * base, 2 * base],
                         "diverged": [False] * 24})
    return rows, base, other


def test_paired_differences_by_hand():
    rows, base, other = _rows()
    rows.loc[(rows.controller == "B") & (rows.seed == 3), "diverged"] = True  # seed 3 leaves the pairs
    out = paired_differences(rows, "A", ["mae", "rmse"])
    assert list(out.columns) == list(PAIRED_COLUMNS)
    mae = out[out.metric == "mae"].iloc[0]
    keep = np.arange(12) != 3
    d = other[keep] - base[keep]
    assert mae["pairs"] == 11 and mae["excluded"] == 1
    assert mae["difference"] == pytest.approx(d.mean(), rel=1e-12)
    half = stats.t.ppf(0.975, 10) * d.std(ddof=1) / np.sqrt(11)
    assert mae["ci"] == pytest.approx(half, rel=1e-12)
    assert (mae["ci_low"], mae["ci_high"]) == pytest.approx((d.mean() - half, d.mean() + half))
    assert mae["p_t"] == pytest.approx(stats.ttest_rel(other[keep], base[keep]).pvalue, rel=1e-12)
    assert mae["p_wilcoxon"] == pytest.approx(stats.wilcoxon(other[keep], base[keep]).pvalue, rel=1e-12)
    assert mae["relative"] == pytest.approx(d.mean() / base[keep].mean())
    assert mae["p_t"] < 1e-4  # B is better by 0.3 on every seed: the test sees it
    rmse = out[out.metric == "rmse"].iloc[0]  # identical runs: no difference, no test
    assert rmse["difference"] == 0.0 and rmse["ci"] == 0.0 and np.isnan(rmse["p_t"]) and np.isnan(rmse["p_wilcoxon"])


def test_pairs_are_matched_by_seed_not_by_order():
    rows, base, other = _rows()
    shuffled = pd.concat([rows[rows.controller == "A"], rows[rows.controller == "B"].iloc[::-1]])
    a = paired_differences(rows, "A", ["mae"])
    b = paired_differences(shuffled, "A", ["mae"])
    assert a["difference"].iloc[0] == pytest.approx(b["difference"].iloc[0], rel=1e-12)
    assert a["p_t"].iloc[0] == pytest.approx(b["p_t"].iloc[0], rel=1e-12)


def test_paired_differences_errors():
    rows, _, _ = _rows()
    with pytest.raises(ConfigurationError, match="baseline"):
        paired_differences(rows, "C")
    with pytest.raises(ConfigurationError, match="unknown"):
        paired_differences(rows, "A", ["itae"])
    with pytest.raises(ConfigurationError, match="twice"):
        paired_differences(pd.concat([rows, rows.iloc[:1]]), "A", ["mae"])
    with pytest.raises(ParameterError):
        paired_differences(rows, "A", confidence=1.0)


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
