"""Display tables: a column's decimals follow its intervals, deterministic rows show no
``± 0``, and notes travel with the table in every format."""

import math

import numpy as np
import pandas as pd
import pytest

from toolbox.studies.tables import format_intervals, interval_table, to_latex, to_markdown, write_tables


def test_a_column_gets_the_decimals_of_two_digits_of_its_narrowest_interval():
    cells = format_intervals([0.543, 0.4514, 12.3456], [0.0021, 0.0150, 0.31])
    # narrowest half-width 0.0021: two significant digits are four decimals, for every row
    assert cells == ["0.5430 ± 0.0021", "0.4514 ± 0.0150", "12.3456 ± 0.3100"]


def test_a_row_without_spread_shows_its_mean_alone():
    cells = format_intervals([0.036, 0.2, 0.31], [0.0, math.nan, 0.012])
    assert cells == ["0.036", "0.200", "0.310 ± 0.012"]
    assert not any("± 0.000" in c or c.endswith("± 0") for c in cells)


def test_a_column_without_any_interval_uses_significant_digits():
    assert format_intervals([0.123456, 1234.5], [math.nan, 0.0], digits=3) == ["0.123", "1.23e+03"]


def test_non_finite_means_read_n_a_and_signed_cells_mark_gains():
    assert format_intervals([math.nan, math.inf, 0.5], [0.1, 0.1, 0.1]) == ["n/a", "n/a", "0.50 ± 0.10"]
    assert format_intervals([0.02, -0.02, 0.0], [0.005, 0.005, 0.0], signed=True) == [
        "+0.0200 ± 0.0050", "-0.0200 ± 0.0050", "0.0000"]


def test_round_off_intervals_do_not_ask_for_more_than_twelve_decimals():
    assert format_intervals([1.0], [1e-17]) == ["1.000000000000 ± 0.000000000000"]


def test_interval_table_formats_each_metric_column_on_its_own():
    summary = pd.DataFrame({"controller": ["a", "b"], "mae_mean": [0.5, 0.25], "mae_ci": [0.01, 0.02],
                            "rmse_mean": [10.0, 20.0], "rmse_ci": [1.5, 0.0]})
    display = interval_table(summary, ("controller",), ["mae", "rmse"])
    assert list(display["mae"]) == ["0.500 ± 0.010", "0.250 ± 0.020"]
    assert list(display["rmse"]) == ["10.0 ± 1.5", "20.0"]


@pytest.mark.parametrize("render", [to_markdown, lambda f, notes: to_latex(f, None, notes)])
def test_notes_are_printed_under_the_table(render):
    frame = pd.DataFrame({"controller": ["a"], "paper †": ["0.0002"]})
    text = render(frame, notes=("† another metric",))
    assert text.index("another metric") > text.index("0.0002")


def test_write_tables_keeps_the_csv_numeric_and_the_notes_in_md_and_tex(tmp_path):
    summary = pd.DataFrame({"controller": ["a"], "mae_mean": [0.5], "mae_ci": [0.01]})
    display = interval_table(summary, ("controller",), ["mae"])
    paths = write_tables(summary, display, tmp_path, "t", caption="cap", notes=("a note",))
    assert "a note" in paths["md"].read_text() and "a note" in paths["tex"].read_text()
    np.testing.assert_array_equal(pd.read_csv(paths["csv"])["mae_ci"], [0.01])
