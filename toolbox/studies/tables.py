"""Tables (Markdown, LaTeX, CSV) from Monte Carlo summaries.

Tables are built from :func:`toolbox.metrics.summarize` frames: every metric as
``mean ± half-width`` of its 95 % interval.

Every cell of a column is printed with the same number of decimals, chosen from the
column's intervals (:func:`format_intervals`): two significant digits of its narrowest
interval, so that the digits shown are the digits the Monte Carlo run resolves and the
rows line up. A row without an interval (a deterministic controller on a network with
no randomness, or a single run) shows its mean alone, never ``± 0``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..metrics import METRICS

__all__ = ["interval_table", "format_intervals", "write_tables", "to_markdown", "to_latex"]


#: The most decimals a column is printed with (a half-width below 1e-12 is round-off).
_MAX_DECIMALS = 12


def format_intervals(means, halves, digits: int = 4, signed: bool = False) -> list[str]:
    """One column of ``mean ± half`` cells, every cell with the same decimals.

    Parameters
    ----------
    means, halves : sequence of float
        The column's means and interval half-widths (NaN: no interval).
    digits : int
        Significant digits of a column none of whose rows has an interval.
    signed : bool
        Print a ``+`` before positive means (paired differences).

    Returns
    -------
    list of str
        ``"n/a"`` for a non-finite mean; the mean alone where the half-width is 0 or
        NaN; ``"mean ± half"`` otherwise, with the decimals that give the column's
        narrowest positive half-width two significant digits.
    """
    means, halves = np.asarray(means, dtype=float), np.asarray(halves, dtype=float)
    positive = halves[np.isfinite(halves) & (halves > 0)]
    decimals = None
    if positive.size:
        decimals = int(min(max(1 - math.floor(math.log10(positive.min())), 0), _MAX_DECIMALS))
    cells = []
    for mean, half in zip(means, halves):
        if not np.isfinite(mean):
            cells.append("n/a")
            continue
        sign = "+" if signed and mean > 0 else ""
        if decimals is None:
            cells.append(f"{sign}{mean:.{digits}g}")
        elif np.isfinite(half) and half > 0:
            cells.append(f"{sign}{mean:.{decimals}f} ± {half:.{decimals}f}")
        else:
            cells.append(f"{sign}{mean:.{decimals}f}")
    return cells


def interval_table(summary: pd.DataFrame, keys: Sequence[str], metrics: Iterable[str] | None = None,
                   digits: int = 4, extra: Sequence[str] = ()) -> pd.DataFrame:
    """A display frame: ``keys`` columns, then ``mean ± ci`` strings per metric (each
    column's decimals from its intervals: :func:`format_intervals`), then ``extra``
    columns copied as they are, then ``runs`` and ``diverged``."""
    metrics = [m for m in (metrics or METRICS) if f"{m}_mean" in summary.columns]
    out = summary[list(keys)].copy()
    for m in metrics:
        out[m] = format_intervals(summary[f"{m}_mean"], summary[f"{m}_ci"], digits)
    for col in extra:
        out[col] = summary[col]
    for col in ("runs", "diverged"):
        if col in summary.columns:
            out[col] = summary[col]
    return out


def to_markdown(frame: pd.DataFrame, notes: Sequence[str] = ()) -> str:
    """A GitHub-flavoured Markdown table (no extra dependency), ``notes`` below it."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join("" if _isna(v) else str(v) for v in row) + " |")
    if notes:
        lines += [""] + list(notes)
    return "\n".join(lines) + "\n"


#: LaTeX's special characters and what a table cell writes for them (``±`` as ``$\\pm$``).
_LATEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$", "{": r"\{",
          "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "<": r"\textless{}",
          ">": r"\textgreater{}", "±": r"$\pm$"}


def to_latex(frame: pd.DataFrame, caption: str | None = None, notes: Sequence[str] = ()) -> str:
    """A booktabs LaTeX table; every cell's text is escaped (``±`` written as ``$\\pm$``);
    ``notes`` in small type under the tabular."""
    def cell(v):
        return "".join(_LATEX.get(ch, ch) for ch in ("" if _isna(v) else str(v)))

    cols = list(frame.columns)
    lines = [r"\begin{table}[ht]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{cell(caption)}}}")
    lines += [r"\begin{tabular}{" + "l" * len(cols) + "}", r"\toprule", " & ".join(cell(c) for c in cols) + r" \\",
              r"\midrule"]
    lines += [" & ".join(cell(v) for v in row) + r" \\" for row in frame.itertuples(index=False)]
    lines += [r"\bottomrule", r"\end{tabular}"]
    lines += [r"\par\footnotesize " + cell(note) for note in notes]
    lines += [r"\end{table}"]
    return "\n".join(lines) + "\n"


def write_tables(summary: pd.DataFrame, display: pd.DataFrame, out_dir, stem: str,
                 formats=("md", "csv", "tex"), caption: str | None = None,
                 notes: Sequence[str] = ()) -> dict[str, Path]:
    """Write ``stem.md`` / ``stem.tex`` (the display table, ``notes`` under it) and
    ``stem.csv`` (numeric means and half-widths, for further processing). Returns the
    paths by format."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for fmt in formats:
        path = out_dir / f"{stem}.{fmt}"
        if fmt == "md":
            text = (f"{caption}\n\n" if caption else "") + to_markdown(display, notes)
            path.write_text(text, encoding="utf-8")
        elif fmt == "tex":
            path.write_text(to_latex(display, caption, notes), encoding="utf-8")
        elif fmt == "csv":
            summary.to_csv(path, index=False)
        else:
            raise ValueError(f"unknown table format {fmt!r}; allowed: md, csv, tex")
        paths[fmt] = path
    return paths


def _isna(v) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False
