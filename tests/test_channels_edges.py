"""Per-channel parameters at their edges (toolbox/channels.py): cost weights as a number, one per
channel or a matrix, with the definiteness test at its threshold; the whole messages.

The definiteness thresholds are met exactly: the matrices are diagonal, whose eigenvalues
LAPACK returns as the diagonal entries, and the scalings are powers of two, so
``1e-12 * 4 == 4e-12`` in floating point and a comparison at the threshold is exact.
"""

import numpy as np
import pytest

from toolbox.channels import channel_matrix, channel_values, channel_weight, loop_pairs, per_channel_field
from toolbox.errors import ParameterError


def _message(call):
    with pytest.raises(ParameterError) as err:
        call()
    return err.value


# ---- channel_weight: one number ------------------------------------------------------------------
def test_a_weight_given_as_one_number_stays_a_float_in_its_range():
    assert channel_weight("q_y", 2, 3, "output", definite=True) == 2.0
    assert type(channel_weight("q_y", 2, 3, "output", definite=True)) is float
    assert channel_weight("r_du", 0.5, 2, "input", definite=True) == 0.5  # below 1: any positive number
    assert channel_weight("r_du", 0.0, 2, "input", definite=False) == 0.0  # semidefinite: zero allowed


@pytest.mark.parametrize("value, definite, message", [
    (0.0, True, "invalid q_y=0.0: expected > 0"),
    (-1.0, False, "invalid q_y=-1.0: expected >= 0"),
    ("a", True, "invalid q_y='a': expected a real number > 0"),
])
def test_a_weight_number_out_of_range_gets_the_whole_message(value, definite, message):
    err = _message(lambda: channel_weight("q_y", value, 2, "output", definite=definite))
    assert str(err) == message and err.name == "q_y"


# ---- one per channel -----------------------------------------------------------------------------
def test_one_weight_per_channel_is_a_tuple_of_floats_in_channel_order():
    out = channel_weight("q_y", [1, 2], 2, "output", definite=True)
    assert out == (1.0, 2.0) and all(type(v) is float for v in out)
    assert channel_weight("q_y", np.array([0.5, 0.0]), 2, "output", definite=False) == (0.5, 0.0)


@pytest.mark.parametrize("value, definite, name, message", [
    ([1.0, 0.0], True, "q_y[1]", "invalid q_y[1]=0.0: expected > 0"),
    ([1.0, -1.0], False, "q_y[1]", "invalid q_y[1]=-1.0: expected >= 0"),
    ([1, 2, 3], True, "q_y", "invalid q_y=(1.0, 2.0, 3.0): expected a real number or a sequence of 2 (one per output), "
                             "shape (2,); got shape (3,)"),
])
def test_a_weight_per_channel_out_of_range_or_of_another_length_is_named(value, definite, name, message):
    err = _message(lambda: channel_weight("q_y", value, 2, "output", definite=definite))
    assert str(err) == message and err.name == name


# ---- a matrix ------------------------------------------------------------------------------------
def test_a_weight_matrix_is_stored_as_nested_tuples_of_floats():
    out = channel_weight("q_y", [[2, 1], [1, 2]], 2, "output", definite=True)
    assert out == ((2.0, 1.0), (1.0, 2.0))
    assert type(out) is tuple and all(type(row) is tuple and all(type(v) is float for v in row) for row in out)


@pytest.mark.parametrize("scale", [2.0**-10, 1.0, 2.0**10])
def test_definiteness_is_relative_to_the_largest_eigenvalue(scale):
    # lambda_min / lambda_max = 1e-12 is refused, 2e-12 accepted, at every scale of the matrix.
    with pytest.raises(ParameterError):
        channel_weight("q_y", scale * np.diag([1.0, 1e-12]), 2, "output", definite=True)
    out = channel_weight("q_y", scale * np.diag([1.0, 2e-12]), 2, "output", definite=True)
    assert out == ((scale, 0.0), (0.0, scale * 2e-12))


def test_the_threshold_is_taken_against_the_largest_of_three_eigenvalues():
    # lambda = 4e-12, 2, 4: refused against 4 (4e-12 <= 1e-12 * 4), it would pass against the middle one.
    with pytest.raises(ParameterError):
        channel_weight("q_y", np.diag([4.0, 2.0, 4e-12]), 3, "output", definite=True)
    channel_weight("q_y", np.diag([4.0, 2.0, 8e-12]), 3, "output", definite=True)


def test_a_negative_definite_matrix_is_refused_as_definite():
    with pytest.raises(ParameterError, match="positive definite"):
        channel_weight("q_y", -np.eye(2), 2, "output", definite=True)


def test_semidefinite_allows_a_zero_eigenvalue_and_rounding_down_to_minus_1e_12():
    assert channel_weight("q_y", np.diag([1.0, 0.0]), 2, "output", definite=False) == ((1.0, 0.0), (0.0, 0.0))
    channel_weight("q_y", np.diag([1.0, -1e-12]), 2, "output", definite=False)  # exactly on the tolerance
    with pytest.raises(ParameterError, match="positive semidefinite"):
        channel_weight("q_y", np.diag([1.0, -1e-6]), 2, "output", definite=False)
    with pytest.raises(ParameterError, match="positive definite"):
        channel_weight("q_y", np.diag([1.0, 0.0]), 2, "output", definite=True)


@pytest.mark.parametrize("definite", [True, False])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_matrix_with_a_non_finite_entry_is_refused(definite, bad):
    kind = "positive definite" if definite else "positive semidefinite"
    value = np.array([[1.0, 0.0], [0.0, bad]])
    err = _message(lambda: channel_weight("q_y", value, 2, "output", definite=definite))
    assert err.name == "q_y" and err.value is value and err.allowed == f"a symmetric {kind} 2 × 2 matrix"


def test_a_matrix_that_is_not_symmetric_is_refused_though_its_lower_triangle_is_definite():
    value = [[1.0, 0.5], [0.4, 1.0]]
    err = _message(lambda: channel_weight("q_y", value, 2, "output", definite=False))
    assert str(err) == "invalid q_y=[[1.0, 0.5], [0.4, 1.0]]: expected a symmetric positive semidefinite 2 × 2 matrix"
    channel_weight("q_y", [[1.0, 0.5], [0.5, 1.0]], 2, "output", definite=True)


@pytest.mark.parametrize("definite, kind", [(True, "positive definite"), (False, "positive semidefinite")])
def test_a_matrix_of_another_size_gets_the_whole_message(definite, kind):
    err = _message(lambda: channel_weight("r_du", [[1.0]], 2, "input", definite=definite))
    assert str(err) == (f"invalid r_du=[[1.0]]: expected a number, 2 weights (one per input) or a symmetric {kind} "
                        "2 × 2 matrix; got shape (1, 1)")


# ---- channel_matrix, channel_values --------------------------------------------------------------
def test_a_matrix_parameter_of_integers_is_a_float_matrix():
    out = channel_matrix("phi0", [[1, 0], [0, 2]], 2, 2)
    assert out.dtype == np.float64
    out[0, 0] = 0.5  # a float array of its own: an estimate starts from it and moves by fractions
    assert out[0, 0] == 0.5


@pytest.mark.parametrize("value", ["x", [["a", "b"], ["c", "d"]], [[1.0, 2.0], [3.0]]])
def test_a_matrix_parameter_that_is_not_numbers_gets_the_whole_message(value):
    err = _message(lambda: channel_matrix("phi0", value, 2, 2))
    assert str(err) == f"invalid phi0={value!r}: expected a real number or a 2 × 2 matrix"
    assert err.name == "phi0" and err.value is value


def test_a_channel_parameter_that_is_not_numbers_gets_the_whole_message():
    err = _message(lambda: channel_values("lam", "x", 3, what="input"))
    assert str(err) == "invalid lam='x': expected a real number or one per input (3)"


def test_channel_values_of_integers_are_floats_of_their_own():
    source = np.array([1, 2])
    out = channel_values("lam", source, 2)
    assert out.dtype == np.float64
    out[0] = 7.0
    assert source[0] == 1


# ---- loop_pairs ----------------------------------------------------------------------------------
ALLOWED = ("one input index per output (pairing = [1, 0]) or one (output, input) pair per loop "
           "(pairing = [[0, 1], [1, 0]]), each output and each input in at most one loop")


@pytest.mark.parametrize("pairing", [(), (0, 0), ((0, 1), (0, 2)), (-1,), ((0, 1, 2),), 3])
def test_a_malformed_pairing_gets_the_whole_message_with_the_value_given(pairing):
    err = _message(lambda: loop_pairs(pairing))
    assert str(err) == f"invalid pairing={pairing!r}: expected {ALLOWED}"
    assert err.value is pairing


def test_a_channel_parameter_of_another_length_names_a_channel_by_default():
    err = _message(lambda: channel_values("lam", (1, 2, 3), 2))
    assert str(err) == ("invalid lam=(1, 2, 3): expected a real number or a sequence of 2 (one per channel), "
                        "shape (2,); got shape (3,)")


@pytest.mark.parametrize("value, ny, nu, allowed", [
    (0.5, 2, 3, "a 2 × 3 matrix (a number fills the diagonal of a square plant's matrix only)"),
    ([1.0, 2.0], 2, 2, "a real number or a 2 × 2 matrix (outputs × inputs), shape (2, 2); got shape (2,)"),
])
def test_a_matrix_parameter_of_the_wrong_shape_names_the_value_given(value, ny, nu, allowed):
    err = _message(lambda: channel_matrix("phi0", value, ny, nu))
    assert str(err) == f"invalid phi0={value!r}: expected {allowed}" and err.value is value


# ---- per_channel_field ---------------------------------------------------------------------------
def test_a_zero_dimensional_array_is_checked_as_the_number_it_holds():
    out = per_channel_field("gain", np.array(0.5), low=0.0, low_open=True)
    assert out == 0.5 and type(out) is float
    err = _message(lambda: per_channel_field("gain", np.array(0.0), low=0.0, low_open=True))
    assert str(err) == "invalid gain=0.0: expected > 0" and err.name == "gain"


@pytest.mark.parametrize("value, allowed", [
    ([[1.0, 2.0]], "a real number or a flat sequence of them (one per channel)"),
    (["a"], "a real number or a flat sequence of them (one per channel)"),
    ([], "a real number or a non-empty sequence of them (one per channel)"),
])
def test_a_per_channel_parameter_that_is_not_a_flat_non_empty_sequence_gets_the_whole_message(value, allowed):
    err = _message(lambda: per_channel_field("gain", value, low=0.0))
    assert str(err) == f"invalid gain={value!r}: expected {allowed}" and err.value is value
