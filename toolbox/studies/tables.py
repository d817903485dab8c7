"""Tables (Markdown, LaTeX, CSV) from Monte Carlo summaries.

Tables are built from :func:`toolbox.metrics.summarize` frames: every metric as
``mean ± half-width`` of its 95 % interval.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..metrics import METRICS

__all__ = ["interval_table", "write_tables", "to_markdown", "to_latex"]


def _format(mean: float, half: float, digits: int) -> str:
    if not np.isfinite(mean):
        return "n/a"
    if not np.isfinite(half):
        return f"{mean:.{digits}g}"
    return f"{mean:.{digits}g} ± {half:.2g}"


def interval_table(summary: pd.DataFrame, keys: Sequence[str], metrics: Iterable[str] | None = None,
                   digits: int = 4, extra: Sequence[str] = ()) -> pd.DataFrame:
    """A display frame: ``keys`` columns, then ``mean ± ci`` strings per metric, then
    ``extra`` columns copied as they are, then ``runs`` and ``diverged``."""
    metrics = [m for m in (metrics or METRICS) if f"{m}_mean" in summary.columns]
    out = summary[list(keys)].copy()
    for m in metrics:
        out[m] = [_format(a, b, digits) for a, b in zip(summary[f"{m}_mean"], summary[f"{m}_ci"])]
    for col in extra:
        out[col] = summary[col]
    for col in ("runs", "diverged"):
        if col in summary.columns:
            out[col] = summary[col]
    return out


def to_markdown(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table (no extra dependency)."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join("" if _isna(v) else str(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


#: LaTeX's special characters and what a table cell writes for them (``±`` as ``$\\pm$``).
_LATEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$", "{": r"\{",
          "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "<": r"\textless{}",
          ">": r"\textgreater{}", "±": r"$\pm$"}


def to_latex(frame: pd.DataFrame, caption: str | None = None) -> str:
    """A booktabs LaTeX table; every cell's text is escaped (``±`` written as ``$\\pm$``)."""
    def cell(v):
        return "".join(_LATEX.get(ch, ch) for ch in ("" if _isna(v) else str(v)))

    cols = list(frame.columns)
    lines = [r"\begin{table}[ht]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{cell(caption)}}}")
    lines += [r"\begin{tabular}{" + "l" * len(cols) + "}", r"\toprule", " & ".join(cell(c) for c in cols) + r" \\",
              r"\midrule"]
    lines += [" & ".join(cell(v) for v in row) + r" \\" for row in frame.itertuples(index=False)]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def write_tables(summary: pd.DataFrame, display: pd.DataFrame, out_dir, stem: str,
                 formats=("md", "csv", "tex"), caption: str | None = None) -> dict[str, Path]:
    """Write ``stem.md`` / ``stem.tex`` (the display table) and ``stem.csv`` (numeric
    means and half-widths, for further processing). Returns the paths by format."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for fmt in formats:
        path = out_dir / f"{stem}.{fmt}"
        if fmt == "md":
            text = (f"{caption}\n\n" if caption else "") + to_markdown(display)
            path.write_text(text, encoding="utf-8")
        elif fmt == "tex":
            path.write_text(to_latex(display, caption), encoding="utf-8")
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
