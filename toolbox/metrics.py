"""Metrics per realization and Monte Carlo summaries.

* :func:`tracking_metrics` — tracking error, input variation and bits of each run
  (the metrics page of the docs defines each);
* :func:`constraint_metrics` — time at an input bound and constraint violations,
  measured against a study's bounds (an unconstrained controller is measured against
  the same bounds, so its violations show what ignoring them costs);
* :func:`fallback_counts` — steps at which an optimizer-based controller applied a
  fallback (the shared ``fallback`` record);
* :func:`summarize` and :func:`mean_interval` — mean and 95 % interval over runs.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .errors import ParameterError
from .validation import check_real

__all__ = ["METRICS", "CONSTRAINT_METRICS", "OVERALL", "tracking_metrics", "channel_metrics", "rows_per_run",
           "constraint_metrics", "channel_constraint_metrics", "constraint_table",
           "fallback_counts", "summarize", "mean_interval"]

#: Metric columns, in table order, with a short description.
METRICS = {
    "mean_error": "signed mean of e = y* - y (our reading of the paper's 'mean tracking error')",
    "mae": "mean |e|",
    "rmse": "root mean square of e",
    "iae": "integral of |e|: sum of |e| times the sample time dt",
    "ise": "integral of e^2: sum of e^2 times dt",
    "itae": "integral of t |e|: sum of t |e| times dt (t = k dt)",
    "max_abs_error": "max |e|",
    "tv_u": "total variation of u: sum |u(t) - u(t-1)|",
    "bits": "bits per sample sent over the network (all channels)",
}


def tracking_metrics(t: np.ndarray, y: np.ndarray, y_star: np.ndarray, u: np.ndarray, bits: np.ndarray,
                     dt: float = 1.0) -> dict:
    """Metrics of each realization over the steps ``k = 1 ... T``.

    Parameters
    ----------
    t : ndarray, shape (T + 1,)
        Time of each step, ``k * dt``.
    y, u : ndarray, shape (B, T + 1)
        Output and input (NaN after a divergence, which makes that row's metrics NaN).
    y_star : ndarray, shape (T + 1,) or (B, T + 1)
        Reference.
    bits : ndarray, shape (B,)
    dt : float
        Sample time: the integrals IAE, ISE and ITAE are sums times ``dt``.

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
        "iae": ae.sum(axis=1) * dt,
        "ise": (e * e).sum(axis=1) * dt,
        "itae": (tt * ae).sum(axis=1) * dt,
        "max_abs_error": ae.max(axis=1),
        "tv_u": np.abs(np.diff(u, axis=1)).sum(axis=1),
        "bits": np.asarray(bits, dtype=float),
    }


#: The ``channel`` label of the rows that sum up every channel of a run with several.
OVERALL = "all"


def rows_per_run(ny: int, nu: int) -> int:
    """Rows of a metrics table per realization: 1 for one output and one input, else one
    per channel and one for all (:func:`channel_metrics`)."""
    return 1 if (ny, nu) == (1, 1) else max(ny, nu) + 1


def channel_metrics(t: np.ndarray, y: np.ndarray, y_star: np.ndarray, u: np.ndarray, channel_bits: np.ndarray,
                    dt: float = 1.0) -> tuple[list[str], dict]:
    """The metrics of each channel and of all channels together, for a run with several.

    Row ``c`` of each metric is output channel ``c``'s tracking metrics, the total
    variation of input ``c`` and the bits of output ``c``'s packets (NaN where the plant
    has no output or input ``c``). The overall column (:data:`OVERALL`) takes every
    output channel's error together: the means and the maximum over channels and time,
    the integrals summed over channels, ``tv_u`` summed over the inputs, ``bits`` over
    the outputs (what one sample of the whole plant costs).

    Parameters
    ----------
    t : ndarray, shape (T + 1,)
    y : ndarray, shape (B, T + 1, ny)
    y_star : ndarray, shape (T + 1, ny) or (B, T + 1, ny)
    u : ndarray, shape (B, T + 1, nu)
    channel_bits : ndarray, shape (B, ny)
    dt : float

    Returns
    -------
    labels : list of str
        ``"0" ... str(max(ny, nu) - 1)`` and :data:`OVERALL`.
    metrics : dict of ndarray, each shape (B, len(labels)), keyed as :data:`METRICS`.
    """
    b, _, ny = y.shape
    nu = u.shape[2]
    width = max(ny, nu)
    e = (y_star - y)[:, 1:]
    ae = np.abs(e)
    tt = t[1:, None]
    tv = np.abs(np.diff(u, axis=1)).sum(axis=1)
    per_output = {
        "mean_error": (e.mean(axis=1), e.mean(axis=(1, 2))),
        "mae": (ae.mean(axis=1), ae.mean(axis=(1, 2))),
        "rmse": (np.sqrt((e * e).mean(axis=1)), np.sqrt((e * e).mean(axis=(1, 2)))),
        "iae": (ae.sum(axis=1) * dt, ae.sum(axis=(1, 2)) * dt),
        "ise": ((e * e).sum(axis=1) * dt, (e * e).sum(axis=(1, 2)) * dt),
        "itae": ((tt * ae).sum(axis=1) * dt, (tt * ae).sum(axis=(1, 2)) * dt),
        "max_abs_error": (ae.max(axis=1), ae.max(axis=(1, 2))),
        "bits": (channel_bits, channel_bits.sum(axis=1)),
    }
    out = {}
    for name in METRICS:
        column = np.full((b, width + 1), np.nan)
        each, overall = (tv, tv.sum(axis=1)) if name == "tv_u" else per_output[name]
        column[:, : each.shape[1]] = each
        column[:, width] = overall
        out[name] = column
    return [*(str(c) for c in range(width)), OVERALL], out


#: Column names, in table order, with a short description (over t = 1 ... T).
CONSTRAINT_METRICS = {
    "time_at_bound": "fraction of steps with u(t) at or beyond u_min/u_max, or |Δu(t)| at or beyond du_max "
                     "(tolerance tol)",
    "violations": "number of steps at which u(t) or Δu(t) breaks a hard bound by more than tol",
    "max_violation": "largest amount by which u(t) or |Δu(t)| exceeds its bound (0 if never)",
}


def constraint_metrics(
    u: np.ndarray,
    *,
    u_min: float = -math.inf,
    u_max: float = math.inf,
    du_max: float = math.inf,
    tol: float = 1e-6,
) -> dict[str, np.ndarray]:
    """Constraint metrics of each realization over ``t = 1 ... T``.

    Parameters
    ----------
    u : ndarray, shape (B, T + 1)
        Applied inputs, realization first (``Results.u``); ``Δu(t) = u(t) - u(t-1)``.
        NaN after a divergence makes that row's metrics NaN.
    u_min, u_max, du_max : float
        The study's bounds (infinite: not checked).
    tol : float
        Absolute tolerance: a value within ``tol`` of a bound is *at* it; one beyond
        it by more than ``tol`` *violates* it.

    Returns
    -------
    dict of ndarray, each shape (B,), keyed as :data:`CONSTRAINT_METRICS`.
    """
    u_min = check_real("u_min", u_min, allow_inf=True)
    u_max = check_real("u_max", u_max, allow_inf=True)
    du_max = check_real("du_max", du_max, low=0.0, low_open=True, allow_inf=True)
    tol = check_real("tol", tol, low=0.0)
    if u_min >= u_max:
        raise ParameterError("u_min", u_min, f"< u_max = {u_max}")
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] < 2:
        raise ParameterError("u", u.shape, "an array of shape (B, T + 1) with T >= 1")
    du = np.abs(np.diff(u, axis=1))
    uu = u[:, 1:]
    with np.errstate(invalid="ignore"):
        excess = np.maximum.reduce([uu - u_max, u_min - uu, du - du_max, np.zeros_like(uu)])
    excess = np.where(np.isnan(uu) | np.isnan(du), np.nan, excess)
    at = (uu >= u_max - tol) | (uu <= u_min + tol) | (du >= du_max - tol)
    bad = np.isnan(excess).any(axis=1)
    out = {
        "time_at_bound": at.mean(axis=1),
        "violations": (excess > tol).sum(axis=1).astype(float),
        "max_violation": excess.max(axis=1),
    }
    for v in out.values():
        v[bad] = np.nan
    return out


def per_input_bounds(bounds: dict, nu: int) -> list[dict]:
    """The bounds of each of ``nu`` inputs: a number is every input's, a sequence one per input.

    Raises
    ------
    ParameterError
        A sequence of another length than ``nu``.
    """
    out = [{} for _ in range(nu)]
    for key, value in bounds.items():
        if key != "tol" and np.ndim(value) == 1:
            if len(value) != nu:
                # tolist(): the message shows 1.0, not np.float64(1.0), for an array
                raise ParameterError(key, tuple(np.asarray(value).tolist()), f"a number, or one per input ({nu})")
            for c in range(nu):
                out[c][key] = value[c]
        else:
            for c in range(nu):
                out[c][key] = value
    return out


def channel_constraint_metrics(u: np.ndarray, width: int, **bounds) -> dict[str, np.ndarray]:
    """:func:`constraint_metrics` of each input of a run with several channels, laid out as
    :func:`channel_metrics`' rows: column ``c`` input ``c`` (NaN past the last input), the
    last column all inputs together (the fraction of steps with any input at a bound, the
    violations summed, the largest violation).

    Parameters
    ----------
    u : ndarray, shape (B, T + 1, nu)
    width : int
        Channel columns before the overall one (``max(ny, nu)``).
    **bounds
        ``u_min``, ``u_max``, ``du_max``, ``tol`` as :func:`constraint_metrics` takes them: a
        number (the same for every input) or, for the three bounds, one per input
        (:func:`per_input_bounds`).

    Returns
    -------
    dict of ndarray, each shape (B, width + 1), keyed as :data:`CONSTRAINT_METRICS`.
    """
    u = np.asarray(u, dtype=float)
    inputs = per_input_bounds(bounds, u.shape[2])
    each = [constraint_metrics(u[:, :, c], **inputs[c]) for c in range(u.shape[2])]
    tol = bounds.get("tol", 1e-6)
    b = u.shape[0]
    out = {name: np.full((b, width + 1), np.nan) for name in CONSTRAINT_METRICS}
    for c, metrics in enumerate(each):
        for name, values in metrics.items():
            out[name][:, c] = values
    du = np.abs(np.diff(u, axis=1))
    uu = u[:, 1:]
    low, high, step = (np.array([i.get(k, d) for i in inputs], dtype=float)
                       for k, d in (("u_min", -math.inf), ("u_max", math.inf), ("du_max", math.inf)))
    at = ((uu >= high - tol) | (uu <= low + tol) | (du >= step - tol)).any(axis=2)
    bad = np.isnan(uu).any(axis=(1, 2))
    out["time_at_bound"][:, width] = np.where(bad, np.nan, at.mean(axis=1))
    out["violations"][:, width] = sum(m["violations"] for m in each)
    out["max_violation"][:, width] = np.max([m["max_violation"] for m in each], axis=0)
    return out


def fallback_counts(results) -> np.ndarray:
    """Per realization, the steps at which an optimizer-based controller applied anything
    but its solution as it was (``fallback`` > 0: projected, the last plan, law (22),
    hold; :class:`toolbox.controllers.solvers.Fallback`), as floats.

    All NaN for a controller without the ``fallback`` record (no optimizer).
    """
    fallback = results.signals.get("fallback")
    if fallback is None:
        return np.full(len(results.seeds), np.nan)
    return (np.asarray(fallback) > 0).sum(axis=1).astype(float)


def constraint_table(results, **bounds) -> pd.DataFrame:
    """:func:`constraint_metrics` of a :class:`toolbox.Results` as a DataFrame with
    ``controller`` and ``seed`` columns (one row per realization, in ``results`` order)."""
    m = constraint_metrics(results.u, **bounds)
    return pd.DataFrame({"controller": results.controller, "seed": results.seeds, **m})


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
    from scipy import stats  # scipy.stats costs half a second to import: only when needed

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
