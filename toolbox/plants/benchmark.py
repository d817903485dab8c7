"""Benchmark plants: the paper's switching plant and a cubic plant of the MFAC literature.

Their equations are written with a math namespace argument (``numpy`` by default)
so that a model-based controller can trace the very same expressions with CasADi
(:meth:`PaperPlant.regime_one`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..registry import register
from ..validation import check_int, set_field
from .base import HistoryPlant

__all__ = ["PaperPlant", "CubicPlant"]


@register
@dataclasses.dataclass(frozen=True)
class PaperPlant(HistoryPlant):
    """The switching plant of the paper's Section 4 (see the theory page).

    ``t <= switch_time``: ``y(t+1) = 2.5 y(t) y(t-1) / (1 + y(t)^2 + y(t-1)^2)
    + 0.7 sin(0.5 (y(t)+y(t-1))) cos(0.5 (y(t)+y(t-1))) + 1.2 u(t) + 1.4 u(t-1)``;

    ``t > switch_time``: ``y(t+1) = -0.1 y(t) - 0.2 y(t-1) - 0.3 y(t-3)
    + 1.1 u(t) + 1.4 u(t-1) + 0.01 u(t-2)``.

    Parameters
    ----------
    switch_time : int
        The last time of the first regime, >= 0 (the paper's is 500).
    """

    switch_time: int = 500

    def __post_init__(self):
        set_field(self, "switch_time", check_int("switch_time", self.switch_time, low=0))

    @staticmethod
    def regime_one(y0, y1, u0, u1, xp=np):
        """First regime, from ``y(t), y(t-1), u(t), u(t-1)``; ``xp`` supplies sin/cos."""
        s = 0.5 * (y0 + y1)
        return 2.5 * y0 * y1 / (1.0 + y0 * y0 + y1 * y1) + 0.7 * xp.sin(s) * xp.cos(s) + 1.2 * u0 + 1.4 * u1

    @staticmethod
    def regime_two(y0, y1, y3, u0, u1, u2):
        """Second regime, from ``y(t), y(t-1), y(t-3), u(t), u(t-1), u(t-2)``."""
        return -0.1 * y0 - 0.2 * y1 - 0.3 * y3 + 1.1 * u0 + 1.4 * u1 + 0.01 * u2

    def step(self, t, y, u) -> np.ndarray:
        if t <= self.switch_time:
            return self.regime_one(y[t], y[t - 1], u[t], u[t - 1])
        return self.regime_two(y[t], y[t - 1], y[max(t - 3, 0)], u[t], u[t - 1], u[max(t - 2, 0)])


@register
@dataclasses.dataclass(frozen=True)
class CubicPlant(HistoryPlant):
    """A benchmark from the MFAC literature: ``y(t+1) = y(t) / (1 + y(t)^2) + u(t)^3``."""

    @staticmethod
    def equation(y0, u0):
        """``y(t) / (1 + y(t)^2) + u(t)^3``."""
        return y0 / (1.0 + y0 * y0) + u0 * u0 * u0

    def step(self, t, y, u) -> np.ndarray:
        return self.equation(y[t], u[t])
