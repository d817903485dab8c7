"""Presets: every named parameter set is a documented method (help() and an IDE list
it), and a keyword the law does not have is a ParameterError listing the allowed names."""

from __future__ import annotations

import inspect
import pydoc

import pytest

from toolbox.controllers import FFDLMFAC, IMFAPC, MFAC, NMPC, PFDLMFAC, Controller, ControllerPreset, PaperPreset
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.network import Receiver
from toolbox.registry import kinds

PRESETS = sorted(name for name, preset in kinds("controller").items() if isinstance(preset, ControllerPreset))


@pytest.mark.parametrize("name", PRESETS)
def test_every_variant_of_every_registered_preset_is_a_documented_method(name):
    preset = kinds("controller")[name]
    for variant in preset.variants:
        method = getattr(type(preset), variant)
        assert inspect.isfunction(method) and method.__doc__, (name, variant)
        assert isinstance(getattr(preset, variant)(), Controller)


def test_help_lists_the_variants():
    text = pydoc.render_doc(IMFAPC, renderer=pydoc.plaintext)
    assert "robust(self, **overrides" in text and "paper(self, **overrides" in text
    assert "hou_4_4(self, **overrides" in pydoc.render_doc(PFDLMFAC, renderer=pydoc.plaintext)


@pytest.mark.parametrize("call, name", [
    (lambda: MFAC.paper(bogus=1.0), "bogus"),
    (lambda: IMFAPC.paper(lamda=5), "lamda"),
    (lambda: IMFAPC(lamda=5), "lamda"),
    (lambda: NMPC.oracle(Np=3), "Np"),
    (lambda: FFDLMFAC.hou_4_7(L=3), "L"),
])
def test_an_unknown_keyword_names_itself_and_the_allowed_ones(call, name):
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.name == name
    assert "receiver, " in info.value.allowed and "label, " in info.value.allowed


def test_an_unknown_attribute_of_a_preset_is_an_attribute_error():
    with pytest.raises(AttributeError):
        IMFAPC.nominal  # noqa: B018 - NMPC's variant, not IMFAPC's


def test_a_variant_without_its_method_is_refused():
    with pytest.raises(ConfigurationError, match="variants \\['slow'\\] have no method"):
        ControllerPreset("MyMFAC", type(MFAC.paper().law), Receiver(), {"slow": {"rho": 0.2}})
    assert PaperPreset("MyMFAC", type(MFAC.paper().law), Receiver(), {"paper": {"rho": 0.2}}).paper().law.rho == 0.2
