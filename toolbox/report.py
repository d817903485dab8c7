"""Tables (Markdown, LaTeX, CSV) and figures from results and summaries.

Tables are built from :func:`toolbox.metrics.summarize` frames: every metric as
``mean ± half-width`` of its 95 % interval. Figures use matplotlib's
object-oriented API with the non-interactive Agg backend, so nothing opens a
window and nothing depends on global pyplot state.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .metrics import METRICS

__all__ = [
    "interval_table",
    "write_tables",
    "to_markdown",
    "to_latex",
    "new_figure",
    "plot_results",
    "plot_signal_comparison",
    "save_figure",
]

_OUTPUT_SIGNALS = ("y_star", "y", "y_compensated", "y_received")
_SIGNAL_LABELS = {
    "y_star": "y*",
    "y": "y",
    "y_compensated": "y_c (compensated)",
    "y_received": "ŷ (decoded)",
    "u": "u",
    "h": "h (1 = arrived)",
    "d": "d",
    "phi": "φ̂",
}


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


def to_latex(frame: pd.DataFrame, caption: str | None = None) -> str:
    """A booktabs LaTeX table (``±`` written as ``$\\pm$``)."""
    def cell(v):
        s = "" if _isna(v) else str(v)
        for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#")):
            s = s.replace(a, b)
        return s.replace("±", r"$\pm$")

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


def new_figure(rows: int = 1, height: float = 3.0):
    """A figure with ``rows`` stacked axes sharing the time axis; returns ``(fig, axes)``."""
    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def plot_results(results, realization: int = 0, signals=("y_star", "y", "y_compensated", "u"), axes=None) -> Figure:
    """Signals of one realization over time: outputs on the top axes, others below."""
    outputs = [s for s in signals if s in _OUTPUT_SIGNALS]
    others = [s for s in signals if s not in _OUTPUT_SIGNALS]
    n_axes = int(bool(outputs)) + len(others)
    if axes is None:
        fig, axes = new_figure(n_axes)
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    t = results.t
    k = 0
    if outputs:
        for s in outputs:
            style = {"y_star": dict(color="k", ls="--", lw=1.0)}.get(s, dict(lw=1.0))
            axes[0].plot(t, getattr(results, s)[realization], label=_SIGNAL_LABELS.get(s, s), **style)
        axes[0].set_ylabel("output")
        axes[0].legend(loc="upper right", fontsize="small")
        k = 1
    for s in others:
        ax = axes[k]
        data = getattr(results, s)[realization]
        (ax.step(t, data, where="post", lw=0.8) if s == "h" else ax.plot(t, data, lw=1.0))
        ax.set_ylabel(_SIGNAL_LABELS.get(s, s))
        k += 1
    axes[-1].set_xlabel("time step t")
    axes[0].set_title(f"{results.controller}, seed {int(results.seeds[realization])}")
    return fig


def plot_signal_comparison(results_list, signal: str, realization: int = 0, title: str | None = None,
                           reference: bool = False, ylabel: str | None = None) -> Figure:
    """One signal of several controllers on common axes (same seed index)."""
    fig, (ax,) = new_figure(1, 3.2)
    first = results_list[0]
    if reference:
        ax.plot(first.t, first.y_star[realization], color="k", ls="--", lw=1.0, label="y*")
    for res in results_list:
        data = res.error if signal == "error" else getattr(res, signal)
        ax.plot(res.t, data[realization], lw=0.9, label=res.controller)
    ax.set_xlabel("time step t")
    ax.set_ylabel(ylabel or _SIGNAL_LABELS.get(signal, signal))
    ax.legend(loc="upper right", fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def save_figure(fig: Figure, path, dpi: int = 130) -> Path:
    """Save a figure (PNG by the suffix) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
