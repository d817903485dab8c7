import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import toolbox
from toolbox.coding import GeometricScaling
from toolbox.config import controller_from_mapping, from_dict, to_dict
from toolbox.controllers import IMFAPC, MFAC, QDDMFAPC
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.experiments import load_study
from toolbox.network import ScheduleDoS
from toolbox.receivers import Receiver
from toolbox.scenarios import from_mapping

ROOT = Path(__file__).resolve().parents[1]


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
    with pytest.raises(ConfigurationError, match=r"'succes_prob'.*allowed: success_prob"):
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
    with pytest.raises(ParameterError, match="success_prob"):
        from_mapping({"preset": "paper", "network": {"attack": {"kind": "BernoulliDoS", "success_prob": 2.0}}})
    with pytest.raises(ParameterError, match="lam"):
        controller_from_mapping({"kind": "IMFAPC", "preset": "paper", "lam": -1.0})


def test_scenario_presets_and_overrides():
    sc = from_mapping({"preset": "paper", "disturbance": True, "steps": 300,
                       "network": {"attack": {"success_prob": 0.8}}})
    assert sc.steps == 300 and sc.network.attack.success_prob == 0.8
    assert sc.network.quantizer == toolbox.network.UniformQuantizer(1.0)
    assert isinstance(sc.disturbance, toolbox.disturbances.PaperDisturbance)
    ideal = from_mapping({"preset": "paper", "ideal_network": True})
    assert ideal.network == toolbox.network.Network.ideal()
    assert from_mapping({"preset": "paper", "network": {"quantizer": {"levels": "inf"}}}).network.quantizer.levels == math.inf


def test_study_files_in_comparisons_load():
    for path in sorted((ROOT / "comparisons" / "paper").glob("*.toml")):
        study = load_study(path)
        assert study.entries and study.scenarios and len(study.seeds) == 100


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
