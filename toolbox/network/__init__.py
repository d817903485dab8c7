"""The network between the plant's sensor and the controller.

* :mod:`~toolbox.network.attacks` — denial-of-service attack models (which packets arrive);
* :mod:`~toolbox.network.quantizer` — the uniform quantizer (what one packet can carry);
* :mod:`~toolbox.network.channel` — :class:`Network`, the two together, part of a scenario;
* :mod:`~toolbox.network.coding` — the encoder/decoder pair and its scaling schedules;
* :mod:`~toolbox.network.receivers` — :class:`Receiver`, compensation and decoding in front
  of a control law (part of a controller).
"""

from .attacks import AttackModel, BernoulliDoS, GilbertElliottDoS, NoAttack, PeriodicDoS, ScheduleDoS
from .channel import Network
from .coding import ConstantScaling, Decoder, Encoder, GeometricScaling, InverseTimeScaling, ScalingSchedule
from .quantizer import RealizationQuantizer, UniformQuantizer, bits_for_level
from .receivers import CODINGS, COMPENSATIONS, Receiver, ReceiverRun

__all__ = [
    "AttackModel",
    "NoAttack",
    "BernoulliDoS",
    "ScheduleDoS",
    "GilbertElliottDoS",
    "PeriodicDoS",
    "UniformQuantizer",
    "RealizationQuantizer",
    "bits_for_level",
    "Network",
    "ScalingSchedule",
    "InverseTimeScaling",
    "ConstantScaling",
    "GeometricScaling",
    "Encoder",
    "Decoder",
    "Receiver",
    "ReceiverRun",
    "COMPENSATIONS",
    "CODINGS",
]
