"""The controller contract: a frozen configuration that starts a batched run.

A controller is *described* by a frozen dataclass (its parameters and its
receiver) and *run* by the object its :meth:`Controller.start` returns. The
simulation loop (:func:`toolbox.simulate`) owns the time loop and the histories;
each step it hands the run the received signals and asks for ``u(t)``.

Histories are **time-major** arrays, ``(time, batch)``, so that the column the
loop touches at step ``t`` (``y_hat[t]``) is contiguous in memory:

* ``y_hat[k]``, ``dy_hat[k]``: what the receiver delivered at time ``k``
  (filled for ``k <= t``), shape ``(steps + 1, B)``;
* ``u[k]``: the inputs applied so far (filled for ``k <= t - 1``), shape
  ``(steps + 2, B)``;
* ``y_star[k]``: the reference ``y*(k)`` for ``k = 0 ... steps + horizon + 1``,
  shape ``(steps + horizon + 2,)``, shared by the batch.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar

import numpy as np

from ..receivers import Receiver

__all__ = ["Controller", "ControllerRun"]


class ControllerRun(abc.ABC):
    """The mutable state of one controller over one batch of realizations."""

    @abc.abstractmethod
    def step(
        self,
        t: int,
        y_hat: np.ndarray,
        dy_hat: np.ndarray,
        u: np.ndarray,
        y_star: np.ndarray,
    ) -> np.ndarray:
        """Return the input ``u(t)`` for every realization, shape ``(B,)``."""

    def signals(self) -> dict[str, np.ndarray]:
        """Per-step records the run kept, each ``(steps + 1, B)`` time-major.

        Data-driven laws record the PPD estimate ``phi``; optimizer-based
        controllers add solver status, iterations, solve time and the fallback
        used. The simulation copies them into :class:`toolbox.Results`.
        """
        return {}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Controller(abc.ABC):
    """Base of every controller configuration.

    Subclasses are frozen, keyword-only dataclasses validated in
    ``__post_init__``; ``receiver`` says how the measurement crossing the
    network is compensated and decoded before the law sees it.
    """

    receiver: Receiver = dataclasses.field(default_factory=Receiver)

    #: Short label used in tables and figures (overridden per class).
    label: ClassVar[str] = "controller"
    #: Names of classmethods that build a preset configuration (for TOML ``preset = ...``).
    presets: ClassVar[tuple[str, ...]] = ()

    @property
    def horizon(self) -> int:
        """How many future reference values ``y*(t+1) ... y*(t+horizon)`` the law reads."""
        return 1

    @abc.abstractmethod
    def start(self, batch: int, steps: int) -> ControllerRun:
        """Allocate the state for ``batch`` realizations of ``steps`` steps."""

    def parameters(self) -> dict[str, Any]:
        """The configuration as plain data (for metadata and tables)."""
        from ..config import to_dict

        return to_dict(self)

    @property
    def name(self) -> str:
        """The label shown in tables (the class label)."""
        return self.label
