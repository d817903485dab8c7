"""Denial-of-service attack models: which measurement packets arrive.

An attack model decides, per realization and step, whether the packet arrives
(``h(t) = 1``) or is dropped by the attacker (``h(t) = 0``), eq. (3) of the
theory page. Random models draw from the attack stream of each realization (see
:mod:`toolbox.random`), so seed ``s`` yields the same attack sequence for every
controller and whatever else in the scenario changes.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ..errors import DeprecatedNameWarning, ParameterError, warn_caller
from ..registry import register
from ..validation import check_int, check_real, set_field

__all__ = ["AttackModel", "NoAttack", "BernoulliDoS", "ScheduleDoS", "GilbertElliottDoS", "PeriodicDoS"]


class AttackModel(abc.ABC):
    """Produces the arrival mask ``h`` of shape ``(B, steps + 1)`` (index = time).

    Subclass it (a frozen dataclass) and implement :meth:`sample` for an attack model
    of your own; :func:`toolbox.register` makes it a ``kind`` study files can name.
    """

    registry_slot: ClassVar[str] = "attack"

    @abc.abstractmethod
    def sample(self, rngs: Sequence[np.random.Generator], steps: int) -> np.ndarray:
        """Return a boolean array ``h[b, t]``: True where the packet of time ``t`` arrives."""


@register
@dataclasses.dataclass(frozen=True)
class NoAttack(AttackModel):
    """An ideal channel: every packet arrives."""

    def sample(self, rngs, steps) -> np.ndarray:
        return np.ones((len(rngs), steps + 1), dtype=bool)


@register
@dataclasses.dataclass(frozen=True, init=False)
class BernoulliDoS(AttackModel):
    """I.i.d. attack, eq. (3): each packet arrives with probability ``arrival_prob``.

    ``arrival_prob`` is the paper's ``h_bar = P(h(t) = 1)``: ``h(t) = 1`` means the
    packet of time ``t`` arrives, so 1 is an ideal channel and 0 drops every packet.
    The paper calls ``h_bar`` the *success probability* (of the transmission); read as
    the attack's success it would mean the opposite, hence the name here.

    Parameters
    ----------
    arrival_prob : float, default 0.5
        ``h_bar = P(h(t) = 1)``, the probability that a packet arrives (the attack
        fails), in [0, 1].
    success_prob : float, optional
        The old name of ``arrival_prob``, with the same meaning (deprecated: a
        :class:`~toolbox.errors.DeprecatedNameWarning`); also accepted in study files
        and grid keys (``network.attack.success_prob``).
    """

    arrival_prob: float = 0.5

    #: Old parameter names, still accepted (study files, grid keys): old name -> new name.
    renamed: ClassVar[dict[str, str]] = {"success_prob": "arrival_prob"}

    def __init__(self, arrival_prob: float | None = None, *, success_prob: float | None = None):
        if success_prob is not None:
            if arrival_prob is not None:
                raise ParameterError("success_prob", success_prob, "None when arrival_prob is given (success_prob is "
                                                                   "its old name)")
            _renamed("success_prob", "arrival_prob")
            value = check_real("success_prob", success_prob, low=0.0, high=1.0)
        else:
            value = check_real("arrival_prob", 0.5 if arrival_prob is None else arrival_prob, low=0.0, high=1.0)
        set_field(self, "arrival_prob", value)

    @property
    def success_prob(self) -> float:
        """The old name of :attr:`arrival_prob` (deprecated)."""
        _renamed("success_prob", "arrival_prob")
        return self.arrival_prob

    def sample(self, rngs, steps) -> np.ndarray:
        h = np.empty((len(rngs), steps + 1), dtype=bool)
        for row, rng in zip(h, rngs):
            np.less(rng.random(steps + 1), self.arrival_prob, out=row)
        return h


def _renamed(old: str, new: str) -> None:
    warn_caller(f"BernoulliDoS: {old!r} is the old name of {new!r} (the probability that a packet arrives, h_bar); "
                f"use {new}", DeprecatedNameWarning, once=True)


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ScheduleDoS(AttackModel):
    """An explicit arrival schedule.

    Parameters
    ----------
    mask : array_like of 0/1
        Shape ``(steps + 1,)`` (the same for every realization) or
        ``(B, steps + 1)``; 1 means the packet arrives.
    """

    mask: np.ndarray

    def __post_init__(self):
        arr = np.asarray(self.mask)
        if arr.ndim not in (1, 2) or arr.size == 0:
            raise ParameterError("mask", arr.shape, "a non-empty 0/1 array of shape (T+1,) or (B, T+1)")
        if not np.all((arr == 0) | (arr == 1)):
            raise ParameterError("mask", "non-binary values", "only 0 and 1")
        arr = arr.astype(bool)
        arr.setflags(write=False)
        set_field(self, "mask", arr)

    def sample(self, rngs, steps) -> np.ndarray:
        batch = len(rngs)
        m = self.mask
        if m.shape[-1] != steps + 1 or (m.ndim == 2 and m.shape[0] != batch):
            raise ParameterError(
                "mask", m.shape, f"shape ({steps + 1},) or ({batch}, {steps + 1}) for this run"
            )
        return np.array(np.broadcast_to(m, (batch, steps + 1)))

    def __eq__(self, other):
        return isinstance(other, ScheduleDoS) and np.array_equal(self.mask, other.mask)

    __hash__ = None


@register
@dataclasses.dataclass(frozen=True)
class GilbertElliottDoS(AttackModel):
    """Bursty attack: a two-state Markov chain (Gilbert–Elliott channel).

    In the *good* state packets arrive with probability ``success_good``, in the
    *bad* (jammed) state with ``success_bad``. The chain starts in the good state.

    Parameters
    ----------
    p_good_to_bad, p_bad_to_good : float
        Transition probabilities per step, in [0, 1].
    success_good, success_bad : float
        Arrival probabilities in each state, in [0, 1].
    """

    p_good_to_bad: float = 0.1
    p_bad_to_good: float = 0.3
    success_good: float = 1.0
    success_bad: float = 0.0

    def __post_init__(self):
        for name in ("p_good_to_bad", "p_bad_to_good", "success_good", "success_bad"):
            set_field(self, name, check_real(name, getattr(self, name), low=0.0, high=1.0))

    def sample(self, rngs, steps) -> np.ndarray:
        # Two uniforms per step and realization: one for the state move, one for arrival.
        draws = np.stack([rng.random((2, steps + 1)) for rng in rngs], axis=1)
        bad = np.zeros(len(rngs), dtype=bool)
        h = np.empty((len(rngs), steps + 1), dtype=bool)
        for t in range(steps + 1):
            if t > 0:
                flip = draws[0, :, t] < np.where(bad, self.p_bad_to_good, self.p_good_to_bad)
                bad ^= flip
            h[:, t] = draws[1, :, t] < np.where(bad, self.success_bad, self.success_good)
        return h

    @property
    def stationary_success(self) -> float:
        """Long-run fraction of packets that arrive."""
        total = self.p_good_to_bad + self.p_bad_to_good
        if total == 0.0:
            return self.success_good
        pi_bad = self.p_good_to_bad / total
        return (1 - pi_bad) * self.success_good + pi_bad * self.success_bad


@register
@dataclasses.dataclass(frozen=True)
class PeriodicDoS(AttackModel):
    """Energy-limited attack: jams for ``duration`` consecutive steps in every ``period``.

    Parameters
    ----------
    period : int
        Length P of each period, >= 1.
    duration : int
        Jamming steps D per period, 0 <= D <= P.
    random_phase : bool
        If True (default) the jamming burst starts at a uniformly drawn offset in
        ``[0, P - D]`` in each period, drawn per realization; otherwise it starts
        at ``phase`` every period.
    phase : int
        Fixed offset used when ``random_phase`` is False, 0 <= phase <= P - D.
    """

    period: int = 20
    duration: int = 5
    random_phase: bool = True
    phase: int = 0

    def __post_init__(self):
        set_field(self, "period", check_int("period", self.period, low=1))
        set_field(self, "duration", check_int("duration", self.duration, low=0, high=self.period))
        set_field(self, "phase", check_int("phase", self.phase, low=0, high=self.period - self.duration))
        if not isinstance(self.random_phase, bool):
            raise ParameterError("random_phase", self.random_phase, "True or False")

    def sample(self, rngs, steps) -> np.ndarray:
        n_periods = math.ceil((steps + 1) / self.period)
        batch = len(rngs)
        if self.random_phase:
            starts = np.stack(
                [rng.integers(0, self.period - self.duration + 1, n_periods) for rng in rngs]
            )
        else:
            starts = np.full((batch, n_periods), self.phase)
        offset = np.arange(n_periods * self.period) % self.period
        start_per_step = np.repeat(starts, self.period, axis=1)
        jammed = (offset >= start_per_step) & (offset < start_per_step + self.duration)
        return ~jammed[:, : steps + 1]
