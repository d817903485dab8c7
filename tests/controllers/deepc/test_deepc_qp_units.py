"""The DeePC QP's polish at its tolerances, on problems of one or two variables written by hand.

:class:`~toolbox.controllers.deepc.qp.DenseQP` guesses the active set from the point it is given
(slack below ``act_tol`` relative to the bound), solves that guess's KKT system, and keeps the
result only if the solve was accurate (residual below ``1e-9`` relative to the right-hand side),
the point is feasible and its multipliers are non-negative (both to ``check_tol`` relative to the
largest bound). Each test puts a point, a bound or a multiplier just inside or just outside one of
these tolerances, at a bound below 1 and at one far above it, so the scale each tolerance is
relative to decides the outcome. Also: the statuses the cvxpy problem reads a plan from, the
problem's matrices without bounds or without regularizer rows, and the working-set shift of a
plan of two inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import toolbox.controllers.deepc.qp as qp_module
from toolbox.controllers.deepc.data import HankelData, RecordedData, reduce_formulation
from toolbox.controllers.deepc.qp import BatchedDeePC, DenseDeePC, DenseQP, dense_form

INF = math.inf


def _reduced(channels=1, regularizer="norm", T_ini=2, N=3):
    """A small reduced problem from exact data of ``y(k+1) = 0.5 y(k) + u(k)`` on every channel
    (decoupled; with two channels a little noise, so that no row of the data is exact)."""
    rng = np.random.default_rng(1)
    u = rng.uniform(-1.0, 1.0, (40, channels))
    y = np.zeros((41, channels))
    for k in range(40):
        y[k + 1] = 0.5 * y[k] + u[k]
    y = y[1:] + (0.05 * rng.standard_normal(y[1:].shape) if channels > 1 else 0.0)
    data = RecordedData(u=u, y=y)
    return reduce_formulation(HankelData.from_data(*data.samples(), T_ini, N), regularizer=regularizer)


def _toy(G, h0, *, c, n=1, act_tol=1e-7, check_tol=1e-9):
    """A :class:`DenseQP` whose problem is replaced by ``min x'x + 2 c'x`` (optimum ``-c`` without
    bounds) s.t. ``G x <= h0`` (no equality rows, nothing depends on theta); and its theta."""
    red = _reduced()
    qp = DenseQP(red, q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, u_min=-INF, u_max=INF, du_max=INF,
                 incremental=False, act_tol=act_tol, check_tol=check_tol)
    nt = red.n_theta
    theta = np.zeros((1, nt))
    theta[0, 0] = 1.0
    qp.P, qp.A, qp.Bq = np.eye(n), np.zeros((0, n)), np.zeros((0, nt))
    qp.C = np.zeros((n, nt))
    qp.C[:, 0] = c
    G = np.asarray(G, dtype=float).reshape(-1, n)
    qp.G, qp.h0, qp.Ht = G, np.asarray(h0, dtype=float), np.zeros((G.shape[0], nt))
    return qp, theta


@pytest.mark.parametrize("bound, slack, accepted", [
    (1000.0, 1e-5, True),  # below act_tol * |h| = 1e-4: guessed active, the vertex is the optimum
    (1000.0, 2e-4, False),  # above it: the unconstrained point breaks the bound
    (0.5, 0.7e-7, True),  # for |h| <= 1 the threshold is act_tol itself
    (0.5, 1.5e-7, False),
])
def test_a_bound_is_guessed_active_within_act_tol_relative_to_the_bound(bound, slack, accepted):
    """``x <= h`` with the optimum outside (``x = 2 h`` unconstrained): a point whose slack is below
    ``act_tol * max(1, |h|)`` makes the polish guess the bound active and return ``x = h``; a larger
    slack leaves it inactive, its KKT point is infeasible and the point given is kept."""
    qp, theta = _toy([1.0], [bound], c=-2.0 * bound)
    start = np.array([[bound - slack]])
    X, ok = qp.polish(start, theta)
    assert ok[0] is np.True_ if accepted else not ok[0]
    np.testing.assert_array_equal(X, [[bound]] if accepted else start)


@pytest.mark.parametrize("bound, excess, accepted", [
    (1000.0, 1e-7, True),  # within check_tol * max |h| = 1e-6
    (1000.0, 2e-6, False),
    (1.0, 0.5e-9, True),  # for max |h| <= 1 the tolerance is check_tol itself
    (1.0, 1.5e-9, False),
])
def test_the_polished_point_is_feasible_to_check_tol_relative_to_the_largest_bound(bound, excess, accepted):
    """Two bounds on ``x`` with the same coefficients, ``x <= h`` and ``x <= h - e``: both are
    guessed active, only the first is kept (the second depends on it), so the KKT point ``x = h``
    breaks the second by ``e``; it is accepted if ``e <= check_tol * max(1, max |h|)``."""
    qp, theta = _toy([[1.0], [1.0]], [bound, bound - excess], c=-2.0 * bound)
    start = np.array([[bound - 1e-8]])
    X, ok = qp.polish(start, theta)
    assert bool(ok[0]) is accepted
    np.testing.assert_array_equal(X, [[bound]] if accepted else start)


@pytest.mark.parametrize("bound, inside, accepted", [
    (1000.0, 1e-8, True),  # multiplier -2e-8, within -check_tol * max |h| = -1e-6
    (1000.0, 1e-6, False),  # multiplier -2e-6
    (0.5, 0.25e-9, True),  # multiplier -0.5e-9; for max |h| <= 1 the tolerance is check_tol itself
    (0.5, 0.75e-9, False),  # multiplier -1.5e-9
])
def test_a_multiplier_is_non_negative_to_check_tol_relative_to_the_largest_bound(bound, inside, accepted):
    """``x <= h`` with the optimum just inside, at ``h - d``: started there the bound is guessed
    active and its multiplier is ``-2 d``; the vertex is accepted if ``2 d <= check_tol * max(1, |h|)``
    (a multiplier negative by rounding), else the point given is kept."""
    qp, theta = _toy([1.0], [bound], c=-(bound - inside))
    start = np.array([[bound - inside]])
    X, ok = qp.polish(start, theta)
    assert bool(ok[0]) is accepted
    np.testing.assert_array_equal(X, [[bound]] if accepted else start)


@pytest.mark.parametrize("optimum, residual, accepted", [
    (500.0, 1e-7, True),  # right-hand side 1000: the threshold is 1e-9 * 1000 = 1e-6
    (500.0, 2e-6, False),
    (0.25, 0.5e-9, True),  # right-hand side 0.5: the threshold is 1e-9 itself
    (0.25, 1.5e-9, False),
])
def test_the_kkt_solve_is_accepted_when_its_residual_is_below_1e_9_relative_to_the_rhs(monkeypatch, optimum,
                                                                                         residual, accepted):
    """Without bounds the KKT system is ``2 x = -2 c``; a linear solve off by ``residual`` in
    ``2 x`` (a stand-in for an inaccurate one) is accepted if the residual is at most
    ``1e-9 * max(1, max |rhs|)``."""
    qp, theta = _toy(np.zeros((0, 1)), np.zeros(0), c=-optimum)
    real = np.linalg.solve

    def inaccurate(K, rhs):
        sol = real(K, rhs)
        sol[0] += residual / K[0, 0]
        return sol

    monkeypatch.setattr(np.linalg, "solve", inaccurate)
    start = np.array([[0.0]])
    X, ok = qp.polish(start, theta)
    assert bool(ok[0]) is accepted
    np.testing.assert_array_equal(X, [[optimum + residual / 2.0]] if accepted else start)


def test_an_active_row_is_dependent_below_1e_9_relative_to_its_norm():
    """Gram-Schmidt keeps a row whose part off the kept rows has a norm above ``1e-9 |g|``: of
    ``(1000, 0)`` and ``(1000, 1e-7)`` the second is dependent (1e-7 < 1e-6), of ``(1000, 0)`` and
    ``(1000, 1e-5)`` it is not; a zero row is never kept, a row of norm 1e-100 is (the test is
    relative)."""
    qp, _ = _toy([[1000.0, 0.0], [1000.0, 1e-7]], [1.0, 1.0], c=0.0, n=2)
    np.testing.assert_array_equal(qp._independent(np.array([0, 1])), [0])
    qp.G = np.array([[1000.0, 0.0], [1000.0, 1e-5]])
    np.testing.assert_array_equal(qp._independent(np.array([0, 1])), [0, 1])
    qp.G = np.array([[0.0, 0.0], [0.0, 1e-100]])
    np.testing.assert_array_equal(qp._independent(np.array([0, 1])), [1])


def test_without_bounds_the_polish_problem_has_no_inequality_rows():
    """With every bound infinite ``G``, ``h0`` and ``Ht`` have no rows (``(0, n_x)``, ``(0,)``,
    ``(0, n_theta)``), and the polish is the equality-constrained KKT point."""
    red = _reduced()
    qp = DenseQP(red, q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, u_min=-INF, u_max=INF, du_max=INF,
                 incremental=False)
    assert qp.G.shape == (0, red.n_x) and qp.h0.shape == (0,) and qp.Ht.shape == (0, red.n_theta)


def test_a_plan_is_read_from_an_inaccurate_solve(monkeypatch):
    """cvxpy's ``optimal_inaccurate`` is a solution: the plan is read from the variable (and
    polished), as for ``optimal``."""
    red = _reduced()
    kw = dict(q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, slack_norm="l2", u_min=-0.3, u_max=0.5, du_max=0.2,
              solver="CLARABEL")
    theta = np.zeros((1, red.n_theta))
    theta[0, red.slices()["ref"]] = 2.0
    exact = BatchedDeePC(red, 1, **kw).solve(theta)
    real = qp_module.solve_problem

    def inaccurate(*args):
        return ("optimal_inaccurate",) + tuple(real(*args)[1:])

    monkeypatch.setattr(qp_module, "solve_problem", inaccurate)
    sol = BatchedDeePC(red, 1, **kw).solve(theta)
    assert sol.status == "optimal_inaccurate" and sol.solved
    np.testing.assert_array_equal(sol.u, exact.u)
    polished = BatchedDeePC(red, 1, polish=True, **kw).solve(theta)
    assert polished.polished.tolist() == [True] and np.all(np.isfinite(polished.u))


def test_a_regularizer_weight_without_regularizer_rows_leaves_the_dense_form_as_it_is():
    """The projection regularizer has no rows on exact data: with a weight on it the dense form
    (and the polish's problem) is the one without it."""
    red = _reduced(regularizer="projection")
    assert red.R_x is None
    kw = dict(q=1.0, w=0.1, lambda_y=0.0, incremental=False)
    P, C, _, _ = dense_form(red, lambda_g=5.0, **kw)
    P0, C0, _, _ = dense_form(red, lambda_g=0.0, **kw)
    assert np.array_equal(P, P0) and np.array_equal(C, C0)
    bounds = dict(u_min=-0.3, u_max=0.5, du_max=0.2)
    assert np.array_equal(DenseQP(red, lambda_g=5.0, **kw, **bounds).P, P0)


def test_the_working_set_of_a_plan_of_two_inputs_moves_by_two_rows_a_stage():
    """The dense problem's rows are time-major over ``nu = 2`` inputs: moved one stage on, row ``i``
    of a block becomes row ``i + 2`` (the same input at the next stage) and the last stage keeps
    its own, for the ``u`` rows and the ``Δu`` rows alike."""
    red = _reduced(channels=2)
    assert red.nu == 2 and red.N == 3
    problem = DenseDeePC(red, 1, q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, u_min=-0.3, u_max=0.5, du_max=0.2,
                         incremental=False)
    block = [2, 3, 4, 5, 4, 5]
    np.testing.assert_array_equal(problem.qp._shift, block + [6 + i for i in block])
