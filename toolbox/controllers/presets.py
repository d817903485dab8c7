"""Named controllers as data: a law, a default receiver, and named parameter sets.

``IMFAPC``, ``QDDMFAPC``, ``NMPC`` ... are :class:`ControllerPreset` objects in the
registry's ``"controller"`` slot, the one place that Python, study files and the
paper's reproduction read them from::

    IMFAPC(lam=10.0)              # law (22) with IMFAPC's receiver, label "IMFAPC"
    IMFAPC.paper(Nu=3)            # the paper's parameters, one changed
    IMFAPC.robust()               # the variant that survives heavy attack
    NMPC.oracle(label="oracle")   # the true switching model, shown as "oracle"

Calling a preset builds a :class:`~toolbox.controllers.Controller`: ``receiver`` and
``label`` keywords go to the controller (defaults: the preset's receiver and name),
every other keyword to the law. A variant (``paper``, ``nominal``, ...) starts from
its parameter set. In a study file the same reads::

    [[controllers]]
    kind = "IMFAPC"
    preset = "paper"
    Nu = 3
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from ..errors import ConfigurationError, ParameterError
from ..network.receivers import Receiver
from ..plants.benchmark import PaperPlant
from ..registry import import_hint, kinds, register
from ..serialization import field_slot, from_dict, value_from_data
from .base import Controller, Law
from .classic.lqi import LQILaw
from .classic.lti import PAPER_LINEARIZATION
from .classic.pid import PIDLaw
from .deepc.data import Experiment
from .deepc.law import DeePCLaw
from .mfac.compact import MFACLaw
from .mfac.forms import FullFormLaw, PartialFormLaw
from .mfac.law import PAPER_PARAMETERS
from .mfac.predictive import PredictiveLaw
from .mfac.qp import ConstrainedPredictiveLaw
from .nmpc.law import PAPER_TUNING, NMPCLaw
from .nmpc.models import PaperModel

__all__ = ["ControllerPreset", "PaperPreset", "MFACPreset", "IMFAPCPreset", "NMPCPreset", "PartialFormPreset",
           "FullFormPreset", "controller_from_mapping", "MFAC", "MFAPC", "QDDMFAPC", "EncodedMFAPC", "IMFAPC",
           "ConstrainedIMFAPC", "NMPC", "ROBUST_PARAMETERS", "PFDLMFAC", "FFDLMFAC", "PID", "LQI", "DeePC"]

_CONTROLLER_KEYS = ("receiver", "label")


@dataclasses.dataclass(frozen=True)
class ControllerPreset:
    """A named controller: a law class, its default receiver, and parameter sets.

    Parameters
    ----------
    name : str
        The ``kind`` study files use and the default label.
    law : type
        A :class:`~toolbox.controllers.Law` subclass.
    receiver : Receiver
        The receiver a controller of this name has unless told otherwise.
    variants : mapping of str to mapping
        Named parameter sets of the law (``"paper"``: the paper's Section 4.1, with what a
        preset changes to work on the paper scenarios said in its method's docstring).
        Each is a documented method of the preset's class, ``IMFAPC.paper(**overrides)``
        (the subclasses below), so ``help()`` and an IDE list them.
    summary : str
        One line on what the preset is.
    """

    name: str
    law: type
    receiver: Receiver
    variants: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    summary: str = ""

    registry_slot: ClassVar[str] = "controller"

    def __post_init__(self) -> None:
        if not (isinstance(self.law, type) and issubclass(self.law, Law)):
            raise ConfigurationError(f"preset {self.name!r}: law must be a Law subclass, got {self.law!r}")
        object.__setattr__(self, "variants", {k: dict(v) for k, v in self.variants.items()})
        unreachable = [v for v in self.variants if not callable(getattr(type(self), v, None))]
        if unreachable:
            raise ConfigurationError(f"preset {self.name!r}: variants {unreachable} have no method of the same name "
                                     f"on {type(self).__name__}")

    def __call__(self, **keywords: Any) -> Controller:
        """A controller of this preset with the law's own defaults and ``keywords``."""
        return self._build({}, keywords)

    def variant(self, variant: str, **keywords: Any) -> Controller:
        """A controller from the named parameter set, with ``keywords`` on top."""
        if variant not in self.variants:
            raise ConfigurationError(
                f"{self.name}: unknown preset {variant!r}; allowed: {', '.join(self.variants) or '(none)'}")
        return self._build(self.variants[variant], keywords)

    def keywords(self) -> tuple[str, ...]:
        """Every keyword a call accepts: the law's parameters, ``receiver`` and ``label``."""
        return tuple(f.name for f in dataclasses.fields(self.law) if f.init) + _CONTROLLER_KEYS

    def from_data(self, data: Mapping[str, Any], *, where: str = "controller") -> Controller:
        """Build from a study file's table (``preset`` names a variant; nested tables are built)."""
        data = dict(data)
        variant = data.pop("preset", None)
        allowed = self.keywords()
        for key in data:
            if key not in allowed:
                raise ConfigurationError(
                    f"{where}: unknown key {key!r} for {self.name}; allowed: {', '.join(sorted(allowed))}")
        keywords = {k: value_from_data(v, f"{where}.{k}", slot=_slot(self.law, k)) for k, v in data.items()}
        if variant is None:
            return self(**keywords)
        if not isinstance(variant, str) or variant not in self.variants:
            raise ConfigurationError(f"{where}.preset: unknown preset {variant!r} for {self.name}; "
                                     f"allowed: {', '.join(self.variants) or '(none)'}")
        return self.variant(variant, **keywords)

    def _build(self, base: Mapping[str, Any], keywords: Mapping[str, Any]) -> Controller:
        allowed = self.keywords()
        for key in keywords:
            if key not in allowed:
                raise ParameterError(key, keywords[key],
                                     f"a keyword of {self.name}: one of {', '.join(sorted(allowed))}")
        params = dict(base) | dict(keywords)
        receiver = params.pop("receiver", self.receiver)
        label = params.pop("label", self.name)
        return Controller(law=self.law(**params), receiver=receiver, label=label)

    def __repr__(self) -> str:
        return f"<controller preset {self.name}: {self.law.__name__}, variants {list(self.variants)}>"


class PaperPreset(ControllerPreset):
    """A preset with the paper's parameter set as :meth:`paper`."""

    def paper(self, **overrides: Any) -> Controller:
        """The controller with the ``"paper"`` parameters (``self.variants["paper"]``),
        ``overrides`` on top (law parameters, ``receiver``, ``label``)."""
        return self.variant("paper", **overrides)


class MFACPreset(PaperPreset):
    """MFAC's preset: :meth:`paper` and the MFAC book's MISO / MIMO compact-form examples' code."""

    def hou_5_1(self, **overrides: Any) -> Controller:
        """The parameters and reset of the book's Example 5.1 code (one output, two inputs),
        ``overrides`` on top: the textbook estimator and law, ``reset="bounds"`` (the first
        input's element reset to 0.5 where ``|phi| < 1e-5`` or ``> 50``, no sign test). The
        script's test on the second element also resets the first; the preset does not
        reproduce that slip (it never fires in the published run)."""
        return self.variant("hou_5_1", **overrides)

    def hou_5_2(self, **overrides: Any) -> Controller:
        """The parameters and reset of the book's Example 5.2 code (two inputs, two outputs),
        ``overrides`` on top: the textbook estimator, the law with the spectral norm, and
        ``reset="bounds"`` on the diagonal (``|phi_ii| < 1e-5`` or ``> 50``; no sign test,
        the off-diagonal tests commented out). The script's second-row test resets the
        off-diagonal element instead of the diagonal one; the preset resets the diagonal
        one (neither fires in the published run)."""
        return self.variant("hou_5_2", **overrides)

    def pang_8_4(self, **overrides: Any) -> Controller:
        """The parameters of the chapter-8 collection's CFDL MIMO program ``chap8_04``,
        ``overrides`` on top: the textbook estimator, the textbook diagonal-dominance reset
        (``b1 = 0.08``, ``b2 = 0.4``, ``alpha = 1.5``) and the law with the spectral norm."""
        return self.variant("pang_8_4", **overrides)


class IMFAPCPreset(PaperPreset):
    """IMFAPC's preset: :meth:`paper` and :meth:`robust`."""

    def robust(self, **overrides: Any) -> Controller:
        """The variant that stays bounded under heavy attack: the paper's parameters with
        ``stale="hold"`` and the gated estimator (:data:`ROBUST_PARAMETERS`), ``overrides``
        on top."""
        return self.variant("robust", **overrides)


class NMPCPreset(ControllerPreset):
    """NMPC's preset: :meth:`nominal` and :meth:`oracle` prediction models."""

    def nominal(self, **overrides: Any) -> Controller:
        """NMPC whose model is the paper plant's first regime (the nominal model),
        ``overrides`` on top."""
        return self.variant("nominal", **overrides)

    def oracle(self, **overrides: Any) -> Controller:
        """NMPC whose model is the true switching plant (the oracle), ``overrides`` on top."""
        return self.variant("oracle", **overrides)


class PartialFormPreset(PaperPreset):
    """PFDL-MFAC's preset: :meth:`paper`, :meth:`paper_literal` and the MFAC book examples' code."""

    def paper(self, **overrides: Any) -> Controller:
        """Section 4.1's estimator parameters and lambda with ``L = 3`` and ``mu = 10`` in place
        of the paper's ``1e-4`` (tuned), ``overrides`` on top.

        ``mu = 10`` was chosen by ``comparisons/tuning/paper_presets.py``: over the decades
        ``mu`` = 1e-4 ... 10, the value with no diverged run and the lowest MAE on the design
        seeds 1000-1049 of both paper scenarios, behind this preset's receiver. ``eta = 1``,
        ``lam = 18``, ``eps = 1e-3``, ``phi0 = 1.5`` (the key component; zeros elsewhere) and
        ``rho = 1`` are unchanged. On seeds 0-99 it diverges on none of them (MAE 5.0 and
        4.97 without and with the disturbance: the zero-on-loss receiver limits it, as
        ``MFAC.paper()``). The paper has no partial form; :meth:`paper_literal` has its
        ``mu = 1e-4``, which diverges.
        """
        return self.variant("paper", **overrides)

    def paper_literal(self, **overrides: Any) -> Controller:
        """Section 4.1's estimator parameters and lambda as the paper gives them (those of
        ``MFAC.paper()``, ``mu = 1e-4``) with ``L = 3``, ``overrides`` on top.

        This variant diverges on the paper scenarios: on 99 and 100 of 100 seeds of
        ``scenarios.paper()`` without and with the disturbance (seeds 0-99), and on some
        seeds of the ideal network too (``comparisons/tuning/``). ``mu = 1e-4`` breaks
        Theorem 2's ``mu > eta**2 / 16`` (stated for law (22), not for this form), and
        with it each update makes the estimate fit the last increment exactly,
        ``Phi(t)^T ΔH(t-1) = Δy_hat(t)``. The components that do not multiply ``Δu(t)``
        are then free to take any value; behind the zero-on-loss receiver, where a lost
        packet reads as a jump to 0, they grow until the law's sum over the past input
        changes feeds back unstably. It is kept for studies that need the literal
        numbers; :meth:`paper` is the tuned variant.
        """
        return self.variant("paper_literal", **overrides)

    def hou_4_4(self, **overrides: Any) -> Controller:
        """The parameters of the book's Example 4.4 code, ``overrides`` on top."""
        return self.variant("hou_4_4", **overrides)

    def hou_4_5(self, **overrides: Any) -> Controller:
        """The parameters of the book's Example 4.5 code, ``overrides`` on top."""
        return self.variant("hou_4_5", **overrides)

    def hou_4_6(self, **overrides: Any) -> Controller:
        """The parameters of the book's Example 4.6 code, ``overrides`` on top."""
        return self.variant("hou_4_6", **overrides)

    def pang_8_2(self, **overrides: Any) -> Controller:
        """The parameters of the chapter-8 collection's PFDL program, ``overrides`` on top."""
        return self.variant("pang_8_2", **overrides)


class FullFormPreset(PaperPreset):
    """FFDL-MFAC's preset: :meth:`paper`, :meth:`paper_literal` and the MFAC book examples' code."""

    def paper(self, **overrides: Any) -> Controller:
        """Section 4.1's estimator parameters and lambda with ``Ly = 1``, ``Lu = 2`` and
        ``mu = 10`` in place of the paper's ``1e-4`` (tuned), ``overrides`` on top.

        ``mu = 10`` was chosen by ``comparisons/tuning/paper_presets.py``: over the decades
        ``mu`` = 1e-4 ... 10, the value with no diverged run and the lowest MAE on the design
        seeds 1000-1049 of both paper scenarios, behind this preset's receiver. ``eta = 1``,
        ``lam = 18``, ``eps = 1e-3``, ``phi0 = 1.5`` (the key component; zeros elsewhere) and
        ``rho = 1`` are unchanged. On seeds 0-99 it diverges on none of them (MAE 4.72 and
        4.69 without and with the disturbance: the zero-on-loss receiver limits it, as
        ``MFAC.paper()``). The paper has no full form; :meth:`paper_literal` has its
        ``mu = 1e-4``, which diverges.
        """
        return self.variant("paper", **overrides)

    def paper_literal(self, **overrides: Any) -> Controller:
        """Section 4.1's estimator parameters and lambda as the paper gives them (those of
        ``MFAC.paper()``, ``mu = 1e-4``) with ``Ly = 1``, ``Lu = 2``, ``overrides`` on top.

        This variant diverges on the paper scenarios: on 97 of 100 seeds of
        ``scenarios.paper()`` both without and with the disturbance (seeds 0-99)
        (``comparisons/tuning/``). ``mu = 1e-4`` breaks Theorem 2's ``mu > eta**2 / 16``
        (stated for law (22), not for this form), and with it each update makes the
        estimate fit the last increment exactly, ``Phi(t)^T ΔH(t-1) = Δy_hat(t)``. The
        components that do not multiply ``Δu(t)`` are then free to take any value;
        behind the zero-on-loss receiver, where a lost packet reads as a jump to 0 (and
        enters ``ΔH`` itself through ``Δy_hat``), they grow until the law's sums over
        the past changes feed back unstably. It is kept for studies that need the
        literal numbers; :meth:`paper` is the tuned variant.
        """
        return self.variant("paper_literal", **overrides)

    def hou_4_7(self, **overrides: Any) -> Controller:
        """The parameters of the book's Example 4.7 code, ``overrides`` on top."""
        return self.variant("hou_4_7", **overrides)

    def hou_4_8(self, **overrides: Any) -> Controller:
        """The parameters of the book's Example 4.8 code, ``overrides`` on top."""
        return self.variant("hou_4_8", **overrides)

    def pang_8_3(self, **overrides: Any) -> Controller:
        """The parameters of the chapter-8 collection's FFDL program, ``overrides`` on top."""
        return self.variant("pang_8_3", **overrides)


def _slot(law: type, key: str) -> str | None:
    return "receiver" if key == "receiver" else field_slot(law, key)


def controller_from_mapping(data: Mapping[str, Any], *, where: str = "controller") -> Controller:
    """Build a controller from a study file's table.

    ``kind`` names a controller preset (``"IMFAPC"``), a registered law (wrapped in a
    :class:`~toolbox.controllers.Controller`; ``receiver`` and ``label`` are then
    keywords too) or ``"Controller"`` itself (with a ``law`` table). ``preset``
    (optional) names one of the preset's parameter sets. Example::

        [[controllers]]
        kind = "IMFAPC"
        preset = "paper"
        lam = 10.0
        receiver = { kind = "Receiver", compensation = "zero", coding = "encoder" }
    """
    if not isinstance(data, Mapping):
        raise ConfigurationError(f"{where}: expected a table with a 'kind' key, got {data!r}")
    kind = data.get("kind")
    presets, laws = kinds("controller"), kinds("law")
    if isinstance(kind, str) and kind in presets:
        return from_dict(data, where=where, slot="controller")
    if isinstance(kind, str) and kind in laws:
        body = {k: v for k, v in data.items() if k != "kind"}
        if "preset" in body:
            raise ConfigurationError(f"{where}.preset: the law {kind} has no presets; give its parameters")
        return ControllerPreset(kind, laws[kind], Receiver()).from_data(body, where=where)
    allowed = sorted(presets) + sorted(laws)
    raise ConfigurationError(f"{where}.kind: unknown controller {kind!r}; allowed controllers: {', '.join(allowed)}"
                             f"{import_hint(kind)}")


# The four receivers of the ablation: compensation (zero on loss / hold-last) × coding
# (plain quantizer / encoder-decoder), each the default of one preset of law (22).
_NAIVE = Receiver("zero", "plain")
_HOLD_PLAIN = Receiver("hold", "plain")
_ZERO_ENCODER = Receiver("zero", "encoder")
_IMFAPC_RECEIVER = Receiver("hold", "encoder")
_MFAC_PAPER = {k: PAPER_PARAMETERS[k] for k in ("eps", "lam", "mu", "eta", "phi0")}
#: The variant of law (22) that survives heavy attack: the paper's parameters, no new
#: input without new data, the estimator run on fresh data only (the robustness page).
ROBUST_PARAMETERS = PAPER_PARAMETERS | {"stale": "hold", "gate_estimator": True}

# The MFAC book's MISO / MIMO compact-form examples, as their code has them (docs: the theory page's
# "Several channels" and the MIMO example code page; checked in tests/reference/test_reference_mimo_code.py).
_HOU_5 = {"eta": 1.0, "mu": 1.0, "rho": 1.0, "eps": 1e-5, "reset": "bounds", "phi_max": 50.0}
MFAC = register(MFACPreset(
    "MFAC", MFACLaw, _NAIVE,
    {"paper": _MFAC_PAPER,
     "hou_5_1": _HOU_5 | {"lam": 3.0, "phi0": ((0.5, -0.2),)},
     "hou_5_2": _HOU_5 | {"lam": 0.5, "phi0": ((0.5, 0.1), (0.1, 0.5)), "norm": "spectral"},
     "pang_8_4": {"eta": 1.0, "mu": 1.0, "rho": 1.0, "lam": 0.5, "phi0": ((0.5, 0.01), (0.01, 0.5)),
                  "reset": "dominance", "b1": 0.08, "b2": 0.4, "alpha": 1.5, "norm": "spectral"}},
    "compact-form MFAC behind the naive receiver (zero on loss, plain quantizer); 'paper': Section 4.1's "
    "estimator parameters and lambda; 'hou_5_1', 'hou_5_2', 'pang_8_4': the MFAC book's MISO / MIMO examples' "
    "code"))
MFAPC = register(PaperPreset(
    "MFAPC", PredictiveLaw, _HOLD_PLAIN, {"paper": PAPER_PARAMETERS},
    "law (22) behind hold-last compensation and the plain quantizer (IMFAPC without its encoder/decoder); "
    "'paper': Section 4.1"))
QDDMFAPC = register(PaperPreset(
    "QDDMFAPC", PredictiveLaw, _NAIVE, {"paper": PAPER_PARAMETERS},
    "the paper's comparison (its ref. [32], as we read it): law (22) fed y_DoS (zero on loss) through the "
    "plain quantizer"))
EncodedMFAPC = register(PaperPreset(
    "EncodedMFAPC", PredictiveLaw, _ZERO_ENCODER, {"paper": PAPER_PARAMETERS},
    "law (22) behind IMFAPC's encoder/decoder on y and Δy but no compensation (a lost packet reads as 0; "
    "IMFAPC without hold-last)"))
IMFAPC = register(IMFAPCPreset(
    "IMFAPC", PredictiveLaw, _IMFAPC_RECEIVER, {"paper": PAPER_PARAMETERS, "robust": ROBUST_PARAMETERS},
    "the paper's method: law (22) + hold-last compensation + encoder/decoder on y and Δy (u_min/u_max "
    "saturate the output); 'robust': the paper's parameters with stale='hold' and the gated estimator"))
ConstrainedIMFAPC = register(PaperPreset(
    "ConstrainedIMFAPC", ConstrainedPredictiveLaw, _IMFAPC_RECEIVER, {"paper": PAPER_PARAMETERS},
    "IMFAPC with the constrained QP step in place of law (22) (u_min/u_max/du_max are hard bounds)"))
NMPC = register(NMPCPreset(
    "NMPC", NMPCLaw, _IMFAPC_RECEIVER,
    {"nominal": {"model": PaperModel(switching=False)} | PAPER_TUNING,
     "oracle": {"model": PaperModel(switching=True)} | PAPER_TUNING},
    "NMPC (CasADi) behind IMFAPC's receiver; 'nominal': the paper plant's first regime as the model; "
    "'oracle': the true switching model"))

# --- the rest of the MFAC family (partial and full form) -------------------------------------------------------
# The book examples' parameters as published in their example code (docs/baselines.md says which example each
# variant reproduces, and to what tolerance). "paper_literal": Section 4.1's estimator parameters and lambda, as
# MFAC's, with the book's usual orders (L = 3; Ly = 1, Lu = 2): the paper itself has no partial or full form.
# Its mu = 1e-4 diverges on the paper scenarios, so "paper" has the mu that comparisons/tuning/paper_presets.py
# selects on its design seeds (its README has the grid, the criterion and the measured tables).
_HOU_CODE_RESET = {"eps": 1e-5, "reset": "component", "phi_reset": 0.5}
_FORMS_TUNED = {"mu": 10.0}
PFDLMFAC = register(PartialFormPreset(
    "PFDLMFAC", PartialFormLaw, _NAIVE,
    {"paper": _MFAC_PAPER | {"L": 3} | _FORMS_TUNED,
     "paper_literal": _MFAC_PAPER | {"L": 3},
     "hou_4_4": {"L": 3, "eta": 0.75, "mu": 0.9, "rho": 0.5, "lam": 0.01, "phi0": 1.0} | _HOU_CODE_RESET,
     "hou_4_5": {"L": 3, "eta": 0.75, "mu": 0.9, "rho": 0.4, "lam": 0.01, "phi0": 1.0} | _HOU_CODE_RESET,
     "hou_4_6": {"L": 3, "eta": 0.5, "mu": 1.0, "rho": 0.5, "lam": 0.01, "phi0": 1.0} | _HOU_CODE_RESET,
     "pang_8_2": {"L": 3, "eta": 0.5, "mu": 1.0, "rho": (0.5, 0.5, 0.5), "lam": 0.01, "eps": 1e-5, "phi0": 2.0}},
    "partial-form MFAC (length L) behind MFAC's receiver; 'paper': Section 4.1's estimator parameters with mu "
    "tuned (10 for 1e-4), L = 3; 'paper_literal': with the paper's mu (diverges); 'hou_4_4', 'hou_4_5', 'hou_4_6', "
    "'pang_8_2': the book examples' code"))
FFDLMFAC = register(FullFormPreset(
    "FFDLMFAC", FullFormLaw, _NAIVE,
    {"paper": _MFAC_PAPER | {"Ly": 1, "Lu": 2} | _FORMS_TUNED,
     "paper_literal": _MFAC_PAPER | {"Ly": 1, "Lu": 2},
     "hou_4_7": {"Ly": 1, "Lu": 2, "eta": 0.2, "mu": 1.0, "rho": 0.7, "lam": 10.0, "phi0": (-2.0, 0.5, 0.2)}
     | _HOU_CODE_RESET,
     "hou_4_8": {"Ly": 1, "Lu": 2, "eta": 0.2, "mu": 1.0, "rho": 0.7, "lam": 0.1, "phi0": (2.0, 0.5, 0.2)}
     | _HOU_CODE_RESET,
     "pang_8_3": {"Ly": 1, "Lu": 1, "eta": 0.2, "mu": 1.0, "rho": (0.7, 0.7), "lam": 0.001, "eps": 1e-5,
                  "phi0": (1.0, 1.0)}},
    "full-form MFAC (pseudo-orders Ly, Lu) behind MFAC's receiver; 'paper': Section 4.1's estimator parameters "
    "with mu tuned (10 for 1e-4), Ly = 1, Lu = 2; 'paper_literal': with the paper's mu (diverges); 'hou_4_7', "
    "'hou_4_8', 'pang_8_3': the book examples' code"))

# --- classic baselines through python-control (PID, LQI) --------------------------------------------------------
# Behind IMFAPC's receiver, as the model-based controllers. "paper": designed on the paper plant's first regime
# linearized at the origin (lti.PAPER_LINEARIZATION): PID by the AMIGO rule, LQI by Bryson's rule (y scaled by
# the reference's amplitude 5, u by the 3 that holds the plant at +-5, the integral state by 3 y_max).
PID = register(PaperPreset(
    "PID", PIDLaw, _IMFAPC_RECEIVER, {"paper": {"model": PAPER_LINEARIZATION, "rule": "amigo_pid"}},
    "discrete PID (derivative filter, back-calculation anti-windup; one loop per output-input pair on a plant of "
    "several channels) behind IMFAPC's receiver; 'paper': AMIGO gains from the paper plant's linearization at the "
    "origin"))
LQI = register(PaperPreset(
    "LQI", LQILaw, _IMFAPC_RECEIVER,
    {"paper": {"model": PAPER_LINEARIZATION, "q_y": 1.0, "q_i": 0.1, "r": (5.0 / 3.0) ** 2}},
    "LQR with integral action (control.dlqr; an integrator per output of a MIMO model) and a Kalman observer "
    "(control.dlqe) behind IMFAPC's receiver; 'paper': Bryson's weights on the paper plant's linearization at the "
    "origin"))

# --- DeePC ------------------------------------------------------------------------------------------------------
# "paper": an experiment on the paper plant during its first regime (t = 1 ... 400, i.i.d. uniform input in
# [-3, 3]: the +-5 steady states need |u| <= 3.2), the NMPC presets' horizon, weights and bounds, and the
# incremental form with lambda_g = 100 (offset-free with a linear data model; see docs/baselines.md).
DeePC = register(PaperPreset(
    "DeePC", DeePCLaw, _IMFAPC_RECEIVER,
    {"paper": {"data": Experiment(plant=PaperPlant(), signal="uniform", length=400, amplitude=3.0, seed=0),
               "T_ini": 4, "incremental": True, "lambda_g": 100.0} | PAPER_TUNING},
    "DeePC (the reduced QP factored once and solved exactly per realization; qp='cvxpy': one cvxpy problem for "
    "the batch) behind IMFAPC's receiver; 'paper': "
    "data from the paper plant's first regime, NMPC's tuning, incremental form"))
