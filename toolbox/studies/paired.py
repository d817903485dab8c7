"""Paired differences against a baseline controller, seed by seed.

Every controller of a study meets the same attack and disturbance realization for a
given seed, so the per-seed difference ``metric(controller) - metric(baseline)``
removes the realization-to-realization spread that dominates the unpaired intervals.
:func:`paired_differences` summarises it per group (scenario, grid point): the mean
difference, its 95 % Student-t interval, the paired t-test and the Wilcoxon
signed-rank test (the rank test is the one to trust when one side has a heavy tail).
A pair counts only if neither run diverged; the pairs left out are counted.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..errors import ParameterError
from ..metrics import mean_interval

__all__ = ["paired_differences", "paired_table"]


def paired_differences(runs: pd.DataFrame, baseline: str, metrics: Sequence[str] = ("mae",),
                       by: Sequence[str] = ("scenario",), confidence: float = 0.95) -> pd.DataFrame:
    """Per-seed differences of every controller against ``baseline``.

    Parameters
    ----------
    runs : DataFrame
        One row per run with ``controller``, ``seed``, ``diverged``, the ``by``
        columns and the metrics (``StudyOutput.runs`` or ``Results.metrics()``).
    baseline : str
        The controller label the others are compared with.
    metrics : sequence of str
        Metric columns to difference.
    by : sequence of str
        Columns that define a group (the seeds are paired within a group).
    confidence : float
        Level of the interval on the mean difference.

    Returns
    -------
    DataFrame
        One row per group and controller (the baseline left out) with ``pairs`` (pairs
        where neither run diverged), ``excluded`` (pairs left out), and for each metric
        ``<m>_diff``, ``<m>_ci`` (half-width), ``<m>_t_p`` (paired t-test) and
        ``<m>_wilcoxon_p`` (signed-rank test; NaN when every difference is 0).
    """
    from scipy import stats  # scipy.stats costs half a second to import: only when used

    by = list(by)
    missing = [c for c in [*by, "controller", "seed", "diverged", *metrics] if c not in runs.columns]
    if missing:
        raise ParameterError("runs", f"columns {sorted(runs.columns)}", f"a table with the columns {missing}")
    if baseline not in set(runs["controller"]):
        raise ParameterError("baseline", baseline, f"one of the controllers {sorted(set(runs['controller']))}")
    rows = []
    groups = runs.groupby(by, sort=False) if by else [((), runs)]
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        base = group[group["controller"] == baseline].set_index("seed")
        for label, other in group.groupby("controller", sort=False):
            if label == baseline:
                continue
            other = other.set_index("seed")
            seeds = other.index.intersection(base.index)
            ok = ~(other.loc[seeds, "diverged"].to_numpy(bool) | base.loc[seeds, "diverged"].to_numpy(bool))
            row = dict(zip(by, key)) | {"controller": label, "baseline": baseline, "pairs": int(ok.sum()),
                                        "excluded": int((~ok).sum())}
            for m in metrics:
                d = other.loc[seeds, m].to_numpy(float)[ok] - base.loc[seeds, m].to_numpy(float)[ok]
                mean, half, _ = mean_interval(d, confidence)
                row[f"{m}_diff"], row[f"{m}_ci"] = mean, half
                spread = d.size > 1 and d.std() > 0
                row[f"{m}_t_p"] = float(stats.ttest_1samp(d, 0.0).pvalue) if spread else float("nan")
                row[f"{m}_wilcoxon_p"] = float(stats.wilcoxon(d).pvalue) if d.size > 1 and np.any(d != 0) \
                    else float("nan")
            rows.append(row)
    return pd.DataFrame(rows)


def paired_table(paired: pd.DataFrame, metrics: Sequence[str] = ("mae",), tests: Sequence[str] = ("mae",),
                 by: Sequence[str] = ("scenario",)) -> pd.DataFrame:
    """A display frame of :func:`paired_differences`: ``diff ± ci`` per metric, and the
    two p-values for the metrics in ``tests``."""
    out = paired[[*by, "controller"]].copy()
    for m in metrics:
        out[f"Δ{m}"] = [_pm(a, b) for a, b in zip(paired[f"{m}_diff"], paired[f"{m}_ci"])]
        if m in tests:
            out[f"{m} t p"] = [_p(p) for p in paired[f"{m}_t_p"]]
            out[f"{m} Wilcoxon p"] = [_p(p) for p in paired[f"{m}_wilcoxon_p"]]
    out["pairs"] = paired["pairs"]
    out["excluded"] = paired["excluded"]
    return out


def _pm(mean: float, half: float) -> str:
    if not np.isfinite(mean):
        return "n/a"
    sign = "+" if mean > 0 else ""
    return f"{sign}{mean:.3g} ± {half:.2g}" if np.isfinite(half) else f"{sign}{mean:.3g}"


def _p(p: float) -> str:
    return "n/a" if not np.isfinite(p) else f"{p:.1g}"
