"""Encoder/decoder pair with a decaying scaling, eqs. (10)–(13), and its schedules.

The encoder sits at the sensor, after the attack compensation; only the
integer-valued ``sigma`` crosses the network. Encoder and decoder run the same
recursion on the same ``sigma``, so the decoder output equals the encoder state
at every step (the lock-step invariant, see the theory page).

Time indexing: the value received at time ``k`` is coded with the scaling
``upsilon(k - 1)`` (eq. (10) writes sigma(t+1) with upsilon(t)).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import numpy as np

from ..registry import register
from ..validation import check_real, set_field
from .quantizer import UniformQuantizer

__all__ = [
    "ScalingSchedule",
    "InverseTimeScaling",
    "ConstantScaling",
    "GeometricScaling",
    "Encoder",
    "Decoder",
]


class ScalingSchedule(abc.ABC):
    """A scaling sequence ``upsilon(t)`` in (0, 1]."""

    registry_slot: ClassVar[str] = "scaling"

    @abc.abstractmethod
    def values(self, steps: int) -> np.ndarray:
        """Return ``upsilon(0) ... upsilon(steps)`` as an array of length ``steps + 1``."""


@register
@dataclasses.dataclass(frozen=True)
class InverseTimeScaling(ScalingSchedule):
    """``upsilon(t) = 1 / t`` (the default reading of the paper's "t^-1"), capped at 1 so
    ``upsilon(0) = 1``."""

    def values(self, steps) -> np.ndarray:
        t = np.arange(steps + 1, dtype=float)
        return 1.0 / np.maximum(t, 1.0)


@register
@dataclasses.dataclass(frozen=True)
class ConstantScaling(ScalingSchedule):
    """``upsilon(t) = value`` for all t (does not decay: the decoded error stays ~value/2).

    Parameters
    ----------
    value : float
        The scaling, in (0, 1].
    """

    value: float = 1.0

    def __post_init__(self):
        set_field(self, "value", check_real("value", self.value, low=0.0, high=1.0, low_open=True))

    def values(self, steps) -> np.ndarray:
        return np.full(steps + 1, self.value)


@register
@dataclasses.dataclass(frozen=True)
class GeometricScaling(ScalingSchedule):
    """``upsilon(t) = max(floor, initial * ratio**t)``.

    Parameters
    ----------
    initial : float
        ``upsilon(0)``, in (0, 1].
    ratio : float
        Decay factor per step, in (0, 1].
    floor : float
        Lower limit, in [0, initial]; 0 lets it decay to zero.
    """

    initial: float = 1.0
    ratio: float = 0.99
    floor: float = 1e-3

    def __post_init__(self):
        set_field(self, "initial", check_real("initial", self.initial, low=0.0, high=1.0, low_open=True))
        set_field(self, "ratio", check_real("ratio", self.ratio, low=0.0, high=1.0, low_open=True))
        set_field(self, "floor", check_real("floor", self.floor, low=0.0, high=self.initial))

    def values(self, steps) -> np.ndarray:
        t = np.arange(steps + 1, dtype=float)
        v = self.initial * self.ratio**t
        v = np.maximum(v, self.floor)
        # A floor of 0 with an underflowing power would give 0: keep upsilon > 0.
        return np.maximum(v, np.finfo(float).tiny)


class Encoder:
    """Sensor-side coder, eq. (10): ``sigma = q((z - m) / upsilon)``, ``m += upsilon * sigma``.

    Parameters
    ----------
    quantizer : UniformQuantizer
        The quantizer applied to the scaled innovation.
    batch : int or tuple of int
        Number of realizations coded at once, or ``(B, ny)``: one coder per realization
        and output channel.
    """

    def __init__(self, quantizer: UniformQuantizer, batch: int | tuple[int, int]):
        self.quantizer = quantizer
        self.state = np.zeros(batch)  # m(t), m(0) = 0
        self.max_level = np.zeros(batch)  # largest |i| sent so far, for bits per sample

    def encode(self, z: np.ndarray, upsilon: float) -> np.ndarray:
        """Code the new value ``z``; return ``sigma`` (a multiple of the quantizer step)."""
        level = self.quantizer.index((z - self.state) / upsilon)
        np.maximum(self.max_level, np.abs(level), out=self.max_level)
        sigma = self.quantizer.value_of(level)
        self.state += upsilon * sigma
        return sigma


class Decoder:
    """Controller-side coder, eq. (11): ``y_hat += upsilon * sigma``, ``y_hat(0) = 0``."""

    def __init__(self, batch: int | tuple[int, int]):
        self.value = np.zeros(batch)

    def decode(self, sigma: np.ndarray, upsilon: float) -> np.ndarray:
        """Update with the received ``sigma``; return the decoded value (a fresh array)."""
        self.value += upsilon * sigma
        return self.value.copy()
