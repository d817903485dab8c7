"""The sensor-to-controller channel of a scenario: an attack model and a quantizer."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from ..errors import ParameterError
from ..random import streams
from ..registry import register
from ..validation import check_choice
from .attacks import AttackModel, NoAttack
from .quantizer import UniformQuantizer

__all__ = ["Network", "PACKETS"]

#: How the output channels' measurements travel: one packet per sample for all of them, or one each.
PACKETS = ("joint", "independent")


@register
@dataclasses.dataclass(frozen=True)
class Network:
    """The sensor-to-controller channel of a scenario.

    Parameters
    ----------
    attack : AttackModel
        Which packets arrive.
    quantizer : UniformQuantizer or None
        What one packet can carry; ``None`` sends exact floats (an ideal channel).
    packets : {"joint", "independent"}, default "joint"
        With several output channels: ``"joint"`` sends one packet per sample holding
        every channel, so the attack drops all of a step's measurements together;
        ``"independent"`` sends one packet per channel, each dropped on its own draw of
        the attack model (channel ``c`` from its own random stream, channel 0 from the
        stream a single-output plant uses). Nothing changes with one output.
    """

    attack: AttackModel = dataclasses.field(default_factory=NoAttack)
    quantizer: UniformQuantizer | None = None
    packets: str = "joint"

    registry_slot: ClassVar[str] = "network"

    def __post_init__(self):
        if not isinstance(self.attack, AttackModel):
            raise ParameterError("network.attack", self.attack, "an AttackModel")
        if self.quantizer is not None and not isinstance(self.quantizer, UniformQuantizer):
            raise ParameterError("network.quantizer", self.quantizer, "a UniformQuantizer or None")
        check_choice("network.packets", self.packets, PACKETS)

    @classmethod
    def ideal(cls) -> Network:
        """No attack, no quantizer."""
        return cls()

    def arrivals(self, seeds: np.ndarray, steps: int, channels: int = 1) -> np.ndarray:
        """The arrival flags of every realization: ``(B, steps + 1)``, or ``(B, steps + 1,
        channels)`` for several output channels (the joint packet's flag repeated on
        every channel, or one draw per channel)."""
        h = self.attack.sample(streams(seeds, "attack"), steps)
        if channels == 1:
            return h
        if self.packets == "joint":
            return np.repeat(h[:, :, None], channels, axis=2)
        out = np.empty((*h.shape, channels), dtype=bool)
        out[:, :, 0] = h
        for c in range(1, channels):
            out[:, :, c] = self.attack.sample(streams(seeds, "attack", channel=c), steps)
        return out
