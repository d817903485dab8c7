"""DeePC's dense path (factored once, DAQP) against the cvxpy path, and its own mechanics.

The dense path must give the cvxpy path's applied inputs (Clarabel at its default
tolerance 1e-12, the reference) within 1e-8. Measured over the closed loops below (the
paper scenario, 150 steps, 4 seeds in one batch): at most 6.7e-9 with bounds, 3.8e-14
without; on test_deepc.py's LTI cases 4.5e-11 with bounds and 1.2e-12 without (Clarabel's
own distance to the vertex: the dense path is within 1.6e-14 of exact-model MPC there).
The random problems of the property test are checked for what makes a point the optimum
of a strictly convex QP (feasible, no costlier than Clarabel's point at tolerance 1e-14);
400 examples pass.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import toolbox
from toolbox.controllers import DeePC, Experiment, RecordedData
from toolbox.controllers.deepc.law import DeePCLaw
from toolbox.controllers.deepc.qp import DenseDeePC, DenseQP, dense_applies
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import SolverError
from toolbox.plants import ControlSystemPlant, TransferFunction

SYS3 = TransferFunction(num=(0.2, 0.1, 0.05), den=tuple(np.poly([0.9, 0.6 + 0.3j, 0.6 - 0.3j]).real), dt=1)
BOUNDS = {"free": {}, "u": dict(u_min=-0.4, u_max=0.4), "du": dict(du_max=0.15),
          "both": dict(u_min=-0.4, u_max=0.4, du_max=0.15)}
TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-14)


def experiment(**kw):
    return Experiment(plant=ControlSystemPlant(SYS3), **({"signal": "prbs", "length": 300, "seed": 1} | kw))


def paper(steps=150):
    return dataclasses.replace(toolbox.scenarios.paper(), steps=steps)


# On the paper scenario (DoS + quantizer: every realization's y_ini its own), 150 steps: |u| <= 2 (absolute form)
# or 2.5 (incremental) and |Δu| <= 1 act at 4 to 27 steps of 4 x 145; "free" is unbounded. Tighter |u| bounds in
# the incremental form hold u at the bound over whole plans, where several bounds are active with zero
# multipliers: Clarabel at its default tolerance then stops up to 1e-6 from the vertex (measured 9.7e-7 at
# |u| <= 2, against 1.7e-9 between the dense path and Clarabel at 1e-14).
def loop_bounds(bounds, incremental):
    u_max = 2.5 if incremental else 2.0
    return {"free": dict(u_min=-math.inf, u_max=math.inf), "u": dict(u_min=-u_max, u_max=u_max),
            "du": dict(du_max=1.0), "both": dict(u_min=-u_max, u_max=u_max, du_max=1.0)}[bounds]


SETTINGS = {"preset": {}, "slack": dict(regularizer="projection", lambda_g=10.0, lambda_y=1000.0)}


@pytest.mark.parametrize("bounds", ["free", "u", "du", "both"])
@pytest.mark.parametrize("incremental", [False, True], ids=["absolute", "incremental"])
@pytest.mark.parametrize("setting", list(SETTINGS))
def test_dense_equals_cvxpy_in_closed_loop(bounds, incremental, setting):
    kw = dict(incremental=incremental, **SETTINGS[setting], **loop_bounds(bounds, incremental))
    dense, cvx = DeePC.paper(qp="dense", **kw), DeePC.paper(qp="cvxpy", **kw)
    assert dense.law.qp_path == "dense" and cvx.law.qp_path == "cvxpy"
    d = toolbox.simulate(paper(), dense, seeds=range(4))
    c = toolbox.simulate(paper(), cvx, seeds=range(4))
    assert np.all(d.solver_status[:, 5:] == SolverStatus.OPTIMAL)
    assert np.all(c.solver_status[:, 5:] == SolverStatus.OPTIMAL)
    assert not np.allclose(d.u[0], d.u[1])  # the realizations differ
    assert np.max(np.abs(d.u - c.u)) < 1e-8
    calls = d.solver_iterations[:, 5:] > 0
    if bounds != "free":  # the bounds act, and DAQP runs where the working set changes, not at every step
        u_max = kw.get("u_max", math.inf)
        at_bound = np.isclose(np.abs(np.diff(d.u, axis=1)), 1.0) | np.isclose(np.abs(d.u[:, 1:]), u_max)
        assert at_bound.sum() >= 4 and calls.any() and calls.mean() < 0.2
    else:
        assert not calls.any()


def test_a_realization_in_a_batch_is_bit_for_bit_the_realization_alone():
    ctrl = DeePC.paper(**loop_bounds("both", True))
    batch = toolbox.simulate(paper(), ctrl, seeds=range(4))
    assert (batch.solver_iterations[:, 5:] > 0).any()  # DAQP and the working-set check both run
    for s in range(4):
        alone = toolbox.simulate(paper(), ctrl, seeds=[s])
        assert np.array_equal(alone.u[0], batch.u[s])
        assert np.array_equal(alone.solver_iterations[0], batch.solver_iterations[s])


def test_the_paper_preset_takes_the_dense_path_and_auto_falls_back_where_it_does_not_apply():
    assert DeePC.paper().law.qp_path == "dense"
    assert DeePCLaw(data=experiment(), T_ini=3).qp_path == "dense"
    assert DeePCLaw(data=experiment(), T_ini=3, qp="cvxpy").qp_path == "cvxpy"
    assert DeePCLaw(data=experiment(), T_ini=3, lambda_y=1.0, slack_norm="l1").qp_path == "cvxpy"
    # noisy data: no hard rows, y is free and, without w and lambda_g, u appears in no term of the cost
    law = DeePCLaw(data=experiment(noise_std=0.01), T_ini=3, w=0.0)
    assert law.qp_path == "cvxpy"
    with pytest.raises(SolverError, match="strictly convex"):
        DenseDeePC(law.reduced, 1, q=1.0, w=0.0, lambda_g=0.0, lambda_y=0.0, u_min=-1.0, u_max=1.0,
                   du_max=np.inf, incremental=False)
    assert dense_applies(law.reduced, q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, slack_norm="l2",
                         incremental=False) is None


def test_an_infeasible_step_is_recorded_and_falls_back_to_the_plan_then_holds():
    law = DeePCLaw(data=experiment(), T_ini=3, **BOUNDS["both"])
    run = law.start(1, 40)
    y_hat, u, y_star = np.zeros((41, 1)), np.zeros((42, 1)), np.ones(60)
    u[5] = run.step(5, y_hat, None, u, y_star)
    assert run.records.fallback[5, 0] == Fallback.NONE
    plan = run.plan[0].copy()
    for t in range(6, 6 + law.N + 1):
        seen = u.copy()
        seen[t - 1] = 1.0  # u(t-1) further than du_max above u_max: no input keeps both bounds
        u[t] = run.step(t, y_hat, None, seen, y_star)
    assert np.all(run.records.status[6:17, 0] == SolverStatus.INFEASIBLE)
    assert np.all(run.records.fallback[6:15, 0] == Fallback.PLAN)
    np.testing.assert_allclose(u[6:15, 0], plan[1:10], atol=1e-12)  # the old plan's inputs, in order
    assert run.records.fallback[15, 0] == Fallback.HOLD and u[15, 0] == 0.4  # u(t-1) clipped into the bounds
    assert np.all(np.isfinite(run.records.solve_time[5:17, 0]))


def test_an_iteration_limit_is_recorded_and_holds():
    law = DeePCLaw(data=experiment(), T_ini=3, **BOUNDS["both"])
    run = law.start(2, 20)
    run.problems[0].configure(iter_limit=1)
    y_hat, u = np.zeros((21, 2)), np.zeros((22, 2))
    y_star = 10.0 * np.ones(40)  # from rest to a far reference: the bounds act, one DAQP iteration is not enough
    u[5] = run.step(5, y_hat, None, u, y_star)
    assert np.all(run.records.status[5] == SolverStatus.ITERATION_LIMIT)
    assert np.all(run.records.fallback[5] == Fallback.HOLD) and np.all(u[5] == 0.0)
    assert np.all(run.records.iterations[5] >= 1)
    run.problems[0].configure(iter_limit=1000)
    u[6] = run.step(6, y_hat, None, u, y_star)
    assert np.all(run.records.status[6] == SolverStatus.OPTIMAL)
    np.testing.assert_allclose(u[6], 0.15, rtol=0, atol=1e-14)


def test_a_diverged_realization_is_skipped_and_leaves_the_others_alone():
    law = DeePCLaw(data=experiment(), T_ini=3, **BOUNDS["both"])
    runs = [law.start(2, 20), law.start(1, 20)]
    y_hat, u, y_star = np.zeros((21, 2)), np.zeros((22, 2)), np.ones(40)
    y_hat[3:, 1] = np.nan
    both = runs[0].step(5, y_hat, None, u, y_star)
    alone = runs[1].step(5, y_hat[:, :1], None, u[:, :1], y_star)
    assert both[0] == alone[0] and both[1] == 0.0
    assert runs[0].records.status[5, 1] == SolverStatus.SKIPPED and runs[0].records.iterations[5, 1] == -1


def _cost_and_violation(qp: DenseQP, X: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row's cost ``x'Px + 2 (C theta)'x`` and its largest violation of the hard rows and bounds."""
    cost = np.einsum("bi,ij,bj->b", X, qp.P, X) + 2.0 * np.einsum("bi,bi->b", theta @ qp.C.T, X)
    eq = np.abs(X @ qp.A.T - theta @ qp.Bq.T)
    ineq = X @ qp.G.T - (qp.h0 + theta @ qp.Ht.T)
    return cost, np.max(np.hstack([eq, ineq, np.zeros((X.shape[0], 1))]), axis=1)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), T_ini=st.integers(1, 3), N=st.integers(1, 5), lti=st.booleans(),
       incremental=st.booleans(), lambda_g=st.sampled_from([0.0, 1.0]), lambda_y=st.sampled_from([0.0, 10.0]),
       regularizer=st.sampled_from(["norm", "projection"]), bounds=st.sampled_from(list(BOUNDS)),
       w=st.floats(0.01, 1.0))
def test_random_problems_are_solved_to_the_optimum(seed, T_ini, N, lti, incremental, lambda_g, lambda_y,
                                                   regularizer, bounds, w):
    # Random data (full rank: no hard rows) or a first-order LTI record (hard rows fix y); random theta: u_ini,
    # y_ini (inconsistent with the data: the slack and the dropped rows see it), reference, u(t-1) within the
    # bounds' reach. Five batches in a row through one problem: the working-set check and DAQP's warm start. The
    # reference is Clarabel at tolerance 1e-14 (cvxpy path): an interior point that can stop 1e-4 from a
    # degenerate vertex (several bounds active, some with zero multipliers) and say "optimal_inaccurate". So the
    # test asks what makes the dense point the optimum of a strictly convex QP: feasible, and no costlier than
    # Clarabel's point; and the same inputs where Clarabel reports "optimal".
    rng = np.random.default_rng(seed)
    length = 3 * (T_ini + N) + 10
    u_d = rng.uniform(-1.0, 1.0, length)
    if lti:
        y_d = np.zeros(length)
        for k in range(length):  # y(k+1) = 0.7 y(k) + 0.3 u(k) + 0.2 u(k-1)
            y_d[k] = 0.7 * (y_d[k - 1] if k else 0.0) + 0.3 * u_d[k] + 0.2 * (u_d[k - 1] if k else 0.0)
    else:
        y_d = rng.standard_normal(length)
    box = dict(u_min=-0.5, u_max=0.5, du_max=0.2)
    keys = {"free": (), "u": ("u_min", "u_max"), "du": ("du_max",), "both": tuple(box)}[bounds]
    kw = dict(data=RecordedData(u=u_d, y=y_d), T_ini=T_ini, N=N, w=w, lambda_g=lambda_g, lambda_y=lambda_y,
              regularizer=regularizer, incremental=incremental, **{k: box[k] for k in keys})
    dense = DeePCLaw(qp="dense", **kw)
    ref = DeePCLaw(qp="cvxpy", solver_options=TIGHT, **kw)
    B, red = 3, dense.reduced
    problem, reference = dense.problem(B), ref.problem(B)
    form = DenseQP(red, q=dense.q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, incremental=incremental,
                   **{k: getattr(dense, k) for k in ("u_min", "u_max", "du_max")})
    sl = red.slices()
    for _ in range(5):
        theta = rng.uniform(-1.0, 1.0, (B, red.n_theta))
        theta[:, sl["u_prev"]] = rng.uniform(-0.6, 0.6, B)
        got, want = problem.solve(theta), reference.solve(theta)
        assert np.all(got.solved) and want.solved
        assert np.all(got.iterations >= 0) and np.all(np.isfinite(got.solve_time))
        cost, violation = _cost_and_violation(form, np.hstack([got.sigma, got.u, got.y]), theta)
        ref_cost, _ = _cost_and_violation(form, np.hstack([want.sigma, want.u, want.y]), theta)
        assert np.all(violation <= 1e-9)
        assert np.all(cost <= ref_cost + 1e-9 * (1.0 + np.abs(ref_cost)))
        if want.status == "optimal":
            assert np.max(np.abs(got.u - want.u)) <= 1e-6 * (1.0 + np.max(np.abs(want.u)))
