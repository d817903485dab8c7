"""Input-constraint metrics per realization: time at a bound and constraint violations.

They complement :func:`toolbox.metrics.tracking_metrics` for studies with input
bounds (``comparisons/constraints/``). The bounds are the study's, not the
controller's: an unconstrained controller is measured against the same bounds
as the constrained ones, so its violations show what ignoring them costs.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .errors import ParameterError
from .validation import check_real

__all__ = ["CONSTRAINT_METRICS", "constraint_metrics", "constraint_table"]

#: Column names, in table order, with a short description (over t = 1 ... T).
CONSTRAINT_METRICS = {
    "time_at_bound": "fraction of steps with u(t) at or beyond u_min/u_max, or |Δu(t)| at or beyond du_max (tolerance tol)",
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


def constraint_table(results, **bounds) -> pd.DataFrame:
    """:func:`constraint_metrics` of a :class:`toolbox.Results` as a DataFrame with
    ``controller`` and ``seed`` columns (one row per realization, in ``results`` order)."""
    m = constraint_metrics(results.u, **bounds)
    return pd.DataFrame({"controller": results.controller, "seed": results.seeds, **m})
