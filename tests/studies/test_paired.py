import numpy as np
import pandas as pd
import pytest
from scipy import stats

from toolbox.errors import ParameterError
from toolbox.studies.paired import PAIRED_COLUMNS, paired_differences, paired_table


def _runs():
    rng = np.random.default_rng(0)
    rows = []
    for scenario, shift in (("a", 1.0), ("b", -0.5)):
        base = rng.normal(5.0, 2.0, 30)  # a large spread across seeds, shared by both controllers
        for seed in range(30):
            rows.append(dict(scenario=scenario, controller="base", seed=seed, mae=base[seed], diverged=False))
            rows.append(dict(scenario=scenario, controller="other", seed=seed, mae=base[seed] + shift + 0.01 * seed,
                             diverged=seed == 3))
    return pd.DataFrame(rows)


def test_differences_are_paired_by_seed_and_leave_out_diverged_pairs():
    out = paired_differences(_runs(), "base", ["mae"])
    assert list(out["scenario"]) == ["a", "b"] and list(out["controller"]) == ["other", "other"]
    seeds = np.array([s for s in range(30) if s != 3])
    np.testing.assert_allclose(out["mae_diff"], [1.0 + 0.01 * seeds.mean(), -0.5 + 0.01 * seeds.mean()])
    assert list(out["pairs"]) == [29, 29] and list(out["excluded"]) == [1, 1]
    # pairing removes the spread across seeds: the interval is that of 0.01 * seed, not of the N(5, 2) draws
    assert np.all(out["mae_ci"] < 0.05)
    assert np.all(out["mae_t_p"] < 1e-10) and np.all(out["mae_wilcoxon_p"] < 1e-5)


def test_identical_controllers_differ_by_exactly_zero():
    runs = _runs()
    twin = runs[runs.controller == "base"].assign(controller="twin")
    out = paired_differences(pd.concat([runs, twin]), "base", ["mae"])
    twins = out[out.controller == "twin"]
    assert len(twins) == 2
    assert (twins.mae_diff == 0.0).all() and (twins.mae_ci == 0.0).all()
    assert twins.mae_wilcoxon_p.isna().all() and twins.mae_t_p.isna().all()
    table = paired_table(out, ["mae"])
    # A difference with no spread is shown as the number it is, never "0 ± 0".
    assert (table.loc[out.controller == "twin", "Δmae"] == "0.000").all()


def test_bad_arguments_name_the_problem():
    with pytest.raises(ParameterError, match="baseline"):
        paired_differences(_runs(), "nobody", ["mae"])
    with pytest.raises(ParameterError, match="rmse"):
        paired_differences(_runs(), "base", ["rmse"])


def _two_controllers():
    rng = np.random.default_rng(0)
    base = rng.uniform(1.0, 2.0, 12)
    other = base - 0.3 + 0.1 * rng.standard_normal(12)
    rows = pd.DataFrame({"controller": ["A"] * 12 + ["B"] * 12, "seed": list(range(12)) * 2,
                         "mae": np.r_[base, other], "rmse": np.r_[2 * base, 2 * base],
                         "diverged": [False] * 24})
    return rows, base, other


def test_long_layout_by_hand():
    rows, base, other = _two_controllers()
    rows.loc[(rows.controller == "B") & (rows.seed == 3), "diverged"] = True  # seed 3 leaves the pairs
    out = paired_differences(rows, "A", ["mae", "rmse"], by=(), layout="long")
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
    rows, base, other = _two_controllers()
    shuffled = pd.concat([rows[rows.controller == "A"], rows[rows.controller == "B"].iloc[::-1]])
    a = paired_differences(rows, "A", ["mae"], by=(), layout="long")
    b = paired_differences(shuffled, "A", ["mae"], by=(), layout="long")
    assert a["difference"].iloc[0] == pytest.approx(b["difference"].iloc[0], rel=1e-12)
    assert a["p_t"].iloc[0] == pytest.approx(b["p_t"].iloc[0], rel=1e-12)


def test_more_bad_arguments_name_the_problem():
    rows, _, _ = _two_controllers()
    with pytest.raises(ParameterError, match="twice"):
        paired_differences(pd.concat([rows, rows.iloc[:1]]), "A", ["mae"], by=())
    with pytest.raises(ParameterError, match="confidence"):
        paired_differences(rows, "A", ["mae"], by=(), confidence=1.0)
    with pytest.raises(ParameterError, match="controllers"):
        paired_differences(rows, "A", ["mae"], by=(), controllers=["C"])
    with pytest.raises(ParameterError, match="layout"):
        paired_differences(rows, "A", ["mae"], by=(), layout="tall")


def test_wide_and_long_layouts_hold_the_same_numbers():
    runs = _runs()
    wide = paired_differences(runs, "base", ["mae"]).set_index("scenario")
    long = paired_differences(runs, "base", ["mae"], layout="long").set_index("scenario")
    for column, name in (("difference", "mae_diff"), ("ci", "mae_ci"), ("p_t", "mae_t_p"),
                         ("p_wilcoxon", "mae_wilcoxon_p"), ("pairs", "pairs"), ("excluded", "excluded")):
        np.testing.assert_array_equal(long[column], wide[name])
    assert list(long.columns) == ["controller", *list(PAIRED_COLUMNS)[1:]] and (long.metric == "mae").all()


def test_a_missing_diverged_column_means_no_run_diverged():
    rows, _, _ = _two_controllers()
    out = paired_differences(rows.drop(columns="diverged"), "A", ["mae"], by=(), layout="long")
    assert out["pairs"].iloc[0] == 12 and out["excluded"].iloc[0] == 0


def test_paired_table_by_hand():
    """The display frame: ``diff ± ci`` with a sign (three significant digits where no row has an
    interval), the two p-values (one significant digit, "n/a" where undefined) only for the
    metrics in ``tests``, and the pair counts."""
    paired = pd.DataFrame({
        "scenario": ["a", "a"], "controller": ["B", "C"],
        "mae_diff": [0.123456, -0.5], "mae_ci": [0.0, np.nan],
        "mae_t_p": [0.0234, np.nan], "mae_wilcoxon_p": [3e-7, np.nan],
        "rmse_diff": [0.25, -1.0], "rmse_ci": [0.05, 0.1],
        "rmse_t_p": [0.5, 0.5], "rmse_wilcoxon_p": [0.5, 0.5],
        "pairs": [29, 30], "excluded": [1, 0],
    })
    table = paired_table(paired, ["mae", "rmse"], tests=["mae"])
    assert list(table.columns) == ["scenario", "controller", "Δmae", "mae t p", "mae Wilcoxon p", "Δrmse", "pairs",
                                   "excluded"]
    assert list(table["Δmae"]) == ["+0.123", "-0.5"]
    assert list(table["Δrmse"]) == ["+0.250 ± 0.050", "-1.000 ± 0.100"]
    assert list(table["mae t p"]) == ["0.02", "n/a"]
    assert list(table["mae Wilcoxon p"]) == ["3e-07", "n/a"]
    assert list(table["pairs"]) == [29, 30] and list(table["excluded"]) == [1, 0]


def _pairs(base, other, diverged=None):
    n = len(base)
    return pd.DataFrame({"controller": ["A"] * n + ["B"] * n, "seed": list(range(n)) * 2,
                         "mae": np.r_[base, other],
                         "diverged": [False] * n + (list(diverged) if diverged is not None else [False] * n)})


@pytest.mark.parametrize("confidence", [0.9, 0.99])
def test_the_interval_is_at_the_confidence_level_asked_for(confidence):
    rows, base, other = _two_controllers()
    out = paired_differences(rows, "A", ["mae"], by=(), confidence=confidence, layout="long").iloc[0]
    d = other - base
    half = stats.t.ppf(0.5 + confidence / 2, 11) * d.std(ddof=1) / np.sqrt(12)
    assert out["ci"] == pytest.approx(half, rel=1e-12)


def test_a_baseline_that_diverged_on_every_seed_leaves_no_pairs_and_no_warning():
    """Every number of a comparison without pairs is NaN (not a mean of nothing, with numpy's warning)."""
    import warnings

    rows = _pairs([1.0, 2.0, 3.0], [1.5, 2.5, 3.0])
    rows.loc[rows.controller == "A", "diverged"] = True
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = paired_differences(rows, "A", ["mae"], by=(), layout="long").iloc[0]
    assert out["pairs"] == 0 and out["excluded"] == 3
    for key in ("baseline_mean", "difference", "ci", "relative", "p_t", "p_wilcoxon"):
        assert isinstance(out[key], float) and np.isnan(out[key]), key


def test_tests_need_two_pairs():
    """One pair: a difference, no test (p = NaN, a float); two pairs: both tests, as scipy computes them."""
    one = paired_differences(_pairs([1.0], [1.5]), "A", ["mae"], by=(), layout="long").iloc[0]
    assert one["pairs"] == 1 and one["difference"] == 0.5
    assert isinstance(one["p_t"], float) and np.isnan(one["p_t"])
    assert isinstance(one["p_wilcoxon"], float) and np.isnan(one["p_wilcoxon"])
    two = paired_differences(_pairs([1.0, 2.0], [1.5, 3.0]), "A", ["mae"], by=(), layout="long").iloc[0]
    assert two["p_t"] == pytest.approx(stats.ttest_rel([1.5, 3.0], [1.0, 2.0]).pvalue, rel=1e-12)
    assert two["p_wilcoxon"] == pytest.approx(stats.wilcoxon([1.5, 3.0], [1.0, 2.0]).pvalue, rel=1e-12)


def test_no_t_test_when_every_difference_is_the_same():
    """A constant nonzero difference has no spread to test against (scipy would say p = 0 with a
    precision-loss warning): p_t is NaN; the signed-rank test still has its p-value."""
    out = paired_differences(_pairs([1.0, 2.0, 3.0, 4.0], [1.5, 2.5, 3.5, 4.5]), "A", ["mae"], by=(),
                             layout="long").iloc[0]
    assert out["difference"] == 0.5 and out["ci"] == 0.0
    assert np.isnan(out["p_t"])
    assert out["p_wilcoxon"] == pytest.approx(stats.wilcoxon([1.5, 2.5, 3.5, 4.5], [1.0, 2.0, 3.0, 4.0]).pvalue)


def test_the_signed_rank_test_ranks_the_differences():
    """Differences of both signs: the Wilcoxon p-value is that of (controller - baseline), which a test
    on either controller's values alone (all positive here) would not give."""
    base = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    other = [1.5, 1.2, 3.7, 3.9, 6.3, 6.2]  # differences 0.5, -0.8, 0.7, -0.1, 1.3, 0.2
    out = paired_differences(_pairs(base, other), "A", ["mae"], by=(), layout="long").iloc[0]
    assert out["p_wilcoxon"] == pytest.approx(stats.wilcoxon(other, base).pvalue, rel=1e-12)
    assert out["p_wilcoxon"] != pytest.approx(stats.wilcoxon(other).pvalue)


def test_relative_difference_against_a_baseline_mean_of_zero_and_of_one():
    zero = paired_differences(_pairs([-1.0, 1.0], [0.0, 2.0]), "A", ["mae"], by=(), layout="long").iloc[0]
    assert zero["baseline_mean"] == 0.0 and zero["difference"] == 1.0 and np.isnan(zero["relative"])
    one = paired_differences(_pairs([0.5, 1.5], [1.0, 2.5]), "A", ["mae"], by=(), layout="long").iloc[0]
    assert one["baseline_mean"] == 1.0 and one["relative"] == one["difference"] == 0.75


@pytest.mark.parametrize("kw, message", [
    ({"confidence": 0.0}, "invalid confidence=0.0: expected in (0, 1)"),
    ({"confidence": -0.5}, "invalid confidence=-0.5: expected in (0, 1)"),
    ({"confidence": 1.0}, "invalid confidence=1.0: expected in (0, 1)"),
    ({"layout": "tall"}, "invalid layout='tall': expected 'wide' or 'long'"),
])
def test_bad_arguments_get_their_whole_message(kw, message):
    import re

    rows, _, _ = _two_controllers()
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        paired_differences(rows, "A", ["mae"], by=(), **kw)


def test_a_seed_twice_is_named_with_its_controller():
    import re

    rows, _, _ = _two_controllers()
    message = "invalid runs=\"controller 'A'\": expected one run per seed and group (a seed is there twice)"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        paired_differences(pd.concat([rows, rows.iloc[:1]]), "A", ["mae"], by=())


def _groups():
    """Scenario "z" before "a", controllers in the order base, zeta, alpha (neither sorted);
    in scenario "a" the controller "zeta" has no runs, in "q" the baseline has none."""
    rows = []
    for scenario, labels in (("z", ("base", "zeta", "alpha")), ("a", ("base", "alpha")), ("q", ("zeta",))):
        for j, label in enumerate(labels):
            for seed in range(4):
                rows.append(dict(scenario=scenario, controller=label, seed=seed, mae=1.0 + j + 0.1 * seed ** 2,
                                 diverged=False))
    return pd.DataFrame(rows)


def test_groups_and_controllers_keep_their_order_and_missing_ones_are_left_out():
    out = paired_differences(_groups(), "base", ["mae"])
    assert list(zip(out.scenario, out.controller)) == [("z", "zeta"), ("z", "alpha"), ("a", "alpha")]
    assert (out.baseline == "base").all()
    chosen = paired_differences(_groups(), "base", ["mae"], controllers=["zeta", "alpha"], layout="long")
    assert list(zip(chosen.scenario, chosen.controller)) == [("z", "zeta"), ("z", "alpha"), ("a", "alpha")]
    assert (chosen.baseline == "base").all()
    only = paired_differences(_groups(), "base", ["mae"], controllers=["alpha"])
    assert list(only.controller) == ["alpha", "alpha"]


def test_a_table_with_the_baseline_alone_gives_an_empty_frame_with_the_columns():
    rows = _groups()
    alone = rows[rows.controller == "base"]
    assert list(paired_differences(alone, "base", ["mae"], layout="long").columns) == ["scenario", *PAIRED_COLUMNS]


def test_a_diverged_column_of_zeros_and_ones_counts_like_booleans():
    rows, _, _ = _two_controllers()
    rows["diverged"] = 0
    rows.loc[(rows.controller == "B") & (rows.seed < 2), "diverged"] = 1
    out = paired_differences(rows, "A", ["mae"], by=(), layout="long").iloc[0]
    assert (out["pairs"], out["excluded"]) == (10, 2)


@pytest.mark.parametrize("kw, message", [
    ({"baseline": "nobody"}, "invalid baseline='nobody': expected one of the controllers ['A', 'B']"),
    ({"controllers": ["C"]}, "invalid controllers=['C']: expected controllers of the table ['A', 'B']"),
    ({"metrics": ["rmse", "itae"]},
     "invalid runs=\"columns ['controller', 'diverged', 'mae', 'rmse', 'seed']\": expected a table with the "
     "columns ['itae']"),
])
def test_unknown_names_get_their_whole_message(kw, message):
    import re

    rows, _, _ = _two_controllers()
    args = {"baseline": "A", "metrics": ["mae"]} | kw
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        paired_differences(rows, args.pop("baseline"), args.pop("metrics"), by=(), **args)
