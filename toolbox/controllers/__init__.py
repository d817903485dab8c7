"""Controllers: the MFAC family (data-driven), the constrained QP step and the
model-based NMPC reference.

All are frozen configuration dataclasses with a ``start(batch, steps)`` method
(see :mod:`toolbox.controllers.base`).
"""

from .base import Controller, ControllerRun
from .datadriven import PAPER_PARAMETERS, DataDrivenController
from .mfac import MFAC
from .mfapc import IMFAPC, MFAPC, QDDMFAPC
from .nmpc import NMPC
from .qp import ConstrainedIMFAPC

__all__ = [
    "Controller",
    "ControllerRun",
    "DataDrivenController",
    "PAPER_PARAMETERS",
    "MFAC",
    "MFAPC",
    "QDDMFAPC",
    "IMFAPC",
    "ConstrainedIMFAPC",
    "NMPC",
]

