"""Controllers: a control law, a receiver and a label (:mod:`~toolbox.controllers.base`).

Named presets (:mod:`~toolbox.controllers.presets`), each a law with a default
receiver and named parameter sets:

* ``MFAC`` — compact-form MFAC (:class:`~toolbox.controllers.mfac.compact.MFACLaw`);
* ``QDDMFAPC``, ``MFAPC``, ``EncodedMFAPC``, ``IMFAPC`` — law (22)
  (:class:`~toolbox.controllers.mfac.predictive.PredictiveLaw`) behind the four receivers of the
  ablation: zero on loss or hold-last, plain quantizer or encoder/decoder;
  ``IMFAPC.robust()`` — law (22) with the stale-data options
  (:mod:`~toolbox.controllers.mfac.stale`) that keep it bounded under heavy attack;
* ``ConstrainedIMFAPC`` — the constrained QP step
  (:class:`~toolbox.controllers.mfac.qp.ConstrainedPredictiveLaw`);
* ``NMPC`` — model-based NMPC in CasADi (:class:`~toolbox.controllers.nmpc.law.NMPCLaw`);
* ``PFDLMFAC``, ``FFDLMFAC`` — the partial and full forms of MFAC
  (:mod:`~toolbox.controllers.mfac.forms`);
* ``PID``, ``LQI`` — the classic baselines through python-control
  (:mod:`~toolbox.controllers.classic.pid`, :mod:`~toolbox.controllers.classic.lqi`);
* ``DeePC`` — data-enabled predictive control in cvxpy (:mod:`~toolbox.controllers.deepc.law`).

:func:`~toolbox.controllers.operating_point.at_operating_point` runs a law designed in
deviation variables (LQI or PID on a linearization) on a plant's absolute signals.
"""

from .base import Controller, Law, LawRun
from .classic.lqi import LQILaw
from .classic.pid import PIDLaw
from .deepc.data import Experiment, RecordedData
from .deepc.law import DeePCLaw
from .mfac.compact import MFACLaw
from .mfac.forms import FormLaw, FullFormLaw, PartialFormLaw, PseudoGradientEstimator
from .mfac.law import PAPER_PARAMETERS, DataDrivenRun, EstimatorLaw, OutputLimits
from .mfac.predictive import PredictionParameters, PredictiveLaw
from .mfac.qp import ConstrainedPredictiveLaw
from .mfac.stale import STALE_CHOICES, StaleDataOptions
from .nmpc.law import NMPCLaw
from .operating_point import OperatingPointLaw, at_operating_point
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
    FullFormPreset,
    IMFAPCPreset,
    NMPCPreset,
    PaperPreset,
    PartialFormPreset,
    controller_from_mapping,
)

__all__ = [
    "Controller",
    "Law",
    "LawRun",
    "ControllerPreset",
    "PaperPreset",
    "IMFAPCPreset",
    "NMPCPreset",
    "PartialFormPreset",
    "FullFormPreset",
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
    "OperatingPointLaw",
    "at_operating_point",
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
