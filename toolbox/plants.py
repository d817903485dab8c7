"""Plants: ``y(t+1) = f(t, y(t), y(t-1), ..., u(t), u(t-1), ...)``, batched.

Every plant advances a whole batch of realizations at once. The simulation loop
keeps time-major histories ``y[k]`` and ``u[k]`` (shape ``(steps + 2, B)``) and
calls :meth:`Plant.step` with them filled through time ``t``; the plant returns
``y(t+1)`` *without* the disturbance, which the loop adds.

The equations of :class:`PaperPlant` and :class:`CubicPlant` are written with a
math namespace argument (``numpy`` by default) so that a model-based controller
can trace the very same expressions with CasADi (:meth:`PaperPlant.regime_one`).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any

import numpy as np

from .errors import ParameterError
from .validation import check_int, set_field

__all__ = ["Plant", "PaperPlant", "CubicPlant", "ControlSystemPlant"]


class Plant(abc.ABC):
    """Base class: a batched discrete-time SISO plant."""

    def start(self, batch: int) -> Any:
        """Return the plant's internal state for a new batch (``None`` for plants that
        are functions of the input/output history alone)."""
        return None

    @abc.abstractmethod
    def step(self, t: int, y: np.ndarray, u: np.ndarray, state: Any) -> np.ndarray:
        """Return ``y(t+1)`` (without disturbance), shape ``(B,)``.

        Parameters
        ----------
        t : int
            Current time; ``y[t]`` and ``u[t]`` are the latest entries.
        y, u : ndarray, shape (steps + 2, B)
            Time-major histories (index = time). Entries before time 1 are 0.
        state : object
            What :meth:`start` returned; stateful plants update it in place.
        """


@dataclasses.dataclass(frozen=True)
class PaperPlant(Plant):
    """The switching plant of the paper's Section 4 (SPEC §2).

    ``t <= switch_time``: ``y(t+1) = 2.5 y(t) y(t-1) / (1 + y(t)^2 + y(t-1)^2)
    + 0.7 sin(0.5 (y(t)+y(t-1))) cos(0.5 (y(t)+y(t-1))) + 1.2 u(t) + 1.4 u(t-1)``;

    ``t > switch_time``: ``y(t+1) = -0.1 y(t) - 0.2 y(t-1) - 0.3 y(t-3)
    + 1.1 u(t) + 1.4 u(t-1) + 0.01 u(t-2)``.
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

    def step(self, t, y, u, state):
        if t <= self.switch_time:
            return self.regime_one(y[t], y[t - 1], u[t], u[t - 1])
        return self.regime_two(y[t], y[t - 1], y[max(t - 3, 0)], u[t], u[t - 1], u[max(t - 2, 0)])


@dataclasses.dataclass(frozen=True)
class CubicPlant(Plant):
    """A benchmark from the MFAC literature: ``y(t+1) = y(t) / (1 + y(t)^2) + u(t)^3``."""

    @staticmethod
    def equation(y0, u0):
        """``y(t) / (1 + y(t)^2) + u(t)^3``."""
        return y0 / (1.0 + y0 * y0) + u0 * u0 * u0

    def step(self, t, y, u, state):
        return self.equation(y[t], u[t])


@dataclasses.dataclass(frozen=True, eq=False)
class ControlSystemPlant(Plant):
    """Adapter for a discrete-time python-control system.

    Accepts an LTI system (``control.ss`` / ``control.tf`` with a timebase
    ``dt``) or a ``control.NonlinearIOSystem`` with one input and one output.
    The state moves as ``x(t+1) = F(t, x(t), u(t))``; the output handed to the
    controller is ``y(t+1) = G(t+1, x(t+1), u(t))``: a direct feed-through term
    sees ``u(t)``, the latest input known at that time. LTI systems run
    vectorized over the batch; nonlinear ones call the system's update
    function once per realization.

    Parameters
    ----------
    system : control.InputOutputSystem
        Discrete-time SISO system (``dt`` True or a positive number).
    x0 : array_like, optional
        Initial state (default zeros).
    """

    system: Any
    x0: Any = None

    def __post_init__(self):
        import control

        sys = self.system
        if isinstance(sys, control.TransferFunction):
            sys = control.ss(sys)
        if not isinstance(sys, control.InputOutputSystem):
            raise ParameterError("system", type(sys).__name__, "a python-control system")
        if not sys.isdtime(strict=True):
            raise ParameterError("system.dt", sys.dt, "a discrete-time system (dt True or > 0)")
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise ParameterError("system", f"{sys.ninputs} inputs, {sys.noutputs} outputs", "a SISO system")
        x0 = np.zeros(sys.nstates) if self.x0 is None else np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.shape != (sys.nstates,):
            raise ParameterError("x0", x0.shape, f"a vector of length {sys.nstates}")
        set_field(self, "system", sys)
        set_field(self, "x0", x0)

    def start(self, batch):
        import control

        x = np.tile(self.x0, (batch, 1))
        if isinstance(self.system, control.StateSpace):
            mats = tuple(np.asarray(m, dtype=float) for m in (self.system.A, self.system.B, self.system.C, self.system.D))
            return _LinearState(x, *mats)
        return _LinearState(x, None, None, None, None)

    def step(self, t, y, u, state):
        u_t = u[t]
        if state.a is not None:
            state.x = state.x @ state.a.T + np.outer(u_t, state.b[:, 0])
            return state.x @ state.c[0] + state.d[0, 0] * u_t
        sys = self.system
        y_next = np.empty(u_t.shape)
        for b, ub in enumerate(u_t):
            ub = np.array([ub])
            state.x[b] = np.asarray(sys.dynamics(t, state.x[b], ub), dtype=float).reshape(-1)
            y_next[b] = np.asarray(sys.output(t + 1, state.x[b], ub), dtype=float).reshape(-1)[0]
        return y_next


@dataclasses.dataclass
class _LinearState:
    """State of a :class:`ControlSystemPlant` run (matrices set for LTI systems only)."""

    x: np.ndarray
    a: np.ndarray | None
    b: np.ndarray | None
    c: np.ndarray | None
    d: np.ndarray | None
