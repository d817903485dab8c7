"""The plant contract: ``y(t+1) = f(t, y(t), y(t-1), ..., u(t), u(t-1), ...)``, batched.

Every plant advances a whole batch of realizations at once. The simulation loop
keeps time-major histories ``y[k]`` and ``u[k]`` (shape ``(steps + 2, B)``) and
calls :meth:`Plant.step` with them filled through time ``t``; the plant returns
``y(t+1)`` *without* the disturbance, which the loop adds, as an array of shape
``(B,)`` (anything else is an error, never broadcast). Until the scenario's first
step the output history holds :meth:`Plant.initial_output` (0 by default).
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

__all__ = ["Plant"]


class Plant(abc.ABC):
    """Base class: a batched discrete-time SISO plant.

    Subclass it (a frozen dataclass whose fields are the plant's parameters) and
    implement :meth:`step`; stateful plants also implement :meth:`start`.
    :func:`toolbox.register` makes it a ``kind`` study files can name.
    """

    registry_slot: ClassVar[str] = "plant"

    @property
    def sample_time(self) -> float:
        """Time between two steps, in the unit results report time in (default 1:
        time is the step index). Integrals such as IAE are sums times this."""
        return 1.0

    def initial_output(self, t: int, state: Any) -> np.ndarray | float:
        """The output before the controller acts, ``y(0) ... y(t)`` with ``t`` the
        scenario's first step: a scalar or shape ``(B,)`` (default 0). ``state`` is
        what :meth:`start` returned."""
        return 0.0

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
            Time-major histories (index = time). Entries up to the first step hold
            :meth:`initial_output`; inputs before it are 0.
        state : object
            What :meth:`start` returned; stateful plants update it in place.
        """
