import ast
import dataclasses
import inspect
import math
import re
import warnings

import numpy as np
import pytest
from numpydoc.docscrape import NumpyDocString

from toolbox.controllers import (
    IMFAPC,
    MFAC,
    MFAPC,
    PAPER_PARAMETERS,
    QDDMFAPC,
    Controller,
    EncodedMFAPC,
    MFACLaw,
    PredictiveLaw,
)
from toolbox.errors import ParameterError, TheoremConditionWarning
from toolbox.network import Receiver

#: Section 4.1 of the paper (Liu et al., Symmetry 2025, 17(3), 471), typed from the paper, not from the code.
PAPER_SECTION_4_1 = dict(eps=1e-3, lam=18.0, mu=1e-4, eta=1.0, delta=0.5, M=10.0, phi0=1.5, theta0=(0.3, 0.3, 0.3),
                         N=5, Nu=1, n_p=3)

BAD = [
    ("eta", 0.0), ("eta", 1.5), ("mu", 0.0), ("mu", -1.0), ("lam", 0.0), ("eps", 0.0), ("eps", -1e-3),
    ("phi0", 0.0), ("rho", 0.0), ("rho", 1.01), ("u_min", float("nan")), ("receiver", "hold"),
]
BAD_PREDICTIVE = BAD + [
    ("N", 0), ("N", 2.5), ("Nu", 0), ("Nu", 6), ("n_p", 0), ("delta", 0.0), ("delta", 1.5), ("M", 0.0),
    ("theta0", (0.3, 0.3)), ("theta0", (20.0, 0.0, 0.0)), ("theta0", (float("nan"), 0, 0)),
]


@pytest.mark.parametrize("name, value", BAD)
def test_mfac_rejects_each_invalid_parameter_by_name(name, value):
    with pytest.raises(ParameterError, match=name):
        MFAC.paper(**{name: value})


@pytest.mark.parametrize("cls", [MFAPC, QDDMFAPC, EncodedMFAPC, IMFAPC])
@pytest.mark.parametrize("name, value", BAD_PREDICTIVE)
def test_predictive_controllers_reject_each_invalid_parameter_by_name(cls, name, value):
    with pytest.raises(ParameterError, match=name):
        cls.paper(**{name: value})


def test_input_bounds_must_be_ordered():
    with pytest.raises(ParameterError, match="u_min"):
        IMFAPC.paper(u_min=2.0, u_max=1.0)


def test_paper_parameters_and_receivers():
    c = IMFAPC.paper()
    for key, value in PAPER_PARAMETERS.items():
        assert getattr(c, key) == value
    assert c.receiver == Receiver("hold", "encoder")
    assert QDDMFAPC.paper().receiver == Receiver("zero", "plain")
    assert MFAC.paper().receiver == Receiver.naive()
    # the four receivers of the ablation, each the default of one preset of law (22)
    assert MFAPC.paper().receiver == Receiver("hold", "plain")
    assert EncodedMFAPC.paper().receiver == Receiver("zero", "encoder")
    for preset in (MFAPC, QDDMFAPC, EncodedMFAPC):
        assert preset.paper().law == c.law
    assert IMFAPC.paper(lam=3.0).lam == 3.0


def documented_defaults(cls):
    """``{name: value}`` from numpydoc types such as ``eta : float, default 1.0`` (the first class in
    the MRO that states one wins; ``u_min, u_max : float, default -inf, inf`` pairs up)."""
    out = {}
    for klass in cls.__mro__:
        doc = klass.__dict__.get("__doc__")
        if not doc or klass is object:
            continue
        for param in NumpyDocString(inspect.cleandoc(doc))["Parameters"]:
            found = re.search(r"default\s+(.+)$", param.type)
            if not found:
                continue
            names = [n.strip() for n in param.name.split(",")]
            values = [_literal(v) for v in found.group(1).split(",")]
            assert len(names) == len(values), param
            for name, value in zip(names, values):
                out.setdefault(name, value)
    return out


def _literal(text):
    """A documented default: a number (``1e-5``, ``-inf``) or a Python literal (``None``, ``False``)."""
    try:
        return float(text)
    except ValueError:
        return ast.literal_eval(text.strip())


ESTIMATOR_DEFAULTS = {"eta", "mu", "lam", "eps", "phi0", "rho", "u_min", "u_max", "du_max", "stale",
                      "gate_estimator"}


@pytest.mark.parametrize("law, names", [
    (MFACLaw, ESTIMATOR_DEFAULTS),
    (PredictiveLaw, ESTIMATOR_DEFAULTS | {"N", "Nu", "n_p", "delta", "M"}),
])
def test_law_defaults_are_the_documented_ones(law, names):
    documented = documented_defaults(law)
    assert names <= set(documented), names - set(documented)
    built = law()
    for name in names:
        assert getattr(built, name) == documented[name], (name, getattr(built, name), documented[name])
    # spot checks of the documentation itself (what the theory page and the docstrings promise)
    assert (documented["eta"], documented["rho"], documented["eps"]) == (1.0, 1.0, 1e-5)
    assert math.isinf(documented["u_max"]) and documented["u_max"] > 0 > documented["u_min"]
    if law is PredictiveLaw:
        assert built.theta0 == (1 / 3, 1 / 3, 1 / 3)  # "default: 1/n_p each"
    preset = MFAC if law is MFACLaw else IMFAPC
    assert preset().law == built  # a preset called without a variant takes the law's own defaults


@pytest.mark.parametrize("preset", [MFAPC, QDDMFAPC, EncodedMFAPC, IMFAPC])
def test_paper_variants_carry_section_4_1_and_the_laws_defaults_elsewhere(preset):
    law = preset.paper().law
    for name, value in PAPER_SECTION_4_1.items():
        assert getattr(law, name) == value, name
    # the paper gives no step factor: law (22) as printed, rho = 1; no saturation; the paper's
    # law at stale steps (no stale-data option)
    assert (law.rho, law.u_min, law.u_max) == (1.0, -math.inf, math.inf)
    assert (law.stale, law.gate_estimator) == (None, False)


def test_the_robust_variant_is_the_paper_variant_with_the_two_stale_data_options():
    paper, robust = IMFAPC.paper(), IMFAPC.robust()
    assert robust.law == dataclasses.replace(paper.law, stale="hold", gate_estimator=True)
    assert robust.receiver == paper.receiver


def test_mfac_paper_variant_takes_section_4_1_estimator_parameters_and_lambda():
    law = MFAC.paper().law
    for name in ("eps", "lam", "mu", "eta", "phi0"):
        assert getattr(law, name) == PAPER_SECTION_4_1[name], name
    assert law.rho == 1.0


def test_theorem_2_condition_is_warned_about_not_enforced():
    with pytest.warns(TheoremConditionWarning, match="mu > eta"):
        IMFAPC.paper()  # the paper's own mu = 1e-4 < eta^2 / 16
    with warnings.catch_warnings():
        warnings.simplefilter("error", TheoremConditionWarning)
        IMFAPC.paper(mu=0.1)  # 0.1 > 1/16: no warning


def test_configurations_are_frozen_and_comparable():
    c = IMFAPC.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.lam = 1.0
    assert c == IMFAPC.paper() and c != IMFAPC.paper(lam=1.0)
    assert c.replace(lam=2.0).lam == 2.0 and c.replace(lam=2.0).label == "IMFAPC"
    assert c.replace(label="x", N=3).law == c.law.__class__(**{**c.law.__dict__, "N": 3})
    with pytest.raises(ParameterError, match="lam"):
        c.replace(lam=-2.0)


def test_horizons():
    assert MFAC.paper().horizon == 1 and IMFAPC.paper(N=7).horizon == 7


def test_saturation_clips_the_output():
    from toolbox.controllers.mfac.predictive import PredictiveRun

    run = PredictiveRun(IMFAPC.paper(u_min=-0.1, u_max=0.1).law, 2, 10)
    y_hat = np.zeros((11, 2))
    u = np.zeros((12, 2))
    y_star = np.full(20, 5.0)
    out = run.step(5, y_hat, y_hat, u, y_star)
    np.testing.assert_array_equal(out, [0.1, 0.1])


PREDICTIVE_KEYWORDS = ("M, N, Nu, alpha, b1, b2, coupling, delta, du_max, eps, eta, gate_estimator, lam, mu, n_p, "
                       "phi0, phi_max, reset, rho, stale, theta0, u_max, u_min")


@pytest.mark.parametrize("call, name, allowed", [
    (lambda: PredictiveLaw(lamda=5), "lamda", f"a keyword of PredictiveLaw: one of {PREDICTIVE_KEYWORDS}"),
    (lambda: IMFAPC.paper().replace(lamda=5), "lamda", f"a keyword of PredictiveLaw: one of {PREDICTIVE_KEYWORDS}"),
    (lambda: Controller(law=MFACLaw(), bogus=1.0), "bogus",
     "a keyword of Controller: one of label, law, receiver"),
])
def test_a_law_or_controller_built_by_hand_names_an_unknown_keyword_and_the_allowed_ones(call, name, allowed):
    # The generated __init__ raised a TypeError naming the stray keyword only.
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.name == name and info.value.allowed == allowed


def test_a_registered_law_as_a_controller_kind_lists_its_keywords_for_an_unknown_one():
    from toolbox.controllers.presets import controller_from_mapping
    from toolbox.errors import ConfigurationError

    with pytest.raises(ConfigurationError) as info:
        controller_from_mapping({"kind": "PredictiveLaw", "lamda": 5.0})
    assert str(info.value).startswith("controller: unknown key 'lamda' for PredictiveLaw; allowed: M, N, Nu, ")
    assert "label, lam, mu" in str(info.value) and "receiver" in str(info.value)


def test_a_law_with_its_own_init_takes_its_own_keywords():
    from toolbox.controllers import Law

    class Scaled(MFACLaw):  # not a dataclass of its own: the generated __init__ of MFACLaw is checked
        pass

    with pytest.raises(ParameterError, match="a keyword of Scaled: one of "):
        Scaled(lamda=1.0)

    class OwnInit(Law):
        def __init__(self, gain):  # a hand-written __init__: Python's own TypeError, nothing refused early
            object.__setattr__(self, "gain", gain)

        def start(self, batch, steps):
            raise NotImplementedError

    assert OwnInit(gain=2.0).gain == 2.0
    with pytest.raises(TypeError):
        OwnInit(bogus=1.0)
