"""The Monte Carlo summary on small hand-made tables: one or no finite value, the
diverged count, the confidence level.

The closed-loop tests summarise many seeds of well-behaved runs, where none of these
edge cases occurs. Each test says which mutant class of the mutation run
(comparisons/benchmarks/MUTATION.md) it guards.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from toolbox.metrics import mean_interval, summarize


# Guards: summary-edge (the n == 0 branch; a single value has a mean but no interval).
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


# Guards: summary-edge (the diverged count, runs, the diverged rows left out of the means).
def test_summary_counts_the_diverged_runs_and_leaves_them_out():
    s = summarize(table(), metrics=["rmse"]).set_index("controller")
    assert s.loc["A", "runs"] == 3 and s.loc["A", "diverged"] == 1
    assert s.loc["B", "runs"] == 2 and s.loc["B", "diverged"] == 0
    assert s.loc["A", "rmse_mean"] == 1.5 and s.loc["B", "rmse_mean"] == 2.0


# Guards: the confidence level (default 0.95, and the one passed reaches mean_interval).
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
