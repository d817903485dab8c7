"""Direct unit tests of the stale-data options with several channels: the prediction of a
block's outputs from its last fresh step, and the per-block memory."""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers import MFACLaw

PHI0 = [[1.0, 0.2], [0.3, 0.8]]


def _histories(t, batch=2):
    """Channel-last histories of two outputs and two inputs up to the step ``t``; every packet
    up to ``t - 1`` arrived."""
    rng = np.random.default_rng(7)
    y_hat = rng.uniform(-1.0, 1.0, (t + 2, batch, 2))
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.zeros((t + 3, batch, 2))
    u[: t] = rng.uniform(-1.0, 1.0, (t, batch, 2))
    arrived = np.ones((t + 2, batch, 2), bool)
    return y_hat, dy_hat, u, arrived


def _spy(run):
    """Replace the run's increment by one that records the outputs it is handed (and returns 0)."""
    seen = []

    def increment(t, phi, y_used, y_star):
        seen.append((np.array(phi), np.array(y_used)))
        return np.zeros(run.layout.inputs(np.zeros((y_used.shape[0], 2))).shape)  # (B, K, q)

    run.increment = increment
    return seen


def test_a_stale_step_of_the_full_matrix_predicts_each_output_from_both_inputs():
    """``coupling="full"`` (one block of 2 outputs, 2 inputs), ``stale="predict"``: where
    output 1's packet is lost at ``t`` the law uses ``ŷ(s) + Φ̂ (u(t-1) - u(s-1))`` for both
    outputs, ``Φ̂`` the 2 × 2 estimate: each output gets the sum over both inputs (worked out
    here as a matrix product); where both arrived it uses ``ŷ(t)``."""
    t = 5
    y_hat, dy_hat, u, arrived = _histories(t)
    arrived[t - 1, 0, 1] = False  # realization 0: step t - 1 stale, s = t - 2
    arrived[t, 0, 1] = False  # realization 0: step t stale too
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=PHI0, stale="predict")
    run = law.start(2, t + 1, ny=2, nu=2)
    seen = _spy(run)
    run.step(t, y_hat, dy_hat, u, np.zeros((t + 3, 2)), arrived=arrived)
    phi, y_used = seen[0]
    assert phi.shape == (2, 1, 2, 2) and y_used.shape == (2, 1, 2)
    s = t - 2
    expected = y_hat[s, 0] + phi[0, 0] @ (u[t - 1, 0] - u[s - 1, 0])
    np.testing.assert_allclose(y_used[0, 0], expected, rtol=1e-14, atol=1e-15)
    assert np.all(np.abs(y_used[0, 0] - y_hat[t, 0]) > 1e-6)  # not the held value
    np.testing.assert_array_equal(y_used[1, 0], y_hat[t, 1])  # realization 1: fresh


def test_with_diagonal_coupling_each_output_is_predicted_from_its_own_input():
    """``coupling="diagonal"``: two blocks of one output and one input; only output 1's
    block is stale at ``t``, and its prediction is ``ŷ_1(s) + φ̂_1 (u_1(t-1) - u_1(s-1))``;
    output 0 is the received one."""
    t = 5
    y_hat, dy_hat, u, arrived = _histories(t)
    arrived[t - 1 :, 0, 1] = False  # output 1 lost at t - 1 and t: s = t - 2 for block 1
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=[[1.0, 0.0], [0.0, 0.8]], coupling="diagonal",
                  stale="predict")
    run = law.start(2, t + 1, ny=2, nu=2)
    seen = _spy(run)
    run.step(t, y_hat, dy_hat, u, np.zeros((t + 3, 2)), arrived=arrived)
    phi, y_used = seen[0]
    assert phi.shape == (2, 2, 1, 1) and y_used.shape == (2, 2, 1)
    s = t - 2
    np.testing.assert_allclose(y_used[0, 1, 0], y_hat[s, 0, 1] + phi[0, 1, 0, 0] * (u[t - 1, 0, 1] - u[s - 1, 0, 1]),
                               rtol=1e-14, atol=1e-15)
    assert y_used[0, 0, 0] == y_hat[t, 0, 0]
    np.testing.assert_array_equal(y_used[1, :, 0], y_hat[t, 1])


@pytest.mark.parametrize("coupling, phi0, K", [("full", PHI0, 1), ("diagonal", [[1.0, 0.0], [0.0, 0.8]], 2)])
def test_the_memory_keeps_each_blocks_last_fresh_step(coupling, phi0, K):
    """The memory is per block: ``(B, K, p)`` outputs and ``(B, K, q)`` inputs; started at
    ``t`` it holds each block's ``ŷ(s)`` and ``u(s-1)`` of its own last fresh step."""
    from toolbox.controllers.mfac.stale import LastFresh

    t = 5
    y_hat, dy_hat, u, arrived = _histories(t)
    arrived[3:t, 0, 1] = False  # output 1 of realization 0: last arrived at 2
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=phi0, coupling=coupling, stale="hold")
    layout = law.start(2, t + 1, ny=2, nu=2).layout
    memory = LastFresh(2, layout)
    p, q = 2 // K, 2 // K
    assert memory.y.shape == (2, K, p) and memory.u_before.shape == (2, K, q)
    assert not memory.y.any() and not memory.u_before.any()
    memory.start(t, y_hat, u, arrived)
    if K == 1:  # one block: output 1 lost makes the whole block stale since 3
        np.testing.assert_array_equal(memory.y[0, 0], y_hat[2, 0])
        np.testing.assert_array_equal(memory.u_before[0, 0], u[1, 0])
    else:  # block 0 fresh at t - 1, block 1 last at 2
        np.testing.assert_array_equal(memory.y[0, :, 0], [y_hat[t - 1, 0, 0], y_hat[2, 0, 1]])
        np.testing.assert_array_equal(memory.u_before[0, :, 0], [u[t - 2, 0, 0], u[1, 0, 1]])
    np.testing.assert_array_equal(memory.y[1].reshape(-1), y_hat[t - 1, 1])
    np.testing.assert_array_equal(memory.u_before[1].reshape(-1), u[t - 2, 1])


def test_started_at_t_one_each_block_remembers_the_initial_output_and_u_zero():
    """Started at ``t = 1`` (no step before it) with two diagonal blocks, every block's
    memory is the initial output 0 and ``u(0)``, in the blocks' shapes."""
    from toolbox.controllers.mfac.stale import LastFresh

    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=[[1.0, 0.0], [0.0, 0.8]], coupling="diagonal",
                  stale="hold")
    memory = LastFresh(3, law.start(3, 4, ny=2, nu=2).layout)
    u = np.zeros((4, 3, 2))
    u[0] = [[0.5, 0.6], [0.7, 0.8], [0.9, 1.0]]
    memory.start(1, np.ones((3, 3, 2)), u, np.ones((3, 3, 2), bool))
    assert memory.started
    np.testing.assert_array_equal(memory.y, np.zeros((3, 2, 1)))
    np.testing.assert_array_equal(memory.u_before, u[0][..., None])


def test_a_single_channels_memory_is_one_number_per_realization():
    """Without a layout (one output, one input) the memory holds ``(B,)`` arrays, zero
    before the first step, in the single-channel shapes the law's other numbers have."""
    from toolbox.controllers.mfac.stale import LastFresh

    memory = LastFresh(3)
    assert memory.y.shape == (3,) and memory.u_before.shape == (3,)
    assert not memory.y.any() and not memory.u_before.any() and not memory.started
