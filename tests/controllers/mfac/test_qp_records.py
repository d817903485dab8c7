"""The constrained QP step's settings and records, by hand.

What the law hands on to its QP (every bound, the solver and its options: a
``ConstrainedIMFAPC(solver="OSQP")`` solved by the default solver would track the same
to solver tolerance), what one solve returns (a soft output bound worked by hand, the
slack, the unsolved result) and what the closed-loop run records per step (every
setting passed on, each record's value and shape).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings

import numpy as np
import pytest

import toolbox
from toolbox.controllers import ConstrainedIMFAPC
from toolbox.controllers.mfac.qp import PredictiveQP
from toolbox.controllers.mfac.qp_batch import BatchedPredictiveQP
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import TheoremConditionWarning
from toolbox.scenarios import paper

CLARABEL_OPTIONS = dict(presolve_enable=False, equilibrate_enable=False, tol_gap_abs=1e-10, tol_gap_rel=1e-10,
                        tol_feas=1e-10)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)  # the paper's mu breaks Theorem 2
        yield


@pytest.mark.parametrize("solver, max_iter, options", [
    ("OSQP", 77, dict(max_iter=77, scaling=0)),
    ("CLARABEL", None, CLARABEL_OPTIONS),
    ("CLARABEL", 9, dict(max_iter=9, **CLARABEL_OPTIONS)),
])
def test_the_law_hands_every_setting_on_to_its_qp(solver, max_iter, options):
    law = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=3, u_min=-4.0, u_max=3.0, du_max=0.5, y_min=-6.0, y_max=7.0,
                                  slack_weight=50.0, solver=solver, max_iter=max_iter).law
    qp = law.qp()
    assert (qp.N, qp.Nu, qp.lam) == (5, 3, 18.0)
    assert (qp.u_min, qp.u_max, qp.du_max, qp.y_min, qp.y_max) == (-4.0, 3.0, 0.5, -6.0, 7.0)
    assert qp.slack_weight == 50.0 and qp.output_bounds
    assert qp.solver == solver and qp.options == options
    batched = BatchedPredictiveQP(2, qp)  # the run's stacked problem: the same solver and options
    assert batched.solver == solver and batched._options == options
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=3, solver=solver, max_iter=max_iter).start(batch=2, steps=5)
    assert run.stacked.solver == solver and run.stacked._options == options


def test_a_soft_output_bound_by_hand():
    # N = 2, Nu = 1, G1 = (1, 1), E = (1, 1), lam = 1, y_hat = 0, y <= 0.5 with weight 0.1:
    # for du > 0.5 the cost is 2 (1 - du)^2 + du^2 + 0.1 * 2 (du - 0.5), least at du = 3.8 / 6 = 19/30,
    # where each slack is 19/30 - 1/2 = 2/15 (sum 4/15); law (22) alone gives du = 2/3.
    qp = PredictiveQP(2, 1, 1.0, y_max=0.5, slack_weight=0.1)
    res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0, y_hat=0.0)
    assert res.status == "optimal" and res.solved
    assert res.du == pytest.approx([19 / 30], abs=1e-7)
    assert res.slack == pytest.approx(4 / 15, abs=1e-7)
    assert res.iterations > 0 and isinstance(res.iterations, int)
    assert math.isfinite(res.solve_time) and res.wall_time > 0 and math.isfinite(res.compile_time)
    # y_hat moves the bound: with y_hat = 0.5 the predicted outputs are 0.5 + du
    res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0, y_hat=0.5)
    # 2 (1 - du)^2 + du^2 + 0.2 du for du > 0: du = 3.8 / 6 again, slack 2 (19/30)
    assert res.du == pytest.approx([19 / 30], abs=1e-7) and res.slack == pytest.approx(38 / 30, abs=1e-7)
    # y_hat defaults to 0
    res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert res.du == pytest.approx([19 / 30], abs=1e-7) and res.slack == pytest.approx(4 / 15, abs=1e-7)


def test_no_output_bound_no_slack_and_an_unsolved_result_is_nan():
    qp = PredictiveQP(2, 1, 1.0, u_max=0.5)
    res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert res.du == pytest.approx([0.5], abs=1e-7) and res.slack == 0.0 and qp.slack is None
    res = PredictiveQP(5, 3, 1.0, u_min=-1.0, u_max=1.0, du_max=0.25, max_iter=1).solve(
        np.tril(np.ones((5, 3))), np.full(5, 5.0), 0.9)
    assert res.status == "user_limit" and not res.solved
    assert np.isnan(res.du).all() and res.du.shape == (3,) and math.isnan(res.slack)


def short(steps=30):
    return dataclasses.replace(paper(), steps=steps)


def test_run_records_the_slack_only_with_output_bounds_and_no_violation_when_the_bounds_hold():
    bounds = dict(u_min=-4.0, u_max=4.0, du_max=1.0)
    res = toolbox.simulate(short(), ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=3, **bounds), seeds=[0, 1])
    assert "qp_slack" not in res.signals
    first = paper().first_step
    v = res.signals["qp_violation"]
    assert np.all(v[:, first:] == 0.0) and np.all(np.isnan(v[:, :first]))
    assert np.all(res.signals["fallback"][:, first:] == Fallback.NONE)
    for y_bound in (dict(y_max=0.8), dict(y_min=-0.8)):
        ctrl = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=3, slack_weight=50.0, **bounds, **y_bound)
        res = toolbox.simulate(short(), ctrl, seeds=[0, 1])
        s = res.signals["qp_slack"]
        assert s.shape == res.y.shape and np.all(np.isnan(s[:, :first]))
        assert np.all(s[:, first:] >= -1e-9) and np.all(np.isfinite(s[:, first:]))
    assert np.nanmax(res.signals["qp_slack"]) >= 0.0


def test_run_step_shares_and_violation_by_hand():
    """One step of a batch of two: the shared solve's time split between the two, the violation
    recorded as max(0, u - u_max, u_min - u, |u - u(t-1)| - du_max)."""
    ctrl = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=0.5, u_max=1.0, du_max=0.1)
    run = ctrl.start(batch=2, steps=10)
    y_hat = np.zeros((11, 2))
    u = np.zeros((12, 2))
    u[4] = [0.45, 0.0]  # row 0: feasible (0.5 is within 0.1); row 1: infeasible (0 is 0.5 below u_min)
    out = run.step(5, y_hat, np.zeros((11, 2)), u, np.full(20, 5.0))
    s = run.signals()
    assert s["solver_status"][5, 0] == SolverStatus.OPTIMAL and s["fallback"][5, 0] == Fallback.NONE
    assert out[0] == pytest.approx(0.55, abs=1e-7)  # law (22) wants more: the rate bound binds
    assert s["solver_status"][5, 1] == SolverStatus.INFEASIBLE and s["fallback"][5, 1] == Fallback.LAW
    assert out[1] == 1.0  # law (22) clipped into the absolute bounds, breaking du_max by 0.9
    assert s["qp_violation"][5, 0] == pytest.approx(0.0, abs=1e-7)
    assert s["qp_violation"][5, 1] == pytest.approx(0.9)
    # only row 0 was solved: it gets the whole solve's time; row 1 none
    assert s["solve_time"][5, 0] > 0 and math.isnan(s["solve_time"][5, 1])
    assert s["solver_iterations"][5, 0] > 0 and s["solver_iterations"][5, 1] == -1
    assert s["qp_step_time"][5].shape == (2,) and np.all(s["qp_step_time"][5] > 0)


def test_an_inaccurate_solve_counts_as_solved(solves_reported_inaccurate):
    """cvxpy's optimal_inaccurate is a solution (QPResult: du is NaN unless optimal or optimal_inaccurate)."""
    import toolbox.controllers.mfac.qp as qp_module

    solves_reported_inaccurate(qp_module)
    res = PredictiveQP(2, 1, 1.0, u_max=0.5).solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert res.status == "optimal_inaccurate" and res.solved
    assert res.du == pytest.approx([0.5], abs=1e-7)


def test_a_solver_that_raises_gives_a_solver_error_result(caplog):
    import cvxpy as cp

    qp = PredictiveQP(2, 1, 1.0, u_max=0.5)

    def fail(*args, **kwargs):
        raise cp.error.SolverError("forced")

    qp.problem.solve = fail
    with caplog.at_level(logging.DEBUG, logger="toolbox.controllers.solvers"):
        res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert [r.getMessage() for r in caplog.records] == ["cvxpy solver CLARABEL failed: forced"]
    assert res.status == "solver_error" and not res.solved
    assert np.isnan(res.du).all() and math.isnan(res.slack) and math.isnan(res.solve_time)
    assert res.iterations == -1 and res.wall_time >= 0


def test_a_solve_is_quiet(capfd):
    """verbose=False: neither cvxpy nor the solver prints (a batch runs thousands of solves)."""
    PredictiveQP(2, 1, 1.0, u_max=0.5).solve(np.ones((2, 1)), np.ones(2), 0.0)
    PredictiveQP(2, 1, 1.0, u_max=0.5, solver="OSQP").solve(np.ones((2, 1)), np.ones(2), 0.0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_cvxpys_inaccurate_solution_warning_is_not_shown():
    """An inaccurate solve is recorded in the status; cvxpy's warning about it is filtered."""
    qp = PredictiveQP(2, 1, 1.0, u_max=0.5)
    real = qp.problem.solve

    def solve_with_warning(*args, **kwargs):
        warnings.warn("Solution may be inaccurate. Try another solver, adjusting the solver settings, "
                      "or solve with verbose=True for more information.", UserWarning, stacklevel=2)
        return real(*args, **kwargs)

    qp.problem.solve = solve_with_warning
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = qp.solve(np.ones((2, 1)), np.ones(2), 0.0)
    assert res.solved and [str(w.message) for w in seen] == []


def test_predictive_qp_defaults_are_the_laws():
    """PredictiveQP's defaults (no bounds, slack weight 1e4, Clarabel, the solver's own iteration limit)
    are ConstrainedPredictiveLaw's documented ones."""
    from toolbox.controllers.mfac.qp import ConstrainedPredictiveLaw

    qp = PredictiveQP(5, 1, 1.0)
    assert (qp.u_min, qp.u_max, qp.du_max, qp.y_min, qp.y_max) == (-math.inf, math.inf, math.inf, -math.inf, math.inf)
    assert qp.slack_weight == 1e4 and qp.solver == "CLARABEL" and qp.options == CLARABEL_OPTIONS
    assert not qp.output_bounds and qp.slack is None
    law = ConstrainedPredictiveLaw()
    assert (law.slack_weight, law.solver, law.max_iter) == (1e4, "CLARABEL", None)


@pytest.mark.parametrize("N, Nu, name", [(0, 1, "N"), (5, 0, "Nu"), (2, 3, "Nu")])
def test_predictive_qp_rejects_horizons_by_name(N, Nu, name):
    from toolbox.errors import ParameterError

    with pytest.raises(ParameterError) as info:
        PredictiveQP(N, Nu, 1.0)
    assert info.value.name == name


def test_the_step_time_is_the_steps_wall_time_shared_by_the_realizations(monkeypatch):
    import types

    import toolbox.controllers.mfac.qp_batch as qp_batch

    clock = iter([10.0, 13.0])  # the step reads the clock twice: at its start and at its end
    monkeypatch.setattr(qp_batch, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-4.0, u_max=4.0).start(batch=2, steps=10)
    u = np.zeros((12, 2))
    run.step(5, np.zeros((11, 2)), np.zeros((11, 2)), u, np.full(20, 5.0))
    np.testing.assert_array_equal(run.signals()["qp_step_time"][5], [1.5, 1.5])  # 3 s over 2 realizations


def test_a_failed_stacked_solve_is_solved_row_by_row_and_each_failure_falls_back_to_the_law(caplog):
    from toolbox.controllers.mfac.prediction import prediction_matrix, predictive_increments
    from toolbox.controllers.solvers import clip_to_feasible

    ctrl = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25, max_iter=1)
    run = ctrl.start(batch=2, steps=10)
    u = np.zeros((12, 2))
    u[4] = [0.9, -0.9]
    y_hat = np.zeros((11, 2))
    with caplog.at_level(logging.INFO, logger="toolbox.controllers.mfac.qp_batch"):
        out = run.step(5, y_hat, np.zeros((11, 2)), u, np.full(20, 5.0))
    assert [r.getMessage() for r in caplog.records] == [
        "t=5: stacked QP user_limit; solving realization by realization",
        "t=5 realization 0: QP user_limit, fell back to law (22) clipped",
        "t=5 realization 1: QP user_limit, fell back to law (22) clipped",
    ]
    s = run.signals()
    assert np.all(s["solver_status"][5] == SolverStatus.ITERATION_LIMIT) and np.all(s["fallback"][5] == Fallback.LAW)
    # law (22) from the run's own phi, clipped into [max(-1, u - 0.25), min(1, u + 0.25)]
    G = prediction_matrix(run.phi_sequence(run.phi_log[5]), 5)
    E = np.full((2, 5), 5.0)
    law = predictive_increments(G, E, 18.0)[:, 0]
    np.testing.assert_array_equal(out, clip_to_feasible(u[4] + law, u[4], -1.0, 1.0, 0.25))
    assert np.all(s["solver_iterations"][5] >= 0) and np.all(s["solve_time"][5] > 0)


@pytest.mark.parametrize("y_max", [math.inf, 50.0])
def test_after_a_failed_stacked_solve_each_row_gets_its_own_qps_move(y_max):
    ctrl = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25, y_max=y_max)
    run = ctrl.start(batch=2, steps=10)
    run.stacked.solve = lambda *args, **kwargs: (None, "solver_error", 0.0, 0.0, -1, None)
    u = np.zeros((12, 2))
    u[4] = [0.9, -0.9]
    out = run.step(5, np.zeros((11, 2)), np.zeros((11, 2)), u, np.full(20, 5.0))
    s = run.signals()
    # law (22) wants a large positive move: the QP's is up to u_max = 1 and up to du_max from -0.9
    np.testing.assert_allclose(out, [1.0, -0.65], atol=1e-7)
    assert np.all(s["solver_status"][5] == SolverStatus.OPTIMAL) and np.all(s["fallback"][5] == Fallback.NONE)
    assert np.all(s["solver_iterations"][5] > 0) and np.all(s["solve_time"][5] > 0)
    assert np.all(np.isfinite(s["qp_compile_time"][5]))
    if math.isfinite(y_max):
        np.testing.assert_allclose(s["qp_slack"][5], 0.0, atol=1e-7)  # the output bound does not bind


def test_a_single_solution_outside_the_bounds_is_projected_and_recorded():
    """A solver's move that breaks du_max by more than the tolerance: applied clipped, recorded PROJECTED."""
    from toolbox.controllers.mfac.qp import QPResult

    class Solved:  # a solver reporting optimal with a move of +2 (du_max is 0.25)
        def solve(self, G, E, u_prev, y_hat):
            return QPResult(np.array([2.0]), "optimal", 1e-3, 1e-4, 3, 0.0, 2e-3)

    run = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=1, u_min=-1.0, u_max=1.0, du_max=0.25).start(batch=2, steps=10)
    run.stacked.solve = lambda *args, **kwargs: (None, "solver_error", 0.0, 0.0, -1, None)
    run._singles = [Solved(), Solved()]
    u = np.zeros((12, 2))
    u[4] = [0.9, -0.9]
    out = run.step(5, np.zeros((11, 2)), np.zeros((11, 2)), u, np.full(20, 5.0))
    s = run.signals()
    np.testing.assert_array_equal(out, [1.0, -0.65])
    assert np.all(s["fallback"][5] == Fallback.PROJECTED) and np.all(s["solver_status"][5] == SolverStatus.OPTIMAL)
    np.testing.assert_array_equal(s["solver_iterations"][5], [3, 3])
    np.testing.assert_array_equal(s["solve_time"][5], [2e-3, 2e-3])  # the wall time of each own solve
    np.testing.assert_array_equal(s["qp_compile_time"][5], [1e-4, 1e-4])
