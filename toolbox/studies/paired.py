"""Paired differences against a baseline controller, seed by seed.

Every controller of a study meets the same attack and disturbance realization for a
given seed, so the per-seed difference ``metric(controller) - metric(baseline)``
removes the realization-to-realization spread that dominates the unpaired intervals.
:func:`paired_differences` summarises it per group (scenario, grid point): the mean
difference, its 95 % Student-t interval, the paired t-test and the Wilcoxon
signed-rank test (the rank test is the one to trust when one side has a heavy tail).
A pair counts only if neither run diverged; the pairs left out are counted. One row per
group and controller (``layout="wide"``: the ablation's tables) or per group, controller
and metric (``layout="long"``: :func:`toolbox.compare`'s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..errors import ParameterError
from ..metrics import mean_interval
from ..validation import check_real
from .tables import format_intervals

__all__ = ["paired_differences", "paired_table", "PAIRED_COLUMNS"]

#: Columns of :func:`paired_differences` with ``layout="long"`` (after the ``by`` columns).
PAIRED_COLUMNS = {
    "controller": "the controller compared",
    "baseline": "the controller it is compared with",
    "metric": "the metric",
    "pairs": "seeds where neither run diverged and both values are finite",
    "excluded": "seeds left out",
    "baseline_mean": "the baseline's mean over the pairs",
    "difference": "mean of (controller - baseline) over the pairs",
    "ci": "half-width of its confidence interval (Student t)",
    "ci_low": "difference - ci",
    "ci_high": "difference + ci",
    "relative": "difference / |baseline_mean|",
    "p_t": "two-sided paired t-test (scipy.stats.ttest_rel); NaN if every difference is the same",
    "p_wilcoxon": "two-sided Wilcoxon signed-rank test (scipy.stats.wilcoxon); NaN if every difference is 0",
}


def paired_differences(runs: pd.DataFrame, baseline: str, metrics: Sequence[str] = ("mae",),
                       by: Sequence[str] = ("scenario",), confidence: float = 0.95, *,
                       controllers: Sequence[str] | None = None, layout: str = "wide") -> pd.DataFrame:
    """Per-seed differences of every controller against ``baseline``.

    Parameters
    ----------
    runs : DataFrame
        One row per run with ``controller``, ``seed``, the ``by`` columns, the metrics
        and ``diverged`` (``StudyOutput.runs`` or ``Results.metrics()``; without a
        ``diverged`` column no run counts as diverged).
    baseline : str
        The controller label the others are compared with.
    metrics : sequence of str
        Metric columns to difference.
    by : sequence of str
        Columns that define a group (the seeds are paired within a group); ``()`` for
        one group.
    confidence : float
        Level of the interval on the mean difference, in (0, 1).
    controllers : sequence of str, optional
        The controllers compared (default: every one but the baseline, in order of
        appearance).
    layout : {"wide", "long"}
        ``"wide"``: one row per group and controller, a set of columns per metric;
        ``"long"``: one row per group, controller and metric (:data:`PAIRED_COLUMNS`).

    Returns
    -------
    DataFrame
        ``"wide"``: the ``by`` columns, ``controller``, ``baseline``, ``pairs`` (pairs
        where neither run diverged), ``excluded`` (pairs left out), and for each metric
        ``<m>_diff``, ``<m>_ci`` (half-width), ``<m>_t_p`` (paired t-test) and
        ``<m>_wilcoxon_p`` (signed-rank test; NaN when every difference is 0).
        ``"long"``: the ``by`` columns and :data:`PAIRED_COLUMNS`. A pair whose metric
        is not finite (NaN) is left out of that metric's numbers.

    Raises
    ------
    ParameterError
        A missing column, an unknown baseline or controller, a seed repeated within a
        controller and group, a confidence outside (0, 1) or an unknown layout.
    """
    confidence = check_real("confidence", confidence, low=0.0, high=1.0, low_open=True, high_open=True)
    if layout not in ("wide", "long"):
        raise ParameterError("layout", layout, "'wide' or 'long'")
    by, metrics = list(by), list(metrics)
    missing = [c for c in [*by, "controller", "seed", *metrics] if c not in runs.columns]
    if missing:
        raise ParameterError("runs", f"columns {sorted(runs.columns)}", f"a table with the columns {missing}")
    names = list(dict.fromkeys(runs["controller"]))
    if baseline not in names:
        raise ParameterError("baseline", baseline, f"one of the controllers {names}")
    unknown = [c for c in controllers or () if c not in names]
    if unknown:
        raise ParameterError("controllers", unknown, f"controllers of the table {names}")
    if "diverged" not in runs.columns:
        runs = runs.assign(diverged=False)
    rows = []
    groups = runs.groupby(by, sort=False) if by else [((), runs)]
    for key, group in groups:
        key = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        tables = {label: _by_seed(label, table) for label, table in group.groupby("controller", sort=False)}
        base = tables.get(baseline)
        chosen = [c for c in tables if c != baseline] if controllers is None else list(controllers)
        for label in chosen:
            if base is None or label not in tables:
                continue
            other = tables[label]
            seeds = other.index.intersection(base.index)
            ok = ~(other.loc[seeds, "diverged"].to_numpy(bool) | base.loc[seeds, "diverged"].to_numpy(bool))
            wide = key | {"controller": label, "baseline": baseline, "pairs": int(ok.sum()),
                          "excluded": int((~ok).sum())}
            for m in metrics:
                stats_m = _difference(other.loc[seeds, m].to_numpy(float), base.loc[seeds, m].to_numpy(float),
                                      ok, confidence)
                if layout == "long":
                    rows.append(key | {"controller": label, "baseline": baseline, "metric": m} | stats_m)
                else:
                    wide |= {f"{m}_diff": stats_m["difference"], f"{m}_ci": stats_m["ci"],
                             f"{m}_t_p": stats_m["p_t"], f"{m}_wilcoxon_p": stats_m["p_wilcoxon"]}
            if layout == "wide":
                rows.append(wide)
    if layout == "long":
        return pd.DataFrame(rows, columns=[*by, *PAIRED_COLUMNS])
    return pd.DataFrame(rows)


def _by_seed(label: str, table: pd.DataFrame) -> pd.DataFrame:
    if table["seed"].duplicated().any():
        raise ParameterError("runs", f"controller {label!r}", "one run per seed and group (a seed is there twice)")
    return table.set_index("seed")


def _difference(a: np.ndarray, b: np.ndarray, ok: np.ndarray, confidence: float) -> dict[str, float]:
    """The numbers of one metric over the pairs ``ok`` where both values are finite."""
    keep = ok & np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    d = a - b
    mean, half, n = mean_interval(d, confidence)
    base_mean = float(b.mean()) if n else math.nan
    p_t = p_w = math.nan
    if n > 1:
        from scipy import stats  # scipy.stats costs half a second to import: only when used

        p_t = math.nan if np.all(d == d[0]) else float(stats.ttest_rel(a, b).pvalue)
        p_w = math.nan if np.all(d == 0) else float(stats.wilcoxon(a, b).pvalue)
    return {"pairs": n, "excluded": int(ok.size - n), "baseline_mean": base_mean, "difference": mean, "ci": half,
            "ci_low": mean - half, "ci_high": mean + half,
            "relative": mean / abs(base_mean) if n and base_mean != 0 else math.nan, "p_t": p_t, "p_wilcoxon": p_w}


def paired_table(paired: pd.DataFrame, metrics: Sequence[str] = ("mae",), tests: Sequence[str] = ("mae",),
                 by: Sequence[str] = ("scenario",)) -> pd.DataFrame:
    """A display frame of :func:`paired_differences`: ``diff ± ci`` per metric, and the
    two p-values for the metrics in ``tests``."""
    out = paired[[*by, "controller"]].copy()
    for m in metrics:
        out[f"Δ{m}"] = format_intervals(paired[f"{m}_diff"], paired[f"{m}_ci"], digits=3, signed=True)
        if m in tests:
            out[f"{m} t p"] = [_p(p) for p in paired[f"{m}_t_p"]]
            out[f"{m} Wilcoxon p"] = [_p(p) for p in paired[f"{m}_wilcoxon_p"]]
    out["pairs"] = paired["pairs"]
    out["excluded"] = paired["excluded"]
    return out


def _p(p: float) -> str:
    return "n/a" if not np.isfinite(p) else f"{p:.1g}"
