"""The condensed QP of NMPC's dense path (toolbox/controllers/nmpc/dense.py) read off small problems
written by hand, and the batch solver's bookkeeping around a recording QP.

``condensed_qp`` is given CasADi problems of two variables and three parameters whose matrices are
known: each check of linearity, of a constant term and of convexity is met by a problem that breaks
only it, with the whole message; the rows follow the bounds given. ``DenseBatchSolver.solve`` is run
on a stand-in QP that records which rows it is asked for and returns chosen statuses. No closed loop.
"""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from toolbox.controllers.nmpc.dense import DenseBatchSolver, condensed_qp
from toolbox.controllers.nmpc.problem import Problem
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError

H = np.array([[2.0, 0.5], [0.5, 1.0]])
F = np.array([[1.0, 0.0, -2.0], [0.0, 3.0, 0.5]])
GX = np.array([[1.0, -1.0], [0.0, 1.0]])
GP = np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 0.0]])
INF = np.inf
LINEAR = "a model linear in its inputs and measurements (LTIModel, a linear StateSpaceModel)"


def _problem(f=None, g=None, lbx=(-INF, -INF), ubx=(INF, INF), lbg=(-1.0, -2.0), ubg=(1.0, 2.0), n_z=0):
    """A single-shooting problem of two variables x and three parameters p: by default the QP
    0.5 x'Hx + x'F p with the rows GX x + GP p in [lbg, ubg]; ``f`` and ``g`` replace its cost and rows."""
    x, p = casadi.SX.sym("x", 2), casadi.SX.sym("p", 3)
    cost = 0.5 * casadi.mtimes([x.T, casadi.DM(H), x]) + casadi.mtimes([x.T, casadi.DM(F), p])
    rows = casadi.mtimes(casadi.DM(GX), x) + casadi.mtimes(casadi.DM(GP), p)
    return Problem(x=x, p=p, f=cost if f is None else f(x, p), g=rows if g is None else g(x, p), r=None,
                   lbx=np.array(lbx, dtype=float), ubx=np.array(ubx, dtype=float), lbg=np.array(lbg, dtype=float),
                   ubg=np.array(ubg, dtype=float), N=2, delay=0, n_meas=1, nu_past=1, n_stage=0, n_z=n_z,
                   state_space=False)


def _refused(pb):
    with pytest.raises(ParameterError) as info:
        condensed_qp(pb)
    return str(info.value)


def test_the_matrices_of_a_hand_written_qp_are_read_off_exactly():
    """H, F, the Δu-like rows and their offsets, its bounds; the identity map to the inputs; no input rows
    while both input bounds are infinite."""
    qp = condensed_qp(_problem())
    np.testing.assert_array_equal(qp["H"], H)
    np.testing.assert_array_equal(qp["F"], F)
    np.testing.assert_array_equal(qp["A"], GX)
    np.testing.assert_array_equal(qp["offset"], GP)
    np.testing.assert_array_equal(qp["low"], [-1.0, -2.0])
    np.testing.assert_array_equal(qp["high"], [1.0, 2.0])
    np.testing.assert_array_equal(qp["Xp"], np.zeros((2, 3)))
    np.testing.assert_array_equal(qp["Z"], np.eye(2))


@pytest.mark.parametrize("lbx, ubx", [((-1.0, -INF), (INF, INF)), ((-INF, -INF), (INF, 2.0)),
                                      ((-1.0, -1.0), (2.0, 2.0))], ids=["lower", "upper", "both"])
def test_an_input_bound_on_any_side_gives_one_row_per_input_before_the_other_rows(lbx, ubx):
    """A finite input bound on either side adds the identity rows with the input bounds, ahead of the problem's
    own rows."""
    qp = condensed_qp(_problem(lbx=lbx, ubx=ubx))
    np.testing.assert_array_equal(qp["A"], np.vstack([np.eye(2), GX]))
    np.testing.assert_array_equal(qp["offset"], np.vstack([np.zeros((2, 3)), GP]))
    np.testing.assert_array_equal(qp["low"], [*lbx, -1.0, -2.0])
    np.testing.assert_array_equal(qp["high"], [*ubx, 1.0, 2.0])


def test_without_rows_the_constraints_are_empty():
    """A problem without rows or input bounds has empty constraint arrays of the right widths."""
    qp = condensed_qp(_problem(g=lambda x, p: casadi.SX(0, 1), lbg=(), ubg=()))
    assert qp["A"].shape == (0, 2) and qp["offset"].shape == (0, 3)
    assert qp["low"].shape == (0,) and qp["high"].shape == (0,)
    np.testing.assert_array_equal(qp["H"], H)


def test_the_hessian_is_made_symmetric():
    """A cost written with an unsymmetric quadratic form x' M x has the Hessian M + M'; read as it is."""
    M = np.array([[1.0, 2.0], [0.0, 3.0]])
    qp = condensed_qp(_problem(f=lambda x, p: casadi.mtimes([x.T, casadi.DM(M), x])))
    np.testing.assert_array_equal(qp["H"], M + M.T)
    np.testing.assert_array_equal(qp["H"], qp["H"].T)


@pytest.mark.parametrize("f, g", [
    (lambda x, p: x[0] ** 4 + x[1] ** 2, None),  # nonlinear in the inputs only
    (lambda x, p: x[0] ** 2 + x[1] ** 2 + x[0] * p[1] ** 2, None),  # nonlinear in the measurements only
    (lambda x, p: x[0] ** 2 + x[1] ** 2 + x[0] * x[1] * p[0], None),  # a product of the two
    (None, lambda x, p: casadi.vertcat(x[0] * x[1], x[1])),  # a row nonlinear in the inputs only
    (None, lambda x, p: casadi.vertcat(x[0], x[1] + p[2] ** 2)),  # a row nonlinear in the measurements only
])
def test_a_problem_nonlinear_in_its_inputs_or_its_measurements_is_refused(f, g):
    """Nonlinear in the inputs only, the measurements only or in their product, in the cost or a row: each is
    refused, so the check must look at both."""
    assert _refused(_problem(f=f, g=g)) == (
        f"invalid solver='dense': expected {LINEAR}: this model makes the problem nonlinear")


@pytest.mark.parametrize("f, g", [
    (lambda x, p: (x[0] - 1.0) ** 2 + x[1] ** 2, None),  # a constant gradient term
    (None, lambda x, p: casadi.vertcat(x[0], x[1] + 1.0)),  # a constant row term
])
def test_an_affine_problem_is_refused(f, g):
    """A constant term in the gradient or a row (an affine model) is refused: the parametric QP has no constant
    terms."""
    assert _refused(_problem(f=f, g=g)) == f"invalid solver='dense': expected {LINEAR}: this one has a constant term"


@pytest.mark.parametrize("f", [lambda x, p: x[0] ** 2, lambda x, p: x[0] ** 2 - x[1] ** 2],
                         ids=["singular", "indefinite"])
def test_a_problem_that_is_not_strictly_convex_is_refused(f):
    """A singular or indefinite Hessian is refused with the whole message (the dense solver needs a unique
    minimiser)."""
    assert _refused(_problem(f=f)) == ("invalid solver='dense': expected a strictly convex problem (w > 0, or every "
                                       "input reaching a weighted output)")


def test_multiple_shooting_is_refused():
    """Lifted variables (multiple shooting) cannot be condensed: refused with the whole message."""
    assert _refused(_problem(n_z=1)) == (
        "invalid shooting='multiple': expected 'single' for solver='dense' (a condensed QP)")


class _RecordingQP:
    """Stands in for ParametricQP: records the rows asked for, returns chosen solutions and statuses."""

    def __init__(self, X, status, iterations):
        self.X, self.status, self.iterations, self.asked = X, status, iterations, []

    def solve(self, theta, rows=None):
        self.asked.append(None if rows is None else np.array(rows))
        return self.X.copy(), self.status.copy(), self.iterations.copy(), np.zeros(len(self.X))


def _solver(batch=4):
    pb = _problem(lbx=(-1.0, -1.0), ubx=(1.0, 1.0))
    sv = DenseBatchSolver(condensed_qp(pb), pb, batch)
    assert (sv.method, sv.B, sv.pb) == ("dense", batch, pb)
    return sv


def test_solve_asks_the_qp_for_the_rows_given_and_copies_only_those():
    """The QP is asked for exactly ``rows`` (its working sets of the other rows stay theirs); the solution,
    status and iterations of the other rows keep their values; every row by default."""
    sv = _solver()
    X = np.arange(8.0).reshape(4, 2)
    status = np.full(4, SolverStatus.OPTIMAL, dtype=np.int8)
    sv.qp = _RecordingQP(X, status, np.array([3, 4, 5, 6], dtype=np.int32))
    sv.solve(np.array([2, 0]))
    np.testing.assert_array_equal(sv.qp.asked[-1], [2, 0])
    np.testing.assert_array_equal(sv.X, [[0.0, 1.0], [0.0, 0.0], [4.0, 5.0], [0.0, 0.0]])
    np.testing.assert_array_equal(sv.iterations, [3, -1, 5, -1])
    np.testing.assert_array_equal(sv.status, [SolverStatus.OPTIMAL, SolverStatus.NOT_SOLVED] * 2)
    np.testing.assert_array_equal(sv.ok, [True, False, True, False])
    sv.solve_single(3)
    np.testing.assert_array_equal(sv.qp.asked[-1], [3])
    np.testing.assert_array_equal(sv.ok, [True, False, True, True])
    sv.solve()
    np.testing.assert_array_equal(sv.qp.asked[-1], np.arange(4))
    np.testing.assert_array_equal(sv.X, X)


def test_a_row_is_ok_only_when_optimal_and_finite():
    """An optimal status with a NaN or infinite solution is not a good row, nor a finite solution
    with another status."""
    sv = _solver()
    X = np.array([[0.1, 0.2], [np.nan, 0.0], [0.0, np.inf], [0.3, 0.4]])
    status = np.array([SolverStatus.OPTIMAL] * 3 + [SolverStatus.INFEASIBLE], dtype=np.int8)
    sv.qp = _RecordingQP(X, status, np.zeros(4, dtype=np.int32))
    sv.solve()
    np.testing.assert_array_equal(sv.ok, [True, False, False, False])
    np.testing.assert_array_equal(sv.status, status)


def test_the_real_qp_solves_a_hand_checked_instance():
    """Unbounded optimum of 0.5 x'Hx + x'F p is x = -H^-1 F p; with p = 0 it is 0.
    Here no bound and no row is active."""
    sv = _solver(batch=2)
    theta = np.array([[0.05, 0.02, 0.1], [0.0, 0.0, 0.0]])
    sv.P[:] = theta
    sv.solve()
    want = -np.linalg.solve(H, F @ theta[0])
    assert np.all(np.abs(want) < 1.0) and np.all(np.abs(GX @ want + GP @ theta[0]) < 1.0)
    np.testing.assert_allclose(sv.X[0], want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sv.X[1], [0.0, 0.0])
    assert sv.ok.all()
