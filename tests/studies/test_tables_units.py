"""The display tables cell by cell and line by line (toolbox/studies/tables.py): the decimals of a
column at their edges, the defaults, the columns an interval table copies, the exact Markdown and
LaTeX texts (what a paper pastes in), and the files ``write_tables`` writes. No simulation runs
here: every frame is written by hand.
"""

from __future__ import annotations

import locale
import math

import pandas as pd
import pytest

from toolbox.studies.tables import format_intervals, interval_table, to_latex, to_markdown, write_tables


def test_a_half_width_of_ten_or_more_gives_whole_numbers_not_negative_decimals():
    """Two significant digits of 12 need no decimals, and of 350 would need -1: a column never
    gets fewer than none (``max(..., 0)``), so both print whole numbers."""
    assert format_intervals([123.4, 2.4], [12.0, 31.0]) == ["123 ± 12", "2 ± 31"]
    assert format_intervals([1234.4], [350.0]) == ["1234 ± 350"]
    # the edges of the rule: a half-width of exactly 1 asks for one decimal, 0.1 for two
    assert format_intervals([2.0], [1.0]) == ["2.0 ± 1.0"]
    assert format_intervals([2.0], [0.1]) == ["2.00 ± 0.10"]


def test_without_intervals_a_column_has_four_significant_digits_by_default():
    """The default ``digits`` is 4, in ``format_intervals`` and in ``interval_table`` alike."""
    assert format_intervals([0.123456, 98765.4], [math.nan, 0.0]) == ["0.1235", "9.877e+04"]
    summary = pd.DataFrame({"controller": ["a"], "mae_mean": [0.123456], "mae_ci": [math.nan]})
    assert list(interval_table(summary, ("controller",), ["mae"])["mae"]) == ["0.1235"]
    assert list(interval_table(summary, ("controller",), ["mae"], digits=2)["mae"]) == ["0.12"]


def test_missing_means_and_half_widths_read_as_nan():
    """An object column with ``None`` (a metric some rows lack) is read as NaN: the mean prints
    ``n/a``, a missing half-width leaves the mean alone."""
    assert format_intervals([0.5, None, 0.25], [0.01, 0.02, None]) == ["0.500 ± 0.010", "n/a", "0.250"]
    assert format_intervals(pd.Series([None, 2.0], dtype=object), pd.Series([0.5, None], dtype=object)) == [
        "n/a", "2.00"]


def test_interval_table_copies_the_extra_the_runs_and_the_diverged_columns_as_they_are():
    """The columns after the metrics are the summary's own values (numbers stay numbers), in the
    order keys, metrics, extra, runs, diverged; a metric missing from the summary is left out."""
    summary = pd.DataFrame({"diverged": [0, 2], "runs": [10, 8], "controller": ["a", "b"], "bits": [5.5, 6.0],
                            "mae_mean": [0.5, 0.25], "mae_ci": [0.01, 0.02]})
    display = interval_table(summary, ("controller",), ["mae", "rmse"], extra=("bits",))
    assert list(display.columns) == ["controller", "mae", "bits", "runs", "diverged"]
    assert display["bits"].tolist() == [5.5, 6.0]
    assert display["runs"].tolist() == [10, 8] and display["diverged"].tolist() == [0, 2]
    without = interval_table(summary.drop(columns=["runs", "diverged"]), ["controller"], ["mae"])
    assert list(without.columns) == ["controller", "mae"]


def test_interval_table_shows_every_summarized_metric_by_default():
    """Without ``metrics``, every metric of the toolbox that the summary holds, in the toolbox's order."""
    summary = pd.DataFrame({"controller": ["a"], "rmse_mean": [2.0], "rmse_ci": [0.5],
                            "mae_mean": [1.0], "mae_ci": [0.25]})
    assert list(interval_table(summary, ["controller"]).columns) == ["controller", "mae", "rmse"]


FRAME = pd.DataFrame({"controller": ["IMFAPC", "PID_1"], "mae": ["0.50 ± 0.01", math.nan],
                      "grid point": [[1, 2], "x"]})


def test_markdown_text_line_by_line():
    """The whole Markdown text: header, separator, one line per row (no index), an empty cell for
    NaN, a cell that holds a list printed as it is (not taken for missing values), a blank line
    before the notes, a final newline."""
    assert to_markdown(FRAME) == (
        "| controller | mae | grid point |\n"
        "|---|---|---|\n"
        "| IMFAPC | 0.50 ± 0.01 | [1, 2] |\n"
        "| PID_1 |  | x |\n")
    assert to_markdown(FRAME.iloc[:1, :1], notes=("† one note", "another")) == (
        "| controller |\n|---|\n| IMFAPC |\n\n† one note\nanother\n")


def test_latex_text_line_by_line():
    """The whole booktabs text: the table and tabular environments, one ``l`` column per column,
    the rules, the escaped caption, header and cells (``±`` as ``$\\pm$``, ``_`` escaped), an
    empty cell for NaN, a list as it prints, no index column, the notes in small type, a final newline."""
    assert to_latex(FRAME, caption="MAE & 95 % CI", notes=("† note_1",)) == "\n".join([
        r"\begin{table}[ht]",
        r"\centering",
        r"\caption{MAE \& 95 \% CI}",
        r"\begin{tabular}{lll}",
        r"\toprule",
        r"controller & mae & grid point \\",
        r"\midrule",
        r"IMFAPC & 0.50 $\pm$ 0.01 & [1, 2] \\",
        r"PID\_1 &  & x \\",
        r"\bottomrule",
        r"\end{tabular}",
        r"\par\footnotesize † note\_1",
        r"\end{table}",
    ]) + "\n"
    assert r"\caption" not in to_latex(FRAME)


def test_latex_escapes_every_special_character():
    """Each of LaTeX's special characters in a cell is written so that it prints as itself."""
    frame = pd.DataFrame({"c": ["\\&%_#${}~^<>±"]})
    row = to_latex(frame).splitlines()[6]
    assert row == (r"\textbackslash{}\&\%\_\#\$\{\}\textasciitilde{}\textasciicircum{}\textless{}"
                   r"\textgreater{}$\pm$ \\")


@pytest.fixture
def ascii_locale():
    """The C locale for the test's duration: Python's default text encoding is then ASCII."""
    old = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")
    try:
        yield
    finally:
        locale.setlocale(locale.LC_CTYPE, old)


def test_write_tables_writes_each_format_into_a_new_nested_folder(tmp_path, ascii_locale):
    """``out_dir`` is created with its parents; ``stem.md`` is the caption, a blank line and the
    Markdown table; ``stem.tex`` is the LaTeX table with the caption; both are UTF-8 whatever the
    locale (``±`` and ``†`` cannot be written in ASCII); ``stem.csv`` is the numeric summary without an index."""
    summary = pd.DataFrame({"controller": ["a"], "mae_mean": [0.5], "mae_ci": [0.01]})
    display = interval_table(summary, ("controller",), ["mae"])
    out = tmp_path / "new" / "tables"
    paths = write_tables(summary, display, out, "t", caption="MAE", notes=("† a note",))
    assert paths == {"md": out / "t.md", "csv": out / "t.csv", "tex": out / "t.tex"}
    assert paths["md"].read_text(encoding="utf-8") == "MAE\n\n" + to_markdown(display, ("† a note",))
    assert paths["tex"].read_text(encoding="utf-8") == to_latex(display, "MAE", ("† a note",))
    assert paths["csv"].read_text(encoding="utf-8") == "controller,mae_mean,mae_ci\na,0.5,0.01\n"


def test_write_tables_without_a_caption_and_in_one_format(tmp_path):
    """Without a caption the Markdown file is the table alone; ``formats`` chooses the files."""
    display = pd.DataFrame({"controller": ["a"]})
    paths = write_tables(display, display, tmp_path, "only", formats=("md",))
    assert paths == {"md": tmp_path / "only.md"} and sorted(p.name for p in tmp_path.iterdir()) == ["only.md"]
    assert paths["md"].read_text(encoding="utf-8") == to_markdown(display)


def test_write_tables_names_an_unknown_format(tmp_path):
    """The message names the format asked for and the three there are."""
    display = pd.DataFrame({"controller": ["a"]})
    with pytest.raises(ValueError) as err:
        write_tables(display, display, tmp_path, "t", formats=("html",))
    assert str(err.value) == "unknown table format 'html'; allowed: md, csv, tex"
