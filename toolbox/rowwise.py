"""Sums and products over a small axis that keep each realization's row to itself.

A reduction or a BLAS product over the batch (``x @ m``, ``einsum``, ``sum(axis=1)``)
may pick its summation order (pairwise, vectorized, blocked) by the batch size and
the memory layout, so one realization's last bits would depend on the others in its
batch. The functions here add the terms of a small axis (a window, a state vector)
one at a time, always in the same order, with elementwise operations over the batch:
a row's numbers are then the same in a batch of any size. The axis they loop over is
short, so the Python loop costs less than the products it replaces.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["ordered_sum", "rows_dot", "rows_times"]


def ordered_sum(terms: Iterable[np.ndarray]) -> np.ndarray:
    """``terms[0] + terms[1] + ...``, added up in that order, as a new array.

    ``terms`` is any iterable of arrays (the rows of a 2-D array: ``ordered_sum(x.T)``
    is ``x.sum(axis=1)`` in column order), at least one.
    """
    it = iter(terms)
    first = next(it)
    second = next(it, None)
    if second is None:
        return np.array(first, dtype=float, copy=True)
    out = first + second
    for term in it:
        out += term
    return out


def rows_dot(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``x @ v`` for ``x`` of shape ``(B, n)`` and ``v`` of shape ``(n,)``: shape ``(B,)``."""
    return ordered_sum(x[:, i] * v[i] for i in range(v.size))


def rows_times(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``x @ m`` for ``x`` of shape ``(B, n)`` and ``m`` of shape ``(n, k)``: shape ``(B, k)``."""
    return ordered_sum(x[:, i : i + 1] * m[i] for i in range(m.shape[0]))
