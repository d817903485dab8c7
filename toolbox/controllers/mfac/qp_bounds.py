"""The bounds of the constrained predictive step, one number or one per channel.

``u_min``, ``u_max`` and ``du_max`` are per input, ``y_min`` and ``y_max`` per output:
each is one number for every channel or a sequence of one per channel.
:func:`check_bounds` checks them before the channel counts are known (on
construction), :func:`channel_bounds` expands them to the counts of a plant
(when a run starts), and :class:`ChannelBounds` lays them out along ``ΔU`` (move by
move, input by input) and the predicted outputs (step by step, output by output).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...channels import channel_values, per_channel_field
from ...errors import ParameterError
from ...validation import check_real

__all__ = ["ChannelBounds", "channel_bounds", "check_bounds", "weighted_squares"]


def check_bounds(u_min, u_max, du_max, y_min, y_max, slack_weight) -> None:
    """Raise ParameterError for contradictory or invalid bounds (entry by entry where both
    sides are sequences of one length, or one is a number)."""
    lo_u, hi_u = per_channel_field("u_min", u_min, allow_inf=True), per_channel_field("u_max", u_max, allow_inf=True)
    _check_pair("u_min", lo_u, "u_max", hi_u)
    per_channel_field("du_max", du_max, low=0.0, low_open=True, allow_inf=True)
    lo_y, hi_y = per_channel_field("y_min", y_min, allow_inf=True), per_channel_field("y_max", y_max, allow_inf=True)
    _check_pair("y_min", lo_y, "y_max", hi_y)
    check_real("slack_weight", slack_weight, low=0.0, low_open=True)


def _check_pair(low_name, low, high_name, high) -> None:
    lows, highs = np.atleast_1d(np.asarray(low, dtype=float)), np.atleast_1d(np.asarray(high, dtype=float))
    if lows.size > 1 and highs.size > 1 and lows.size != highs.size:
        raise ParameterError(high_name, high, f"as many values as {low_name} ({lows.size}), or one number")
    for i, (lo, hi) in enumerate(zip(*np.broadcast_arrays(lows, highs))):
        if not lo < hi or lo == math.inf or hi == -math.inf:
            where = "" if lows.size == highs.size == 1 else f" (entry {i})"
            raise ParameterError(low_name, low, f"< {high_name} = {high}{where}")


@dataclasses.dataclass(frozen=True)
class ChannelBounds:
    """The bounds expanded to a plant's channels: ``u_min``, ``u_max``, ``du_max`` ``(nu,)``,
    ``y_min``, ``y_max`` ``(ny,)``."""

    u_min: np.ndarray
    u_max: np.ndarray
    du_max: np.ndarray
    y_min: np.ndarray
    y_max: np.ndarray

    @property
    def output_bounds(self) -> bool:
        """True if any output has a finite soft bound."""
        return bool(np.isfinite(self.y_min).any() or np.isfinite(self.y_max).any())

    @staticmethod
    def columns(values: np.ndarray, repeat: int) -> np.ndarray | None:
        """``values`` once per move (or prediction step), ``(repeat · len(values),)``; None if
        every entry is infinite (no constraint on that side)."""
        if not np.isfinite(values).any():
            return None
        return np.tile(values, repeat)


def channel_bounds(u_min, u_max, du_max, y_min, y_max, ny: int, nu: int) -> ChannelBounds:
    """The bounds checked and expanded to ``ny`` outputs and ``nu`` inputs.

    Raises
    ------
    ParameterError
        A bound out of range, a lower bound not below its upper bound, or a sequence
        whose length is not the number of inputs (``u_min``, ``u_max``, ``du_max``) or
        outputs (``y_min``, ``y_max``).
    """
    check_bounds(u_min, u_max, du_max, y_min, y_max, 1.0)
    return ChannelBounds(channel_values("u_min", u_min, nu, what="input"),
                         channel_values("u_max", u_max, nu, what="input"),
                         channel_values("du_max", du_max, nu, what="input"),
                         channel_values("y_min", y_min, ny, what="output"),
                         channel_values("y_max", y_max, ny, what="output"))


def weighted_squares(lam, du) -> object:
    """The cvxpy term ``lam ||ΔU||^2`` for one weight (as the single-channel problem writes
    it), ``sum_c lam_c ΔU_c^2`` for one weight per column of ``du`` (its last axis)."""
    import cvxpy as cp

    if np.ndim(lam) == 0:
        return lam * cp.sum_squares(du)
    return cp.sum_squares(cp.multiply(np.broadcast_to(np.sqrt(lam), du.shape), du))
