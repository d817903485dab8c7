"""The layout of NMPC's NLP for a state-space model with multiple shooting: where each lifted
state sits in the decision vector, and what a cold start puts there.

A lifted-state slot taken from the wrong stage is the same NLP with its variables permuted,
so the solution does not show it; the start points (cold, and the shifted warm start) do.
These tests evaluate the formulation itself on a trajectory simulated by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from toolbox.controllers.nmpc.law import StateSpaceModel  # noqa: E402
from toolbox.controllers.nmpc.problem import build_problem  # noqa: E402

A = np.array([[0.9, 0.2], [-0.1, 0.7]])
B = np.array([0.0, 0.5])


def _linear(delay):
    return StateSpaceModel(transition=lambda x, u, xp: [A[0, 0] * x[0] + A[0, 1] * x[1] + B[0] * u,
                                                        A[1, 0] * x[0] + A[1, 1] * x[1] + B[1] * u],
                           output=lambda x, xp: x[0], nx=2, delay=delay)


@pytest.mark.parametrize("delay", [0, 1])
def test_each_lifted_state_is_its_stages_state(delay):
    """At the decision vector [U, x_1 block, x_2 block] of a trajectory simulated by hand,
    every shooting residual is zero, and the outputs are that trajectory's."""
    N = 4
    problem = build_problem(_linear(delay), N=N, q=1.0, w=0.1, u_min=-np.inf, u_max=np.inf, du_max=np.inf,
                            multiple=True)
    assert problem.n_z == 2 and problem.n_x == 3 * N
    U = np.array([0.3, -0.2, 0.5, 0.1])
    u_past = np.array([0.7] * problem.nu_past)  # u(t-1), ... (the input acting first when delay = 1)
    x = np.array([0.4, -0.3])
    acting = np.concatenate([u_past[:delay][::-1], U])  # the input that moves each stage
    states = []
    for k in range(N + delay):
        x = A @ x + B * acting[k]
        if k >= delay:
            states.append(x)
    states = np.array(states)  # (N, 2): the state after each stage the plan reaches
    ref = np.zeros(N)
    p = np.concatenate([[0.4, -0.3], u_past, ref])
    z = np.concatenate([U, states[:, 0], states[:, 1]])
    g = casadi.Function("g", [problem.x, problem.p], [problem.g])
    residuals = np.asarray(g(z, p)).ravel()[:2 * N]
    np.testing.assert_allclose(residuals, 0.0, atol=1e-14)
    # and the cost is that of this trajectory's outputs x_1
    f = casadi.Function("f", [problem.x, problem.p], [problem.f])
    dU = U - np.concatenate([[u_past[0]], U[:-1]])
    assert float(f(z, p)) == pytest.approx(np.sum(states[:, 0] ** 2) + 0.1 * np.sum(dU ** 2), rel=1e-12)


def test_a_cold_start_holds_each_measured_state_in_its_own_block():
    N = 3
    problem = build_problem(_linear(0), N=N, q=1.0, w=0.1, u_min=-1.0, u_max=1.0, du_max=np.inf, multiple=True)
    p = np.array([[0.4, -0.3, 0.0, 1.0, 1.0, 1.0],
                  [2.0, 5.0, 0.1, 1.0, 1.0, 1.0]])  # rows: [x_hat(t), u(t-1), y*]
    assert p.shape[1] == problem.n_p
    out = problem.cold_start(np.array([0.25, -0.5]), p)
    np.testing.assert_array_equal(out, [[0.25] * N + [0.4] * N + [-0.3] * N,
                                        [-0.5] * N + [2.0] * N + [5.0] * N])
