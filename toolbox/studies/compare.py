"""A paired comparison in one call: every controller on the same realizations, against a baseline.

:func:`compare` runs each controller on the same scenario and seeds (so on the same
attack and disturbance realizations: the comparison is paired by construction) and
returns a :class:`Comparison`:

* ``rows`` — one row per controller and seed (:meth:`toolbox.Results.metrics`);
* ``summary`` — mean and 95 % interval of each metric per controller
  (:func:`toolbox.metrics.summarize`; diverged runs excluded and counted);
* ``paired`` — per controller and metric, the per-seed difference
  ``controller - baseline``: its mean, interval, and two paired tests
  (:func:`toolbox.studies.paired.paired_differences`, ``layout="long"``).

Each writes Markdown, LaTeX and CSV (:meth:`Comparison.write`) and plots
(:meth:`Comparison.plot`, :meth:`Comparison.plot_differences`)::

    cmp = toolbox.compare(scenario, {"IMFAPC": IMFAPC.paper(), "PID": PID.paper()}, seeds=range(100),
                          baseline="IMFAPC")
    cmp.paired            # PID - IMFAPC, per metric
    cmp.write("results/cmp")
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..controllers.base import Controller
from ..errors import ConfigurationError, ParameterError
from ..metrics import METRICS, summarize
from ..progress import Progress
from ..random import normalize_seeds
from ..results import Results
from ..scenarios import Scenario
from ..simulate import run_loop
from .paired import paired_differences
from .tables import interval_table, to_latex, to_markdown

if TYPE_CHECKING:  # matplotlib and xarray are imported only when used
    import xarray
    from matplotlib.figure import Figure

__all__ = ["compare", "Comparison"]


@dataclasses.dataclass
class Comparison:
    """What :func:`compare` returns.

    Attributes
    ----------
    scenario : Scenario
    baseline : str
    seeds : ndarray
    results : dict of str to Results
        Each controller's run, by label (empty with ``keep_results=False``).
    rows : DataFrame
        One row per controller and seed.
    summary : DataFrame
        Mean and half-width of each metric per controller.
    paired : DataFrame
        :func:`~toolbox.studies.paired.paired_differences` against the baseline
        (``layout="long"``: one row per controller and metric).
    metrics : tuple of str
        The metrics of the tables.
    confidence : float
    """

    scenario: Scenario
    baseline: str
    seeds: np.ndarray
    results: dict[str, Results]
    rows: pd.DataFrame
    summary: pd.DataFrame
    paired: pd.DataFrame
    metrics: tuple[str, ...]
    confidence: float = 0.95

    @property
    def labels(self) -> list[str]:
        """The controllers, in the order given."""
        return list(self.summary["controller"])

    # -- display tables ----------------------------------------------------------------------
    @property
    def channels(self) -> tuple[str, ...]:
        """``("channel",)`` for a plant with several channels (the tables have a row per
        channel and one for all, :func:`toolbox.metrics.channel_metrics`), else ``()``."""
        return ("channel",) if "channel" in self.rows.columns else ()

    def summary_table(self, digits: int = 4) -> pd.DataFrame:
        """``mean ± half-width`` per controller (and channel) and metric, with ``runs`` and ``diverged``."""
        return interval_table(self.summary, ("controller", *self.channels), self.metrics, digits=digits)

    def paired_table(self, digits: int = 3) -> pd.DataFrame:
        """One row per controller (and channel) and metric: difference ``± ci``, relative, the two
        p-values, pairs."""
        p = self.paired
        return pd.DataFrame({
            **{name: p[name] for name in self.channels},
            "controller - baseline": [f"{c} - {b}" for c, b in zip(p["controller"], p["baseline"])],
            "metric": p["metric"],
            "difference": [_interval(m, h, digits) for m, h in zip(p["difference"], p["ci"])],
            "relative": [f"{r:+.1%}" if np.isfinite(r) else "n/a" for r in p["relative"]],
            "p (paired t)": [_p(v) for v in p["p_t"]],
            "p (Wilcoxon)": [_p(v) for v in p["p_wilcoxon"]],
            "pairs": p["pairs"],
        })

    def caption(self) -> str:
        """One line saying what the tables hold."""
        level = f"{self.confidence:.0%}"
        return (f"{len(self.seeds)} seeds (the same realizations for every controller); mean ± {level} interval; "
                f"differences paired by seed against {self.baseline}")

    def to_markdown(self) -> str:
        """Both tables as Markdown, with the caption."""
        return (f"{self.caption()}\n\n" + to_markdown(self.summary_table())
                + f"\npaired differences against {self.baseline}\n\n" + to_markdown(self.paired_table()))

    def to_latex(self) -> str:
        """Both tables as LaTeX (booktabs; text escaped)."""
        return (to_latex(self.summary_table(), caption=self.caption())
                + to_latex(self.paired_table(), caption=f"Paired differences against {self.baseline}"))

    def write(self, out_dir, stem: str = "comparison", formats=("md", "tex", "csv")) -> dict[str, Path]:
        """Write ``stem.md`` and ``stem.tex`` (both tables), and ``stem_summary.csv``, ``stem_paired.csv``,
        ``stem_runs.csv`` (numbers, for further processing); returns the paths by name."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {}
        for fmt in formats:
            if fmt == "md":
                paths["md"] = out / f"{stem}.md"
                paths["md"].write_text(self.to_markdown(), encoding="utf-8")
            elif fmt == "tex":
                paths["tex"] = out / f"{stem}.tex"
                paths["tex"].write_text(self.to_latex(), encoding="utf-8")
            elif fmt == "csv":
                for part in ("summary", "paired", "runs"):
                    paths[f"{part}.csv"] = out / f"{stem}_{part}.csv"
                    (self.rows if part == "runs" else getattr(self, part)).to_csv(paths[f"{part}.csv"], index=False)
            else:
                raise ConfigurationError(f"unknown table format {fmt!r}; allowed: md, tex, csv")
        return paths

    # -- other libraries' forms ---------------------------------------------------------------
    def to_xarray(self) -> xarray.Dataset:
        """Every controller's signals in one ``xarray.Dataset`` (the optional extra ``xarray``).

        As :meth:`toolbox.Results.to_xarray` with a leading ``controller`` dimension
        (coordinate: the labels, in the order given): the controllers share seeds and
        time. A signal only some controllers record (``phi``, a solver's records) is
        NaN for the others.

        Returns
        -------
        xarray.Dataset
            Attributes ``controllers``, ``config`` (each controller's metadata by label)
            and ``fingerprints`` (by label) as JSON strings, and ``sample_time``.

        Raises
        ------
        ConfigurationError
            The comparison kept no results (``keep_results=False``).
        ImportError
            xarray is not installed; the message names the extra to install.
        """
        from ..export import comparison_to_xarray

        return comparison_to_xarray(self.results)

    def to_dataframe(self) -> pd.DataFrame:
        """Every controller's signals as one long table (:meth:`toolbox.Results.to_dataframe`, stacked).

        Returns
        -------
        DataFrame
            Columns ``controller``, ``seed``, ``k``, ``time`` and one per signal; a
            signal a controller does not record is NaN in its rows.

        Raises
        ------
        ConfigurationError
            The comparison kept no results (``keep_results=False``).
        """
        from ..export import comparison_to_dataframe

        return comparison_to_dataframe(self.results)

    # -- figures -----------------------------------------------------------------------------
    def plot(self, signal: str = "y", realization: int = 0, title: str | None = None) -> Figure:
        """One signal of every controller over time (the same seed; ``"error"`` for ``y* - y``)."""
        from ..plotting import plot_signal_comparison

        if not self.results:
            raise ConfigurationError("this comparison kept no results (keep_results=False): nothing to plot")
        return plot_signal_comparison(list(self.results.values()), signal, realization=realization,
                                      reference=signal == "y", title=title)

    def plot_differences(self, metric: str = "mae") -> Figure:
        """Each controller's mean difference from the baseline with its interval, for one metric."""
        from ..plotting import new_figure

        rows = self.paired[self.paired["metric"] == metric]
        if rows.empty:
            raise ConfigurationError(f"no paired differences of metric {metric!r}; metrics: {', '.join(self.metrics)}")
        fig, (ax,) = new_figure(1, 0.45 * len(rows) + 1.2)
        y = np.arange(len(rows))
        ax.errorbar(rows["difference"], y, xerr=rows["ci"], fmt="o", capsize=3, lw=1.0)
        ax.axvline(0.0, color="k", lw=0.8, ls="--")
        ax.set_yticks(y, list(rows["controller"]))
        ax.invert_yaxis()
        ax.set_xlabel(f"{metric}: controller - {self.baseline} (mean, {self.confidence:.0%} interval)")
        return fig


def compare(scenario: Scenario, controllers: Mapping[str, Controller] | Sequence[Controller], seeds=range(20),
            baseline: str | None = None, *, metrics: Sequence[str] | None = None, confidence: float = 0.95,
            keep_results: bool = True, progress=False) -> Comparison:
    """Run every controller on the same realizations and compare them with a baseline.

    Parameters
    ----------
    scenario : Scenario
    controllers : mapping of label to Controller, or sequence of Controller
        The keys (or each controller's ``label``) name the rows; they must be distinct.
    seeds : int or sequence of int
        The realizations, the same for every controller.
    baseline : str, optional
        The label the others are compared with (default: the first).
    metrics : sequence of str, optional
        Metrics of the tables, at least one (default :data:`toolbox.metrics.METRICS`; every metric is in
        ``rows``).
    confidence : float
        Level of the intervals, in (0, 1).
    keep_results : bool
        Keep each controller's :class:`~toolbox.Results` (for :meth:`Comparison.plot`).
    progress : bool or {"bar", "lines"}, default False
        Show the steps done over all controllers: ``True`` a tqdm bar when standard
        error is a terminal, else a plain line per 10 % (:mod:`toolbox.progress`).

    Returns
    -------
    Comparison
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError("scenario", type(scenario).__name__, "a toolbox Scenario")
    if isinstance(controllers, Mapping):
        items = list(controllers.items())
    else:
        items = [(getattr(c, "label", None), c) for c in controllers]
    if not items:
        raise ConfigurationError("compare: no controllers")
    labelled: dict[str, Controller] = {}
    for label, ctl in items:
        if not isinstance(ctl, Controller):
            raise ParameterError(f"controllers[{label!r}]", type(ctl).__name__, "a toolbox Controller")
        if not isinstance(label, str) or not label:
            raise ConfigurationError(f"compare: labels must be non-empty strings, got {label!r}")
        if label in labelled:
            raise ConfigurationError(f"compare: the label {label!r} is given twice")
        labelled[label] = ctl if ctl.label == label else ctl.replace(label=label)
    baseline = items[0][0] if baseline is None else baseline
    if baseline not in labelled:
        raise ConfigurationError(f"compare: baseline {baseline!r} is not one of {', '.join(labelled)}")
    metrics = tuple(METRICS) if metrics is None else tuple(metrics)
    if not metrics:  # tables without a metric column
        raise ConfigurationError(f"compare: metrics=[] names no metric; give at least one of {', '.join(METRICS)} "
                                 "(or leave metrics out for all)")
    bad = [m for m in metrics if m not in METRICS]
    if bad:
        raise ConfigurationError(f"compare: unknown metric(s) {bad}; allowed: {', '.join(METRICS)}")
    seeds = normalize_seeds(seeds)
    results, frames = {}, []
    with Progress(len(labelled) * scenario.steps, progress, desc="compare", unit="step") as bar:
        for label, ctl in labelled.items():
            res = run_loop(scenario, ctl, seeds, bar)
            frames.append(res.metrics())
            if keep_results:
                results[label] = res
    rows = pd.concat(frames, ignore_index=True)
    by = ("channel",) if "channel" in rows.columns else ()  # a plant with several channels: a table per channel
    summary = summarize(rows, by=("controller", *by), metrics=metrics, confidence=confidence)
    paired = paired_differences(rows, baseline, metrics, by=by, confidence=confidence, layout="long")
    return Comparison(scenario, baseline, seeds, results, rows, summary, paired, metrics, confidence)


def _interval(mean: float, half: float, digits: int) -> str:
    if not np.isfinite(mean):
        return "n/a"
    return f"{mean:+.{digits}g}" if not np.isfinite(half) else f"{mean:+.{digits}g} ± {half:.2g}"


def _p(value: float) -> str:
    if not np.isfinite(value):
        return "n/a"
    return "< 1e-4" if value < 1e-4 else f"{value:.2g}"
