"""A law designed in deviation variables, run on a plant's absolute signals.

A law designed on a linearization (LQI on ``linearized()``, PID from its AMIGO fit)
works in the deviations from the operating point: ``y - y_op``, ``u - u_op``. On the
plant itself (the quadruple tank at 6 V of level and 3 V of pump voltage) it must see
those deviations and its input must be shifted back, or it starts by driving the input
to where the deviation model puts zero (for the tank: the pumps off).
:class:`OperatingPointLaw` does the shift around any law:

.. math::

    u(t) = u_{op} + \\mathrm{law}(\\hat y - y_{op},\\; \\Delta \\hat y,\\; u - u_{op},\\; y^* - y_{op})

(``Δŷ`` is a difference, so it is not shifted; the arrival flags pass through). The
inner law's bounds are in deviations too: a pump in ``[0, v_max]`` at ``u_op = 3`` is
``u_min = -3``, ``u_max = v_max - 3`` for the inner law. The shifted histories are the
run's own preallocated arrays, filled one row per step (the rows the loop filled since
the last step), so a step costs two row subtractions more than the inner law's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..registry import register
from ..validation import set_field
from .base import Controller, Law, LawRun, start_law

__all__ = ["OperatingPointLaw", "OperatingPointRun", "at_operating_point"]


def _point(name: str, value: Any) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number or one per channel") from None
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "a finite number or one finite number per channel")
    return tuple(float(v) for v in arr)


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class OperatingPointLaw(Law):
    """``law`` run in the deviations from an operating point ``(y_op, u_op)`` (see the module docs).

    Parameters
    ----------
    law : Law
        The law, designed in deviation variables (its bounds in deviations too).
    y_op : float or sequence of float
        The outputs at the operating point: a number, or one per output.
    u_op : float or sequence of float
        The inputs at the operating point: a number, or one per input.

    Raises
    ------
    ParameterError
        ``law`` not a law; a non-finite point; at the start of a run, a point of
        another length than the plant's channels (a number is every channel's).
    """

    law: Law
    y_op: Any = 0.0
    u_op: Any = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.law, Law):
            raise ParameterError("law", self.law, "a toolbox.controllers.Law (the law in deviation variables)")
        set_field(self, "y_op", _point("y_op", self.y_op))
        set_field(self, "u_op", _point("u_op", self.u_op))

    @property
    def horizon(self) -> int:
        return self.law.horizon

    def check_channels(self, ny: int, nu: int) -> None:
        self.law.check_channels(ny, nu)
        for name, value, count, what in (("y_op", self.y_op, ny, "output"), ("u_op", self.u_op, nu, "input")):
            if len(value) not in (1, count):
                raise ParameterError(name, value, f"one number, or one per {what} ({count})")

    def start(self, batch: int, steps: int, ny: int = 1, nu: int = 1) -> OperatingPointRun:
        self.check_channels(ny, nu)
        return OperatingPointRun(self, start_law(self.law, batch, steps, ny=ny, nu=nu), batch, steps, ny, nu)


class OperatingPointRun(LawRun):
    """The inner law's run behind the shift: its own deviation histories, filled as the loop fills its."""

    def __init__(self, law: OperatingPointLaw, inner: LawRun, batch: int, steps: int, ny: int, nu: int):
        self.inner = inner
        self.channel_axis = getattr(inner, "channel_axis", False)
        single = (ny, nu) == (1, 1) and not self.channel_axis
        self._y_op = np.asarray(law.y_op[0] if single else np.broadcast_to(law.y_op, (ny,)), dtype=float)
        self._u_op = np.asarray(law.u_op[0] if single else np.broadcast_to(law.u_op, (nu,)), dtype=float)
        tail = () if single else (ny,)
        self._y = np.zeros((steps + 1, batch) + tail)
        self._u = np.zeros((steps + 2, batch) + (() if single else (nu,)))
        self._y_star: np.ndarray | None = None
        self._y_star_of: np.ndarray | None = None
        self._y_done = self._u_done = -1  # the last rows shifted

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        # Rows up to t of y_hat, up to t - 1 of u, are filled (the contract); shift the new ones.
        if t > self._y_done:
            np.subtract(y_hat[self._y_done + 1 : t + 1], self._y_op, out=self._y[self._y_done + 1 : t + 1])
            self._y_done = t
        if t - 1 > self._u_done:
            np.subtract(u[self._u_done + 1 : t], self._u_op, out=self._u[self._u_done + 1 : t])
            self._u_done = t - 1
        if y_star is not self._y_star_of:  # the reference is the loop's one array: shifted once
            self._y_star, self._y_star_of = np.asarray(y_star) - self._y_op, y_star
        return self.inner.step(t, self._y, dy_hat, self._u, self._y_star, arrived) + self._u_op

    def signals(self) -> dict[str, np.ndarray]:
        return self.inner.signals()


def at_operating_point(controller: Controller, y_op: Any, u_op: Any, label: str | None = None) -> Controller:
    """``controller`` with its law run in the deviations from ``(y_op, u_op)``: the same receiver,
    the same label unless ``label`` is given."""
    if not isinstance(controller, Controller):
        raise ParameterError("controller", controller, "a toolbox.controllers.Controller")
    return Controller(law=OperatingPointLaw(law=controller.law, y_op=y_op, u_op=u_op), receiver=controller.receiver,
                      label=controller.label if label is None else label)
