"""What the attack models accept, how they store it, and the exact error for the rest.

test_network.py checks that bad values raise with the parameter's name somewhere in the
text; these pin the whole message, the accepted boundary values, the normalised stored
types and ScheduleDoS's frozen boolean mask. Guards the validation-message,
validation-bound, set_field-target and read-only-flag mutant classes of the mutation
run (comparisons/benchmarks/MUTATION.md).
"""

import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, GilbertElliottDoS, NoAttack, PeriodicDoS, ScheduleDoS
from toolbox.random import streams


def exactly(message):
    return "^" + re.escape(message) + "$"


@pytest.mark.parametrize("model, kw, message", [
    (BernoulliDoS, dict(success_prob=-0.1), "invalid success_prob=-0.1: expected in [0, 1]"),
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
    assert BernoulliDoS(0.0).success_prob == 0.0
    assert ScheduleDoS([1]).sample(streams([0], "attack"), 0).tolist() == [[True]]  # one step is not empty


def test_parameters_are_stored_as_plain_python_numbers():
    p = PeriodicDoS(period=np.int64(5), duration=np.int64(2), phase=np.int64(1))
    assert (type(p.period), type(p.duration), type(p.phase)) == (int, int, int)
    assert type(BernoulliDoS(np.float32(0.5)).success_prob) is float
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
