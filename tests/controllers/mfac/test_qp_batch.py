"""The batched constrained step: one stacked cvxpy problem per step equals the per-realization
QPs, and ConstrainedIMFAPC whose bounds never bind is IMFAPC step by step."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, ConstrainedIMFAPC
from toolbox.controllers.mfac.qp_batch import BatchedPredictiveQP
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import TheoremConditionWarning
from toolbox.scenarios import paper

BOUNDS = dict(u_min=-4.0, u_max=4.0, du_max=1.0)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)  # the paper's mu breaks Theorem 2
        yield


def _instances(rng, B, N, Nu):
    G = rng.uniform(0.2, 1.5, (B, N, Nu)) * np.tril(np.ones((N, Nu)))
    return G, rng.normal(scale=3.0, size=(B, N)), rng.uniform(-3.5, 3.5, B), rng.uniform(-5.0, 5.0, B)


def _cost(law, G, E, y_hat, du):
    """The step's objective at ``du`` with the slack it implies (the L1 penalty is exact)."""
    pred = y_hat + G @ du
    slack = np.maximum(0.0, np.maximum(pred - law.y_max, law.y_min - pred)).sum()
    r = E - G @ du
    return r @ r + law.lam * du @ du + law.slack_weight * slack


@pytest.mark.parametrize("solver, cost_tol, tol", [("CLARABEL", 1e-7, 1e-5), ("OSQP", 1e-4, 1e-2)])
@pytest.mark.parametrize("Nu, outputs", [(1, False), (3, False), (3, True)])
def test_stacked_blocks_equal_the_per_realization_qps(solver, cost_tol, tol, Nu, outputs):
    """Within the solver's tolerance, with bounds that bind on many of the blocks: the same
    objective (Clarabel: to 1e-7 relative, as the per-realization QP meets its scipy reference;
    the stack's stopping test is on the sum of the blocks. OSQP: ADMM, eps 1e-5, polished),
    hence by lam-strong convexity the same minimiser to sqrt(gap / lam), and close in ΔU
    directly (measured: Clarabel 2e-6, OSQP 3e-3 where the soft output bounds make the cost flat)."""
    rng = np.random.default_rng(0)
    B, N = 12, 5
    extra = dict(y_min=-3.0, y_max=3.0) if outputs else {}
    law = ConstrainedIMFAPC.paper(Nu=Nu, lam=0.5, solver=solver, **BOUNDS, **extra).law  # lam: moves that bind
    single = law.qp()
    stacked = BatchedPredictiveQP(B, single)
    binding = 0
    for _ in range(4):
        G, E, u_prev, y_hat = _instances(rng, B, N, Nu)
        du, status, *_ = stacked.solve(G, E, u_prev, y_hat)
        assert status == "optimal"
        for b in range(B):
            ref = single.solve(G[b], E[b], u_prev[b], y_hat[b])
            ours, theirs = _cost(law, G[b], E[b], y_hat[b], du[b]), _cost(law, G[b], E[b], y_hat[b], ref.du)
            assert ours == pytest.approx(theirs, rel=cost_tol, abs=cost_tol)
            gap = abs(ours - theirs) + cost_tol * (1 + abs(theirs))
            assert np.linalg.norm(du[b] - ref.du) <= np.sqrt(gap / law.lam) + 1e-9
            np.testing.assert_allclose(du[b], ref.du, atol=tol)
            u = u_prev[b] + np.cumsum(ref.du)
            binding += bool(np.isclose(np.abs(ref.du), 1.0, atol=1e-6).any() or np.isclose(np.abs(u), 4.0).any())
    assert binding >= 12  # the bounds matter on a good share of the 48 blocks


def test_a_dummy_block_leaves_the_others_alone():
    rng = np.random.default_rng(1)
    ctrl = ConstrainedIMFAPC.paper(Nu=3, **BOUNDS)
    single = ctrl.law.qp()
    stacked = BatchedPredictiveQP(4, single)
    G, E, u_prev, y_hat = _instances(rng, 4, 5, 3)
    use = np.array([True, False, True, True])
    G[1], u_prev[1] = np.nan, 40.0  # garbage that would break the stack if it were solved
    du = stacked.solve(G, E, u_prev, y_hat, use)[0]
    for b in (0, 2, 3):
        np.testing.assert_allclose(du[b], single.solve(G[b], E[b], u_prev[b], y_hat[b]).du, atol=1e-6)


def test_batch_closed_loop_equals_each_realization_alone():
    sc = dataclasses.replace(paper(disturbance=True), steps=60)
    ctrl = ConstrainedIMFAPC.paper(Nu=1, **BOUNDS)
    seeds = [0, 1, 2, 3]
    batch = toolbox.simulate(sc, ctrl, seeds=seeds)
    alone = np.vstack([toolbox.simulate(sc, ctrl, seeds=[s]).u for s in seeds])
    np.testing.assert_allclose(batch.u, alone, atol=1e-7)
    assert not np.allclose(batch.u[0], batch.u[1])  # different attack realizations


@pytest.mark.parametrize("Nu", [1, 3])
def test_bounds_that_never_bind_give_imfapc_step_by_step(Nu):
    """Both laws driven along IMFAPC's own closed loop (same received data, same past inputs):
    the QP's move is (22)'s at every step, and its PPD estimate is IMFAPC's. This fails for a
    step that applies the last planned move, reads y*(t) for y*(t+1), or freezes phi at phi0."""
    sc = dataclasses.replace(paper(), steps=130)  # past the reference jump at t = 100
    seeds = [0, 1]
    free = toolbox.simulate(sc, IMFAPC.paper(Nu=Nu), seeds=seeds)
    wide = dict(u_min=-1e3, u_max=1e3, du_max=1e3)  # finite: in the QP, but never active
    qp_run = ConstrainedIMFAPC.paper(Nu=Nu, **wide).start(len(seeds), sc.steps)
    law_run = IMFAPC.paper(Nu=Nu).start(len(seeds), sc.steps)
    y_hat, dy_hat = np.ascontiguousarray(free.y_received.T), np.ascontiguousarray(free.dy_received.T)
    u = np.zeros((sc.steps + 2, len(seeds)))
    u[: sc.steps + 1] = free.u.T
    y_star = sc.reference.values(sc.steps + 5 + 2)  # what simulate hands a law of horizon N = 5
    moves = 0
    for t in range(sc.first_step, sc.steps + 1):
        a = qp_run.step(t, y_hat, dy_hat, u, y_star)
        b = law_run.step(t, y_hat, dy_hat, u, y_star)
        np.testing.assert_allclose(a, b, atol=1e-6, rtol=0)
        np.testing.assert_allclose(a, free.u[:, t], atol=1e-6, rtol=0)
        moves += np.abs(b - u[t - 1]).max() > 1e-3
    np.testing.assert_array_equal(qp_run.signals()["phi"], law_run.signals()["phi"])
    assert np.unique(np.round(law_run.signals()["phi"][sc.first_step:], 6)).size > 10  # phi moves
    assert moves > 20
    s = qp_run.signals()
    assert np.all(s["solver_status"][sc.first_step:] == SolverStatus.OPTIMAL)
    assert np.all(s["fallback"][sc.first_step:] == Fallback.NONE)


def test_one_infeasible_realization_does_not_stop_the_others():
    """u(4) = 0 is more than du_max below u_min for realization 0 only: it gets law (22) clipped
    into [u_min, u_max] (the absolute bounds win; the Δu breach is recorded), realization 1 its
    own QP solution."""
    ctrl = ConstrainedIMFAPC.paper(Nu=3, u_min=0.5, u_max=4.0, du_max=0.1)
    run = ctrl.start(batch=2, steps=10)
    y_hat, dy_hat = np.zeros((11, 2)), np.zeros((11, 2))
    u = np.zeros((12, 2))
    u[4] = [0.0, 0.45]
    out = run.step(5, y_hat, dy_hat, u, np.full(20, 5.0))
    s = run.signals()
    assert s["solver_status"][5, 0] == SolverStatus.INFEASIBLE and s["fallback"][5, 0] == Fallback.LAW
    assert 0.5 <= out[0] <= 4.0 and s["qp_violation"][5, 0] == pytest.approx(out[0] - 0.1)
    assert s["solver_status"][5, 1] == SolverStatus.OPTIMAL and s["fallback"][5, 1] == Fallback.NONE
    assert out[1] == pytest.approx(0.55, abs=1e-7)  # y* = 5 far above: the rate limit binds
