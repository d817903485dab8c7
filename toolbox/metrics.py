"""Tracking metrics per realization (SPEC §5) and Monte Carlo summaries."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["METRICS", "tracking_metrics", "summarize", "mean_interval"]

#: Metric columns, in table order, with a short description.
METRICS = {
    "mean_error": "signed mean of e = y* - y (our reading of the paper's 'mean tracking error')",
    "mae": "mean |e|",
    "rmse": "root mean square of e",
    "iae": "sum of |e| (sample time 1)",
    "ise": "sum of e^2",
    "itae": "sum of t |e|",
    "max_abs_error": "max |e|",
    "tv_u": "total variation of u: sum |u(t) - u(t-1)|",
    "bits": "bits per sample sent over the network (all channels)",
}


def tracking_metrics(t: np.ndarray, y: np.ndarray, y_star: np.ndarray, u: np.ndarray, bits: np.ndarray) -> dict:
    """Metrics of each realization over ``t = 1 ... T``.

    Parameters
    ----------
    t : ndarray, shape (T + 1,)
        Time index ``0 ... T``.
    y, u : ndarray, shape (B, T + 1)
        Output and input (NaN after a divergence, which makes that row's metrics NaN).
    y_star : ndarray, shape (T + 1,) or (B, T + 1)
        Reference.
    bits : ndarray, shape (B,)

    Returns
    -------
    dict of ndarray, each shape (B,), keyed as :data:`METRICS`.
    """
    e = (y_star - y)[:, 1:]
    ae = np.abs(e)
    tt = t[1:]
    return {
        "mean_error": e.mean(axis=1),
        "mae": ae.mean(axis=1),
        "rmse": np.sqrt((e * e).mean(axis=1)),
        "iae": ae.sum(axis=1),
        "ise": (e * e).sum(axis=1),
        "itae": (tt * ae).sum(axis=1),
        "max_abs_error": ae.max(axis=1),
        "tv_u": np.abs(np.diff(u, axis=1)).sum(axis=1),
        "bits": np.asarray(bits, dtype=float),
    }


def mean_interval(values, confidence: float = 0.95) -> tuple[float, float, int]:
    """Mean and half-width of a Student-t confidence interval over the finite values.

    Returns ``(mean, half_width, n)``; the half-width is NaN for fewer than two values.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return float("nan"), float("nan"), 0
    mean = float(x.mean())
    if n < 2:
        return mean, float("nan"), n
    if x.min() == x.max():  # identical runs (a deterministic scenario): exactly no spread
        return mean, 0.0, n
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / np.sqrt(n))
    return mean, half, n


def summarize(table: pd.DataFrame, by=("controller",), metrics=None, confidence: float = 0.95) -> pd.DataFrame:
    """Mean and confidence half-width of each metric per group.

    Diverged realizations are excluded from the means and counted in the
    ``diverged`` column (so nothing is silently dropped).

    Returns
    -------
    DataFrame
        One row per group with ``<metric>_mean``, ``<metric>_ci`` for each metric,
        ``runs`` (realizations in the group) and ``diverged`` (how many diverged).
    """
    metrics = [m for m in (metrics or METRICS) if m in table.columns]
    by = list(by)
    rows = []
    for key, group in table.groupby(by, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(by, key))
        ok = ~group["diverged"].to_numpy(bool) if "diverged" in group else np.ones(len(group), bool)
        for m in metrics:
            mean, half, _ = mean_interval(group[m].to_numpy()[ok], confidence)
            row[f"{m}_mean"], row[f"{m}_ci"] = mean, half
        row["runs"] = len(group)
        row["diverged"] = int((~ok).sum())
        rows.append(row)
    return pd.DataFrame(rows)
