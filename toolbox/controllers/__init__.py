"""Controllers: a control law, a receiver and a label (:mod:`~toolbox.controllers.base`).

Named presets (:mod:`~toolbox.controllers.presets`), each a law with a default
receiver and named parameter sets:

* ``MFAC`` — compact-form MFAC (:class:`~toolbox.controllers.mfac.MFACLaw`);
* ``QDDMFAPC``, ``MFAPC``, ``EncodedMFAPC``, ``IMFAPC`` — law (22)
  (:class:`~toolbox.controllers.mfapc.PredictiveLaw`) behind the four receivers of the
  ablation: zero on loss or hold-last, plain quantizer or encoder/decoder;
  ``IMFAPC.robust()`` — law (22) with the stale-data options
  (:mod:`~toolbox.controllers.stale`) that keep it bounded under heavy attack;
* ``ConstrainedIMFAPC`` — the constrained QP step
  (:class:`~toolbox.controllers.qp.ConstrainedPredictiveLaw`);
* ``NMPC`` — model-based NMPC in CasADi (:class:`~toolbox.controllers.nmpc.NMPCLaw`);
* ``PFDLMFAC``, ``FFDLMFAC`` — the partial and full forms of MFAC
  (:mod:`~toolbox.controllers.mfac_forms`);
* ``PID``, ``LQI`` — the classic baselines through python-control
  (:mod:`~toolbox.controllers.pid`, :mod:`~toolbox.controllers.lqi`);
* ``DeePC`` — data-enabled predictive control in cvxpy (:mod:`~toolbox.controllers.deepc`).
"""

from .base import Controller, Law, LawRun
from .datadriven import PAPER_PARAMETERS, DataDrivenRun, EstimatorLaw, OutputLimits
from .deepc import DeePCLaw
from .deepc_data import Experiment, RecordedData
from .lqi import LQILaw
from .mfac import MFACLaw
from .mfac_forms import FormLaw, FullFormLaw, PartialFormLaw, PseudoGradientEstimator
from .mfapc import PredictionParameters, PredictiveLaw
from .nmpc import NMPCLaw
from .pid import PIDLaw
from .presets import (
    FFDLMFAC,
    IMFAPC,
    LQI,
    MFAC,
    MFAPC,
    NMPC,
    PFDLMFAC,
    PID,
    QDDMFAPC,
    ROBUST_PARAMETERS,
    ConstrainedIMFAPC,
    ControllerPreset,
    DeePC,
    EncodedMFAPC,
    controller_from_mapping,
)
from .qp import ConstrainedPredictiveLaw
from .stale import STALE_CHOICES, StaleDataOptions

__all__ = [
    "Controller",
    "Law",
    "LawRun",
    "ControllerPreset",
    "controller_from_mapping",
    "PAPER_PARAMETERS",
    "EstimatorLaw",
    "OutputLimits",
    "DataDrivenRun",
    "PredictionParameters",
    "StaleDataOptions",
    "STALE_CHOICES",
    "ROBUST_PARAMETERS",
    "MFACLaw",
    "PredictiveLaw",
    "ConstrainedPredictiveLaw",
    "NMPCLaw",
    "MFAC",
    "MFAPC",
    "QDDMFAPC",
    "EncodedMFAPC",
    "IMFAPC",
    "ConstrainedIMFAPC",
    "NMPC",
    "FormLaw",
    "PartialFormLaw",
    "FullFormLaw",
    "PseudoGradientEstimator",
    "PFDLMFAC",
    "FFDLMFAC",
    "PIDLaw",
    "LQILaw",
    "PID",
    "LQI",
    "DeePCLaw",
    "Experiment",
    "RecordedData",
    "DeePC",
]
