"""One step of the batched constrained run on two inputs and two outputs
(toolbox/controllers/mfac/qp_batch.py, ``ConstrainedRun``), each realization of the batch
against its own reference.

Every bound and ``lam`` differs between the inputs, and the realizations of one batch take
different branches (solved, fallen back, infeasible, skipped), so a record written for the
wrong realization, input or time step, or a bound or weight of the wrong input, changes a
value these tests read. The solver failures are forced by replacing the solver call of the
one run (DAQP on the dense path, the stacked solve on the cvxpy path); the data the step
builds (``G1``, ``E``) are recorded on the way in and the references computed from them.
"""

import logging

import numpy as np
import pytest

from toolbox.controllers import ConstrainedPredictiveLaw
from toolbox.controllers.mfac.prediction import predictive_increments
from toolbox.controllers.mfac.qp import QPResult
from toolbox.controllers.solvers import Fallback, SolverStatus, clip_to_feasible

#: As the channel tests (test_qp_channels.py): the cvxpy solution within 1e-6 of another solve of the same QP
#: (Clarabel at 1e-10). The dense path's move without an active bound is law (22)'s closed form, summed in the same
#: order: equal to rounding (1e-12).
QP_TOL, EXACT_TOL = 1e-6, 1e-12
#: The step tested, and two outputs, two inputs.
T, NY, NU = 5, 2, 2
LAM = (0.5, 2.0)
BOUNDS = dict(u_min=(-1.0, -2.0), u_max=(0.2, 3.0), du_max=(0.5, 1.0))
LOW, HIGH, RATE = (np.array(BOUNDS[k]) for k in ("u_min", "u_max", "du_max"))


def _law(**extra):
    return ConstrainedPredictiveLaw(N=3, Nu=2, phi0=[[1.0, 0.2], [0.1, 0.8]], lam=LAM, **BOUNDS, **extra)


def _data(batch, y_hat, u_prev):
    """Histories holding ``y_hat`` at step T and ``u_prev`` at T - 1 per realization; a constant reference."""
    y = np.zeros((T + 6, batch, NY))
    y[:] = y_hat
    u = np.zeros((T + 7, batch, NU))
    u[T - 1] = u_prev
    return y, np.zeros_like(y), u, np.tile([1.0, 0.5], (20, 1))


def _recording(run, name):
    """Record the arguments of ``run.<name>.solve`` (the step's ``G1``, ``E``, ...) and pass them on."""
    target = getattr(run, name)
    solve, seen = target.solve, {}

    def recorded(G, E, u_prev, *rest):
        seen.update(G=G.copy(), E=E.copy(), u_prev=np.array(u_prev))
        return solve(G, E, u_prev, *rest)

    target.solve = recorded
    return seen


def _law_move(G, E):
    """Law (22)'s first move for one realization, each input weighted by its own lam."""
    return predictive_increments(G[None], E[None], np.tile(LAM, 2))[0][:NU]


def test_dense_rows_daqp_fails_on_or_solves_outside_a_bound_each_get_their_own_move_and_records(caplog):
    """On the dense path realization 0's law (22) move keeps every bound (applied as it is, no DAQP
    call); realizations 1 and 2 break input 0's ``u_max`` (0.2), so DAQP is called for each. Made to
    fail on realization 1 (its iteration-limit flag), that realization alone gets law (22)'s move
    clipped into its inputs' own bounds, the LAW fallback and DAQP's status and iterations, at this
    step only; on realization 2 it returns a point 0.1 above input 0's bound, which is applied
    clipped to it (PROJECTED) with input 1's move as returned. The fallback is logged with the step,
    the realization and DAQP's status."""
    run = _law().start(3, 10, ny=NY, nu=NU)
    assert run.dense is not None
    seen = _recording(run, "dense")
    calls = []

    def daqp(H, f, A, bupper, blower, **settings):
        calls.append(H.shape)
        if len(calls) == 1:
            return np.full(H.shape[0], np.nan), np.nan, -4, {"iterations": 17}
        return np.array([0.3, -0.1, 0.0, 0.0]), 0.0, 1, {"iterations": 3}

    run.dense._daqp = daqp
    u_prev = np.array([[0.1, 0.3], [0.0, 0.0], [0.0, 0.0]])
    with caplog.at_level(logging.INFO, logger="toolbox.controllers.mfac.qp_batch"):
        out = run.step(T, *_data(3, np.array([[0.9, 0.4], [-2.0, 1.0], [-2.0, 1.0]]), u_prev))
    assert [r.getMessage() for r in caplog.records] == [
        "t=5 realization 1: DAQP ITERATION_LIMIT, fell back to law (22) clipped"]
    assert calls == [(4, 4), (4, 4)]  # realizations 1 and 2, each its whole problem (Nu nu = 4 moves)
    G, E = seen["G"], seen["E"]
    move0, move1 = _law_move(G[0], E[0]), _law_move(G[1], E[1])
    assert np.all(np.abs(move0) < RATE) and np.all((LOW < u_prev[0] + move0) & (u_prev[0] + move0 < HIGH))
    assert move1[0] > HIGH[0] and LOW[1] < move1[1] < HIGH[1]  # input 0 breaks its bound, input 1 keeps its own
    np.testing.assert_allclose(out[0], u_prev[0] + move0, rtol=0, atol=EXACT_TOL)
    np.testing.assert_array_equal(out[1], clip_to_feasible(u_prev[1] + move1, u_prev[1], LOW, HIGH, RATE))
    assert out[1, 0] == HIGH[0]  # clipped to input 0's u_max, inside its du_max 0.5
    np.testing.assert_array_equal(out[2], [HIGH[0], -0.1])
    s = run.signals()
    np.testing.assert_array_equal(s["solver_status"][T],
                                  [SolverStatus.OPTIMAL, SolverStatus.ITERATION_LIMIT, SolverStatus.OPTIMAL])
    np.testing.assert_array_equal(s["fallback"][T], [Fallback.NONE, Fallback.LAW, Fallback.PROJECTED])
    np.testing.assert_array_equal(s["solver_iterations"][T], [0, 17, 3])
    assert np.all(np.isfinite(s["solve_time"][T])) and np.all(s["solve_time"][T] > 0)
    np.testing.assert_array_equal(s["qp_violation"][T], [0.0, 0.0, 0.0])
    others = np.arange(11) != T  # the other steps keep their initial records
    assert np.all(s["fallback"][others] == Fallback.NONE)
    assert np.all(s["solver_status"][others] == SolverStatus.NOT_SOLVED)


def _reference_qp_move(law, G, E, u_prev, y_hat):
    """The first move of the same QP solved on its own (one realization, PredictiveQP)."""
    res = law.qp(NY, NU).solve(G, E, u_prev, y_hat)
    assert res.solved
    return res.du[:NU], res


@pytest.mark.parametrize("stacked_fails", [False, True], ids=["stacked", "stacked-fails"])
def test_the_cvxpy_rows_solved_infeasible_and_skipped_each_get_their_own_records(stacked_fails):
    """On the cvxpy path (output bounds on both outputs, inactive) a batch of three: realization 0 is
    solved (its move the per-realization QP's), realization 1 starts with input 0 at 5, further than
    its du_max 0.5 above its u_max 0.2 (infeasible: law (22) clipped, input 0 held to 0.2 breaks
    du_max by 4.8 - 0.5 = 4.3 while input 1 keeps its bounds), realization 2 has a NaN output (held).
    ``qp_violation`` is each realization's largest excess over its inputs: 0, 4.3, 0. With the stacked
    solve made to fail, realization 0 is solved on its own with the same result and records."""
    law = _law(y_min=(-50.0, -60.0), y_max=(50.0, 60.0))
    run = law.start(3, 10, ny=NY, nu=NU)
    assert run.dense is None and run.slack is not None
    seen = _recording(run, "stacked")
    if stacked_fails:
        run.stacked.solve = lambda G, E, u_prev, y_hat, use=None: (
            seen.update(G=G.copy(), E=E.copy()), (None, "solver_error", 0.0, 0.0, -1, None))[1]
    y_hat = np.array([[0.9, 0.4], [0.0, 0.0], [np.nan, 0.0]])
    u_prev = np.array([[0.1, 0.3], [5.0, 0.0], [0.1, -0.5]])
    out = run.step(T, *_data(3, y_hat, u_prev))
    G, E = seen["G"], seen["E"]
    move0, single = _reference_qp_move(law, G[0], E[0], u_prev[0], y_hat[0])
    assert np.all(np.abs(move0) < RATE - 0.01) and np.all(u_prev[0] + move0 < HIGH - 0.01)  # no bound active
    np.testing.assert_allclose(out[0], u_prev[0] + move0, rtol=0, atol=QP_TOL)
    move1 = _law_move(G[1], E[1])
    np.testing.assert_array_equal(out[1], clip_to_feasible(u_prev[1] + move1, u_prev[1], LOW, HIGH, RATE))
    assert out[1, 0] == HIGH[0]
    np.testing.assert_array_equal(out[2], u_prev[2])  # held: inside every bound already
    s = run.signals()
    np.testing.assert_array_equal(s["solver_status"][T],
                                  [SolverStatus.OPTIMAL, SolverStatus.INFEASIBLE, SolverStatus.SKIPPED])
    np.testing.assert_array_equal(s["fallback"][T], [Fallback.NONE, Fallback.LAW, Fallback.HOLD])
    np.testing.assert_allclose(s["qp_violation"][T], [0.0, 4.3, 0.0], rtol=0, atol=1e-12)
    assert s["qp_violation"][T, 0] == 0.0 and s["qp_violation"][T, 2] == 0.0
    assert s["qp_slack"][T, 0] == pytest.approx(0.0, abs=1e-8)
    assert np.isnan(s["qp_slack"][T, 1:]).all() and np.isnan(s["qp_compile_time"][T, 1:]).all()
    assert np.isfinite(s["qp_compile_time"][T, 0]) and np.isfinite(s["solve_time"][T, 0])
    if stacked_fails:  # the single solve's own records
        assert s["solver_iterations"][T, 0] == single.iterations
    others = np.arange(11) != T
    assert np.all(s["fallback"][others] == Fallback.NONE)
    assert np.all(s["solver_status"][others] == SolverStatus.NOT_SOLVED)


class _FailingQP:
    """A per-realization problem whose solve fails with the given records."""

    def solve(self, G, E, u_prev, y_hat):
        return QPResult(np.full(G.shape[1], np.nan), "solver_error", np.nan, 0.25, 7, np.nan, 0.125)


def test_a_realization_whose_own_solve_fails_after_the_stack_failed_gets_law_22_clipped():
    """After a failed stacked solve each realization is solved on its own: realization 0's QP (the
    per-realization problem's move, slack 0), realization 1's made to fail (cvxpy's ``solver_error``,
    7 iterations, 0.125 s, compile 0.25 s): it gets law (22)'s move clipped into its inputs' bounds,
    the LAW fallback at this step only, and its own solve's status and records."""
    law = _law(y_min=(-50.0, -60.0), y_max=(50.0, 60.0))
    run = law.start(2, 10, ny=NY, nu=NU)
    seen = {}
    run.stacked.solve = lambda G, E, u_prev, y_hat, use=None: (
        seen.update(G=G.copy(), E=E.copy()), (None, "solver_error", 0.0, 0.0, -1, None))[1]
    run._singles = [None, _FailingQP()]
    y_hat = np.array([[0.9, 0.4], [-2.0, 1.0]])
    u_prev = np.array([[0.1, 0.3], [0.0, 0.0]])
    out = run.step(T, *_data(2, y_hat, u_prev))
    G, E = seen["G"], seen["E"]
    move0, single = _reference_qp_move(law, G[0], E[0], u_prev[0], y_hat[0])
    np.testing.assert_allclose(out[0], u_prev[0] + move0, rtol=0, atol=QP_TOL)
    move1 = _law_move(G[1], E[1])
    assert move1[0] > HIGH[0]
    np.testing.assert_array_equal(out[1], clip_to_feasible(u_prev[1] + move1, u_prev[1], LOW, HIGH, RATE))
    s = run.signals()
    np.testing.assert_array_equal(s["solver_status"][T], [SolverStatus.OPTIMAL, SolverStatus.NUMERICAL_ERROR])
    np.testing.assert_array_equal(s["fallback"][T], [Fallback.NONE, Fallback.LAW])
    np.testing.assert_array_equal(s["solver_iterations"][T], [single.iterations, 7])
    assert s["solve_time"][T, 1] == 0.125 and s["qp_compile_time"][T, 1] == 0.25
    assert s["qp_slack"][T, 0] == pytest.approx(0.0, abs=1e-8) and np.isnan(s["qp_slack"][T, 1])
    others = np.arange(11) != T
    assert np.all(s["fallback"][others] == Fallback.NONE)
