"""Scenarios without running them (toolbox/scenarios.py): every check of a Scenario with
its whole message, the channel counts of its parts, the presets' fields and keywords, and
a scenario built from a table (a preset with overrides, an old field name, an ideal
network) or read from a TOML file.
"""

from __future__ import annotations

import dataclasses
import warnings

import pytest

from toolbox.errors import ConfigurationError, DeprecatedNameWarning, ParameterError
from toolbox.network import BernoulliDoS, Network, NoAttack, UniformQuantizer
from toolbox.plants import (
    ArrayReference,
    ChannelDisturbance,
    ChannelReference,
    Constant,
    NoDisturbance,
    PaperDisturbance,
    PaperPlant,
    SquareWave,
)
from toolbox.plants.base import HistoryPlant
from toolbox.scenarios import Scenario, _attacked_network, cstr, from_mapping, ideal, load, paper, quadruple_tank

R = SquareWave()


@dataclasses.dataclass(frozen=True)
class _Plant(HistoryPlant):
    """A plant of ``outputs`` outputs and one input."""

    outputs: object = 2

    @property
    def ny(self):
        return self.outputs

    def step(self, t, y, u):
        return y[t]


def _message(make, error=ParameterError):
    with pytest.raises(error) as err:
        make()
    return str(err.value)


# --- the checks of a Scenario ----------------------------------------------------------------

@pytest.mark.parametrize("kw, message", [
    (dict(plant=1), "invalid plant=1: expected a toolbox.plants.base.Plant"),
    (dict(reference=1), "invalid reference=1: expected a toolbox.plants.references.Reference"),
    (dict(disturbance=1), "invalid disturbance=1: expected a toolbox.plants.disturbances.Disturbance"),
    (dict(network=1), "invalid network=1: expected a toolbox.network.channel.Network"),
    (dict(first_step=1), "invalid first_step=1: expected an integer >= 2"),
    (dict(first_step=2.5), "invalid first_step=2.5: expected an integer >= 2"),
    (dict(steps=3, first_step=4), "invalid steps=3: expected an integer >= first_step = 4 (the step at which the "
                                  "controller starts; lower first_step for a shorter run)"),
    (dict(steps=2.0), "invalid steps=2.0: expected an integer >= first_step = 5 (the step at which the controller "
                      "starts; lower first_step for a shorter run)"),
    (dict(reference=ArrayReference([1.0] * 10), steps=10),
     "invalid reference.data='10 values': expected at least steps + 1 = 11 values"),
    (dict(divergence_bound=0.0), "invalid divergence_bound=0.0: expected > 0"),
    (dict(divergence_bound=float("nan")), "invalid divergence_bound=nan: expected a finite real number > 0"),
])
def test_each_check_of_a_scenario_has_its_whole_message(kw, message):
    """The parts' types, the first step, the horizon, an array reference's length and the bound."""
    assert _message(lambda: Scenario(**(dict(plant=PaperPlant(), reference=R) | kw))) == message


def test_a_scenario_stores_checked_values_and_its_defaults():
    """steps and first_step as ints, the bound as a float; the defaults: no disturbance, an ideal
    network without quantizer, T = 1000, first step 5, bound 1e6; first_step = steps is enough,
    and an array reference of exactly steps + 1 values."""
    import numpy as np

    sc = Scenario(plant=PaperPlant(), reference=R, steps=np.int64(7), first_step=np.int64(7), divergence_bound=3)
    assert (sc.steps, sc.first_step) == (7, 7) and type(sc.steps) is int and type(sc.first_step) is int
    assert type(sc.divergence_bound) is float and sc.divergence_bound == 3.0
    d = Scenario(plant=PaperPlant(), reference=R)
    assert (d.steps, d.first_step, d.divergence_bound) == (1000, 5, 1e6)
    assert d.disturbance == NoDisturbance() and d.network == Network()
    assert Scenario(plant=PaperPlant(), reference=ArrayReference([1.0] * 11), steps=10).steps == 10
    assert Scenario(plant=PaperPlant(), reference=R, first_step=2, steps=2).first_step == 2


@pytest.mark.parametrize("outputs", [True, 0, 2.0, "2"])
def test_a_plant_must_count_its_outputs_with_an_integer(outputs):
    """plant.ny is an int >= 1 (a bool, 0, a float or a string are refused)."""
    assert _message(lambda: Scenario(plant=_Plant(outputs), reference=R)) == (
        f"invalid plant.ny={outputs!r}: expected an integer >= 1 (the plant's number of outputs / inputs)")


def test_a_plant_must_count_its_inputs_with_an_integer():
    """plant.nu likewise."""
    @dataclasses.dataclass(frozen=True)
    class _NoInput(_Plant):
        @property
        def nu(self):
            return 0

    assert _message(lambda: Scenario(plant=_NoInput(1), reference=R)) == (
        "invalid plant.nu=0: expected an integer >= 1 (the plant's number of outputs / inputs)")


def test_the_parts_need_one_entry_per_output_channel():
    """A reference, disturbance or quantizer step of another channel count than the plant's is
    refused naming both; NoDisturbance and one quantizer step fit any count."""
    two = ChannelReference((R, R))
    assert _message(lambda: Scenario(plant=_Plant(2), reference=R)) == (
        "invalid reference='1 channel(s)': expected one reference per output channel: 2 "
        "(toolbox.plants.ChannelReference)")
    assert _message(lambda: Scenario(plant=PaperPlant(), reference=two)) == (
        "invalid reference='2 channel(s)': expected one reference per output channel: 1 "
        "(toolbox.plants.ChannelReference)")
    assert _message(lambda: Scenario(plant=_Plant(2), reference=two, disturbance=PaperDisturbance())) == (
        "invalid disturbance='1 channel(s)': expected one disturbance per output channel: 2 "
        "(toolbox.plants.ChannelDisturbance), or NoDisturbance()")
    for step, n in (((1.0, 2.0, 3.0), 2), ((1.0, 2.0), 3)):
        refs = ChannelReference((R,) * n)
        net = Network(quantizer=UniformQuantizer(step=step))
        assert _message(lambda n=n, refs=refs, net=net: Scenario(plant=_Plant(n), reference=refs, network=net)) == (
            f"invalid network.quantizer.step={step!r}: expected one step, or one per output channel: {n} values")
    Scenario(plant=_Plant(2), reference=two, disturbance=ChannelDisturbance((NoDisturbance(), PaperDisturbance())),
             network=Network(quantizer=UniformQuantizer(step=(1.0, 2.0))))
    Scenario(plant=_Plant(2), reference=two, network=Network(quantizer=UniformQuantizer(step=1.0)))
    Scenario(plant=_Plant(2), reference=two, network=Network(quantizer=None))


# --- presets ----------------------------------------------------------------------------------

def test_the_paper_preset_is_section_4():
    """Switching plant, square wave 5 / 200, DoS at 0.5 with the unit quantizer, T = 1000 from t = 5;
    the disturbance only when asked, and asked with a bool."""
    sc = paper()
    assert sc.plant == PaperPlant() and sc.reference == SquareWave(5.0, 200.0)
    assert sc.network == Network(attack=BernoulliDoS(0.5), quantizer=UniformQuantizer(step=1.0))
    assert (sc.steps, sc.first_step, sc.divergence_bound) == (1000, 5, 1e6)
    assert sc.disturbance == NoDisturbance() and paper(disturbance=True).disturbance == PaperDisturbance()
    assert _message(lambda: paper(disturbance=1)) == "invalid disturbance=1: expected True or False"


def test_the_attacked_network_of_the_process_presets():
    """Ideal unless attacked; attacked: DoS at 0.8 and the given steps and packets; a bool only."""
    assert _attacked_network(False, (1.0, 2.0), "joint") == Network.ideal()
    net = _attacked_network(True, (1.0, 2.0), "joint")
    assert net == Network(attack=BernoulliDoS(0.8), quantizer=UniformQuantizer(step=(1.0, 2.0)), packets="joint")
    assert _message(lambda: _attacked_network(1, (1.0,), "joint")) == "invalid attacked=1: expected True or False"


def test_the_process_presets_run_their_documented_horizons():
    """The quadruple tank: 600 steps from t = 5, bound 1e3, independent packets when attacked; the
    CSTR: 100 steps from t = 2, bound 1e4, set points 0.6 and 130, inputs (5, 0) before its first step."""
    tank = quadruple_tank()
    assert (tank.steps, tank.first_step, tank.divergence_bound) == (600, 5, 1e3)
    assert quadruple_tank(attacked=True).network.packets == "independent"
    reactor = cstr()
    assert (reactor.steps, reactor.first_step, reactor.divergence_bound) == (100, 2, 1e4)
    assert reactor.reference == ChannelReference((Constant(0.6), Constant(130.0)))
    assert reactor.plant.inputs0 == (5.0, 0.0) and reactor.network == Network.ideal()
    assert cstr(attacked=True, packets="joint").network.packets == "joint"


def test_ideal_replaces_only_the_network():
    """The same scenario on a network without attack or quantizer."""
    sc = ideal(paper(disturbance=True))
    assert sc.network == Network.ideal() and sc.network.attack == NoAttack() and sc.network.quantizer is None
    assert sc.disturbance == PaperDisturbance() and sc.steps == 1000


# --- from a table -----------------------------------------------------------------------------

def test_a_full_description_is_a_scenario_of_its_own_kind():
    """Without a preset the table is a Scenario (its kind implied), its parts tables of their kinds."""
    sc = from_mapping({"plant": {"kind": "PaperPlant", "switch_time": 3}, "reference": {"kind": "Constant"},
                       "steps": 20})
    assert sc == Scenario(plant=PaperPlant(3), reference=Constant(), steps=20)
    assert from_mapping({"kind": "Scenario", "plant": {"kind": "CubicPlant"},
                         "reference": {"kind": "Constant"}}).steps == 1000


def test_a_preset_takes_its_own_keywords_and_fields_override_it():
    """The preset's keyword goes to it (a bool disturbance), a field overrides what it made, a table of
    the same kind is merged into the preset's, one of another kind replaces it."""
    sc = from_mapping({"preset": "paper", "disturbance": True, "steps": 50,
                       "network": {"attack": {"arrival_prob": 0.9}}})
    assert sc.disturbance == PaperDisturbance() and sc.steps == 50
    assert sc.network == Network(attack=BernoulliDoS(0.9), quantizer=UniformQuantizer(step=1.0))
    other = from_mapping({"preset": "paper", "network": {"attack": {"kind": "NoAttack"}}})
    assert other.network.attack == NoAttack() and other.network.quantizer == UniformQuantizer(step=1.0)
    table = from_mapping({"preset": "paper", "disturbance": {"kind": "PaperDisturbance", "sin_amplitude": 1.0}})
    assert table.disturbance == PaperDisturbance(sin_amplitude=1.0)
    assert from_mapping({"preset": "paper"}, where="x") == paper()


def test_an_ideal_network_is_asked_with_a_bool():
    """ideal_network = true removes attack and quantizer; false keeps them; anything else is refused."""
    assert from_mapping({"preset": "paper", "ideal_network": True}).network == Network.ideal()
    assert from_mapping({"preset": "paper", "ideal_network": False}).network == paper().network
    assert _message(lambda: from_mapping({"preset": "paper", "ideal_network": "yes"}), ConfigurationError) == (
        "scenario.ideal_network: expected true or false, got 'yes'")


def test_an_unknown_preset_or_key_is_named_with_what_is_allowed():
    """The preset's name (with the hint for a name the toolbox does not know), an unknown key, a
    wrong kind, each under the table's name."""
    assert _message(lambda: from_mapping({"preset": "nope"}, where="study.scenario"), ConfigurationError) == (
        "study.scenario.preset: unknown scenario preset 'nope'; allowed: paper, quadruple_tank, cstr ('nope' is no "
        "toolbox name: if a module of yours registers it, import that module first, with --import MODULE on the "
        "command line)")
    assert _message(lambda: from_mapping({"preset": 3}), ConfigurationError) == (
        "scenario.preset: unknown scenario preset 3; allowed: paper, quadruple_tank, cstr")
    assert _message(lambda: from_mapping({"preset": "paper", "stepz": 3}), ConfigurationError) == (
        "scenario: unknown key 'stepz'; allowed: disturbance, divergence_bound, first_step, network, plant, "
        "reference, steps")
    assert _message(lambda: from_mapping({"preset": "paper", "network": {"atack": {}}}), ConfigurationError) == (
        "scenario.network: unknown key 'atack'; allowed: attack, packets, quantizer")


def test_an_old_field_name_in_an_override_is_taken_with_a_warning_and_not_with_the_new_one():
    """success_prob (the old name of arrival_prob) replaces the preset's arrival_prob and warns; both
    names together are refused."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        sc = from_mapping({"preset": "paper", "network": {"attack": {"success_prob": 0.7}}})
    assert sc.network.attack == BernoulliDoS(0.7)
    assert any(issubclass(w.category, DeprecatedNameWarning) for w in record)
    assert _message(lambda: from_mapping({"preset": "paper",
                                          "network": {"attack": {"success_prob": 0.7, "arrival_prob": 0.4}}}),
                    ConfigurationError) == (
        "scenario.network.attack: 'success_prob' is the old name of 'arrival_prob'; give one of them")


def test_a_table_is_not_changed_by_reading_it():
    """from_mapping works on a copy: the caller's table keeps its preset and flags."""
    table = {"preset": "paper", "ideal_network": True, "disturbance": True}
    from_mapping(table)
    assert table == {"preset": "paper", "ideal_network": True, "disturbance": True}


def test_a_scenario_file_needs_its_scenario_table(tmp_path):
    """load reads [scenario]; a file without one is named."""
    path = tmp_path / "s.toml"
    path.write_text('[scenario]\npreset = "paper"\nsteps = 30\n')
    assert load(path) == dataclasses.replace(paper(), steps=30)
    assert load(str(path)).steps == 30
    empty = tmp_path / "e.toml"
    empty.write_text("[study]\n")
    assert _message(lambda: load(empty), ConfigurationError) == f"{empty}: no [scenario] table"


def test_a_table_of_another_kind_is_refused_for_the_scenario_slot():
    """A full description or a preset's override whose kind is no scenario is refused by the scenario
    slot (the kinds of that slot listed), not built as the part it names."""
    assert _message(lambda: from_mapping({"kind": "PaperPlant"}), ConfigurationError) == (
        "scenario.kind: unknown scenario 'PaperPlant'; allowed scenarios: Scenario")
    assert _message(lambda: from_mapping({"preset": "paper", "kind": "PaperPlant"}, where="s"),
                    ConfigurationError) == "s.kind: unknown scenario 'PaperPlant'; allowed scenarios: Scenario"


def test_a_scenario_slot_entry_that_builds_something_else_is_named(monkeypatch):
    """An entry of the scenario slot that is not a Scenario (a user's registration gone wrong) is
    refused naming the table and the type it built."""
    from toolbox import registry

    @dataclasses.dataclass(frozen=True)
    class NotAScenario:
        pass

    registry.kinds("scenario")  # the built-in entries are loaded before one is added
    monkeypatch.setitem(registry._ENTRIES["scenario"], "NotAScenario", NotAScenario)
    assert _message(lambda: from_mapping({"kind": "NotAScenario"}, where="t"), ConfigurationError) == (
        "t: expected a Scenario, got NotAScenario")


def test_a_field_given_a_value_that_is_no_table_replaces_the_preset_s_table():
    """A plain value in place of a preset's sub-table is handed on as it is (and refused by the
    Scenario's check of that part), and a table in place of a part the preset left empty (the
    unattacked quadruple tank has no quantizer) is taken whole: neither is merged."""
    assert _message(lambda: from_mapping({"preset": "paper", "network": 3})) == (
        "invalid network=3: expected a toolbox.network.channel.Network")
    sc = from_mapping({"preset": "quadruple_tank",
                       "network": {"quantizer": {"kind": "UniformQuantizer", "step": [0.1, 0.2]}}})
    assert quadruple_tank().network.quantizer is None
    assert sc.network.quantizer == UniformQuantizer(step=(0.1, 0.2)) and sc.network.attack == NoAttack()


def test_the_keys_after_an_old_name_are_still_checked():
    """An old field name does not end its table: an unknown key after it is still refused
    (BernoulliDoS takes nothing but arrival_prob, under either name)."""
    assert _message(lambda: from_mapping({"preset": "paper",
                                          "network": {"attack": {"success_prob": 0.7, "bogus": 1}}}),
                    ConfigurationError) == "scenario.network.attack: unknown key 'bogus'; allowed: arrival_prob"


def test_an_override_of_a_part_no_registry_knows_names_the_table(monkeypatch):
    """A preset of the user's whose plant is an unregistered class: a table overriding that plant's
    fields cannot be merged (its kind names no class), and the error names the table it is in."""
    from toolbox import registry

    @dataclasses.dataclass(frozen=True)
    class UnlistedPlant(_Plant):
        pass

    registry.kinds("scenario_preset")  # the built-in entries are loaded before one is added
    monkeypatch.setitem(registry._ENTRIES["scenario_preset"], "unlisted",
                        lambda: Scenario(plant=UnlistedPlant(1), reference=R))
    message = _message(lambda: from_mapping({"preset": "unlisted", "plant": {"outputs": 1}}, where="study.scenario"),
                       ConfigurationError)
    qualname = UnlistedPlant.__qualname__
    assert message.startswith(f"study.scenario.plant.kind: unknown kind {qualname!r}; allowed: ")
