"""Per-channel parameters (toolbox/channels.py): one number or one value per channel, the form a
law stores them in, and the pairings of decentralized loops."""

import numpy as np
import pytest

from toolbox.channels import channel_field, channel_matrix, channel_values, loop_pairs, require_square
from toolbox.errors import ParameterError
from toolbox.validation import check_real


def test_one_number_serves_every_channel_and_a_sequence_gives_each_its_own():
    np.testing.assert_array_equal(channel_values("lam", 2.0, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(channel_values("lam", (1, 2), 2), [1.0, 2.0])


def test_a_sequence_of_another_length_names_the_parameter_and_the_shape():
    with pytest.raises(ParameterError, match=r"invalid lam=\(1, 2, 3\): expected a real number or a sequence of 2 "
                                             r"\(one per input\), shape \(2,\); got shape \(3,\)"):
        channel_values("lam", (1, 2, 3), 2, what="input")
    with pytest.raises(ParameterError, match="invalid lam='x'"):
        channel_values("lam", "x", 2)


def test_a_number_fills_the_diagonal_of_a_square_matrix_and_a_matrix_is_taken_as_it_is():
    np.testing.assert_array_equal(channel_matrix("phi0", 0.5, 2, 2), [[0.5, 0.0], [0.0, 0.5]])
    m = [[1.0, 0.1, 0.0], [0.2, 1.0, 0.3]]
    np.testing.assert_array_equal(channel_matrix("phi0", m, 2, 3), m)


@pytest.mark.parametrize("value, message", [
    (0.5, r"expected a 2 × 3 matrix \(a number fills the diagonal of a square plant's matrix only\)"),
    (np.eye(2), r"expected a real number or a 2 × 3 matrix \(outputs × inputs\), shape \(2, 3\); got shape \(2, 2\)"),
])
def test_a_matrix_of_the_wrong_shape_is_refused(value, message):
    with pytest.raises(ParameterError, match=message):
        channel_matrix("phi0", value, 2, 3)


def test_a_square_only_law_refuses_a_non_square_plant():
    require_square("MFAC", 2, 2)
    with pytest.raises(ParameterError, match=r"plant channels='2 output\(s\), 3 input\(s\)': expected as many inputs "
                                             "as outputs: MFAC needs a square plant"):
        require_square("MFAC", 2, 3)


def _positive(name, value):
    return check_real(name, value, low=0.0, low_open=True)


@pytest.mark.parametrize("value, stored", [
    (2, 2.0), (np.float64(0.5), 0.5), ([1, 2], (1.0, 2.0)), ((0.5,), (0.5,)), (np.array([3.0, 4.0]), (3.0, 4.0)),
])
def test_a_per_channel_parameter_is_stored_as_a_float_or_a_tuple_of_floats(value, stored):
    out = channel_field("gain", value, _positive)
    assert out == stored and type(out) is type(stored)
    assert all(type(v) is float for v in (out if isinstance(out, tuple) else (out,)))


@pytest.mark.parametrize("value", [-1.0, (1.0, 0.0), [], [[1.0, 2.0]], [[1.0], [1.0, 2.0]], "ab", None])
def test_a_per_channel_parameter_out_of_range_or_not_a_flat_sequence_is_named(value):
    with pytest.raises(ParameterError) as err:
        channel_field("gain", value, _positive)
    assert err.value.name == "gain"


@pytest.mark.parametrize("pairing, pairs, stored", [
    (None, None, None),
    ((1, 0), [(0, 1), (1, 0)], (1, 0)),
    ([2], [(0, 2)], (2,)),
    ([[0, 1], [2, 0]], [(0, 1), (2, 0)], ((0, 1), (2, 0))),
    (np.array([[1, 1]]), [(1, 1)], ((1, 1),)),
])
def test_a_pairing_gives_the_loops_output_and_input(pairing, pairs, stored):
    out = loop_pairs(pairing)
    assert out == (None if pairs is None else (pairs, stored))


@pytest.mark.parametrize("pairing", [(), (0, 0), ((0, 1), (0, 2)), ((0, 1), (1, 1)), (-1,), (True, 0), (0.0,),
                                     ((0, 1, 2),), (0, (1, 2)), "01", 3])
def test_a_malformed_pairing_is_named(pairing):
    with pytest.raises(ParameterError) as err:
        loop_pairs(pairing)
    assert err.value.name == "pairing" and "at most one loop" in str(err.value)
