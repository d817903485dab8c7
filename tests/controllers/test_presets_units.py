"""Controller presets as data (toolbox/controllers/presets.py) piece by piece: what a call, a
variant and a study file's table build (the receiver, the label, the law's parameters and
which wins), the keywords a preset takes, every refusal with its whole message, and
controller_from_mapping for a preset, a bare law and an unknown kind. No closed loop is run.
"""

from __future__ import annotations

import pytest

from toolbox.controllers import (
    IMFAPC,
    MFAC,
    NMPC,
    Controller,
    ControllerPreset,
    PaperPreset,
    controller_from_mapping,
)
from toolbox.controllers.mfac.compact import MFACLaw
from toolbox.controllers.mfac.law import PAPER_PARAMETERS
from toolbox.controllers.nmpc.models import PaperModel
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.network import GeometricScaling, Receiver
from toolbox.registry import kinds

#: The keywords of a preset of MFACLaw, sorted as the messages list them.
MFAC_KEYWORDS = ", ".join(sorted(MFAC.keywords()))


def _config_error(call, *args, **kw) -> str:
    with pytest.raises(ConfigurationError) as err:
        call(*args, **kw)
    return str(err.value)


def test_a_call_builds_the_law_with_the_presets_receiver_and_name():
    """Without keywords: the law's own defaults, the preset's receiver, its name as label."""
    c = IMFAPC()
    assert isinstance(c, Controller) and c.label == "IMFAPC"
    assert c.receiver == Receiver("hold", "encoder") and c.law == type(IMFAPC.paper().law)()
    naive = MFAC(lam=2.0)
    assert naive.receiver == Receiver("zero", "plain") and naive.law.lam == 2.0 and naive.label == "MFAC"


def test_a_variant_starts_from_its_parameters_and_keywords_win():
    """The variant's parameter set, then the keywords on top; ``receiver`` and ``label`` go
    to the controller, not to the law."""
    paper = IMFAPC.paper()
    assert (paper.law.lam, paper.law.mu, paper.law.Nu) == (PAPER_PARAMETERS["lam"], PAPER_PARAMETERS["mu"],
                                                           PAPER_PARAMETERS["Nu"])
    receiver = Receiver("zero", "encoder", GeometricScaling(ratio=0.9))
    c = IMFAPC.variant("paper", lam=3.0, receiver=receiver, label="mine")
    assert (c.law.lam, c.law.mu, c.receiver, c.label) == (3.0, PAPER_PARAMETERS["mu"], receiver, "mine")
    robust = IMFAPC.robust(Nu=1)
    assert (robust.law.stale, robust.law.gate_estimator, robust.law.Nu) == ("hold", True, 1)
    assert NMPC.oracle().law.model == PaperModel(switching=True)
    assert NMPC.nominal().law.model == PaperModel(switching=False)


@pytest.mark.parametrize("name", sorted(n for n, p in kinds("controller").items() if isinstance(p, ControllerPreset)))
def test_every_variant_method_passes_its_overrides_on(name):
    """Each documented variant method (``MFAC.hou_5_1(...)``, ``NMPC.nominal(...)``, ...)
    hands its keywords to the variant: the label given is the controller's."""
    preset = kinds("controller")[name]
    for variant in preset.variants:
        assert getattr(preset, variant)(label=f"{name}.{variant}").label == f"{name}.{variant}"


def test_the_keywords_are_the_laws_init_fields_then_receiver_and_label():
    """In the law's field order, the controller's two keywords last."""
    import dataclasses

    fields = tuple(f.name for f in dataclasses.fields(MFACLaw) if f.init)
    assert MFAC.keywords() == fields + ("receiver", "label")


def test_an_unknown_keyword_is_refused_with_the_sorted_keywords():
    """The message names the keyword, its value and every keyword of the preset, sorted."""
    with pytest.raises(ParameterError) as err:
        MFAC.variant("paper", lamda=5.0)
    assert (err.value.name, err.value.value) == ("lamda", 5.0)
    assert str(err.value) == f"invalid lamda=5.0: expected a keyword of MFAC: one of {MFAC_KEYWORDS}"


def test_an_unknown_variant_lists_the_variants_in_order():
    """In their definition order; a preset without variants says ``(none)``."""
    assert _config_error(MFAC.variant, "robust") == (
        "MFAC: unknown preset 'robust'; allowed: paper, hou_5_1, hou_5_2, pang_8_4")
    bare = ControllerPreset("Bare", MFACLaw, Receiver())
    assert _config_error(bare.variant, "paper") == "Bare: unknown preset 'paper'; allowed: (none)"


def test_a_preset_checks_its_law_and_its_variants_with_the_whole_message():
    """The law must be a Law subclass; every variant needs a method of its name."""
    assert _config_error(ControllerPreset, "Bad", Receiver, Receiver()) == (
        f"preset 'Bad': law must be a Law subclass, got {Receiver!r}")
    assert _config_error(ControllerPreset, "Bad", MFACLaw(), Receiver()).startswith(
        "preset 'Bad': law must be a Law subclass, got MFACLaw(")
    assert _config_error(PaperPreset, "Bad", MFACLaw, Receiver(), {"paper": {}, "slow": {}, "fast": {}}) == (
        "preset 'Bad': variants ['slow', 'fast'] have no method of the same name on PaperPreset")


def test_a_presets_variants_are_its_own_copies():
    """Changing the mapping a preset was made from changes nothing in the preset."""
    params = {"rho": 0.2}
    variants = {"paper": params}
    preset = PaperPreset("Copy", MFACLaw, Receiver(), variants)
    params["rho"] = 0.9
    variants["paper"] = {"rho": 0.7}
    assert preset.variants == {"paper": {"rho": 0.2}} and preset.paper().law.rho == 0.2
    assert type(preset.variants["paper"]) is dict


def test_the_repr_names_the_law_and_the_variants():
    """What the REPL shows for a preset."""
    assert repr(IMFAPC) == "<controller preset IMFAPC: PredictiveLaw, variants ['paper', 'robust']>"
    assert repr(ControllerPreset("Bare", MFACLaw, Receiver())) == "<controller preset Bare: MFACLaw, variants []>"


def test_a_table_builds_the_variant_its_keywords_and_its_nested_tables():
    """``preset`` names the variant; ``receiver`` is built as a receiver, ``inf`` read."""
    c = IMFAPC.from_data({"preset": "paper", "lam": 4.0, "u_max": "inf", "label": "tab",
                          "receiver": {"kind": "Receiver", "compensation": "zero", "coding": "plain"}})
    assert (c.law.lam, c.law.mu, c.label) == (4.0, PAPER_PARAMETERS["mu"], "tab")
    assert c.receiver == Receiver("zero", "plain") and c.law.u_max == float("inf")
    plain = IMFAPC.from_data({"lam": 4.0})
    assert plain == IMFAPC(lam=4.0)
    assert IMFAPC.from_data({"preset": "robust"}) == IMFAPC.robust()


def test_a_tables_mistakes_get_their_whole_message():
    """An unknown key (the keywords sorted), an unknown or non-string preset (the variants
    in order), each naming the table's place."""
    assert _config_error(MFAC.from_data, {"lamda": 1.0}, where="controllers[2]") == (
        f"controllers[2]: unknown key 'lamda' for MFAC; allowed: {MFAC_KEYWORDS}")
    assert _config_error(MFAC.from_data, {"preset": "papr"}, where="controllers[0]") == (
        "controllers[0].preset: unknown preset 'papr' for MFAC; allowed: paper, hou_5_1, hou_5_2, pang_8_4")
    assert _config_error(MFAC.from_data, {"preset": 1}) == (
        "controller.preset: unknown preset 1 for MFAC; allowed: paper, hou_5_1, hou_5_2, pang_8_4")
    bare = ControllerPreset("Bare", MFACLaw, Receiver())
    assert _config_error(bare.from_data, {"preset": "paper"}) == (
        "controller.preset: unknown preset 'paper' for Bare; allowed: (none)")
    with pytest.raises(ConfigurationError) as err:
        IMFAPC.from_data({"receiver": {"kind": "UniformQuantizer"}}, where="c")
    assert str(err.value).startswith("c.receiver.kind: unknown receiver 'UniformQuantizer'; allowed receivers: ")


def test_controller_from_mapping_builds_a_preset_a_bare_law_and_a_controller():
    """A preset's kind through the registry; a law's kind wrapped with the default receiver
    and the law's name as label (``receiver``/``label`` as keywords); ``Controller`` with a
    law table."""
    assert controller_from_mapping({"kind": "IMFAPC", "preset": "paper"}) == IMFAPC.paper()
    bare = controller_from_mapping({"kind": "MFACLaw", "lam": 2.0})
    assert bare == Controller(law=MFACLaw(lam=2.0), receiver=Receiver(), label="MFACLaw")
    labelled = controller_from_mapping({"kind": "MFACLaw", "label": "m", "receiver": {"kind": "Receiver",
                                                                                     "coding": "plain"}})
    assert (labelled.label, labelled.receiver) == ("m", Receiver(coding="plain"))
    built = controller_from_mapping({"kind": "Controller", "law": {"kind": "MFACLaw"}, "label": "c"})
    assert built == Controller(law=MFACLaw(), label="c")


def test_a_controllers_kind_is_looked_up_among_controllers_first():
    """A plant registered under a preset's name does not shadow the preset."""
    import dataclasses

    from toolbox.plants import HistoryPlant
    from toolbox.registry import register, unregister

    @dataclasses.dataclass(frozen=True)
    class Shadow(HistoryPlant):
        def step(self, t, y, u):
            return u[t]

    register(Shadow, name="IMFAPC")
    try:
        assert controller_from_mapping({"kind": "IMFAPC", "preset": "paper"}) == IMFAPC.paper()
    finally:
        unregister("plant", "IMFAPC")


def test_controller_from_mapping_errors_name_the_tables_place():
    """Inside a preset's table and a bare law's table alike."""
    assert _config_error(controller_from_mapping, {"kind": "IMFAPC", "lamda": 1.0}, where="controllers[3]") == (
        f"controllers[3]: unknown key 'lamda' for IMFAPC; allowed: {', '.join(sorted(IMFAPC.keywords()))}")
    assert _config_error(controller_from_mapping, {"kind": "MFACLaw", "lamda": 1.0}, where="controllers[0]") == (
        f"controllers[0]: unknown key 'lamda' for MFACLaw; allowed: {MFAC_KEYWORDS}")


def test_controller_from_mapping_refusals_get_their_whole_message():
    """Not a table; a preset for a bare law; an unknown kind, listing the presets then the
    laws, each sorted, with the import hint for a name registered nowhere."""
    assert _config_error(controller_from_mapping, ["IMFAPC"], where="controllers[1]") == (
        "controllers[1]: expected a table with a 'kind' key, got ['IMFAPC']")
    assert _config_error(controller_from_mapping, {"kind": "MFACLaw", "preset": "paper"}) == (
        "controller.preset: the law MFACLaw has no presets; give its parameters")
    allowed = ", ".join(sorted(kinds("controller")) + sorted(kinds("law")))
    assert _config_error(controller_from_mapping, {"kind": "PaperPlant"}, where="c") == (
        f"c.kind: unknown controller 'PaperPlant'; allowed controllers: {allowed}")
    assert _config_error(controller_from_mapping, {"kind": "Tank"}) == (
        f"controller.kind: unknown controller 'Tank'; allowed controllers: {allowed} ('Tank' is no toolbox name: if "
        "a module of yours registers it, import that module first, with --import MODULE on the command line)")
    assert _config_error(controller_from_mapping, {}).startswith("controller.kind: unknown controller None; ")
