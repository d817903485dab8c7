"""The stacked QP of a batch and the cvxpy solve call under it.

What a whole closed loop rarely reaches: a step where only some realizations are solved (the
others get a dummy block), rows with non-finite data beside finite ones, an inaccurate stacked
solve, a stacked move outside the bounds, the shares of one solve's time, a single feasible
input, a failed stacked solve whose single QPs end differently; and what ``solve_problem``
promises (DPP enforced, only cvxpy's inaccurate-solution warning hidden, its own wall time).
The values are worked by hand in the comments.
"""

from __future__ import annotations

import types
import warnings

import numpy as np
import pytest

from toolbox.controllers import ConstrainedIMFAPC
from toolbox.controllers.mfac.qp import PredictiveQP, QPResult
from toolbox.controllers.mfac.qp_batch import BatchedPredictiveQP
from toolbox.controllers.solvers import Fallback, SolverStatus, solve_problem
from toolbox.errors import ParameterError, SolverError, TheoremConditionWarning


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)  # the paper's mu breaks Theorem 2
        yield


def _step(run, u_prev, t=5):
    """One step of ``run`` at ``t`` from ``u(t-1) = u_prev`` (zero outputs and history) toward y* = 5."""
    batch = len(u_prev)
    u = np.zeros((12, batch))
    u[t - 1] = u_prev
    out = run.step(t, np.zeros((11, batch)), np.zeros((11, batch)), u, np.full(20, 5.0))
    return out, run.signals()


# --- the stacked problem -------------------------------------------------------------------------

def test_a_dummy_block_is_the_zero_move_inside_the_bounds_and_leaves_the_others_alone():
    # N = 2, Nu = 1, G1 = (1, 1), E = (1, 1), lam = 1: law (22) wants du = 2/3; u in [0.4, 0.52],
    # |du| <= 0.1. Row 0 from 0.45 may rise 0.07, row 2 from 0.48 only 0.04. Row 1 is garbage
    # (NaN) and unused: its block is G = 0, E = 0 with u(t-1) = 0.4 inside the bounds, whose
    # minimiser is du = 0 (u(t-1) = 0 would make it infeasible: 0.4 is more than 0.1 away).
    qp = PredictiveQP(2, 1, 1.0, u_min=0.4, u_max=0.52, du_max=0.1)
    stacked = BatchedPredictiveQP(3, qp)
    G = np.ones((3, 2, 1))
    G[1] = np.nan
    E = np.ones((3, 2))
    E[1] = np.nan
    du, status, *_ = stacked.solve(G, E, np.array([0.45, np.nan, 0.48]), np.zeros(3),
                                   use=np.array([True, False, True]))
    assert status == "optimal"
    np.testing.assert_allclose(du[[0, 2], 0], [0.07, 0.04], atol=1e-7)
    # the dummy's zero move sits on its bound u_min: the interior-point answer is 6e-6 inside;
    # a dummy with G = E = 1 would move by 0.1, one at u(t-1) = 0 would make the stack infeasible
    assert abs(du[1, 0]) < 1e-4
    for row, u_prev in ((0, 0.45), (2, 0.48)):  # each used block is that realization's own QP
        alone = qp.solve(G[row], E[row], u_prev)
        np.testing.assert_allclose(du[row], alone.du, atol=1e-6)


def test_a_failed_stacked_solve_returns_no_move_and_no_slack():
    qp = PredictiveQP(5, 3, 1.0, u_min=-1.0, u_max=1.0, du_max=0.25, y_max=0.5, max_iter=1)
    du, status, solve_time, compile_time, iterations, slack = BatchedPredictiveQP(2, qp).solve(
        np.tile(np.tril(np.ones((5, 3))), (2, 1, 1)), np.full((2, 5), 5.0), np.array([0.9, -0.9]), np.zeros(2))
    assert status == "user_limit" and du is None and slack is None
    assert iterations == 1 and solve_time > 0


def test_the_stacked_slack_is_each_blocks_own():
    # block 0 is the soft bound by hand of test_qp_records (du = 19/30, slack 4/15); block 1 has
    # E = 0, so du = 0 and its predictions stay at y_hat = 0, under the bound: slack 0.
    qp = PredictiveQP(2, 1, 1.0, y_max=0.5, slack_weight=0.1)
    du, status, *_, slack = BatchedPredictiveQP(2, qp).solve(
        np.ones((2, 2, 1)), np.array([[1.0, 1.0], [0.0, 0.0]]), np.zeros(2), np.zeros(2))
    assert status == "optimal"
    np.testing.assert_allclose(du[:, 0], [19 / 30, 0.0], atol=1e-7)
    np.testing.assert_allclose(slack, [4 / 15, 0.0], atol=1e-7)


def test_an_inaccurate_stacked_solve_is_applied_without_single_solves(solves_reported_inaccurate):
    import toolbox.controllers.mfac.qp_batch as qp_batch

    solves_reported_inaccurate(qp_batch)
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=2, steps=10)
    out, s = _step(run, [0.9, -0.9])
    np.testing.assert_allclose(out, [1.0, -0.65], atol=1e-7)  # u_max binds on row 0, du_max on row 1
    assert np.all(s["solver_status"][5] == SolverStatus.INACCURATE) and np.all(s["fallback"][5] == Fallback.NONE)
    assert run._singles is None  # no realization was solved on its own


# --- which rows a step solves ----------------------------------------------------------------------

def test_rows_with_non_finite_data_are_held_and_only_they():
    # row 1: its PPD estimate is NaN (an estimator that failed), so G1 is, while u(t-1) and y_hat
    # are finite; row 2: u(t-1) is NaN while G1 and y_hat are finite (the estimator resets on a
    # NaN increment). Both are held; row 0 is solved.
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=3, steps=10)
    estimate = run.estimate

    def failing_on_row_1(t, dy_hat, u):
        phi = np.array(estimate(t, dy_hat, u))
        phi[1] = np.nan
        return phi

    run.estimate = failing_on_row_1
    out, s = _step(run, [0.9, 0.3, np.nan])
    assert np.isfinite(run.phi_log[5, [0, 2]]).all()
    np.testing.assert_array_equal(s["solver_status"][5], [SolverStatus.OPTIMAL, SolverStatus.SKIPPED,
                                                          SolverStatus.SKIPPED])
    np.testing.assert_array_equal(s["fallback"][5], [Fallback.NONE, Fallback.HOLD, Fallback.HOLD])
    assert out[0] == pytest.approx(1.0, abs=1e-7)  # law (22) wants more: u_max binds
    assert out[1] == 0.3  # u(t-1) held (inside the bounds)


def test_a_single_feasible_input_is_solved_not_called_infeasible():
    # u(t-1) = 1.25 with u_max = 1 and du_max = 0.25: u(t) = 1 is the one input that keeps both
    # bounds, so the QP has a solution (its feasible set is a point) and law (22) is not used.
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=2, steps=10)
    out, s = _step(run, [1.25, 0.0])
    assert out[0] == pytest.approx(1.0, abs=1e-7)
    assert s["solver_status"][5, 0] == SolverStatus.OPTIMAL and s["fallback"][5, 0] == Fallback.NONE


# --- records of the stacked path -------------------------------------------------------------------

def _fixed_stacked(run, du, solve_time=3.0, compile_time=1.0, iterations=7):
    batch = len(du)
    run.stacked.solve = lambda *args, **kwargs: (np.array(du, dtype=float), "optimal", solve_time, compile_time,
                                                 iterations, np.zeros(batch))


@pytest.mark.parametrize("batch", [1, 2])
def test_one_solves_times_are_shared_by_the_rows_it_solved(monkeypatch, batch):
    import toolbox.controllers.mfac.qp_batch as qp_batch

    clock = iter([10.0, 14.0])  # the step reads the clock at its start and at its end
    monkeypatch.setattr(qp_batch, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-4.0, u_max=4.0).start(batch=batch, steps=10)
    _fixed_stacked(run, np.zeros((batch, 1)))
    _, s = _step(run, np.zeros(batch))
    np.testing.assert_array_equal(s["solve_time"][5], np.full(batch, 3.0 / batch))
    np.testing.assert_array_equal(s["qp_compile_time"][5], np.full(batch, 1.0 / batch))
    np.testing.assert_array_equal(s["qp_step_time"][5], np.full(batch, 4.0 / batch))
    np.testing.assert_array_equal(s["solver_iterations"][5], np.full(batch, 7))


def test_a_stacked_move_outside_the_bounds_is_projected_and_recorded():
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=2, steps=10)
    _fixed_stacked(run, [[2.0], [0.1]])  # row 0 breaks du_max by 1.75; row 1 is inside
    out, s = _step(run, [0.0, 0.0])
    np.testing.assert_array_equal(out, [0.25, 0.1])
    np.testing.assert_array_equal(s["fallback"][5], [Fallback.PROJECTED, Fallback.NONE])
    assert np.all(s["solver_status"][5] == SolverStatus.OPTIMAL)


# --- after a failed stacked solve ------------------------------------------------------------------

class _Single:
    """A stand-in single QP that returns a fixed result."""

    def __init__(self, du, status):
        self.result = QPResult(np.array(du, dtype=float), status, 1e-3, 1e-4, 3, 0.0, 2e-3)

    def solve(self, G, E, u_prev, y_hat):
        return self.result


def _failed_stack(run, *singles):
    run.stacked.solve = lambda *args, **kwargs: (None, "solver_error", 0.0, 0.0, -1, None)
    run._singles = list(singles)


def test_each_single_qp_keeps_its_own_outcome():
    # row 0's QP solves, row 1's fails: only row 1 falls back to law (22)
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=2, steps=10)
    _failed_stack(run, _Single([0.1], "optimal"), _Single([np.nan], "user_limit"))
    out, s = _step(run, [0.0, 0.0])
    np.testing.assert_array_equal(s["fallback"][5], [Fallback.NONE, Fallback.LAW])
    np.testing.assert_array_equal(s["solver_status"][5], [SolverStatus.OPTIMAL, SolverStatus.ITERATION_LIMIT])
    assert out[0] == 0.1 and out[1] == 0.25  # law (22) wants more than du_max


def test_a_status_cvxpy_may_add_is_recorded_as_other():
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0).start(batch=2, steps=10)
    _failed_stack(run, _Single([np.nan], "infeasible_or_unbounded"), _Single([0.2], "optimal"))
    out, s = _step(run, [0.0, 0.0])
    np.testing.assert_array_equal(s["solver_status"][5], [SolverStatus.OTHER, SolverStatus.OPTIMAL])
    np.testing.assert_array_equal(s["fallback"][5], [Fallback.LAW, Fallback.NONE])


# --- the solve call and the single problem ---------------------------------------------------------

def test_solve_problem_enforces_dpp():
    import cvxpy as cp

    p = cp.Parameter(nonneg=True, value=2.0)
    x = cp.Variable()
    problem = cp.Problem(cp.Minimize(cp.square(p * p * x - 1)))  # a product of parameters: not DPP
    assert not problem.is_dpp()
    with pytest.raises(cp.error.DPPError):
        solve_problem(problem, "CLARABEL", {})


def test_solve_problem_hides_only_the_inaccurate_solution_warning():
    qp = PredictiveQP(2, 1, 1.0, u_max=0.5)
    real = qp.problem.solve

    def solve_with_warnings(*args, **kwargs):
        warnings.warn("Solution may be inaccurate. Try another solver.", UserWarning, stacklevel=2)
        warnings.warn("some other cvxpy warning", UserWarning, stacklevel=2)
        return real(*args, **kwargs)

    qp.problem.solve = solve_with_warnings
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert res.solved and [str(w.message) for w in seen] == ["some other cvxpy warning"]


def test_solve_problem_times_its_own_call(monkeypatch):
    import toolbox.controllers.solvers as solvers_module

    qp = PredictiveQP(2, 1, 1.0, u_max=0.5)
    qp.theta.value = np.concatenate([np.ones(2), np.ones(2), (0.0, 0.0)])
    clock = iter([100.0, 102.5])
    monkeypatch.setattr(solvers_module, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    status, stats, wall_time, iterations, compile_time = solve_problem(qp.problem, "CLARABEL", qp.options)
    assert status == "optimal" and wall_time == 2.5 and iterations > 0


@pytest.mark.parametrize("max_iter", [0, -3, 2.5])
def test_predictive_qp_rejects_an_iteration_limit_by_name(max_iter):
    with pytest.raises(ParameterError) as info:
        PredictiveQP(5, 1, 1.0, max_iter=max_iter)
    assert info.value.name == "max_iter"


def test_a_solver_cvxpy_lacks_is_named_when_the_run_starts(monkeypatch):
    import cvxpy as cp

    monkeypatch.setattr(cp, "installed_solvers", lambda: ["CLARABEL"])
    with pytest.raises(SolverError, match=r"cvxpy solver OSQP is not installed; installed: \['CLARABEL'\]"):
        ConstrainedIMFAPC.paper(qp_path="cvxpy", solver="OSQP").start(batch=1, steps=5)


def test_the_dense_path_starts_without_the_cvxpy_solver(monkeypatch):
    """The dense path solves its QPs itself: a cvxpy solver it never calls may be missing."""
    import cvxpy as cp

    monkeypatch.setattr(cp, "installed_solvers", lambda: ["CLARABEL"])
    run = ConstrainedIMFAPC.paper(qp_path="dense", solver="OSQP").start(batch=1, steps=5)
    assert type(run).__name__ == "ConstrainedRun"


def test_osqp_warm_starts_from_the_previous_solution():
    """Twenty nearby steps: OSQP started from the last solution needs fewer iterations in all
    than started cold (2000 against 3275 here), for the same moves within OSQP's accuracy."""
    G = np.tril(np.ones((5, 3)))
    steps = [(np.full(5, 5.0 - 0.05 * k), 0.2 + 0.01 * k) for k in range(20)]
    qp = PredictiveQP(5, 3, 1.0, u_min=-1.0, u_max=1.0, du_max=0.25, solver="OSQP")
    warm = [qp.solve(G, E, u_prev) for E, u_prev in steps]
    cold_qp = PredictiveQP(5, 3, 1.0, u_min=-1.0, u_max=1.0, du_max=0.25, solver="OSQP")
    cold_iterations = 0
    for (E, u_prev), res in zip(steps, warm):
        cold_qp.theta.value = np.concatenate([G.ravel(), E, (u_prev, 0.0)])
        cold_qp.problem.solve(solver="OSQP", warm_start=False, verbose=False, **cold_qp.options)
        cold_iterations += cold_qp.problem.solver_stats.num_iters
        np.testing.assert_allclose(res.du, cold_qp.du.value, atol=1e-4)  # OSQP eps 1e-5
    assert sum(r.iterations for r in warm) < 0.8 * cold_iterations
