"""The uniform quantizer (9), generalised to a step and a top level, and the bits a level costs."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..registry import register
from ..validation import check_int, check_real, check_vector, set_field

__all__ = ["UniformQuantizer", "RealizationQuantizer", "bits_for_level"]


@register
@dataclasses.dataclass(frozen=True)
class UniformQuantizer:
    """The uniform quantizer (9), generalised to a step: ``q(z) = step * i``.

    ``i = sign(z) * floor(|z| / step + 1/2)`` (ties round away from zero, so
    ``q(-z) = -q(z)``), saturated at ``|i| <= levels``.

    Parameters
    ----------
    step : float or sequence of float
        Quantization step (the paper's quantizer has step 1), > 0; on a plant with
        several outputs a sequence gives each output channel its own step (one per
        channel, in output order), a single number serves every channel.
    levels : float
        Largest level ``L_q`` (an integer >= 1) or ``inf`` for an unbounded quantizer.
    """

    step: float | tuple[float, ...] = 1.0
    levels: float = math.inf

    registry_slot: ClassVar[str] = "quantizer"

    def __post_init__(self):
        if isinstance(self.step, (list, tuple, np.ndarray)):
            steps = check_vector("step", self.step)
            if not steps:  # zero channels: nothing a plant's output could be divided by
                raise ParameterError("step", self.step, "a number > 0, or one per output channel (none given)")
            for i, value in enumerate(steps):
                check_real(f"step[{i}]", value, low=0.0, low_open=True)
            # One number per channel; the array divides a (B, ny) row channel by channel.
            set_field(self, "step", steps[0] if len(steps) == 1 else steps)
        else:
            set_field(self, "step", check_real("step", self.step, low=0.0, low_open=True))
        object.__setattr__(self, "_step", np.asarray(self.step) if isinstance(self.step, tuple) else self.step)
        levels = check_real("levels", self.levels, low=1.0, allow_inf=True)
        if not math.isinf(levels) and levels != int(levels):
            raise ParameterError("levels", self.levels, "an integer >= 1 or inf")
        set_field(self, "levels", levels)

    @classmethod
    def for_bits(cls, bits: int, step: float = 1.0) -> UniformQuantizer:
        """The bounded quantizer that uses exactly ``bits`` bits per sample and channel.

        ``levels = 2**(bits - 1) - 1``, the largest ``L_q`` with
        ``ceil(log2(2 L_q + 1)) = bits`` (the symmetric alphabet ``-L_q ... L_q`` has an
        odd number of symbols, so one code of the ``2**bits`` stays unused).

        Parameters
        ----------
        bits : int
            Bits per sample and channel, >= 2 (the smallest alphabet, ``{-1, 0, 1}``,
            needs two).
        step : float
            Quantization step, > 0.
        """
        bits = check_int("bits", bits, low=2, high=52)
        return cls(step=step, levels=float(2 ** (bits - 1) - 1))

    @property
    def channels(self) -> int | None:
        """The number of output channels the steps are given for, ``None`` for one step
        that serves any number of channels."""
        return len(self.step) if isinstance(self.step, tuple) else None

    @property
    def bounded(self) -> bool:
        """True if the quantizer saturates at a finite top level."""
        return not math.isinf(self.levels)

    def index(self, z: np.ndarray) -> np.ndarray:
        """The integer level ``i`` of each value (as floats), saturated at ``±levels``."""
        i = np.floor(np.abs(z) / self._step + 0.5)
        if self.bounded:
            np.minimum(i, self.levels, out=i)
        return np.copysign(i, z)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Quantized value ``step * index(z)``."""
        return self.value_of(self.index(z))

    def value_of(self, level: np.ndarray) -> np.ndarray:
        """The value a level stands for, ``step * level`` (channel by channel with a step per channel)."""
        return self._step * level

    @property
    def bits(self) -> float:
        """Bits per sample for a bounded quantizer (``inf`` if unbounded)."""
        return bits_for_level(self.levels) if self.bounded else math.inf


class RealizationQuantizer:
    """Several :class:`UniformQuantizer` side by side, one per block of realizations of a batch.

    Realization ``b`` is quantized with the step and top level of its block's quantizer,
    each operation elementwise as :class:`UniformQuantizer`'s (an unbounded level is
    ``inf``, and ``min(i, inf) = i``), so every realization gets the numbers its own
    quantizer gives it. This is how the grid points of a study that differ only in the
    quantizer run as one batch (:mod:`toolbox.studies.batching`); it is not a
    configuration (a scenario holds a :class:`UniformQuantizer`).

    Parameters
    ----------
    quantizers : sequence of UniformQuantizer
    counts : sequence of int
        Realizations of each quantizer's block, in batch order.
    channels : int
        Output channels of the run (1: the arrays are ``(B,)``, else ``(B, channels)``).
    """

    def __init__(self, quantizers, counts, channels: int = 1):
        shape = (lambda n: (n,)) if channels == 1 else (lambda n: (n, channels))
        self._step = np.concatenate([np.broadcast_to(np.asarray(q._step, dtype=float), shape(n))
                                     for q, n in zip(quantizers, counts)])
        top = np.repeat([float(q.levels) for q in quantizers], counts)
        self.levels = top if channels == 1 else top[:, None]
        self.bounded = any(q.bounded for q in quantizers)

    index = UniformQuantizer.index
    value_of = UniformQuantizer.value_of
    __call__ = UniformQuantizer.__call__


def bits_for_level(level) -> np.ndarray:
    """Bits needed to send an integer in ``[-level, level]``: ``ceil(log2(2 L + 1))``."""
    return np.ceil(np.log2(2.0 * np.asarray(level, dtype=float) + 1.0))
