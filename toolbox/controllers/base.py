"""The controller contract: a control law, a receiver and a label.

A :class:`Controller` is a composition:

* a :class:`Law` — the per-step computation and its parameters, a frozen dataclass
  whose :meth:`Law.start` returns the mutable :class:`LawRun` of one batch;
* a :class:`~toolbox.network.Receiver` — how the measurement that crossed the network
  is compensated and decoded before the law sees it;
* a ``label`` — the name shown in tables, figures and result files.

The named algorithms (``IMFAPC``, ``QDDMFAPC``, ``NMPC``, ...) are presets of a law and
a receiver (:mod:`toolbox.controllers.presets`). The simulation loop
(:func:`toolbox.simulate`) owns the time loop and the histories; each step it hands
the run the received signals and asks for ``u(t)``.

Histories are **time-major** arrays, ``(time, batch)``, so that the row the loop
touches at step ``t`` (``y_hat[t]``) is contiguous in memory:

* ``y_hat[k]``, ``dy_hat[k]``: what the receiver delivered at time ``k``
  (filled for ``k <= t``), shape ``(steps + 1, B)``;
* ``u[k]``: the inputs applied so far (filled for ``k <= t - 1``), shape
  ``(steps + 2, B)``;
* ``y_star[k]``: the reference ``y*(k)`` for ``k = 0 ... steps + horizon + 1``,
  shape ``(steps + horizon + 2,)``, shared by the batch.

**Arrivals.** A law that must know whether the packet of time ``t`` arrived (the
receiver knows it: hold-last compensation uses it) declares so with
``reads_arrivals = True`` on its run (a class attribute, or an instance attribute set
in ``__init__``). The loop then calls ``step(t, y_hat, dy_hat, u, y_star,
arrived=arrived)`` with

* ``arrived[k]``: the arrival flag ``h(k)`` (bool, True = the packet of time ``k``
  arrived), filled for ``k <= t`` like ``y_hat``, shape ``(steps + 1, B)``.

The loop decides this once per run, before the first step; a run that does not
declare it is called with the five arguments above, so laws written without it
work unchanged. The data-driven laws read it only when configured to act on stale
data (``stale``, ``gate_estimator``: :mod:`toolbox.controllers.stale`).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError
from ..network.receivers import Receiver
from ..registry import register

__all__ = ["Law", "LawRun", "Controller"]


class LawRun(abc.ABC):
    """The mutable state of one control law over one batch of realizations.

    Attributes
    ----------
    reads_arrivals : bool
        True if :meth:`step` takes the keyword ``arrived`` (see the module docs);
        default False.
    """

    reads_arrivals: bool = False

    @abc.abstractmethod
    def step(
        self,
        t: int,
        y_hat: np.ndarray,
        dy_hat: np.ndarray,
        u: np.ndarray,
        y_star: np.ndarray,
    ) -> np.ndarray:
        """Return the input ``u(t)`` for every realization, shape ``(B,)``.

        A run with ``reads_arrivals = True`` also receives ``arrived=`` (keyword).
        """

    def signals(self) -> dict[str, np.ndarray]:
        """Per-step records the run kept, each ``(steps + 1, B)`` time-major.

        Data-driven laws record the PPD estimate ``phi``; optimizer-based
        controllers add solver status, iterations, solve time and the fallback
        used. The simulation copies them into :class:`toolbox.Results`.
        """
        return {}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Law(abc.ABC):
    """Base of every control law: a frozen, keyword-only dataclass of parameters.

    Subclasses validate their fields in ``__post_init__`` (raising
    :class:`~toolbox.errors.ParameterError`; call ``super().__post_init__()``) and
    implement :meth:`start`. :func:`toolbox.register` makes a law a ``kind`` study
    files can name; wrap it in a :class:`Controller` to simulate it.
    """

    registry_slot: ClassVar[str] = "law"

    def __post_init__(self) -> None:  # noqa: B027 - an optional hook, not an abstract method
        """Validate the parameters (the base has none)."""

    @property
    def horizon(self) -> int:
        """How many future reference values ``y*(t+1) ... y*(t+horizon)`` the law reads."""
        return 1

    @abc.abstractmethod
    def start(self, batch: int, steps: int) -> LawRun:
        """Allocate the state for ``batch`` realizations of ``steps`` steps."""


@register
@dataclasses.dataclass(frozen=True)
class Controller:
    """A control law, the receiver in front of it, and the label it is shown under.

    Parameters
    ----------
    law : Law
        The per-step computation and its parameters.
    receiver : Receiver
        Compensation and decoding of the measurement before the law sees it;
        default hold-last compensation with the encoder/decoder pair.
    label : str
        Name in tables, figures and result files; default the law's class name.

    Notes
    -----
    The law's parameters read through: ``controller.lam`` is ``controller.law.lam``.
    :meth:`replace` changes law parameters, the receiver or the label in one call.
    """

    law: Law
    receiver: Receiver = dataclasses.field(default_factory=Receiver)
    label: str = ""

    registry_slot: ClassVar[str] = "controller"

    def __post_init__(self) -> None:
        if not isinstance(self.law, Law):
            raise ParameterError("law", self.law, "a toolbox.controllers.Law")
        if not isinstance(self.receiver, Receiver):
            raise ParameterError("receiver", self.receiver, "a toolbox.network.Receiver")
        if not isinstance(self.label, str):
            raise ParameterError("label", self.label, "a string")
        if not self.label:
            object.__setattr__(self, "label", type(self.law).__name__)

    @property
    def name(self) -> str:
        """The label shown in tables."""
        return self.label

    @property
    def horizon(self) -> int:
        """How many future reference values the law reads (see :attr:`Law.horizon`)."""
        return self.law.horizon

    def start(self, batch: int, steps: int) -> LawRun:
        """Start the law for one batched run (the receiver is started by the loop)."""
        return self.law.start(batch, steps)

    def replace(self, **changes: Any) -> Controller:
        """A copy with law parameters, ``receiver`` or ``label`` changed (validated)."""
        own = {k: changes.pop(k) for k in ("law", "receiver", "label") if k in changes}
        if changes:
            own["law"] = dataclasses.replace(own.get("law", self.law), **changes)
        return dataclasses.replace(self, **own)

    def parameters(self) -> dict[str, Any]:
        """The configuration as plain data (for metadata and tables)."""
        from ..config import to_dict

        return to_dict(self)

    def __getattr__(self, name: str) -> Any:
        # Only called for names the controller lacks: read the law's parameters through.
        if name.startswith("_") or "law" not in self.__dict__:
            raise AttributeError(name)
        law = self.__dict__["law"]
        if name in {f.name for f in dataclasses.fields(law)} or hasattr(type(law), name):
            return getattr(law, name)
        raise AttributeError(f"controller {self.label!r} has no attribute {name!r} (nor has its law "
                             f"{type(law).__name__})")
