"""Additive output disturbances ``d(t)``: ``y(t+1) = f(...) + d(t)``."""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..random import streams
from ..registry import register
from ..validation import check_int, check_real, set_field

__all__ = ["Disturbance", "NoDisturbance", "PaperDisturbance", "ChannelDisturbance"]


class Disturbance(abc.ABC):
    """Produces ``d[b, t]``, shape ``(B, steps + 1)``, from each realization's stream.

    A disturbance is on one output channel; :class:`ChannelDisturbance` puts one on
    each channel of a plant with several outputs.
    """

    registry_slot: ClassVar[str] = "disturbance"

    @property
    def channels(self) -> int | None:
        """Output channels the disturbance is for (1; ``None``: any number, as no disturbance)."""
        return 1

    @abc.abstractmethod
    def sample(self, rngs: Sequence[np.random.Generator], steps: int) -> np.ndarray:
        """Return the disturbance for every realization and time ``0 ... steps``."""

    def realize(self, seeds: Sequence[int], steps: int, channels: int = 1) -> np.ndarray:
        """The disturbance of every seed: ``(B, steps + 1)``, or ``(B, steps + 1, channels)``
        for several output channels (only a disturbance of that many channels, or none)."""
        if self.channels not in (None, channels):
            raise ParameterError("disturbance", f"{self.channels} channel(s)", f"a disturbance of {channels} output "
                                 "channel(s) (toolbox.plants.ChannelDisturbance: one per channel), or none")
        d = self.sample(streams(seeds, "disturbance"), steps)
        return d if channels == 1 else np.zeros((*d.shape, channels))


@register
@dataclasses.dataclass(frozen=True)
class NoDisturbance(Disturbance):
    """``d(t) = 0`` (on every output channel)."""

    @property
    def channels(self) -> None:
        return None

    def sample(self, rngs, steps) -> np.ndarray:
        return np.zeros((len(rngs), steps + 1))


@register
@dataclasses.dataclass(frozen=True)
class PaperDisturbance(Disturbance):
    """The disturbance of the paper's Section 4.2.

    ``d(t) = sin_amplitude * sin(2 pi t / sin_period)`` for ``sin_start <= t <= sin_end``;
    ``d(t) = noise_amplitude * U(0, 1)``, drawn afresh each step, for
    ``noise_start < t <= noise_end``; 0 otherwise.

    Parameters
    ----------
    sin_amplitude, sin_period : float
        Amplitude and period (> 0) of the sinusoidal part.
    sin_start, sin_end : int
        Its window, ``sin_start <= t <= sin_end`` (``sin_end >= sin_start >= 0``).
    noise_amplitude : float
        Amplitude of the uniform part.
    noise_start, noise_end : int
        Its window, ``noise_start < t <= noise_end`` (``noise_end >= noise_start >= 0``).
    """

    sin_amplitude: float = 2.0
    sin_period: float = 50.0
    sin_start: int = 300
    sin_end: int = 400
    noise_amplitude: float = 2.0
    noise_start: int = 600
    noise_end: int = 700

    def __post_init__(self):
        set_field(self, "sin_amplitude", check_real("sin_amplitude", self.sin_amplitude))
        set_field(self, "sin_period", check_real("sin_period", self.sin_period, low=0.0, low_open=True))
        set_field(self, "noise_amplitude", check_real("noise_amplitude", self.noise_amplitude))
        for name in ("sin_start", "sin_end", "noise_start", "noise_end"):
            set_field(self, name, check_int(name, getattr(self, name), low=0))
        if self.sin_end < self.sin_start:
            raise ParameterError("sin_end", self.sin_end, f">= sin_start = {self.sin_start}")
        if self.noise_end < self.noise_start:
            raise ParameterError("noise_end", self.noise_end, f">= noise_start = {self.noise_start}")

    def sample(self, rngs, steps) -> np.ndarray:
        t = np.arange(steps + 1)
        d = np.zeros((len(rngs), steps + 1))
        sin_window = (t >= self.sin_start) & (t <= self.sin_end)
        d[:, sin_window] = self.sin_amplitude * np.sin(2 * np.pi * t[sin_window] / self.sin_period)
        noise_window = (t > self.noise_start) & (t <= self.noise_end)
        n = int(noise_window.sum())
        if n:
            d[:, noise_window] = self.noise_amplitude * np.stack([rng.random(n) for rng in rngs])
        return d


@register
@dataclasses.dataclass(frozen=True)
class ChannelDisturbance(Disturbance):
    """One disturbance per output channel of a plant with several outputs.

    Channel ``c`` draws from its own random stream (channel 0 from the stream a
    single-output scenario uses, see :func:`toolbox.random.streams`), so adding a
    channel changes no other channel's draws.

    Parameters
    ----------
    disturbances : sequence of Disturbance
        The disturbance of each output channel, in output order (``NoDisturbance()``
        for a channel without one), each of one channel.
    """

    disturbances: tuple[Disturbance, ...] = ()

    def __post_init__(self):
        parts = tuple(self.disturbances) if isinstance(self.disturbances, (list, tuple)) else ()
        if not parts or not all(isinstance(p, Disturbance) and p.channels in (1, None) for p in parts):
            raise ParameterError("disturbances", self.disturbances,
                                 "a non-empty sequence of single-channel Disturbances, one per output channel")
        object.__setattr__(self, "disturbances", parts)

    @property
    def channels(self) -> int:
        """The number of output channels."""
        return len(self.disturbances)

    def sample(self, rngs, steps) -> np.ndarray:
        """Channel 0's disturbance (:meth:`realize` draws them all)."""
        return self.disturbances[0].sample(rngs, steps)

    def realize(self, seeds, steps, channels=1) -> np.ndarray:
        if channels != self.channels:
            super().realize(seeds, steps, channels)  # refuses the mismatch
        return np.stack([part.sample(streams(seeds, "disturbance", channel=c), steps)
                         for c, part in enumerate(self.disturbances)], axis=2)
