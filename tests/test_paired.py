import numpy as np
import pandas as pd
import pytest

from toolbox.errors import ParameterError
from toolbox.studies.paired import paired_differences, paired_table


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
    assert (table.loc[out.controller == "twin", "Δmae"] == "0 ± 0").all()


def test_bad_arguments_name_the_problem():
    with pytest.raises(ParameterError, match="baseline"):
        paired_differences(_runs(), "nobody", ["mae"])
    with pytest.raises(ParameterError, match="rmse"):
        paired_differences(_runs(), "base", ["rmse"])
