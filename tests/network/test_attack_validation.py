"""What the attack models accept, how they store it, and the exact error for the rest.

test_network.py checks that bad values raise with the parameter's name somewhere in the
text; these pin the whole message, the accepted boundary values, the normalised stored
types and ScheduleDoS's frozen boolean mask.
"""

import dataclasses
import re
import warnings

import numpy as np
import pytest

import toolbox
from toolbox.errors import DeprecatedNameWarning, ParameterError
from toolbox.network import BernoulliDoS, GilbertElliottDoS, NoAttack, PeriodicDoS, ScheduleDoS
from toolbox.random import streams


def exactly(message):
    return "^" + re.escape(message) + "$"


@pytest.mark.parametrize("model, kw, message", [
    (BernoulliDoS, dict(arrival_prob=-0.1), "invalid arrival_prob=-0.1: expected in [0, 1]"),
    (BernoulliDoS, dict(arrival_prob=1.5), "invalid arrival_prob=1.5: expected in [0, 1]"),
    (GilbertElliottDoS, dict(p_good_to_bad=-0.1), "invalid p_good_to_bad=-0.1: expected in [0, 1]"),
    (GilbertElliottDoS, dict(p_bad_to_good=1.5), "invalid p_bad_to_good=1.5: expected in [0, 1]"),
    (GilbertElliottDoS, dict(success_bad=-0.5), "invalid success_bad=-0.5: expected in [0, 1]"),
    (PeriodicDoS, dict(period=0), "invalid period=0: expected an integer >= 1"),
    (PeriodicDoS, dict(duration=-1), "invalid duration=-1: expected an integer in [0, 20]"),
    (PeriodicDoS, dict(period=5, duration=2, phase=4), "invalid phase=4: expected an integer in [0, 3]"),
    (PeriodicDoS, dict(random_phase=1), "invalid random_phase=1: expected True or False"),
    (ScheduleDoS, dict(mask=[]), "invalid mask=(0,): expected a non-empty 0/1 array of shape (T+1,) or (B, T+1)"),
    (ScheduleDoS, dict(mask=np.ones((2, 2, 2))),
     "invalid mask=(2, 2, 2): expected a non-empty 0/1 array of shape (T+1,) or (B, T+1)"),
    (ScheduleDoS, dict(mask=[0, 2]), "invalid mask='non-binary values': expected only 0 and 1"),
])
def test_invalid_parameters_are_rejected_with_their_exact_message(model, kw, message):
    with pytest.raises(ParameterError, match=exactly(message)):
        model(**kw)


def test_boundary_values_are_accepted():
    assert PeriodicDoS(period=1, duration=0).period == 1  # period >= 1, duration >= 0
    assert PeriodicDoS(period=4, duration=4).duration == 4  # duration <= period
    assert PeriodicDoS(period=3, duration=0, random_phase=False, phase=3).phase == 3
    assert GilbertElliottDoS(0.0, 1.0, 0.0, 1.0).p_bad_to_good == 1.0
    assert BernoulliDoS(0.0).arrival_prob == 0.0 and BernoulliDoS(1.0).arrival_prob == 1.0
    assert ScheduleDoS([1]).sample(streams([0], "attack"), 0).tolist() == [[True]]  # one step is not empty


def test_parameters_are_stored_as_plain_python_numbers():
    p = PeriodicDoS(period=np.int64(5), duration=np.int64(2), phase=np.int64(1))
    assert (type(p.period), type(p.duration), type(p.phase)) == (int, int, int)
    assert type(BernoulliDoS(np.float32(0.5)).arrival_prob) is float
    g = GilbertElliottDoS(*(np.float32(v) for v in (0.25, 0.5, 1.0, 0.0)))
    assert all(type(getattr(g, n)) is float for n in ("p_good_to_bad", "p_bad_to_good", "success_good", "success_bad"))


def test_schedule_mask_is_a_frozen_boolean_array():
    s = ScheduleDoS([1, 0, 1])
    assert s.mask.dtype == bool and not s.mask.flags.writeable
    with pytest.raises(ValueError):
        s.mask[0] = False
    h = s.sample(streams(range(2), "attack"), 2)
    assert h.dtype == bool and h.flags.writeable  # the run gets its own copy


def test_schedule_mask_must_fit_the_run():
    one_row = "invalid mask=(3,): expected shape (6,) or (2, 6) for this run"
    with pytest.raises(ParameterError, match=exactly(one_row)):
        ScheduleDoS([1, 0, 1]).sample(streams(range(2), "attack"), 5)
    per_row = "invalid mask=(3, 3): expected shape (3,) or (2, 3) for this run"
    with pytest.raises(ParameterError, match=exactly(per_row)):
        ScheduleDoS([[1, 0, 1]] * 3).sample(streams(range(2), "attack"), 2)


def test_schedules_compare_by_their_masks():
    assert ScheduleDoS([1, 0, 1]) == ScheduleDoS(np.array([True, False, True]))
    assert ScheduleDoS([1, 0, 1]) != ScheduleDoS([1, 1, 1])
    assert ScheduleDoS([1, 1]) != NoAttack()


# --------------------------------------------------------------------------- BernoulliDoS's old name
def test_arrival_prob_is_the_probability_that_a_packet_arrives():
    assert BernoulliDoS(1.0).sample(streams(range(3), "attack"), 9).all()  # 1: an ideal channel
    assert not BernoulliDoS(0.0).sample(streams(range(3), "attack"), 9).any()  # 0: every packet dropped
    assert BernoulliDoS().arrival_prob == 0.5 and "arrival_prob" in BernoulliDoS.__doc__


def test_success_prob_is_a_deprecated_alias_with_the_same_meaning():
    with pytest.warns(DeprecatedNameWarning, match=r"'success_prob' is the old name of 'arrival_prob'"):
        old = BernoulliDoS(success_prob=0.3)
    assert old == BernoulliDoS(0.3) and old.arrival_prob == 0.3
    rngs = streams(range(4), "attack")
    assert np.array_equal(old.sample(rngs, 50), BernoulliDoS(arrival_prob=0.3).sample(streams(range(4), "attack"), 50))
    with pytest.warns(DeprecatedNameWarning, match="success_prob"):
        assert old.success_prob == 0.3  # the attribute too
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new name warns about nothing
        assert BernoulliDoS(arrival_prob=0.3).arrival_prob == 0.3
        assert dataclasses.replace(old, arrival_prob=0.4).arrival_prob == 0.4


@pytest.mark.parametrize("kw, message", [
    (dict(success_prob=1.5), "invalid success_prob=1.5: expected in [0, 1]"),  # named as the user spelled it
    (dict(arrival_prob=0.2, success_prob=0.3),
     "invalid success_prob=0.3: expected None when arrival_prob is given (success_prob is its old name)"),
])
def test_the_old_name_is_validated_under_its_own_name(kw, message):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecatedNameWarning)
        with pytest.raises(ParameterError, match=exactly(message)):
            BernoulliDoS(**kw)


def test_old_study_files_keep_running_with_the_old_name(tmp_path):
    from toolbox.studies import load_study

    path = tmp_path / "old.toml"
    path.write_text('[study]\nseeds = 2\n[scenarios.a]\npreset = "paper"\nsteps = 30\n'
                    'network.attack = { kind = "BernoulliDoS", success_prob = 0.4 }\n'
                    '[[controllers]]\nkind = "MFAC"\n[grid]\n"network.attack.success_prob" = [0.3, 0.6]\n')
    with pytest.warns(DeprecatedNameWarning) as caught:
        study = load_study(path)
    said = [str(w.message) for w in caught]
    assert any(m.startswith("BernoulliDoS: 'success_prob' is the old name of 'arrival_prob'") for m in said)
    assert any(m.startswith("grid key 'network.attack.success_prob': 'success_prob' is the old name of "
                            "BernoulliDoS's 'arrival_prob'") for m in said)
    assert [a.key for a in study.grid] == ["network.attack.success_prob"]  # the column keeps the file's name
    assert [study.resolved("a", p)[0].network.attack.arrival_prob for p in (0, 1)] == [0.3, 0.6]
    with pytest.warns(DeprecatedNameWarning):  # an override of a preset's attack
        preset = toolbox.scenarios.from_mapping({"preset": "paper", "network": {"attack": {"success_prob": 0.8}}})
    assert preset.network.attack == BernoulliDoS(0.8)


def test_the_old_and_the_new_grid_key_name_one_parameter():
    from toolbox.controllers import MFAC
    from toolbox.errors import ConfigurationError
    from toolbox.studies import Study, StudyEntry

    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=30)
    with pytest.raises(ConfigurationError, match=r"grid keys 'network.attack.success_prob' and "
                                                 r"'network.attack.arrival_prob' name the same parameter"):
        Study("s", {"a": sc}, (StudyEntry(MFAC.paper(), ("a",)),), (0,),
              grid={"network.attack.success_prob": [0.2], "network.attack.arrival_prob": [0.4]})
    with pytest.raises(ConfigurationError, match=r"'success_prob' is the old name of 'arrival_prob'; give one"):
        toolbox.scenarios.from_mapping({"preset": "paper",
                                        "network": {"attack": {"success_prob": 0.8, "arrival_prob": 0.2}}})
