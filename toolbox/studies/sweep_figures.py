"""Figures of parameter sweeps: a metric against the swept value, and heat maps.

Both read a summary frame made by :func:`toolbox.metrics.summarize` (columns
``<metric>_mean`` and ``<metric>_ci``) with one column per grid key, as
:func:`toolbox.studies.run_study` writes it. Figures use matplotlib's
object-oriented API (no pyplot state, nothing opens a window).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..metrics import METRICS
from ..plotting import save_figure

__all__ = ["plot_metric_sweep", "plot_heatmap", "sweep_figures"]

log = logging.getLogger(__name__)


def _check_columns(summary: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in summary.columns]
    if missing:
        raise ParameterError("summary", f"missing columns {missing}", f"a summary with {list(columns)}")


def plot_metric_sweep(summary: pd.DataFrame, key: str, metric: str, *, by: str = "controller",
                      numeric: bool = True, logy: bool | None = None, title: str | None = None) -> Figure:
    """Mean of ``metric`` against the swept ``key``, one line per ``by`` group, with the
    95 % interval as a band.

    Parameters
    ----------
    summary : DataFrame
        Rows of one scenario; columns ``key``, ``by``, ``<metric>_mean``, ``<metric>_ci``.
    key : str
        The grid key on the horizontal axis.
    metric : str
    by : str
        Column that tells the lines apart.
    numeric : bool
        Numeric axis (values as they are) or categorical (labels in grid order).
    logy : bool, optional
        Logarithmic vertical axis; by default chosen when every mean is positive and
        they span more than two decades (bands are then cut at the smallest mean / 10).
    title : str, optional
    """
    _check_columns(summary, [key, by, f"{metric}_mean", f"{metric}_ci"])
    fig = Figure(figsize=(7.0, 3.8), layout="constrained")
    ax = fig.subplots()
    categories = list(dict.fromkeys(summary[key]))
    means = summary[f"{metric}_mean"].to_numpy(float)
    means = means[np.isfinite(means)]
    if logy is None:
        logy = bool(means.size) and means.min() > 0 and means.max() > 100 * means.min()
    floor = means.min() / 10 if logy and means.size and means.min() > 0 else -np.inf
    for name, group in summary.groupby(by, sort=False):
        x = group[key].to_numpy(float) if numeric else np.array([categories.index(v) for v in group[key]], float)
        order = np.argsort(x, kind="stable")
        x = x[order]
        mean = group[f"{metric}_mean"].to_numpy(float)[order]
        half = np.nan_to_num(group[f"{metric}_ci"].to_numpy(float)[order])
        (line,) = ax.plot(x, mean, marker="o", ms=3.5, lw=1.2, label=str(name))
        ax.fill_between(x, np.maximum(mean - half, floor), mean + half, color=line.get_color(), alpha=0.2, lw=0)
    if not numeric:
        ax.set_xticks(range(len(categories)), [str(c) for c in categories], rotation=20, ha="right")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(f"{metric} (mean, 95 % band)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(title or f"{metric} against {key}")
    return fig


def plot_heatmap(summary: pd.DataFrame, keys: tuple[str, str], metric: str, *, by: str = "controller",
                 title: str | None = None) -> Figure:
    """Heat maps of the mean of ``metric`` over a two-key grid, one panel per ``by`` group.

    Cells are labelled with their mean; rows are ``keys[0]``, columns ``keys[1]``,
    both in grid order. All panels share one colour scale.
    """
    k0, k1 = keys
    _check_columns(summary, [k0, k1, by, f"{metric}_mean"])
    rows, cols = list(dict.fromkeys(summary[k0])), list(dict.fromkeys(summary[k1]))
    groups = list(summary.groupby(by, sort=False))
    grids = []
    for _, group in groups:
        grid = np.full((len(rows), len(cols)), np.nan)
        for a, b, v in zip(group[k0], group[k1], group[f"{metric}_mean"]):
            grid[rows.index(a), cols.index(b)] = v
        grids.append(grid)
    finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else np.array([])
    vmin, vmax = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    fig = Figure(figsize=(3.6 * len(groups) + 1.0, 0.45 * len(rows) + 1.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(groups), sharey=True, squeeze=False)[0])
    image = None
    for ax, (name, _), grid in zip(axes, groups, grids):
        image = ax.imshow(grid, aspect="auto", origin="lower", vmin=vmin, vmax=vmax, cmap="viridis")
        ax.set_xticks(range(len(cols)), [str(c) for c in cols], rotation=30, ha="right", fontsize="small")
        ax.set_yticks(range(len(rows)), [str(r) for r in rows], fontsize="small")
        for (i, j), v in np.ndenumerate(grid):
            if np.isfinite(v):  # dark text on the bright end of viridis
                bright = vmax > vmin and (v - vmin) / (vmax - vmin) > 0.6
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6, color="k" if bright else "w")
        ax.set_title(str(name), fontsize="medium")
        ax.set_xlabel(k1)
    axes[0].set_ylabel(k0)
    if image is not None:
        fig.colorbar(image, ax=list(axes), label=f"{metric} (mean)")
    fig.suptitle(title or f"{metric} over {k0} × {k1}")
    return fig


def _stem(key: str) -> str:
    return key.replace(".", "_")


def sweep_figures(summary: pd.DataFrame, grid, metrics: Sequence[str] | None, out_dir) -> list[Path]:
    """Write the figures of a sweep: per scenario and metric, a line plot with interval
    bands (one-key grid) or a heat map (two-key grid). Grids of three or more keys get
    tables only.

    Parameters
    ----------
    summary : DataFrame
        As :func:`toolbox.studies.run_study` builds it (a ``scenario`` column, one
        column per grid key).
    grid : sequence of GridAxis
    metrics : sequence of str, optional
        Default: every metric in the summary.
    out_dir : path

    Returns
    -------
    list of Path
    """
    out = Path(out_dir)
    metrics = [m for m in (metrics or METRICS) if f"{m}_mean" in summary.columns]
    if len(grid) > 2:
        log.info("sweep figures: %d grid keys; only one- and two-key grids are plotted", len(grid))
        return []
    paths = []
    for sname, rows in summary.groupby("scenario", sort=False):
        for metric in metrics:
            if len(grid) == 1:
                axis = grid[0]
                fig = plot_metric_sweep(rows, axis.key, metric, numeric=axis.numeric, title=f"{sname}: {metric}")
                paths.append(save_figure(fig, out / f"{sname}_{metric}_vs_{_stem(axis.key)}.png"))
            else:
                keys = (grid[0].key, grid[1].key)
                fig = plot_heatmap(rows, keys, metric, title=f"{sname}: {metric}")
                paths.append(save_figure(fig, out / f"{sname}_{metric}_heatmap.png"))
    return paths
