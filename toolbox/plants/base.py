"""The plant contract: ``start(batch)`` returns a run whose ``step(t, y, u)`` is ``y(t+1)``.

Every plant advances a whole batch of realizations at once, with the same per-step
contract as a control law (:mod:`toolbox.controllers.base`): a frozen description
(:class:`Plant`, its fields the parameters) whose :meth:`Plant.start` returns the
mutable run of one batch (:class:`PlantRun`). The simulation loop keeps time-major
histories ``y[k]`` and ``u[k]`` (shape ``(steps + 2, B)``) and calls
:meth:`PlantRun.step` with them filled through time ``t``; the run returns ``y(t+1)``
*without* the disturbance, which the loop adds, as an array of shape ``(B,)``
(anything else is an error, never broadcast). Until the scenario's first step the
output history holds :meth:`PlantRun.initial_output` (0 by default).

A plant whose next output is a function of the input/output history alone is its own
run: subclass :class:`HistoryPlant` and write :meth:`PlantRun.step`. A plant with
internal state (a state-space model, say) returns a new :class:`PlantRun` from
:meth:`Plant.start`. :func:`toolbox.check_plant` names every breach of this contract.

**Channels.** A plant declares its output and input counts, :attr:`Plant.ny` and
:attr:`Plant.nu` (1 and 1 by default). A single-input single-output plant sees the
histories and returns ``y(t+1)`` in the shapes above. A plant with several channels
sees ``y`` of shape ``(steps + 2, B, ny)`` and ``u`` of shape ``(steps + 2, B, nu)``
and returns ``(B, ny)``; a run that sets :attr:`PlantRun.channel_axis` gets those
three-dimensional arrays with one channel too (one code for every channel count).

Plants written for the earlier contract (``step(t, y, u, state)`` on the plant, with
``start`` returning the state) still run, through :func:`start_plant`, with a
:class:`DeprecationWarning`.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError, warn_caller

__all__ = ["Plant", "PlantRun", "HistoryPlant", "start_plant", "initial_row"]


class PlantRun(abc.ABC):
    """The mutable state of one plant over one batch of realizations."""

    #: True: the run takes channel-last histories, ``(steps + 2, B, n)``, and returns
    #: ``(B, ny)`` even with one channel (False: squeezed single-channel arrays then).
    channel_axis: ClassVar[bool] = False

    def initial_output(self, t: int) -> np.ndarray | float:
        """The output before the controller acts, ``y(0) ... y(t)`` with ``t`` the
        scenario's first step: a scalar or shape ``(B,)`` (``(ny,)`` or ``(B, ny)`` with
        several outputs; default 0)."""
        return 0.0

    @abc.abstractmethod
    def step(self, t: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return ``y(t+1)`` (without disturbance), shape ``(B,)`` (``(B, ny)`` with channels).

        Parameters
        ----------
        t : int
            Current time; ``y[t]`` and ``u[t]`` are the latest entries.
        y, u : ndarray, shape (steps + 2, B) or (steps + 2, B, n)
            Time-major histories (index = time), with a last axis of ``ny`` outputs
            and ``nu`` inputs for a plant with several channels. Entries up to the first step hold
            :meth:`initial_output`; inputs before it are :attr:`Plant.initial_input` (0
            by default).
        """


class Plant:
    """Base class: a batched discrete-time plant, described by its parameters.

    Subclass it (a frozen dataclass whose fields are the plant's parameters) and
    implement :meth:`start`, or subclass :class:`HistoryPlant` for a plant without
    internal state. :func:`toolbox.register` makes it a ``kind`` study files can name.
    """

    registry_slot: ClassVar[str] = "plant"

    @property
    def ny(self) -> int:
        """The number of outputs (default 1)."""
        return 1

    @property
    def nu(self) -> int:
        """The number of inputs (default 1)."""
        return 1

    @property
    def initial_input(self) -> float | tuple[float, ...]:
        """The input held before the controller's first step (default 0; one value per
        input, or one for all): a plant kept at an operating point by a steady input
        starts from it, and an incremental law ``u(t) = u(t-1) + ...`` steps from there."""
        return 0.0

    @property
    def sample_time(self) -> float:
        """Time between two steps, in the unit results report time in (default 1:
        time is the step index). Integrals such as IAE are sums times this."""
        return 1.0

    def start(self, batch: int) -> PlantRun | Any:
        """Return the :class:`PlantRun` of a new batch of ``batch`` realizations.

        The base returns ``None``, the earlier contract's "no internal state"
        (see :func:`start_plant`); a plant of the current contract overrides it.
        """
        return None


class HistoryPlant(Plant, PlantRun):
    """A plant whose next output is a function of the input/output history alone.

    It holds no state of its own, so it is its own run: :meth:`start` returns the
    plant, and a subclass implements :meth:`PlantRun.step` (and, if it is not 0,
    :meth:`PlantRun.initial_output`).
    """

    def start(self, batch: int) -> HistoryPlant:
        """The plant itself: a history plant carries no state between steps."""
        return self


class _EarlierContractRun(PlantRun):
    """A plant of the earlier contract (``plant.step(t, y, u, state)``) as a run."""

    def __init__(self, plant: Plant, state: Any):
        self.plant, self.state = plant, state

    def initial_output(self, t: int) -> np.ndarray | float:
        initial = getattr(self.plant, "initial_output", None)
        return 0.0 if initial is None else initial(t, self.state)

    def step(self, t: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.plant.step(t, y, u, self.state)


def start_plant(plant: Plant, batch: int) -> PlantRun:
    """``plant.start(batch)`` as a :class:`PlantRun`, whatever contract the plant follows.

    A plant whose ``start`` returns something else (its state, or ``None``) and that
    has ``step(t, y, u, state)`` follows the earlier contract: it runs through an
    adapter, with a :class:`DeprecationWarning` naming the plant.

    Raises
    ------
    ParameterError
        ``start`` returns no run and the plant has no earlier-contract ``step``.
    """
    run = plant.start(batch)
    if isinstance(run, PlantRun):
        return run
    if not callable(getattr(plant, "step", None)):
        raise ParameterError("plant.start", type(run).__name__,
                             f"a toolbox.plants.PlantRun from {type(plant).__name__}.start(batch)")
    warn_caller(f"{type(plant).__name__} follows the earlier plant contract (step(t, y, u, state) on the plant); "
                  "return a PlantRun from start(batch), or subclass HistoryPlant (see the Extending page)",
                  DeprecationWarning, once=True)
    return _EarlierContractRun(plant, run)


def initial_row(value, y_row: tuple[int, ...], name: str = "plant.initial_output") -> np.ndarray:
    """The plant's initial output (or input) as one row of its history, shape ``y_row``
    (``(B,)`` or ``(B, channels)``), or a ParameterError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, type(value).__name__, f"real numbers, shape {y_row}") from None
    allowed = {(), y_row, y_row[1:]} | ({(1,), (y_row[0], 1)} if len(y_row) == 1 else set())
    if arr.shape not in allowed:
        raise ParameterError(f"{name} result shape", arr.shape,
                             f"a number or shape {' or '.join(str(s) for s in sorted(allowed - {()}, key=len))}")
    if arr.shape == (y_row[0], 1) and len(y_row) == 1:
        arr = arr[:, 0]
    return np.broadcast_to(arr, y_row)
