"""The block layout of a data-driven law's channels (toolbox/controllers/mfac/coupling.py), method by
method: the block counts of each coupling, the reshapes in and out (a reshape moves no number:
the values are compared exactly), the arrival flags of a block, and the estimate as the plant's
matrix and back (``"diagonal"``: zeros off the diagonal).
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.mfac.coupling import ChannelLayout


def test_the_default_layout_is_one_channel():
    L = ChannelLayout()
    assert (L.ny, L.nu, L.coupling, L.K, L.p, L.q, L.single, L.state_shape) == (1, 1, "full", 1, 1, 1, True, ())


@pytest.mark.parametrize("ny, nu, coupling, blocks", [
    (2, 2, "full", (1, 2, 2)), (2, 3, "full", (1, 2, 3)), (3, 3, "diagonal", (3, 1, 1)), (1, 2, "full", (1, 1, 2)),
])
def test_the_blocks_of_each_coupling(ny, nu, coupling, blocks):
    L = ChannelLayout(ny, nu, coupling) if coupling != "full" else ChannelLayout(ny, nu)  # "full" is the default
    assert (L.K, L.p, L.q) == blocks and L.single is False and L.state_shape == blocks


def test_a_single_channels_arrays_pass_every_helper_unchanged():
    L = ChannelLayout()
    x = np.arange(3.0)
    for out in (L.outputs(x), L.inputs(x), L.reference(x), L.plant_inputs(x), L.flags(x), L.column(x),
                L.sum_outputs(x), L.per_block(x), L.matrix(x), L.sequence_matrix(x[:, None])):
        assert out is x or out.base is x or np.shares_memory(out, x)
    assert L.column(x) is x and L.sum_outputs(x) is x and L.matrix(x) is x and L.per_block(x) is x
    assert L.state(x[:, None, None]).shape == (3,)


def test_signals_are_reshaped_to_blocks_and_back_in_channel_order():
    L = ChannelLayout(4, 4, "diagonal")
    y = np.arange(8.0).reshape(2, 4)  # (B, ny)
    np.testing.assert_array_equal(L.outputs(y), y.reshape(2, 4, 1))
    np.testing.assert_array_equal(L.inputs(y), y.reshape(2, 4, 1))
    history = np.arange(24.0).reshape(3, 2, 4)  # (T, B, ny)
    assert L.outputs(history, history=True).shape == (3, 2, 4, 1)
    assert L.inputs(history, history=True).shape == (3, 2, 4, 1)
    np.testing.assert_array_equal(L.outputs(history, history=True)[2, 1, :, 0], history[2, 1])
    full = ChannelLayout(2, 3)
    u = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(full.inputs(u), u.reshape(2, 1, 3))
    np.testing.assert_array_equal(full.plant_inputs(full.inputs(u)), u)
    rows = np.arange(10.0).reshape(5, 2)  # (N, ny)
    np.testing.assert_array_equal(full.reference(rows), rows.reshape(5, 1, 2))


def test_a_blocks_data_are_fresh_when_every_one_of_its_outputs_arrived():
    arrived = np.array([[True, False], [True, True]])  # (B, ny)
    full = ChannelLayout(2, 2)
    np.testing.assert_array_equal(full.flags(arrived), [[False], [True]])  # one block of both outputs
    diagonal = ChannelLayout(2, 2, "diagonal")
    np.testing.assert_array_equal(diagonal.flags(arrived), arrived)  # one block per output
    history = np.stack([arrived, ~arrived])  # (T, B, ny)
    np.testing.assert_array_equal(full.flags(history, history=True), [[[False], [True]], [[False], [False]]])
    np.testing.assert_array_equal(full.per_block(np.array([[True], [False]])), [[[True]], [[False]]])


def test_the_column_and_the_sum_over_outputs_of_a_block():
    L = ChannelLayout(2, 3)
    x = np.arange(12.0).reshape(2, 1, 2, 3)  # (B, K, p, q)
    assert L.column(np.ones((2, 1, 2))).shape == (2, 1, 2, 1)
    np.testing.assert_array_equal(L.sum_outputs(x), x[:, :, 0] + x[:, :, 1])  # (B, K, q)


def test_per_input_values_and_the_initial_estimate_as_blocks():
    full, diagonal = ChannelLayout(2, 2), ChannelLayout(2, 2, "diagonal")
    np.testing.assert_array_equal(full.per_input([1, 2]), [[1.0, 2.0]])
    np.testing.assert_array_equal(diagonal.per_input([1, 2]), [[1.0], [2.0]])
    assert diagonal.per_input([1, 2]).dtype == np.float64
    phi0 = np.array([[1.0, 0.2], [0.3, 2.0]])
    np.testing.assert_array_equal(full.blocks(phi0), phi0[None])
    np.testing.assert_array_equal(diagonal.blocks(phi0), [[[1.0]], [[2.0]]])  # the off-diagonal is not estimated
    assert full.blocks([[1, 0], [0, 1]]).dtype == np.float64


def test_the_estimate_as_the_plants_matrix_and_back():
    full = ChannelLayout(2, 3)
    state = np.arange(12.0).reshape(2, 1, 2, 3)  # (B, K, p, q)
    matrix = full.matrix(state)
    np.testing.assert_array_equal(matrix, state.reshape(2, 2, 3))
    np.testing.assert_array_equal(full.state(matrix), state)
    diagonal = ChannelLayout(3, 3, "diagonal")
    state = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).reshape(2, 3, 1, 1)
    matrix = diagonal.matrix(state)
    np.testing.assert_array_equal(matrix, [np.diag([1.0, 2.0, 3.0]), np.diag([4.0, 5.0, 6.0])])
    back = diagonal.state(matrix + np.ones((3, 3)) - np.eye(3))  # whatever is off the diagonal is not read
    np.testing.assert_array_equal(back, state)
    single = ChannelLayout()
    np.testing.assert_array_equal(single.state(np.array([[[1.5]], [[2.5]]])), [1.5, 2.5])


def test_a_sequence_of_estimates_as_the_plants_matrices_in_order():
    diagonal = ChannelLayout(2, 2, "diagonal")
    sequence = np.arange(12.0).reshape(2, 2, 1, 1, 3)  # (B, K, p, q, n): three estimates per realization
    out = diagonal.sequence_matrix(sequence)
    assert out.shape == (2, 3, 2, 2)
    for b in range(2):
        for j in range(3):
            np.testing.assert_array_equal(out[b, j], np.diag(sequence[b, :, 0, 0, j]))
    full = ChannelLayout(2, 2)
    sequence = np.arange(16.0).reshape(2, 1, 2, 2, 2)
    np.testing.assert_array_equal(full.sequence_matrix(sequence)[1, 0], sequence[1, 0, :, :, 0])
