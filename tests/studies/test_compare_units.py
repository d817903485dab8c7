"""Direct unit tests of a comparison's display tables on a plant with several channels (the
tables written by hand, no closed loop)."""

from __future__ import annotations

import numpy as np
import pandas as pd

import toolbox
from toolbox.studies.compare import Comparison


def _by_channel():
    """A Comparison of two controllers on a two-channel plant: rows with a ``channel`` column,
    a summary and paired differences per channel and for all."""
    channels = ["0", "1", "all"]
    rows = pd.DataFrame({"controller": ["A"] * 3 + ["B"] * 3, "channel": channels * 2, "mae": [1.0] * 6})
    summary = pd.DataFrame({"controller": ["A"] * 3 + ["B"] * 3, "channel": channels * 2,
                            "mae_mean": [1.25, 0.5, 0.875, 0.75, 0.25, 0.5], "mae_ci": [0.125] * 6,
                            "runs": [5] * 6, "diverged": [0] * 6})
    paired = pd.DataFrame({
        "channel": channels, "controller": ["B"] * 3, "baseline": ["A"] * 3, "metric": ["mae"] * 3,
        "pairs": [5] * 3, "excluded": [0] * 3, "baseline_mean": [1.25, 0.5, 0.875],
        "difference": [-0.5, -0.25, -0.375], "ci": [0.125] * 3, "ci_low": [-0.625, -0.375, -0.5],
        "ci_high": [-0.375, -0.125, -0.25], "relative": [-0.4, -0.5, -0.4286], "p_t": [0.01] * 3,
        "p_wilcoxon": [0.0625] * 3})
    return Comparison(toolbox.scenarios.paper(), "A", np.arange(5), {}, rows, summary, paired, ("mae",), 0.95)


def test_the_tables_of_a_plant_with_channels_have_a_channel_column_after_the_controller():
    """With a ``channel`` column in the rows, :attr:`channels` is ``("channel",)``; the
    summary table keys its rows by controller and channel (in that order, before the
    metrics) and the paired table puts each row's channel first."""
    cmp = _by_channel()
    assert cmp.channels == ("channel",)
    summary = cmp.summary_table()
    assert list(summary.columns) == ["controller", "channel", "mae", "runs", "diverged"]
    assert summary[["controller", "channel"]].values.tolist() == [
        ["A", "0"], ["A", "1"], ["A", "all"], ["B", "0"], ["B", "1"], ["B", "all"]]
    assert list(summary["mae"]) == ["1.25 ± 0.12", "0.50 ± 0.12", "0.88 ± 0.12", "0.75 ± 0.12", "0.25 ± 0.12",
                                    "0.50 ± 0.12"]
    table = cmp.paired_table()
    assert list(table.columns) == ["channel", "controller - baseline", "metric", "difference", "relative",
                                   "p (paired t)", "p (Wilcoxon)", "pairs"]
    assert list(table["channel"]) == ["0", "1", "all"]
    assert list(table["difference"]) == ["-0.5 ± 0.12", "-0.25 ± 0.12", "-0.375 ± 0.12"]


def test_a_plant_of_one_channel_has_no_channel_column():
    """Rows without a ``channel`` column: no channels, and neither table has the column."""
    cmp = _by_channel()
    one = Comparison(cmp.scenario, "A", cmp.seeds, {}, cmp.rows.drop(columns="channel"),
                     cmp.summary[cmp.summary["channel"] == "all"].drop(columns="channel"),
                     cmp.paired[cmp.paired["channel"] == "all"].drop(columns="channel"), ("mae",), 0.95)
    assert one.channels == ()
    assert "channel" not in one.summary_table().columns and "channel" not in one.paired_table().columns
