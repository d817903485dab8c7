"""Controllers: the MFAC family (data-driven) and the model-based references.

All are frozen configuration dataclasses with a ``start(batch, steps)`` method
(see :mod:`toolbox.controllers.base`).
"""

from .base import Controller, ControllerRun
from .datadriven import PAPER_PARAMETERS, DataDrivenController
from .mfac import MFAC
from .mfapc import IMFAPC, MFAPC, QDDMFAPC

__all__ = [
    "Controller",
    "ControllerRun",
    "DataDrivenController",
    "PAPER_PARAMETERS",
    "MFAC",
    "MFAPC",
    "QDDMFAPC",
    "IMFAPC",
]

try:  # optional modules added by later work (model-based and constrained controllers)
    from .qp import ConstrainedIMFAPC  # noqa: F401

    __all__.append("ConstrainedIMFAPC")
except ImportError:  # pragma: no cover - module not present yet
    pass
try:
    from .nmpc import NMPC  # noqa: F401

    __all__.append("NMPC")
except ImportError:  # pragma: no cover
    pass
