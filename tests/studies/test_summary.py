"""The Monte Carlo summary on small hand-made tables: one or no finite value, the
diverged count, the confidence level.

The closed-loop tests summarise many seeds of well-behaved runs, where none of these
edge cases occurs. The comment above each test says what it catches.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from toolbox.metrics import mean_interval, summarize


# No finite value (the n == 0 branch), and a single one: a mean but no interval.
def test_mean_interval_of_one_value_and_of_none():
    assert mean_interval([5.0])[0] == 5.0 and mean_interval([5.0])[2] == 1
    assert math.isnan(mean_interval([5.0])[1])
    mean, half, n = mean_interval([np.nan, 2.5, np.inf])  # only finite values count
    assert (mean, n) == (2.5, 1) and math.isnan(half)
    for empty in ([], [np.nan, np.inf]):
        mean, half, n = mean_interval(empty)
        assert math.isnan(mean) and math.isnan(half) and n == 0


def table():
    # A: three runs, the third diverged (its value must not enter the mean);
    # B: two runs with values 1 and 3.
    return pd.DataFrame({
        "controller": ["A", "A", "A", "B", "B"],
        "seed": [0, 1, 2, 0, 1],
        "rmse": [1.0, 2.0, 100.0, 1.0, 3.0],
        "diverged": [False, False, True, False, False],
    })


# The diverged count and runs, and the diverged rows left out of the means.
def test_summary_counts_the_diverged_runs_and_leaves_them_out():
    s = summarize(table(), metrics=["rmse"]).set_index("controller")
    assert s.loc["A", "runs"] == 3 and s.loc["A", "diverged"] == 1
    assert s.loc["B", "runs"] == 2 and s.loc["B", "diverged"] == 0
    assert s.loc["A", "rmse_mean"] == 1.5 and s.loc["B", "rmse_mean"] == 2.0


# The confidence level: default 0.95, and the one passed reaches mean_interval.
@pytest.mark.parametrize("confidence", [None, 0.9, 0.5])
def test_summary_half_width_is_student_t_at_the_confidence_level(confidence):
    kw = {} if confidence is None else {"confidence": confidence}
    level = 0.95 if confidence is None else confidence
    s = summarize(table(), metrics=["rmse"], **kw).set_index("controller")
    # group B: values 1, 3: sd sqrt(2), n = 2
    expected = stats.t.ppf(0.5 + level / 2, 1) * math.sqrt(2) / math.sqrt(2)
    np.testing.assert_allclose(s.loc["B", "rmse_ci"], expected, rtol=1e-12)
    np.testing.assert_allclose(s.loc["A", "rmse_ci"], stats.t.ppf(0.5 + level / 2, 1) * math.sqrt(0.5) / math.sqrt(2),
                               rtol=1e-12)


# The time step in the integral metrics: iae, ise, itae are sums times dt.
def test_integral_metrics_scale_with_the_time_step():
    from toolbox.metrics import tracking_metrics

    dt = 0.5
    t = dt * np.arange(4)
    y_star = np.array([0.0, 1.0, 1.0, 1.0])
    y = np.array([[0.0, 0.0, 0.5, 2.0]])  # errors 1, 0.5, -1 at t = 0.5, 1.0, 1.5
    m = tracking_metrics(t, y, y_star, np.zeros((1, 4)), np.array([8.0]), dt=dt)
    assert m["iae"][0] == (1 + 0.5 + 1) * dt
    assert m["ise"][0] == (1 + 0.25 + 1) * dt
    assert m["itae"][0] == (0.5 * 1 + 1.0 * 0.5 + 1.5 * 1) * dt
    assert m["mae"][0] == 2.5 / 3  # the means do not depend on dt


# Groups in order of first appearance, a NaN key kept as a group, a table without a
# diverged column, a diverged column read back as 0/1 integers.
def test_summary_groups_keep_their_order_and_nan_keys():
    t = pd.DataFrame({"controller": ["B", "A", "B", None], "rmse": [1.0, 2.0, 3.0, 4.0]})
    s = summarize(t, metrics=["rmse"])
    assert s["controller"].iloc[:2].tolist() == ["B", "A"] and pd.isna(s["controller"].iloc[2])
    assert s["rmse_mean"].tolist() == [2.0, 2.0, 4.0]
    assert s["runs"].tolist() == [2, 1, 1] and s["diverged"].tolist() == [0, 0, 0]


def test_summary_reads_a_diverged_column_of_zeros_and_ones():
    t = table().assign(diverged=[0, 0, 1, 0, 0])
    s = summarize(t, metrics=["rmse"]).set_index("controller")
    assert s.loc["A", "rmse_mean"] == 1.5 and s.loc["A", "diverged"] == 1
