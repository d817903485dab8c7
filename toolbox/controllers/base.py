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

* ``arrived[k]``: the arrival flag ``h(k)`` (bool, True = the packet of time ``k``
  arrived), filled for ``k <= t`` like ``y_hat``, shape ``(steps + 1, B)``. The
  receiver already compensates lost packets; a law reads the flags only when it acts
  on them (the data-driven laws' ``stale`` and ``gate_estimator`` options,
  :mod:`toolbox.controllers.mfac.stale`).

``y_hat`` is what :class:`toolbox.Results` calls ``y_received`` and ``arrived`` what it
calls ``h``: the run sees them as histories filled through ``t``, the results keep
them whole. A plant follows the same pattern (:mod:`toolbox.plants.base`), and
:func:`toolbox.check_law` names every breach of this contract.

**Channels.** With a plant of ``ny`` outputs and ``nu`` inputs the histories carry a
last axis: ``y_hat`` and ``dy_hat`` ``(steps + 1, B, ny)``, ``u`` ``(steps + 2, B,
nu)``, ``y_star`` ``(steps + horizon + 2, ny)``, ``arrived`` ``(steps + 1, B, ny)``
(one flag per channel's packet), and ``step`` returns ``(B, nu)``. A law says which
channel counts it takes in :meth:`Law.check_channels` (the base: one and one) and is
started with ``start(batch, steps, ny=ny, nu=nu)`` when they are not 1 and 1. A run
that sets :attr:`LawRun.channel_axis` gets the channel axis with one channel too.

Runs written for the earlier contract, whose ``step`` takes five arguments, still run
(:func:`start_law` adapts them, with a :class:`DeprecationWarning`).
"""

from __future__ import annotations

import abc
import dataclasses
import inspect
import weakref
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import ParameterError, warn_caller
from ..network.receivers import Receiver
from ..registry import register

if TYPE_CHECKING:
    import control

__all__ = ["Law", "LawRun", "Controller", "start_law"]


class LawRun(abc.ABC):
    """The mutable state of one control law over one batch of realizations."""

    #: Dotted paths of the attributes that carry the run's state from one step to the next
    #: (``"estimator.phi"``; a path through an attribute that is ``None`` is skipped), per-step
    #: records excluded. :meth:`Controller.to_iosys` makes them the state of a python-control
    #: system; ``None`` (the default) declares nothing, and such a law cannot become one.
    carried: ClassVar[tuple[str, ...] | None] = None

    #: True: the run takes channel-last histories and returns ``(B, nu)`` even with one
    #: input and one output (False: squeezed single-channel arrays then).
    channel_axis: ClassVar[bool] = False

    def take_realization_values(self, values: dict[str, np.ndarray]) -> None:
        """Use one value per realization of the law's :attr:`Law.realization_fields` instead of
        the law's own numbers (before the first step).

        ``values`` maps field names to arrays of shape ``(B,)``. The base takes none: a run
        of a law that declares fields overrides this.

        Raises
        ------
        ParameterError
            A name the run does not take per realization.
        """
        if values:
            raise ParameterError("realization values", sorted(values),
                                 f"none: {type(self).__name__} takes no law number per realization")

    @abc.abstractmethod
    def step(
        self,
        t: int,
        y_hat: np.ndarray,
        dy_hat: np.ndarray,
        u: np.ndarray,
        y_star: np.ndarray,
        arrived: np.ndarray | None = None,
    ) -> np.ndarray:
        """Return the input ``u(t)`` for every realization, shape ``(B,)``.

        Parameters
        ----------
        t : int
            Current time.
        y_hat, dy_hat : ndarray, shape (steps + 1, B)
            What the receiver delivered (``y`` and ``Δy``), filled for ``k <= t``.
        u : ndarray, shape (steps + 2, B)
            The inputs applied so far, filled for ``k <= t - 1``.
        y_star : ndarray, shape (steps + horizon + 2,)
            The reference, shared by the batch.
        arrived : ndarray of bool, shape (steps + 1, B)
            The arrival flags ``h(k)``, filled for ``k <= t``. The loop always passes
            them; ``None`` (a direct call) reads as "every packet arrived" for the
            laws that use them.
        """

    def signals(self) -> dict[str, np.ndarray]:
        """Per-step records the run kept, each ``(steps + 1, B)`` time-major.

        Data-driven laws record the PPD estimate ``phi``; optimizer-based
        controllers add solver status, iterations, solve time and the fallback
        used. The simulation copies them into :class:`toolbox.Results`.
        """
        return {}


#: The generated keywords by class (empty: a hand-written ``__init__``, not checked).
_KEYWORDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class _NamedKeywords:
    """Refuses an unknown keyword with a :class:`~toolbox.errors.ParameterError` that lists
    the class's keywords, where the dataclass's generated ``__init__`` would raise a bare
    TypeError naming only the stray keyword. A hand-written ``__init__`` is left alone."""

    def __new__(cls, *args: Any, **kwargs: Any):
        if kwargs:
            names = _generated_keywords(cls)
            unknown = [k for k in kwargs if names is not None and k not in names]
            if unknown:
                raise ParameterError(unknown[0], kwargs[unknown[0]],
                                     f"a keyword of {cls.__name__}: one of {', '.join(sorted(names))}")
        return super().__new__(cls)


def _generated_keywords(cls: type) -> frozenset[str] | None:
    """The keywords of ``cls``'s dataclass-generated ``__init__``; ``None`` if it has its own."""
    cached = _KEYWORDS.get(cls)
    if cached is not None:
        return cached or None
    init = cls.__init__
    code = getattr(init, "__code__", None)
    owner = next((c for c in cls.__mro__ if "__init__" in c.__dict__), None)
    # dataclasses compile the generated __init__ from a string: its file is "<string>"
    if code is None or code.co_filename != "<string>" or owner is None or not dataclasses.is_dataclass(owner):
        names = frozenset()
    else:
        names = frozenset(f.name for f in dataclasses.fields(owner) if f.init)
    _KEYWORDS[cls] = names
    return names or None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Law(_NamedKeywords, abc.ABC):
    """Base of every control law: a frozen, keyword-only dataclass of parameters.

    Subclasses validate their fields in ``__post_init__`` (raising
    :class:`~toolbox.errors.ParameterError`; call ``super().__post_init__()``) and
    implement :meth:`start`. :func:`toolbox.register` makes a law a ``kind`` study
    files can name; wrap it in a :class:`Controller` to simulate it. An unknown
    keyword raises a ParameterError listing the law's keywords.
    """

    registry_slot: ClassVar[str] = "law"
    #: True if a realization's numbers do not depend, bit for bit, on the other realizations
    #: of its batch (every operation elementwise over the batch): such a law's runs at several
    #: scenarios that differ only per realization may be one batch (a study's grid points,
    #: :mod:`toolbox.studies.batching`). False (the safe default) for a law that solves its batch
    #: together (an optimizer's tolerance is met for the stack, not per realization).
    batch_independent: ClassVar[bool] = False
    #: The law's numbers its single-channel run takes as one value per realization
    #: (:meth:`LawRun.take_realization_values`): a batch-independent law whose every operation
    #: on them is elementwise over the batch gives each realization the numbers of a run at
    #: its own value, bit for bit, so a study's grid points that differ only there run as
    #: one batch. Empty (the default): none.
    realization_fields: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:  # noqa: B027 - an optional hook, not an abstract method
        """Validate the parameters (the base has none)."""

    @property
    def horizon(self) -> int:
        """How many future reference values ``y*(t+1) ... y*(t+horizon)`` the law reads."""
        return 1

    @property
    def lookback(self) -> int | None:
        """How many samples before ``t`` of ``y_hat``, ``dy_hat``, ``u`` and ``arrived`` the run reads
        (``u[t - 2]``: 2), or ``None`` if the law does not say (the default); with its run's
        :attr:`LawRun.carried`, what :meth:`Controller.to_iosys` needs."""
        return None

    def check_channels(self, ny: int, nu: int) -> None:
        """Refuse a plant of ``ny`` outputs and ``nu`` inputs the law cannot control.

        The base takes one output and one input; a law for several channels overrides
        it, checking its per-channel parameters against ``ny`` and ``nu`` and that the
        plant is square if it must be.

        Raises
        ------
        ParameterError
            Naming the plant's channels and what the law takes.
        """
        if (ny, nu) != (1, 1):
            raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                                 f"one output and one input: {type(self).__name__} is a single-channel law")

    @abc.abstractmethod
    def start(self, batch: int, steps: int) -> LawRun:
        """Allocate the state for ``batch`` realizations of ``steps`` steps (a law for
        several channels also takes ``ny=`` and ``nu=``, the plant's channel counts)."""


@register
@dataclasses.dataclass(frozen=True)
class Controller(_NamedKeywords):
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

    def start(self, batch: int, steps: int, **channels: int) -> LawRun:
        """Start the law for one batched run (the receiver is started by the loop);
        ``ny=`` and ``nu=`` reach a law for several channels."""
        return self.law.start(batch, steps, **channels)

    def to_iosys(self, dt: Any = 1, *, first_step: int = 5, name: str | None = None) -> control.NonlinearIOSystem:
        """The law as a discrete-time python-control ``NonlinearIOSystem`` (ideal network only).

        Inputs ``y`` (the measurement ``y(k)``) and ``y_star[0] ... y_star[N]``, the
        reference preview ``y*(k + j)`` with ``N`` = :attr:`horizon`
        (:func:`~toolbox.controllers.iosys.reference_preview` builds it); output ``u``,
        with direct feed-through from ``y``. The state is the law's own (estimates,
        integrators, observer), its last ``lookback`` inputs and received outputs, and
        the step count; start from the zero state. See :mod:`toolbox.controllers.iosys`
        and the interoperability page.

        Parameters
        ----------
        dt : float or True, default 1
            The system's sample time (the plant's, for ``control.interconnect``).
        first_step : int, default 5
            The first sample at which the law acts (``Scenario.first_step``, whose
            default is 5); before it ``u = 0``.
        name : str, optional
            The system's name (default: the label).

        Returns
        -------
        control.NonlinearIOSystem

        Raises
        ------
        NotImplementedError
            The law's state cannot be carried as a vector: it declares no
            :attr:`Law.lookback` or its run no :attr:`LawRun.carried` (NMPC: the message
            says what is missing).

        Notes
        -----
        The network is not modelled: the law receives the measurement itself, as with
        every packet arriving and no quantizer (the receiver's compensation is then the
        identity), so the system equals :func:`toolbox.simulate` on
        :func:`toolbox.scenarios.ideal`. The receiver of the controller is not used.
        The law's per-step records (``phi``, solver statistics) are not outputs.
        """
        from .iosys import LawSystem

        law = self.law
        lookback = law.lookback
        if lookback is None:
            missing = getattr(law, "iosys_missing", None) or (
                f"{type(law).__name__} declares no lookback (how many past samples its run reads) and its run no "
                "carried state; declare both to make it an I/O system (see the interoperability page)")
            raise NotImplementedError(f"{self.label}: {missing}")
        system = LawSystem(lambda batch, steps: start_law(self, batch, steps), self.label, lookback, self.horizon,
                           first_step)
        return system.system(dt, self.label if name is None else name)

    def replace(self, **changes: Any) -> Controller:
        """A copy with law parameters, ``receiver`` or ``label`` changed (validated)."""
        own = {k: changes.pop(k) for k in ("law", "receiver", "label") if k in changes}
        if changes:
            own["law"] = dataclasses.replace(own.get("law", self.law), **changes)
        return dataclasses.replace(self, **own)

    def parameters(self) -> dict[str, Any]:
        """The configuration as plain data (for metadata and tables)."""
        from ..serialization import to_dict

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


class _FiveArgumentRun(LawRun):
    """A run of the earlier contract (``step`` without ``arrived``) under the current one."""

    def __init__(self, run: Any):
        self.run = run

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        return self.run.step(t, y_hat, dy_hat, u, y_star)

    def signals(self) -> dict[str, np.ndarray]:
        return self.run.signals() if callable(getattr(self.run, "signals", None)) else {}


def start_law(controller: Controller | Law, batch: int, steps: int, ny: int = 1, nu: int = 1) -> LawRun:
    """``controller.start(batch, steps)``, its ``step`` taking the six arguments of the contract.

    With ``ny`` or ``nu`` other than 1 the law first checks it can take them
    (:meth:`Law.check_channels`) and is started with ``ny=`` and ``nu=``. A run whose
    ``step`` cannot take ``arrived`` (the earlier five-argument contract) is adapted,
    with a :class:`DeprecationWarning` naming its class.
    """
    if (ny, nu) != (1, 1):
        law = controller.law if isinstance(controller, Controller) else controller
        law.check_channels(ny, nu)
        run = controller.start(batch, steps, ny=ny, nu=nu)
    else:
        run = controller.start(batch, steps)
    step = getattr(run, "step", None)
    if not callable(step):
        raise ParameterError("law.start", type(run).__name__, "a run with a step(t, y_hat, dy_hat, u, y_star, arrived) "
                             "method (toolbox.controllers.LawRun)")
    try:
        inspect.signature(step).bind(0, None, None, None, None, None)
    except TypeError:
        warn_caller(f"{type(run).__name__}.step takes no 'arrived' argument (the earlier five-argument contract); "
                      "add it: step(t, y_hat, dy_hat, u, y_star, arrived=None) (see the Extending page)",
                      DeprecationWarning, once=True)
        return _FiveArgumentRun(run)
    except ValueError:  # no signature to read (a builtin): take it as it is
        pass
    return run
