"""Reference trajectories ``y*(k)``, evaluated on the integer time grid."""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..registry import register
from ..validation import check_real, set_field

__all__ = ["Reference", "SquareWave", "Constant", "Sinusoid", "Steps", "ArrayReference", "ChannelReference"]


class Reference(abc.ABC):
    """A reference known in advance over the whole run, for one output channel
    (:class:`ChannelReference` combines one per channel)."""

    registry_slot: ClassVar[str] = "reference"

    #: Output channels the reference is for.
    channels: ClassVar[int] = 1

    @abc.abstractmethod
    def values(self, length: int) -> np.ndarray:
        """Return ``y*(0), ..., y*(length - 1)``, shape ``(length,)`` (``(length, ny)``
        for several channels)."""


@register
@dataclasses.dataclass(frozen=True)
class SquareWave(Reference):
    """The paper's reference: ``y*(t+1) = amplitude * (-1)^round(t / half_period)``.

    ``round`` is MATLAB's (half away from zero), so the sign flips at
    ``t = 100, 300, 500, ...`` for ``half_period = 200``.

    Parameters
    ----------
    amplitude : float
        Level of the wave (the paper's is 5).
    half_period : float
        Steps between sign changes, > 0 (the paper's is 200).
    """

    amplitude: float = 5.0
    half_period: float = 200.0

    def __post_init__(self):
        set_field(self, "amplitude", check_real("amplitude", self.amplitude))
        set_field(self, "half_period", check_real("half_period", self.half_period, low=0.0, low_open=True))

    def values(self, length) -> np.ndarray:
        t = np.arange(length, dtype=float) - 1.0  # y*(k) is defined through t = k - 1
        x = t / self.half_period
        n = np.copysign(np.floor(np.abs(x) + 0.5), x)
        return self.amplitude * np.where(n % 2 == 0, 1.0, -1.0)


@register
@dataclasses.dataclass(frozen=True)
class Constant(Reference):
    """``y*(k) = value``.

    Parameters
    ----------
    value : float
        The set point.
    """

    value: float = 1.0

    def __post_init__(self):
        set_field(self, "value", check_real("value", self.value))

    def values(self, length) -> np.ndarray:
        return np.full(length, self.value)


@register
@dataclasses.dataclass(frozen=True)
class Sinusoid(Reference):
    """``y*(k) = offset + amplitude * sin(2 pi k / period + phase)``.

    Parameters
    ----------
    amplitude, phase, offset : float
        Amplitude, phase (radians) and offset.
    period : float
        Period in steps, > 0.
    """

    amplitude: float = 1.0
    period: float = 100.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        set_field(self, "amplitude", check_real("amplitude", self.amplitude))
        set_field(self, "period", check_real("period", self.period, low=0.0, low_open=True))
        set_field(self, "phase", check_real("phase", self.phase))
        set_field(self, "offset", check_real("offset", self.offset))

    def values(self, length) -> np.ndarray:
        k = np.arange(length, dtype=float)
        return self.offset + self.amplitude * np.sin(2 * np.pi * k / self.period + self.phase)


@register
@dataclasses.dataclass(frozen=True)
class Steps(Reference):
    """A piecewise-constant set point: ``initial`` until the first change, then each level
    from its time on.

    Parameters
    ----------
    initial : float
        The set point before the first change.
    times : sequence of int
        The steps at which the set point changes, increasing, >= 0.
    levels : sequence of float
        The set point from each of those steps on (as many as ``times``).
    """

    initial: float = 0.0
    times: tuple[int, ...] = ()
    levels: tuple[float, ...] = ()

    def __post_init__(self):
        set_field(self, "initial", check_real("initial", self.initial))
        times = tuple(self.times) if isinstance(self.times, (list, tuple)) else None
        if times is None or any(isinstance(t, bool) or not isinstance(t, int) or t < 0 for t in times) \
                or list(times) != sorted(set(times)):
            raise ParameterError("times", self.times, "increasing integers >= 0")
        if not isinstance(self.levels, (list, tuple)) or len(self.levels) != len(times):
            raise ParameterError("levels", self.levels, f"{len(times)} numbers, one per time")
        set_field(self, "times", times)
        set_field(self, "levels", tuple(check_real(f"levels[{i}]", v) for i, v in enumerate(self.levels)))

    def values(self, length) -> np.ndarray:
        out = np.full(length, self.initial)
        for t, level in zip(self.times, self.levels):
            out[t:] = level
        return out


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ArrayReference(Reference):
    """A user-given trajectory ``data[k] = y*(k)``.

    A scenario needs at least ``steps + 1`` values; past the end (the look-ahead of
    a predictive law at the last steps) the last value is held.

    Parameters
    ----------
    data : array_like
        ``y*(0), y*(1), ...``: a non-empty 1-D array of finite values.
    """

    data: np.ndarray

    def __post_init__(self):
        arr = np.asarray(self.data, dtype=float)
        if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ParameterError("data", arr.shape, "a non-empty 1-D array of finite values")
        arr.setflags(write=False)
        set_field(self, "data", arr)

    def values(self, length) -> np.ndarray:
        out = np.empty(length)
        n = min(length, self.data.size)
        out[:n] = self.data[:n]
        out[n:] = self.data[-1]
        return out

    def __eq__(self, other):
        return isinstance(other, ArrayReference) and np.array_equal(self.data, other.data)

    __hash__ = None


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ChannelReference(Reference):
    """One reference per output channel of a plant with several outputs.

    Parameters
    ----------
    references : sequence of Reference
        The reference of each output channel, in output order (at least two: one
        channel is the reference itself).
    """

    references: tuple[Reference, ...] = ()

    def __post_init__(self):
        parts = tuple(self.references) if isinstance(self.references, (list, tuple)) else ()
        if len(parts) < 2 or not all(isinstance(p, Reference) and not isinstance(p, ChannelReference)
                                     for p in parts):
            raise ParameterError("references", self.references, "a sequence of at least two single-channel References, "
                                 "one per output channel")
        object.__setattr__(self, "references", parts)

    @property
    def channels(self) -> int:
        """The number of output channels."""
        return len(self.references)

    def values(self, length) -> np.ndarray:
        """``y*(k)`` of every channel, shape ``(length, ny)``."""
        return np.stack([part.values(length) for part in self.references], axis=1)

    def __eq__(self, other):
        return isinstance(other, ChannelReference) and self.references == other.references

    __hash__ = None
