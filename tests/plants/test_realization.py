"""State-space realizations of transfer functions: python-control's for one channel, element
by element for a matrix (without Slycot)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from toolbox.plants.realization import state_space_form

NUM = [[[1.0], [0.5, 0.1]], [[0.2], [1.0, -0.3]], [[0.0], [2.0]]]
DEN = [[[1.0, -0.5], [1.0, -0.3, 0.02]], [[1.0, -0.4], [1.0, -0.6]], [[1.0], [1.0, 0.5]]]  # G[1][1]: D != 0


def test_a_siso_transfer_function_is_realized_as_control_ss_does():
    tf = control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1)
    mine, theirs = state_space_form(tf), control.ss(tf)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name))


@pytest.mark.parametrize("z", [2.0, 0.3 + 0.8j, -1.5j, 0.9])
def test_a_transfer_function_matrix_is_realized_exactly(z):
    matrix = control.tf(NUM, DEN, dt=1)
    realized = state_space_form(matrix)
    assert (realized.noutputs, realized.ninputs) == (3, 2) and realized.dt == 1
    np.testing.assert_allclose(realized(z), matrix(z), rtol=1e-12, atol=1e-15)  # G(z) off the poles


def test_a_zero_element_adds_no_state_and_a_proper_one_its_feed_through():
    realized = state_space_form(control.tf(NUM, DEN, dt=1))
    assert realized.nstates == 1 + 2 + 1 + 1 + 0 + 1  # element orders; G[2][0] = 0 has none
    np.testing.assert_array_equal(realized.D, [[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
