"""The partial and full forms' parameters checked directly (toolbox/controllers/mfac/forms.py):
the stacked ``phi0`` and the per-channel ``phi_reset`` with their whole messages, the initial
estimate a run starts from, and the form's shape (lookback, saturation). No loop is run here.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from toolbox.controllers.mfac.forms import FullFormLaw, PartialFormLaw
from toolbox.errors import ParameterError

EYE2 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]  # two channels, L = 2: Phi_1 = I, Phi_2 = 0
FLIPPED = [[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]]  # the key block's diagonal (1, -1)
EYE3 = np.concatenate([np.eye(3), np.zeros((3, 3))], axis=1).tolist()  # three channels, L = 2


def _error(make) -> ParameterError:
    with pytest.raises(ParameterError) as err:
        make()
    return err.value


# -- the whole messages -------------------------------------------------------------------------

MESSAGES = [
    (lambda: PartialFormLaw(L=2, phi0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), "phi0",
     "invalid phi0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]: expected a stacked matrix of finite numbers with 2 blocks "
     "of m × m (lags 2, m channels): shape (m, 2 m); got shape (2, 3)"),
    (lambda: PartialFormLaw(L=2, phi0=[[1.0, 0.0, 0.0, 0.0]]), "phi0",
     "invalid phi0=[[1.0, 0.0, 0.0, 0.0]]: expected a stacked matrix of finite numbers with 2 blocks of m × m "
     "(lags 2, m channels): shape (m, 2 m); got shape (1, 4)"),
    (lambda: PartialFormLaw(L=2, phi0=[[1.0, 0.0, np.nan, 0.0], [0.0, 1.0, 0.0, 0.1]]), "phi0",
     "invalid phi0=[[1.0, 0.0, nan, 0.0], [0.0, 1.0, 0.0, 0.1]]: expected a stacked matrix of finite numbers with "
     "2 blocks of m × m (lags 2, m channels): shape (m, 2 m); got shape (2, 4)"),
    (lambda: PartialFormLaw(L=2, phi0=[[1.0, "a", 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), "phi0",
     "invalid phi0=[[1.0, 'a', 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]: expected a real number, 2 real numbers or a "
     "stacked matrix"),
    (lambda: PartialFormLaw(L=2, phi0=[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]), "phi0",
     "invalid phi0=[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]: expected a matrix whose block 1 (the Δu(t) "
     "coefficients) has a nonzero diagonal"),
    (lambda: FullFormLaw(Ly=1, Lu=1, phi0=[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), "phi0",
     "invalid phi0=[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]: expected a matrix whose block 2 (the Δu(t) "
     "coefficients) has a nonzero diagonal"),
    (lambda: PartialFormLaw(L=2, phi0=EYE2, reset="component", phi_reset=-0.5), "phi_reset",
     "invalid phi_reset=-0.5: expected nonzero values of the signs of phi0's component 1 (the key block's "
     "diagonal)"),
    (lambda: PartialFormLaw(L=2, phi0=FLIPPED, reset="component", phi_reset=(0.5, 0.5)), "phi_reset",
     "invalid phi_reset=(0.5, 0.5): expected nonzero values of the signs of phi0's component 1 (the key block's "
     "diagonal)"),
    (lambda: PartialFormLaw(L=2, phi0=EYE2, reset="component", phi_reset=(0.5, 0.0)), "phi_reset",
     "invalid phi_reset=(0.5, 0.0): expected nonzero values of the signs of phi0's component 1 (the key block's "
     "diagonal)"),
    (lambda: PartialFormLaw(L=2, phi0=EYE2, reset="component", phi_reset=(0.5, 0.5, 0.5)), "phi_reset",
     "invalid phi_reset=(0.5, 0.5, 0.5): expected a number or one per channel (2)"),
    (lambda: PartialFormLaw(L=2, phi0=EYE3, reset="component", phi_reset=(0.5, 0.5)), "phi_reset",
     "invalid phi_reset=(0.5, 0.5): expected a number or one per channel (3)"),
    (lambda: PartialFormLaw(L=2, phi0=EYE2, reset="component", phi_reset=(0.5, np.nan)), "phi_reset",
     "invalid phi_reset=(0.5, nan): expected a 1-D sequence of finite real numbers"),
    (lambda: FullFormLaw(Ly=1, Lu=1, reset="component", phi_reset=(0.5, -0.5)), "phi_reset",
     "invalid phi_reset=(0.5, -0.5): expected a value of the sign of phi0's component 2"),
    (lambda: PartialFormLaw(L=2, reset="component", phi_reset=True), "phi_reset",
     "invalid phi_reset=True: expected a nonzero real number (or one per channel)"),
    (lambda: PartialFormLaw(L=2, phi0=EYE2).stacked_estimate(1), "phi0",
     "invalid phi0=((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0)): expected a number, 2 numbers (one per lag) or a "
     "1 × 2 matrix for 1 channel(s), shape (1, 2); got shape (2, 4)"),
    (lambda: FullFormLaw(Ly=1, Lu=2, phi0=[[1.0, 0.0, 0.5, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.5, 0.0, 0.0]])
     .stacked_estimate(3), "phi0",
     "invalid phi0=((1.0, 0.0, 0.5, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.5, 0.0, 0.0)): expected a number, 3 numbers "
     "(one per lag) or a 3 × 9 matrix for 3 channel(s), shape (3, 9); got shape (2, 6)"),
    (lambda: PartialFormLaw(L=2, reset="component", phi_reset=(0.5, 0.5, 0.5)).check_channels(2, 2), "phi_reset",
     "invalid phi_reset=(0.5, 0.5, 0.5): expected a real number or a sequence of 2 (one per channel), shape (2,); "
     "got shape (3,)"),
    (lambda: FullFormLaw(Ly=1, Lu=1).check_channels(1, 2), "plant channels",
     "invalid plant channels='1 output(s), 2 input(s)': expected as many inputs as outputs: FullFormLaw needs a "
     "square plant"),
]


@pytest.mark.parametrize("make, name, message", MESSAGES)
def test_a_bad_stacked_value_or_channel_count_gets_its_whole_message(make, name, message):
    """Each refusal names the parameter and says what it needs, in full: the stacked
    matrix's shape with the form's lag count (``L`` or ``Ly + Lu``), the key block's number
    (``Ly + 1``), one ``phi_reset`` per channel and of the key diagonal's signs, and the
    channel count a stacked ``phi0`` or a ``phi_reset`` sequence was made for."""
    err = _error(make)
    assert err.name == name
    assert str(err) == message


def test_a_matrix_phi0_that_numpy_cannot_read_as_numbers_is_a_parameter_error():
    """Entries that are not numbers fail in the conversion (a ``TypeError`` from a dict, a
    ``ValueError`` from text): both become the one ``ParameterError`` naming ``phi0``."""
    for bad in ([[1.0, {}, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]], [[1.0, "x", 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
                [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]):  # and ragged rows, which numpy cannot even count
        err = _error(lambda bad=bad: PartialFormLaw(L=2, phi0=bad))
        assert err.name == "phi0"
        assert re.fullmatch(r"invalid phi0=.*: expected a real number, 2 real numbers or a stacked matrix", str(err))


def test_an_empty_phi_reset_with_a_stacked_phi0_is_refused_by_name():
    """``phi_reset=()`` is not one number nor one per channel: with a stacked ``phi0`` of two
    channels it is refused on construction as a ``ParameterError`` naming ``phi_reset``
    (not a broadcasting error of the sign comparison); with one channel, when the run
    starts (the count is known then)."""
    err = _error(lambda: PartialFormLaw(L=2, phi0=EYE2, reset="component", phi_reset=()))
    assert err.name == "phi_reset"
    assert str(err) == "invalid phi_reset=(): expected a number or one per channel (2)"
    single = PartialFormLaw(L=2, reset="component", phi_reset=())
    err = _error(lambda: single.check_channels(1, 1))
    assert err.name == "phi_reset"
    assert str(err) == ("invalid phi_reset=(): expected a real number or a sequence of 1 (one per channel), "
                        "shape (1,); got shape (0,)")


# -- what is stored and what a run starts from --------------------------------------------------


def test_a_stacked_phi0_is_stored_as_tuples_of_floats_and_read_back_as_given():
    """A matrix ``phi0`` (a list of lists of ints, or an array) is stored as a tuple of tuples
    of floats, and the run's initial estimate is that matrix, for its channel count."""
    law = PartialFormLaw(L=2, phi0=[[1, 0, 2, 0], [0, 3, 0, 4]])
    assert law.phi0 == ((1.0, 0.0, 2.0, 0.0), (0.0, 3.0, 0.0, 4.0))
    assert all(type(v) is float for row in law.phi0 for v in row)
    assert PartialFormLaw(L=2, phi0=np.array([[1.0, 0.0, 2.0, 0.0], [0.0, 3.0, 0.0, 4.0]])) == law
    np.testing.assert_array_equal(law.initial_estimate, [[1.0, 0.0, 2.0, 0.0], [0.0, 3.0, 0.0, 4.0]])
    np.testing.assert_array_equal(law.stacked_estimate(2), law.initial_estimate)


def test_a_number_or_a_vector_phi0_gives_the_stacked_estimate_of_any_channel_count():
    """A number fills the key block's diagonal (zeros elsewhere), a vector one diagonal per
    lag; one channel gives the vector as one row."""
    full = FullFormLaw(Ly=1, Lu=2, phi0=0.7)
    np.testing.assert_array_equal(full.stacked_estimate(2), [[0.0, 0.0, 0.7, 0.0, 0.0, 0.0],
                                                             [0.0, 0.0, 0.0, 0.7, 0.0, 0.0]])
    partial = PartialFormLaw(L=2, phi0=(1.0, 0.5))
    np.testing.assert_array_equal(partial.stacked_estimate(1), [[1.0, 0.5]])
    np.testing.assert_array_equal(partial.stacked_estimate(3)[:, 3:], 0.5 * np.eye(3))
    np.testing.assert_array_equal(partial.stacked_estimate(3)[:, :3], np.eye(3))


def test_a_phi_reset_per_channel_is_stored_as_a_tuple_and_keeps_the_key_diagonal_s_signs():
    """``phi_reset`` one per channel (a list or an array) is stored as a tuple of floats; the
    signs are compared channel by channel with the key block's diagonal (here ``(-1, 2)``)."""
    flipped = [[-1.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0]]
    law = PartialFormLaw(L=2, phi0=flipped, reset="component", phi_reset=np.array([-0.5, 1.0]))
    assert law.phi_reset == (-0.5, 1.0) and isinstance(law.phi_reset, tuple)
    assert PartialFormLaw(L=2, phi0=flipped, reset="component", phi_reset=[-0.5, 1.0]) == law
    # one number has one sign, so it cannot match (-1, 2)
    assert _error(lambda: PartialFormLaw(L=2, phi0=flipped, reset="component", phi_reset=0.5)).name == "phi_reset"
    # a single channel's key component: one number, or a sequence of that one sign
    assert FullFormLaw(Ly=1, Lu=1, phi0=(0.2, -1.0), reset="component", phi_reset=(-0.3, -0.4)).phi_reset == (
        -0.3, -0.4)


@pytest.mark.parametrize("ly, lu, lookback", [(0, 1, 2), (0, 3, 4), (1, 2, 3), (3, 1, 3), (5, 2, 5)])
def test_the_lookback_is_the_longer_of_the_input_and_the_output_history(ly, lu, lookback):
    """``max(Lu + 1, Ly)``: ``u(t-1) ... u(t-Lu-1)`` against ``Δy(t) ... Δy(t-Ly)``."""
    law = FullFormLaw(Ly=ly, Lu=lu)
    assert law.lookback == lookback
    assert (law.size, law.key) == (ly + lu, ly)


def test_saturated_says_whether_some_input_has_a_finite_bound():
    """Unbounded: not saturated; a finite bound on one side (one number or on one input of
    several) saturates."""
    assert FullFormLaw(Ly=1, Lu=1).saturated is False
    assert FullFormLaw(Ly=1, Lu=1, u_max=1.0).saturated is True
    assert PartialFormLaw(L=2, u_min=-1.0).saturated is True
    assert PartialFormLaw(L=2, u_min=(-np.inf, -1.0), u_max=np.inf).saturated is True
    assert PartialFormLaw(L=2, u_min=(-np.inf, -np.inf), u_max=(np.inf, np.inf)).saturated is False
