"""What the controller receives: attack compensation followed by decoding.

A :class:`Receiver` is part of a controller's configuration (a controller is a
control law, a receiver and a label). Per step it turns the plant output ``y(t)`` and the arrival
flag ``h(t)`` into

* ``y_c(t)``: the compensated measurement, eq. (4) (``hold``) or
  ``h(t) y(t)`` (``zero``, eq. (3));
* ``y_hat(t)`` and ``dy_hat(t)``: the decoded output and output increment the
  law works with.

Coding choices (the quantizer itself belongs to the scenario's network):

``"encoder"``
    two encoder/decoder channels, eqs. (10)–(13): one for ``y_c``, one for
    ``Δy_c``; bits per sample count both channels.
``"plain"``
    the plain quantizer on ``y_c``, ``dy_hat = y_hat(t) - y_hat(t-1)``
    (QDDMFAPC's receiver, as we read the paper's ref. [32]).
``"none"``
    no coding; also what every choice falls back to on a network without a
    quantizer, so that an ideal network gives exactly the same numbers to
    every receiver.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..registry import register
from ..validation import check_choice
from .coding import Decoder, Encoder, InverseTimeScaling, ScalingSchedule
from .quantizer import UniformQuantizer, bits_for_level

__all__ = ["Receiver", "ReceiverRun", "COMPENSATIONS", "CODINGS"]

COMPENSATIONS = ("hold", "zero")
CODINGS = ("encoder", "plain", "none")

#: Bits per sample reported for an unquantized channel (one IEEE double).
UNQUANTIZED_BITS = 64.0


@register
@dataclasses.dataclass(frozen=True)
class Receiver:
    """Attack compensation and decoding in front of a control law.

    Parameters
    ----------
    compensation : {"hold", "zero"}
        ``"hold"``: a lost packet is replaced by the last output that arrived
        (eq. (4)); ``"zero"``: a lost packet reads as 0 (eq. (3)).
    coding : {"encoder", "plain", "none"}
        How the quantized measurement is coded (see the module docs).
    scaling : ScalingSchedule
        The encoder's scaling ``upsilon(t)``; default ``1/t``.
    """

    compensation: str = "hold"
    coding: str = "encoder"
    scaling: ScalingSchedule = dataclasses.field(default_factory=InverseTimeScaling)

    registry_slot: ClassVar[str] = "receiver"

    def __post_init__(self):
        check_choice("receiver.compensation", self.compensation, COMPENSATIONS)
        check_choice("receiver.coding", self.coding, CODINGS)
        if not isinstance(self.scaling, ScalingSchedule):
            raise ParameterError("receiver.scaling", self.scaling, "a ScalingSchedule")

    @property
    def channels(self) -> int:
        """Quantized channels the receiver's coding uses: 2 for ``"encoder"`` (``y`` and
        ``Δy``), 1 otherwise. Its bits per sample with a bounded quantizer are
        ``channels * ceil(log2(2 L_q + 1))``."""
        return 2 if self.coding == "encoder" else 1

    @classmethod
    def imfapc(cls, scaling: ScalingSchedule | None = None) -> Receiver:
        """IMFAPC's receiver: hold-last compensation and two encoder/decoder channels."""
        return cls("hold", "encoder", scaling or InverseTimeScaling())

    @classmethod
    def naive(cls) -> Receiver:
        """A naive receiver: zero on loss and the plain quantizer (QDDMFAPC's)."""
        return cls("zero", "plain")

    def start(self, batch: int | tuple[int, int], steps: int, quantizer: UniformQuantizer | None,
              upsilon: np.ndarray | None = None) -> ReceiverRun:
        """Allocate the receiver state for one batched run: ``batch`` realizations, or
        ``(batch, ny)`` for a plant with ``ny`` output channels, each channel with its own
        compensation, encoder/decoder pair and quantizer step.

        ``upsilon``, shape ``(steps + 1, B)``, replaces the scaling schedule's values with
        one column per realization (realizations of receivers that differ only in their
        schedule, run as one batch: :mod:`toolbox.studies.batching`)."""
        return ReceiverRun(self, batch, steps, quantizer, upsilon)


class ReceiverRun:
    """The mutable state of a :class:`Receiver` over one batch."""

    def __init__(self, config: Receiver, batch: int | tuple[int, int], steps: int,
                 quantizer: UniformQuantizer | None, upsilon: np.ndarray | None = None):
        self.hold = config.compensation == "hold"
        self.coding = "none" if quantizer is None else config.coding
        self.quantizer = quantizer
        self.last_arrived = np.zeros(batch)  # y(t - l); before any arrival: the initial output 0
        self.prev_compensated = np.zeros(batch)
        self.prev_decoded = np.zeros(batch)
        self.max_level = np.zeros(batch)
        if self.coding == "encoder":
            self.upsilon = config.scaling.values(steps) if upsilon is None else np.asarray(upsilon, dtype=float)
            if self.upsilon.ndim == 2 and isinstance(batch, tuple):  # a column per realization, every channel
                self.upsilon = self.upsilon[:, :, None]
            self.encoders = (Encoder(quantizer, batch), Encoder(quantizer, batch))
            self.decoders = (Decoder(batch), Decoder(batch))

    def receive(self, t: int, y: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Process the measurement of time ``t`` (``t >= 1``).

        Every operation is channel by channel: ``y`` and ``h`` are ``(B,)``, or
        ``(B, ny)`` with several output channels.

        Returns
        -------
        y_c, y_hat, dy_hat : ndarray, shape (B,) or (B, ny)
            Compensated measurement, decoded output and decoded increment.
        """
        if self.hold:
            y_c = np.where(h, y, self.last_arrived)
            self.last_arrived = y_c
        else:
            y_c = np.where(h, y, 0.0)
        dy_c = y_c - self.prev_compensated
        self.prev_compensated = y_c
        if self.coding == "none":
            return y_c, y_c, dy_c
        if self.coding == "plain":
            level = self.quantizer.index(y_c)
            np.maximum(self.max_level, np.abs(level), out=self.max_level)
            y_hat = self.quantizer.value_of(level)
            dy_hat = y_hat - self.prev_decoded
            self.prev_decoded = y_hat
            return y_c, y_hat, dy_hat
        ups = self.upsilon[t - 1]
        (enc_y, enc_dy), (dec_y, dec_dy) = self.encoders, self.decoders
        y_hat = dec_y.decode(enc_y.encode(y_c, ups), ups)
        dy_hat = dec_dy.decode(enc_dy.encode(dy_c, ups), ups)
        return y_c, y_hat, dy_hat

    def bits(self) -> np.ndarray:
        """Bits per sample actually used per realization (and output channel), shape
        ``(B,)`` (or ``(B, ny)``).

        ``ceil(log2(2 L + 1))`` with ``L`` the largest level sent (or ``L_q`` for a
        bounded quantizer), summed over the coded signals (``y`` and ``Δy`` for the
        encoder); 64 for an unquantized channel.
        """
        if self.coding == "none":
            return np.full(self.max_level.shape, UNQUANTIZED_BITS)
        if self.coding == "plain":
            levels = [self.max_level]
        else:
            levels = [enc.max_level for enc in self.encoders]
        if self.quantizer.bounded:  # levels may be one per realization: inf (unbounded) keeps the largest sent
            top = np.broadcast_to(self.quantizer.levels, levels[0].shape)
            levels = [np.where(np.isinf(top), lv, top) for lv in levels]
        return sum(bits_for_level(lv) for lv in levels)
