import dataclasses
import math
import re

import numpy as np
import pytest
from paths import ROOT

import toolbox
from toolbox.controllers import IMFAPC, MFAC, QDDMFAPC, controller_from_mapping
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.network import GeometricScaling, Receiver, ScheduleDoS
from toolbox.plugins import import_plugin
from toolbox.scenarios import from_mapping
from toolbox.serialization import from_dict, to_dict
from toolbox.studies import load_study


@pytest.mark.parametrize("disturbance", [False, True])
def test_scenario_round_trips_through_plain_data(disturbance):
    sc = toolbox.scenarios.paper(disturbance)
    assert from_dict(to_dict(sc)) == sc


def test_controllers_round_trip_through_plain_data():
    for c in (IMFAPC.paper(lam=3.0, receiver=Receiver("hold", "encoder", GeometricScaling(ratio=0.9))),
              MFAC.paper(u_max=4.0), QDDMFAPC.paper(Nu=2)):
        assert from_dict(to_dict(c)) == c


def test_schedule_attack_round_trips():
    sc = dataclasses.replace(
        toolbox.scenarios.paper(), steps=6,
        network=toolbox.network.Network(attack=ScheduleDoS([1, 0, 1, 1, 0, 1, 1]))
    )
    back = from_dict(to_dict(sc))
    np.testing.assert_array_equal(back.network.attack.mask, sc.network.attack.mask)


def test_unknown_keys_fail_naming_the_key_and_the_allowed_ones():
    with pytest.raises(ConfigurationError, match=r"'succes_prob'.*allowed: arrival_prob"):
        from_dict({"kind": "BernoulliDoS", "succes_prob": 0.5})
    with pytest.raises(ConfigurationError, match=r"unknown kind 'Bernouli'"):
        from_dict({"kind": "Bernouli"})
    with pytest.raises(ConfigurationError, match=r"scenario: unknown key 'stepz'"):
        from_mapping({"preset": "paper", "stepz": 10})
    with pytest.raises(ConfigurationError, match=r"'lamda'"):
        controller_from_mapping({"kind": "IMFAPC", "preset": "paper", "lamda": 1.0})
    with pytest.raises(ConfigurationError, match=r"unknown preset 'papr'"):
        controller_from_mapping({"kind": "IMFAPC", "preset": "papr"})
    with pytest.raises(ConfigurationError, match=r"unknown controller 'Scenario'"):
        controller_from_mapping({"kind": "Scenario"})


def test_values_are_validated_when_read():
    with pytest.raises(ParameterError, match="arrival_prob"):
        from_mapping({"preset": "paper", "network": {"attack": {"kind": "BernoulliDoS", "arrival_prob": 2.0}}})
    with pytest.raises(ParameterError, match="lam"):
        controller_from_mapping({"kind": "IMFAPC", "preset": "paper", "lam": -1.0})


def test_scenario_presets_and_overrides():
    sc = from_mapping({"preset": "paper", "disturbance": True, "steps": 300,
                       "network": {"attack": {"arrival_prob": 0.8}}})
    assert sc.steps == 300 and sc.network.attack.arrival_prob == 0.8
    assert sc.network.quantizer == toolbox.network.UniformQuantizer(1.0)
    assert isinstance(sc.disturbance, toolbox.plants.PaperDisturbance)
    ideal = from_mapping({"preset": "paper", "ideal_network": True})
    assert ideal.network == toolbox.network.Network.ideal()
    unbounded = from_mapping({"preset": "paper", "network": {"quantizer": {"levels": "inf"}}})
    assert unbounded.network.quantizer.levels == math.inf


def test_study_files_in_comparisons_load():
    for path in sorted((ROOT / "comparisons" / "paper").glob("*.toml")):
        study = load_study(path)
        assert study.entries and study.scenarios and len(study.seeds) == 100


#: TOML files under comparisons/ that are not study files (the mutation runner's config).
NOT_STUDIES = {"benchmarks/mutation_equivalents.toml"}
STUDY_FILES = [p for p in sorted((ROOT / "comparisons").glob("*/*.toml"))
               if p.relative_to(ROOT / "comparisons").as_posix() not in NOT_STUDIES]


@pytest.mark.parametrize("path", STUDY_FILES, ids=lambda p: p.stem)
def test_every_study_file_in_comparisons_builds(path):
    # a file whose parts live in a module says so in its run command (`--import MODULE`): import it first
    for module in re.findall(r"--import (\S+\.py)", path.read_text()):
        import_plugin(str(ROOT / module))
    study = load_study(path)  # every grid point resolved and validated
    assert study.entries and study.scenarios and study.chunks()
    assert study.config(strict=True)  # and fingerprinted, as the results store needs


_ONE_SCENARIO = '[study]\nseeds = 2\n[scenarios.a]\npreset = "paper"\n'


@pytest.mark.parametrize("text, message", [
    (_ONE_SCENARIO.replace("seeds = 2", "seeds = 2\nfoo = 1") + '[[controllers]]\nkind = "MFAC"\n', "'foo'"),
    (_ONE_SCENARIO + '[[controllers]]\nkind = "MFAC"\nscenarios = ["b"]\n', "unknown scenario 'b'"),
    (_ONE_SCENARIO, "no controllers"),
    ("[study\nseeds = 2\n", "not valid TOML"),
])
def test_bad_study_files_fail_before_running(tmp_path, text, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ConfigurationError, match=message):
        load_study(bad)


@pytest.mark.parametrize(
    "build, noun, member, outsider",
    [
        (lambda: from_mapping({"preset": "paper", "plant": {"kind": "Nope"}}), "plant", "PaperPlant", "BernoulliDoS"),
        (lambda: from_mapping({"preset": "paper", "reference": {"kind": "Nope"}}), "reference", "SquareWave",
         "PaperPlant"),
        (lambda: from_mapping({"preset": "paper", "disturbance": {"kind": "Nope"}}), "disturbance",
         "PaperDisturbance", "SquareWave"),
        (lambda: from_mapping({"preset": "paper", "network": {"attack": {"kind": "Nope"}}}), "attack model",
         "GilbertElliottDoS", "PaperPlant"),
        (lambda: from_mapping({"preset": "paper", "network": {"quantizer": {"kind": "Nope"}}}), "quantizer",
         "UniformQuantizer", "BernoulliDoS"),
        (lambda: controller_from_mapping({"kind": "IMFAPC", "receiver": {"kind": "Nope"}}), "receiver", "Receiver",
         "UniformQuantizer"),
        (lambda: controller_from_mapping({"kind": "IMFAPC", "receiver": {"kind": "Receiver",
                                                                         "scaling": {"kind": "Nope"}}}),
         "scaling schedule", "GeometricScaling", "Receiver"),
        (lambda: controller_from_mapping({"kind": "NMPC", "model": {"kind": "Nope"}}), "prediction model",
         "PaperModel", "PaperPlant"),
        (lambda: controller_from_mapping({"kind": "Nope"}), "controller", "QDDMFAPC", "PaperPlant"),
        (lambda: from_dict({"kind": "Controller", "law": {"kind": "Nope"}}), "control law", "PredictiveLaw",
         "IMFAPC"),
    ],
)
def test_an_unknown_kind_lists_the_kinds_of_its_slot_only(build, noun, member, outsider):
    with pytest.raises(ConfigurationError) as info:
        build()
    message = str(info.value)
    assert f"unknown {noun} 'Nope'" in message and member in message
    assert outsider not in message.split("allowed")[-1]


HINT = ("('Nope' is no toolbox name: if a module of yours registers it, import that module first, with "
        "--import MODULE on the command line)")


@pytest.mark.parametrize("slot", sorted(toolbox.registry.SLOTS))
def test_an_unknown_name_of_any_slot_says_it_may_need_its_module_imported(slot):
    with pytest.raises(ConfigurationError) as info:
        toolbox.registry.lookup(slot, "Nope", "x")
    assert str(info.value).startswith(f"x.kind: unknown {toolbox.registry.SLOTS[slot]} 'Nope'; allowed ")
    assert str(info.value).endswith(HINT)


@pytest.mark.parametrize("build", [
    lambda: controller_from_mapping({"kind": "Nope"}),
    lambda: from_mapping({"preset": "Nope"}),
    lambda: toolbox.registry.lookup_any("Nope", "x"),
    lambda: from_mapping({"preset": "paper", "network": {"attack": {"kind": "Nope"}}}),
])
def test_controller_kinds_scenario_presets_and_untyped_tables_say_it_too(build):
    with pytest.raises(ConfigurationError) as info:
        build()
    assert str(info.value).endswith(HINT)


def test_a_name_of_another_slot_gets_no_import_hint():
    # "PaperPlant" is the toolbox's own plant: as an attack model the list of attack models is the answer.
    with pytest.raises(ConfigurationError) as info:
        from_mapping({"preset": "paper", "network": {"attack": {"kind": "PaperPlant"}}})
    assert "unknown attack model 'PaperPlant'" in str(info.value) and "--import" not in str(info.value)


def test_a_study_file_whose_function_lives_in_a_module_says_to_import_it(tmp_path, capsys, monkeypatch):
    from toolbox.cli import main

    # As in a fresh process: an earlier test may have imported the module that registers it.
    toolbox.registry.kinds("function")
    monkeypatch.delitem(toolbox.registry._ENTRIES["function"], "baselines_lti", raising=False)
    assert main(["run", str(ROOT / "comparisons/baselines/lti.toml"), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    registered = ", ".join(sorted(toolbox.registry.kinds("function")))  # the toolbox's own (the process plants')
    assert f"unknown function 'baselines_lti'; allowed functions: {registered} ('baselines_lti' is no toolbox " \
           "name: if a module of yours registers it, import that module first, with --import MODULE" in err


def test_a_name_is_taken_once_per_slot():
    from toolbox.plants import HistoryPlant
    from toolbox.registry import kinds, register, unregister

    @dataclasses.dataclass(frozen=True)
    class PaperPlant(HistoryPlant):  # the same name as the toolbox's own plant
        def step(self, t, y, u):
            return y[t]

    with pytest.raises(ConfigurationError, match="'PaperPlant' is taken"):
        register(PaperPlant)
    register(PaperPlant, name="MyPaperPlant")
    try:
        assert kinds("plant")["MyPaperPlant"] is PaperPlant
        assert register(PaperPlant, name="MyPaperPlant") is PaperPlant  # the same object again: fine
    finally:
        unregister("plant", "MyPaperPlant")


def test_python_control_systems_are_data_by_content():
    import control

    from toolbox.plants import ControlSystemPlant

    a = ControlSystemPlant(control.tf([1.0], [1.0, -0.5], True))
    b = ControlSystemPlant(control.tf([3.0], [1.0, 0.9], True))
    assert to_dict(a) != to_dict(b)
    assert to_dict(a)["system"]["kind"] == "StateSpace"
    back = from_dict(to_dict(a))
    assert np.array_equal(back.system.A, a.system.A) and np.array_equal(back.system.C, a.system.C)
    toml_plant = from_dict({"kind": "ControlSystemPlant",
                            "system": {"kind": "TransferFunction", "num": [1.0], "den": [1.0, -0.5], "dt": True}})
    assert to_dict(toml_plant) == to_dict(a)
