"""The per-state values of NMPC's state terms (toolbox/controllers/nmpc/states.py), checked directly:
a number, one number per state or a mapping {state index: number}, the values returned and their
types, the limits handed on to the check of each number, and every message whole. No problem is built.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolbox.controllers.nmpc.states import as_state_array, state_values
from toolbox.errors import ParameterError


def _message(*args, **limits):
    with pytest.raises(ParameterError) as info:
        state_values(*args, **limits)
    return str(info.value)


def test_a_number_is_checked_and_returned_as_one_float():
    """A number stays one number (every state's), as a float; the limits apply to it."""
    got = state_values("q_x", 2, 3, 0.0, low=0.0)
    assert got == 2.0 and type(got) is float
    assert state_values("x_max", np.float32(1.5), 3, math.inf, allow_inf=True) == 1.5
    assert state_values("x_max", math.inf, 3, math.inf, allow_inf=True) == math.inf
    assert _message("q_x", -1.0, 3, 0.0, low=0.0) == "invalid q_x=-1.0: expected >= 0"


def test_a_string_is_refused_as_a_number_not_read_as_a_sequence():
    """A string has one dimension for numpy only as an array of characters: it goes to the number check."""
    assert _message("x_ref", "ab", 2, 0.0) == "invalid x_ref='ab': expected a real number"
    assert _message("x_ref", b"ab", 2, 0.0) == "invalid x_ref=b'ab': expected a real number"


def test_one_number_per_state_becomes_a_tuple_of_floats_each_checked_by_index():
    """A sequence of nx numbers becomes nx floats, each checked with the limits and named by its index."""
    got = state_values("x_min", [0, 1.5, np.int64(-2)], 3, -math.inf, allow_inf=True)
    assert got == (0.0, 1.5, -2.0) and all(type(v) is float for v in got)
    assert state_values("x_min", np.array([1.0, 2.0]), 2, 0.0) == (1.0, 2.0)
    assert _message("q_x", (1.0, -1.0, 0.0), 3, 0.0, low=0.0) == (
        "invalid q_x[1]=-1.0: expected >= 0")


@pytest.mark.parametrize("value, got", [((1.0, 2.0), 2), ((1.0, 2.0, 3.0, 4.0), 4), ((), 0)])
def test_a_sequence_of_another_length_is_refused_with_the_states_count(value, got):
    """A sequence must have one entry per state: the message gives nx and the length received."""
    assert _message("x_max", value, 3, math.inf) == (
        f"invalid x_max={value!r}: expected a number, 3 numbers (one per state of the model, nx = 3) or a "
        f"mapping {{state index: number}}; got {got}")


def test_a_matrix_is_refused_as_neither_a_number_nor_one_per_state():
    """A 2-D value is neither form: refused before its length is looked at."""
    value = np.ones((2, 2))
    assert _message("x_ref", value, 2, 0.0) == (
        f"invalid x_ref={value!r}: expected a number, 2 numbers (one per state) or a mapping {{state index: "
        f"number}}")


def test_a_mapping_sets_the_chosen_states_and_leaves_the_default_elsewhere():
    """Every state not in the mapping keeps ``default``; the keys may be numpy integers; the values
    are checked by their index with the limits and returned as floats."""
    got = state_values("x_soft_max", {2: 140, np.int32(0): 1.5}, 4, math.inf, allow_inf=True)
    assert got == (1.5, math.inf, 140.0, math.inf) and type(got) is tuple and type(got[2]) is float
    assert state_values("q_x", {}, 2, 0.0) == (0.0, 0.0)
    assert state_values("q_x", {0: 1.0, 1: 2.0}, 2, 0.0) == (1.0, 2.0)  # the last state too
    assert _message("soft_penalty", {1: 0.0}, 2, 1.0, low=0.0, low_open=True) == (
        "invalid soft_penalty[1]=0.0: expected > 0")


@pytest.mark.parametrize("key", [2, 5, -1, True, False, 1.0, "0", None])
def test_a_mapping_key_outside_the_states_or_not_an_integer_is_refused(key):
    """Keys 0 ... nx-1 only: not nx, not negative (no Python wrap-around), not a bool (an int to Python)
    and not a float or a string."""
    assert _message("x_max", {key: 1.0}, 2, math.inf) == (
        f"invalid x_max state index={key!r}: expected an integer in 0 ... 1 (the model has 2 state(s))")


def test_the_state_array_broadcasts_a_number_and_is_a_writable_copy():
    """``as_state_array`` gives nx floats, a number repeated; the result is the caller's own array (numpy's
    broadcast is a read-only view)."""
    a = as_state_array(2, 3)
    np.testing.assert_array_equal(a, [2.0, 2.0, 2.0])
    assert a.dtype == np.float64 and a.shape == (3,)
    a[0] = 5.0  # would raise on the read-only broadcast view
    values = (1, 2)
    b = as_state_array(values, 2)
    np.testing.assert_array_equal(b, [1.0, 2.0])
    assert b.dtype == np.float64
    source = np.array([1.0, 2.0])
    c = as_state_array(source, 2)
    c[0] = 9.0
    assert source[0] == 1.0
