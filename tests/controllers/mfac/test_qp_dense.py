"""The constrained step's dense path (toolbox/controllers/mfac/qp_dense.py) against an exact reference and the
cvxpy path.

* the exact reference: every working set of a small QP enumerated, its KKT system solved, the one that is
  feasible with multipliers of the right sign kept (a strictly convex QP has one minimiser);
* the cvxpy path (Clarabel, tolerances 1e-10) on the QPs a closed loop meets, step by step;
* the closed loop against the cvxpy path within the tolerance the per-step agreement allows;
* a realization in a batch is bit for bit the realization alone; the path choice; DAQP's failures.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings

import numpy as np
import pytest

import toolbox
from toolbox.controllers import ConstrainedIMFAPC, ConstrainedPredictiveLaw
from toolbox.controllers.mfac.prediction import prediction_matrix
from toolbox.controllers.mfac.qp_bounds import channel_bounds
from toolbox.controllers.mfac.qp_dense import DenseConstrainedQP
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import ParameterError, TheoremConditionWarning
from toolbox.scenarios import paper

#: The dense path ends at the vertex of its working set: the exact minimiser to rounding. The enumeration's
#: KKT solves round too; both are O(cond * eps) with condition numbers below 1e4 here.
EXACT_TOL = 1e-10
#: The cvxpy path's Clarabel stops at gap and feasibility tolerances of 1e-10, an interior point that lies a
#: distance of about tol / multiplier inside an active bound: so near a weakly active bound (a multiplier of
#: 1e-3, say) its move is 1e-7 from the vertex. Measured on the constraint study's closed loops (300 steps,
#: 3 seeds): 7e-9 with Nu = 1, 5e-8 with Nu = 3.
CVXPY_TOL = 1e-7


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)  # the paper's mu breaks Theorem 2
        yield


def _rows(N, Nu, nu, bounds, u_prev):
    """Every constraint row of one realization as ``(a, low, high)``: the Nu nu moves' |ΔU| bounds and the
    cumulative input bounds of every move (the first move's included, as the cvxpy problem writes it)."""
    C = Nu * nu
    rows = []
    for j in range(C):
        rows.append((np.eye(C)[j], -bounds.du_max[j % nu], bounds.du_max[j % nu]))
    lower = np.kron(np.tril(np.ones((Nu, Nu))), np.eye(nu))
    for j in range(C):
        i = j % nu
        rows.append((lower[j], bounds.u_min[i] - u_prev[i], bounds.u_max[i] - u_prev[i]))
    return rows


def _enumerated(H, g, rows):
    """The minimiser of 0.5 z'Hz - g'z over the rows, by enumerating every working set."""
    C = H.shape[0]
    best, best_cost = None, np.inf
    for signs in itertools.product((-1, 0, 1), repeat=len(rows)):
        active = [(r, s) for r, s in zip(rows, signs) if s]
        if len(active) > C or any(not np.isfinite(r[1] if s < 0 else r[2]) for r, s in active):
            continue
        A = np.array([r[0] for r, _ in active]).reshape(len(active), C)
        b = np.array([r[1] if s < 0 else r[2] for r, s in active])
        if active and np.linalg.matrix_rank(A) < len(active):
            continue
        K = np.block([[H, A.T], [A, np.zeros((len(active), len(active)))]])
        sol = np.linalg.solve(K, np.concatenate([g, b]))
        z, mu = sol[:C], sol[C:]
        feasible = all(lo - 1e-9 <= a @ z <= hi + 1e-9 for a, lo, hi in rows)
        # H z - g + A' mu = 0: an upper row active needs mu >= 0, a lower one mu <= 0
        signs_ok = all(s * m >= -1e-9 for (_, s), m in zip(active, mu))
        cost = 0.5 * z @ H @ z - g @ z
        if feasible and signs_ok and cost < best_cost:
            best, best_cost = z, cost
    return best


def _instance(rng, batch, N, Nu, ny, nu):
    phi = rng.uniform(-1.5, 1.5, size=(batch, Nu, ny, nu)) + 2.0 * np.eye(ny, nu)
    G = prediction_matrix(phi, N) if (ny, nu) != (1, 1) else prediction_matrix(phi[..., 0, 0], N)
    # every other realization with a small error: law (22)'s move then keeps the bounds
    scale = np.where(np.arange(batch) % 2, 4.0, 0.02)[:, None]
    return G, scale * rng.uniform(-1.0, 1.0, size=(batch, N * ny))


@pytest.mark.parametrize("N, Nu, ny, nu", [(5, 1, 1, 1), (5, 3, 1, 1), (4, 2, 1, 1), (3, 1, 2, 2), (4, 2, 2, 2)])
def test_the_dense_step_is_the_exact_minimiser(N, Nu, ny, nu):
    rng = np.random.default_rng(100 * N + 10 * Nu + nu)
    batch, lam = 60, 0.8
    bounds = channel_bounds(np.linspace(-1.0, -0.6, nu), np.linspace(0.8, 1.2, nu), np.linspace(0.3, 0.5, nu),
                            -np.inf, np.inf, ny, nu)
    G, E = _instance(rng, batch, N, Nu, ny, nu)
    u_prev = rng.uniform(-0.9, 0.7, size=(batch, nu))
    dense = DenseConstrainedQP(batch, N, Nu, lam, bounds, ny=ny, nu=nu)
    du, status, iterations, times = dense.solve(G, E, u_prev if nu > 1 else u_prev[:, 0], np.arange(batch))
    assert np.all(status == SolverStatus.OPTIMAL) and np.all(times > 0)
    active = 0
    for b in range(batch):
        H = G[b].T @ G[b] + lam * np.eye(Nu * nu)
        rows = _rows(N, Nu, nu, bounds, u_prev[b])
        ref = _enumerated(H, G[b].T @ E[b], rows)
        np.testing.assert_allclose(du[b], ref, rtol=0, atol=EXACT_TOL, err_msg=f"realization {b}")
        active += any(abs(a @ ref - lo) < 1e-9 or abs(a @ ref - hi) < 1e-9 for a, lo, hi in rows)
    assert active >= batch // 3, "too few realizations with an active bound to test anything"
    if Nu * nu > 1:
        assert (iterations > 0).any() and (iterations == 0).any()  # DAQP and law (22) both exercised
    else:
        assert np.all(iterations == 0)  # one variable: the clip


@pytest.mark.parametrize("Nu", [1, 3])
def test_the_dense_step_matches_the_cvxpy_step_on_a_closed_loops_qps(Nu):
    # The cvxpy path's closed loop on the constraint study's bounds; at every step the dense path solves the
    # same QPs (the same G1, E, u(t-1)) and its moves are compared with the stacked problem's.
    ctrl = ConstrainedIMFAPC.paper(Nu=Nu, u_min=-4.0, u_max=4.0, du_max=1.0, qp_path="cvxpy")
    scenario = dataclasses.replace(paper(disturbance=True), steps=300)
    seen = {"steps": 0, "active": 0, "worst": 0.0}
    original = ConstrainedPredictiveLaw.start

    def start(self, batch, steps, ny=1, nu=1):
        run = original(self, batch, steps, ny, nu)
        dense = DenseConstrainedQP(batch, self.N, self.Nu, run._law_lam, self.channel_bounds())
        solve = run.stacked.solve

        def both(G, E, u_prev, y_hat, use=None):
            out = solve(G, E, u_prev, y_hat, use)
            rows = np.flatnonzero(use)
            mine = dense.solve(G, E, u_prev, rows)[0]
            seen["worst"] = max(seen["worst"], float(np.max(np.abs(mine[rows] - out[0][rows]))))
            seen["steps"] += 1
            cum = u_prev[rows, None] + np.cumsum(mine[rows], axis=1)
            seen["active"] += int(np.sum(np.isclose(np.abs(mine[rows]), 1.0) | np.isclose(np.abs(cum), 4.0)))
            return out

        run.stacked.solve = both
        return run

    ConstrainedPredictiveLaw.start = start
    try:
        toolbox.simulate(scenario, ctrl, seeds=[0, 1, 2])
    finally:
        ConstrainedPredictiveLaw.start = original
    assert seen["steps"] > 250 and seen["active"] >= 10, seen
    assert seen["worst"] <= CVXPY_TOL, seen


def test_the_dense_closed_loop_stays_within_the_cvxpy_paths_tolerance():
    # Per step the two paths agree within CVXPY_TOL (above); over a stable run such differences add up at
    # most step by step, and the estimator's division by mu + Δu^2 may amplify one by 1 / mu (as the batch
    # independence contract derives it): steps x CVXPY_TOL / mu. 100 steps with an active upper bound.
    scenario = dataclasses.replace(paper(), steps=100)
    dense = ConstrainedIMFAPC.paper(u_max=2.0, qp_path="dense")
    cvx = ConstrainedIMFAPC.paper(u_max=2.0, qp_path="cvxpy")
    a, b = (toolbox.simulate(scenario, c, seeds=[0, 1, 2]) for c in (dense, cvx))
    assert np.nanmax(a.u) >= 2.0 - 1e-9, "the bound is never reached"
    tol = scenario.steps * CVXPY_TOL / dense.law.mu
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=tol)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=tol)


@pytest.mark.parametrize("Nu", [1, 3])
def test_a_realization_in_a_batch_is_bit_for_bit_the_realization_alone(Nu):
    scenario = dataclasses.replace(paper(disturbance=True), steps=250)
    ctrl = ConstrainedIMFAPC.paper(Nu=Nu, u_min=-4.0, u_max=4.0, du_max=1.0)
    assert ctrl.law.resolved_qp_path == "dense"
    together = toolbox.simulate(scenario, ctrl, seeds=[0, 1, 2, 3])
    assert (together.signals["solver_iterations"] > 0).any() == (Nu > 1)
    for i, seed in enumerate(together.seeds):
        alone = toolbox.simulate(scenario, ctrl, seeds=[seed])
        for key in ("y", "u", "phi"):
            np.testing.assert_array_equal(alone.signals[key][0], together.signals[key][i], err_msg=f"{seed} {key}")


def test_the_path_follows_the_output_bounds_and_is_checked():
    assert ConstrainedPredictiveLaw().resolved_qp_path == "dense"
    assert ConstrainedPredictiveLaw(y_max=3.0).resolved_qp_path == "cvxpy"
    assert ConstrainedPredictiveLaw(qp_path="cvxpy").resolved_qp_path == "cvxpy"
    with pytest.raises(ParameterError, match="qp_path"):
        ConstrainedPredictiveLaw(qp_path="daqp")
    with pytest.raises(ParameterError, match="qp_path.*output bounds"):
        ConstrainedPredictiveLaw(qp_path="dense", y_min=(-1.0, -np.inf))


def test_a_failed_daqp_solve_falls_back_to_the_clipped_law():
    # Nu = 3 with a bound law (22) breaks (u_max = 0.2 from u(t-1) = 0, y* = 5): DAQP is called; made to fail
    # with its iteration-limit flag, the realization gets law (22)'s move clipped into the bounds.
    run = ConstrainedIMFAPC.paper(Nu=3, u_min=-1.0, u_max=0.2, du_max=0.5).law.start(batch=2, steps=10)

    def failing(H, f, A, bupper, blower, **settings):
        return np.full(H.shape[0], np.nan), np.nan, -4, {"iterations": 1000}

    run.dense._daqp = failing
    u = np.zeros((12, 2))
    out = run.step(5, np.zeros((11, 2)), np.zeros((11, 2)), u, np.full(20, 5.0))
    s = run.signals()
    assert np.all(s["solver_status"][5] == SolverStatus.ITERATION_LIMIT)
    assert np.all(s["fallback"][5] == Fallback.LAW) and np.all(s["solver_iterations"][5] == 1000)
    np.testing.assert_array_equal(out, [0.2, 0.2])  # law (22) wants more than u_max: clipped to it
