"""The dense parametric QP (toolbox/controllers/parametric_qp.py) on QPs solved by hand.

A box QP ``min z'z/2 + theta'z`` s.t. ``-1 <= z <= 1`` has the solution ``clip(-theta, -1, 1)``
and the working set ``sign`` of the clipped entries, so every step's solution and which way
it was found (the working-set check: 0 iterations; DAQP: at least one) can be said in advance.
A coupled QP (a full Hessian, offsets, a map ``x = Xp theta + Z z``) checks the solution map of
a working set against its KKT system.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest

from toolbox.controllers.parametric_qp import DAQP_DEFAULTS, ParametricQP, positive_definite
from toolbox.controllers.solvers import SolverStatus

INF = math.inf


def box(batch=1, n=3, stages=None, channels=1, **kw):
    """The box QP of ``n`` variables, one block of ``stages = n`` rows (``x = z``)."""
    eye = np.eye(n)
    return ParametricQP(eye, eye, eye, np.zeros((n, n)), -np.ones(n), np.ones(n), np.zeros((n, n)), eye,
                        batch=batch, stages=stages or n, channels=channels, **kw)


def step(qp, *thetas):
    """One solve of the batch ``thetas``: ``(X, status, iterations)``."""
    X, status, iterations, times = qp.solve(np.array(thetas, dtype=float))
    assert np.all(np.isfinite(times)) and np.all(times >= 0)
    return X, status, iterations


def test_positive_definite_is_relative_to_the_largest_eigenvalue():
    """Smallest eigenvalue above ``rtol`` times the largest: ``diag(1, 1e-11)`` is not at the default
    1e-10 and is at 1e-12; an empty matrix is; a negative eigenvalue is not."""
    assert positive_definite(np.diag([1.0, 1e-9]))
    assert not positive_definite(np.diag([1.0, 1e-11]))
    assert positive_definite(np.diag([1.0, 1e-11]), rtol=1e-12)
    assert not positive_definite(np.diag([2.0, 1.0]), rtol=0.5) and positive_definite(np.diag([2.0, 1.1]), rtol=0.5)
    assert positive_definite(np.zeros((0, 0)))
    assert not positive_definite(np.diag([1.0, -1.0]))


def test_the_box_qp_steps_through_check_and_daqp_as_the_working_set_changes():
    """The solution is ``clip(-theta)`` at every step. The first step calls DAQP; a steady working set
    is then confirmed by the check (0 iterations); when it breaks DAQP solves (and the next step
    too, the set not yet held twice); a plan moving one stage per step is predicted by the set
    moved one stage on and confirmed by the check; when that prediction fails, DAQP again."""
    qp = box()
    sequence = [  # (theta, by the check?)
        ([0.5, 0.5, 0.5], False),  # first call: DAQP
        ([0.2, 0.3, 0.4], True),  # held: no bound active, confirmed
        ([-2.0, 0.3, 0.4], False),  # held set fails: z_0 at its upper bound
        ([-3.0, 0.3, 0.4], False),  # changed last step: DAQP (same set: held from now)
        ([-4.0, 0.1, 0.4], True),
        ([0.3, 0.3, -2.0], False),  # DAQP: (0, 0, +1)
        ([0.3, -2.0, -2.0], False),  # DAQP: (0, +1, +1), the last set moved one stage on
        ([-2.0, -2.0, -2.0], True),  # predicted: (0, +1, +1) moved on is (+1, +1, +1)
        ([-3.0, -2.0, -5.0], True),  # again (the moved set of (+1, +1, +1) is itself)
        ([0.3, 0.3, 0.3], False),  # the prediction fails
        ([2.0, 0.3, 0.3], False),  # lower bound: (-1, 0, 0)
        ([2.0, 0.5, 0.3], False),  # changed last step: DAQP once more
        ([2.0, 0.4, 0.3], True),
    ]
    for theta, checked in sequence:
        X, status, iterations = step(qp, theta)
        np.testing.assert_array_equal(X[0], np.clip(-np.array(theta), -1.0, 1.0))
        assert status[0] == SolverStatus.OPTIMAL
        assert bool(iterations[0] == 0) is checked, theta
        np.testing.assert_array_equal(qp.active[0], np.sign(np.clip(-np.array(theta), -1, 1)).astype(int)
                                      * (np.abs(theta) >= 1.0))


def test_the_check_s_tolerances_on_a_bound_and_on_a_multiplier():
    """A held set is accepted while it breaks a bound by up to ``check_tol (1 + |bound|)`` (2e-10
    here): 1.5e-10 over is the set's own point, 2.5e-10 over goes to DAQP (the bound itself);
    below the lower bound alike. A multiplier of the wrong sign is accepted up to
    ``check_tol (1 + max |multiplier|)``: at ``theta_0 = -1 + 0.5e-10`` the held set (z_0 at its
    bound) gives z_0 = 1, at ``-1 + 1.5e-10`` DAQP frees z_0."""
    for sign in (1.0, -1.0):
        for over, kept in ((1.5e-10, True), (2.5e-10, False)):
            qp = box(n=1)
            step(qp, [0.0])
            step(qp, [0.1])
            X, _, iterations = step(qp, [-sign * (1.0 + over)])
            assert bool(iterations[0] == 0) is kept
            assert X[0, 0] == (sign * (1.0 + over) if kept else sign)
    for delta, kept in ((0.5e-10, True), (1.5e-10, False)):
        qp = box(n=1)
        step(qp, [-2.0])
        step(qp, [-3.0])  # z_0 at its upper bound, held
        X, _, iterations = step(qp, [-1.0 + delta])
        assert bool(iterations[0] == 0) is kept
        assert X[0, 0] == (1.0 if kept else 1.0 - delta)


def test_the_largest_multiplier_scales_the_sign_tolerance():
    """With a second active bound whose multiplier is 99, the tolerance on the first multiplier's
    sign is ``1e-10 (1 + 99)``: a wrong sign of 5e-9 is accepted."""
    qp = box(n=2)
    step(qp, [-2.0, -100.0])
    step(qp, [-3.0, -100.0])  # both at their upper bounds, held; z_1's multiplier 99
    X, _, iterations = step(qp, [-1.0 + 5e-9, -100.0])
    assert iterations[0] == 0 and X[0, 0] == 1.0
    X, _, iterations = step(qp, [-1.0 + 5e-8, -100.0])
    assert iterations[0] > 0 and X[0, 0] == 1.0 - 5e-8


def test_the_moved_working_set_of_stages_and_channels():
    """A block of ``stages * channels`` rows moved one stage on: row ``i`` takes row ``i + channels``,
    the last stage keeps its own; two blocks are moved alike; without rows nothing moves."""
    qp = ParametricQP(np.eye(2), np.eye(2), np.vstack([np.eye(2)] * 6), np.zeros((12, 2)), -np.ones(12),
                      np.ones(12), np.eye(2), np.eye(2), batch=1, stages=3, channels=2)
    np.testing.assert_array_equal(qp._shift, [2, 3, 4, 5, 4, 5, 8, 9, 10, 11, 10, 11])
    one = box(n=3)
    np.testing.assert_array_equal(one._shift, [1, 2, 2])
    empty = ParametricQP(np.eye(2), np.eye(2), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0),
                         np.zeros((2, 2)), np.eye(2), batch=2, stages=3)
    assert empty._shift.shape == (0,) and np.all(empty.held) and not np.any(box(batch=2).held)
    X, status, iterations = step(empty, [1.0, 2.0], [3.0, 4.0])
    np.testing.assert_array_equal(X, [[-1.0, -2.0], [-3.0, -4.0]])  # x = z = -theta, no DAQP call
    assert np.all(iterations == 0) and np.all(status == SolverStatus.OPTIMAL)


def _coupled(**kw):
    """A QP with a full Hessian, offsets and a map to ``x``: two variables, three parameters."""
    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    F = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, -1.0]])
    A = np.array([[1.0, 1.0], [1.0, -1.0]])
    offset = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 0.0]])
    Xp, Z = np.array([[1.0, 0.0, 0.0]]), np.array([[2.0, -1.0]])
    return ParametricQP(H, F, A, offset, np.array([-1.0, -0.5]), np.array([0.5, 0.5]), Xp, Z, batch=1, stages=1, **kw)


@pytest.mark.parametrize("signs", [(0, 0), (1, 0), (0, -1), (1, -1), (-1, 1)])
def test_a_working_set_s_solution_map_is_its_kkt_system(signs):
    """``L theta + c = [x; multipliers; A z + O theta]`` where ``H z + F theta + A_w' mu = 0`` and the
    active rows sit at their bounds (upper for +1, lower for -1), for every working set of a
    coupled QP; the inverse Hessian is symmetric."""
    qp = _coupled()
    signs = np.array(signs, dtype=np.int8)
    LT, c, side = qp.law(signs)
    idx = np.flatnonzero(signs)
    np.testing.assert_array_equal(side, signs[idx].astype(float))
    theta = np.array([0.3, -0.7, 0.2])
    Aw = qp.A[idx]
    bound = np.where(signs[idx] > 0, qp.high[idx], qp.low[idx])
    k = idx.size
    K = np.block([[qp.H, Aw.T], [Aw, np.zeros((k, k))]])
    sol = np.linalg.solve(K, np.concatenate([-qp.F @ theta, bound - qp.O[idx] @ theta]))
    z, mu = sol[:2], sol[2:]
    want = np.concatenate([qp.Xp @ theta + qp.Z @ z, mu, qp.A @ z + qp.O @ theta])
    np.testing.assert_allclose(theta @ LT + c, want, rtol=0, atol=1e-14)
    assert np.array_equal(qp.Hinv, qp.Hinv.T)


def test_dependent_active_rows_have_no_solution_map_and_go_to_daqp():
    """Two active rows with the same coefficients have no solution map (left to DAQP), and a
    realization whose held set is such a set is solved by DAQP."""
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    qp = ParametricQP(np.eye(2), np.eye(2), A, np.zeros((2, 2)), -np.ones(2), np.ones(2), np.zeros((2, 2)),
                      np.eye(2), batch=1, stages=2)
    assert qp.law(np.array([1, 1], dtype=np.int8)) is None
    assert qp.law(np.array([1, 0], dtype=np.int8)) is not None
    qp.active[0], qp.held[0] = (1, 1), True
    X, status, iterations = step(qp, [-2.0, 0.5])
    np.testing.assert_allclose(X[0], [1.0, -0.5], rtol=0, atol=1e-12)
    assert iterations[0] > 0


def test_the_cache_drops_the_oldest_working_set():
    """With room for two solution maps, a third drops the first one asked for."""
    qp = box(n=2, cache_size=2)
    sets = [np.array(s, dtype=np.int8) for s in ((0, 0), (1, 0), (0, 1))]
    for s in sets:
        qp.law(s)
    assert list(qp.laws) == [sets[1].tobytes(), sets[2].tobytes()]
    qp.law(sets[1])
    assert len(qp.laws) == 2


def test_a_realization_is_solved_the_same_in_a_batch_and_alone():
    """Three realizations through one problem over steps that mix the check and DAQP give, row
    by row, the solutions, statuses and iterations of each one alone."""
    rng = np.random.default_rng(0)
    thetas = rng.uniform(-2.0, 2.0, (6, 3, 2))
    thetas[1:4] = thetas[1]  # steady steps: the check confirms the third
    batch = _coupled_batch(3)
    alone = [_coupled_batch(1) for _ in range(3)]
    seen = []
    for theta in thetas:
        X, status, iterations, _ = batch.solve(theta)
        seen.append(iterations.copy())
        for b in range(3):
            Xb, sb, ib, _ = alone[b].solve(theta[b : b + 1])
            assert np.array_equal(X[b], Xb[0]) and status[b] == sb[0] and iterations[b] == ib[0]
    seen = np.array(seen)
    assert (seen == 0).any() and (seen > 0).any()  # both the check and DAQP ran


def _coupled_batch(batch):
    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    A = np.array([[1.0, 1.0], [1.0, -1.0]])
    return ParametricQP(H, np.eye(2), A, np.zeros((2, 2)), np.array([-1.0, -0.5]), np.array([0.5, 0.5]),
                        np.zeros((2, 2)), np.eye(2), batch=batch, stages=1)


def test_the_rows_asked_for_are_solved_and_the_others_left_unsolved():
    """Outside ``rows``: NaN, NOT_SOLVED, -1 iterations, NaN time."""
    qp = box(batch=3, n=1)
    X, status, iterations, times = qp.solve(np.array([[0.5], [np.nan], [-2.0]]), rows=[0, 2])
    np.testing.assert_array_equal(X[[0, 2], 0], [-0.5, 1.0])
    assert np.isnan(X[1, 0]) and status[1] == SolverStatus.NOT_SOLVED and iterations[1] == -1 and np.isnan(times[1])
    assert status.dtype == np.int8 and iterations.dtype == np.int32


def test_an_infeasible_qp_and_an_iteration_limit_are_recorded():
    """DAQP's failure flags become the solver status, with NaN solutions; the settings are DAQP's
    defaults with the overrides on top, and ``configure`` reaches a workspace already set up."""
    A = np.array([[1.0], [1.0]])  # z <= -1 and z >= 1
    qp = ParametricQP(np.eye(1), np.eye(1), A, np.zeros((2, 1)), np.array([-INF, 1.0]), np.array([-1.0, INF]),
                      np.zeros((1, 1)), np.eye(1), batch=1, stages=1)
    X, status, iterations = step(qp, [0.0])
    assert status[0] == SolverStatus.INFEASIBLE and np.isnan(X[0, 0]) and not qp.held[0]
    assert qp.settings == DAQP_DEFAULTS
    limited = box(n=3, settings={"iter_limit": 1})
    assert limited.settings == DAQP_DEFAULTS | {"iter_limit": 1}
    X, status, iterations = step(limited, [-5.0, 5.0, -5.0])  # three active bounds from a cold start
    assert status[0] == SolverStatus.ITERATION_LIMIT and np.all(np.isnan(X[0]))
    limited.configure(iter_limit=1000)
    assert limited.models[0].settings["iter_limit"] == 1000
    X, status, iterations = step(limited, [-5.0, 5.0, -5.0])
    assert status[0] == SolverStatus.OPTIMAL
    np.testing.assert_array_equal(X[0], [1.0, -1.0, 1.0])


def test_nearly_dependent_rows_are_left_to_daqp_above_a_condition_number_of_1e10():
    """Rows ``(1, 0)`` and ``(1, e)``: their normalized Gram matrix has condition number about
    ``4 / e^2``; at 2e10 the pair has no solution map, at 5e9 it has one."""
    for cond, has_map in ((2e10, False), (5e9, True)):
        e = 2.0 / math.sqrt(cond)
        A = np.array([[1.0, 0.0], [1.0, e]])
        qp = ParametricQP(np.eye(2), np.eye(2), A, np.zeros((2, 2)), -np.ones(2), np.ones(2), np.zeros((2, 2)),
                          np.eye(2), batch=1, stages=2)
        assert (qp.law(np.array([1, 1], dtype=np.int8)) is not None) is has_map


def test_daqp_solves_the_coupled_qp_with_its_offsets():
    """The coupled QP through ``solve`` (DAQP at the first steps, then the check): the solution is
    cvxpy's (Clarabel at 1e-14) for several ``theta``, ``x = Xp theta + Z z``, and each step's
    times are shares of the call's wall time."""
    import time

    qp = _coupled()
    rng = np.random.default_rng(1)
    for theta in [*rng.uniform(-3.0, 3.0, (4, 3)), *([np.array([0.1, -2.0, 0.4])] * 3)]:
        begin = time.perf_counter()
        X, status, iterations, times = qp.solve(theta[None, :])
        wall = time.perf_counter() - begin
        assert status[0] == SolverStatus.OPTIMAL and 0 <= times[0] <= wall
        z = cp.Variable(2)
        lo, hi = qp.low - qp.O @ theta, qp.high - qp.O @ theta
        cost = 0.5 * cp.quad_form(z, qp.H) + (qp.F @ theta) @ z
        prob = cp.Problem(cp.Minimize(cost), [qp.A @ z <= hi, qp.A @ z >= lo])
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-14)
        np.testing.assert_allclose(X[0], qp.Xp @ theta + qp.Z @ z.value, rtol=0, atol=1e-7)
    assert iterations[0] == 0  # the repeated theta: confirmed by the check
    for key, value in DAQP_DEFAULTS.items():
        assert qp.models[0].settings[key] == value


def test_the_dependence_guard_is_blind_to_the_rows_scale():
    """Independent rows of very different norms, ``(1, 0)`` and ``(0, 1e6)``, have a solution map:
    the guard measures the Gram matrix normalized by its diagonal (condition number 1 here), not
    the raw one (condition number 1e12)."""
    A = np.array([[1.0, 0.0], [0.0, 1e6]])
    qp = ParametricQP(np.eye(2), np.eye(2), A, np.zeros((2, 2)), -np.ones(2), np.ones(2), np.zeros((2, 2)),
                      np.eye(2), batch=1, stages=2)
    law = qp.law(np.array([1, 1], dtype=np.int8))
    assert law is not None
    LT, c, side = law
    # both rows at their upper bound 1: z = (1, 1e-6) whatever theta
    np.testing.assert_allclose(np.array([0.3, -0.2]) @ LT[:, :2] + c[:2], [1.0, 1e-6], rtol=1e-12, atol=0)


def test_the_inverse_hessian_is_symmetrized():
    """``Hinv`` is the mean of ``inv(H)`` and its transpose, bit for bit: for this ``H`` numpy's
    inverse is not exactly symmetric (entries (0, 1) and (1, 0) differ by 1.4e-17), ``Hinv`` is."""
    H = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.25], [0.5, 0.25, 2.0]])
    inv = np.linalg.inv(H)
    assert not np.array_equal(inv, inv.T)
    eye = np.eye(3)
    qp = ParametricQP(H, eye, eye, np.zeros((3, 3)), -np.ones(3), np.ones(3), np.zeros((3, 3)), eye,
                      batch=1, stages=3)
    np.testing.assert_array_equal(qp.Hinv, 0.5 * (inv + inv.T))
    assert np.array_equal(qp.Hinv, qp.Hinv.T)


def test_integer_problem_data_is_stored_and_solved_as_floats():
    """Matrices, bounds and maps given as integers are kept as float arrays (DAQP's workspace and
    the solution maps are in floating point): the box QP given in integers solves as in floats."""
    eye = np.eye(2, dtype=int)
    qp = ParametricQP(eye, eye, eye, np.zeros((2, 2), dtype=int), [-1, -1], [1, 1], np.zeros((2, 2), dtype=int),
                      eye, batch=1, stages=2)
    for name in ("H", "F", "A", "O", "low", "high", "Xp", "Z"):
        assert getattr(qp, name).dtype == np.float64, name
    assert qp.H.flags.c_contiguous and qp.A.flags.c_contiguous
    X, status, _ = step(qp, [0.5, -3.0])
    np.testing.assert_array_equal(X[0], [-0.5, 1.0])
    assert status[0] == SolverStatus.OPTIMAL


def test_an_empty_selection_of_rows_solves_nothing():
    """``rows=[]`` (every realization skipped) leaves every realization unsolved and changes no
    working set."""
    qp = box(batch=2, n=1)
    step(qp, [0.5], [-2.0])
    before = qp.active.copy(), qp.held.copy()
    X, status, iterations, times = qp.solve(np.array([[0.1], [0.2]]), rows=[])
    assert np.all(np.isnan(X)) and np.all(status == SolverStatus.NOT_SOLVED) and np.all(iterations == -1)
    assert np.all(np.isnan(times))
    np.testing.assert_array_equal(qp.active, before[0])
    np.testing.assert_array_equal(qp.held, before[1])


def test_a_failed_prediction_keeps_the_old_working_set_for_daqp_s_comparison():
    """When the moved set fails its check, the realization's working set stays the old one; DAQP
    then finds that same set again, so it counts as held and the next step is confirmed by the
    check (0 iterations)."""
    qp = box()
    for theta in ([0.5, 0.5, 0.5], [0.3, 0.3, -2.0], [0.3, -2.0, -2.0]):  # (0, 0, +1), then (0, +1, +1): a move
        step(qp, theta)
    assert qp.moves[0] and not qp.held[0]
    X, _, iterations = step(qp, [0.3, -2.0, -2.0])  # (+1, +1, +1) predicted and refused; DAQP: (0, +1, +1)
    assert iterations[0] > 0
    np.testing.assert_array_equal(qp.active[0], [0, 1, 1])
    assert qp.held[0] and not qp.moves[0]
    X, _, iterations = step(qp, [0.3, -2.0, -2.0])
    assert iterations[0] == 0
    np.testing.assert_array_equal(X[0], [-0.3, 1.0, 1.0])


def test_after_a_failed_daqp_solve_the_next_step_goes_to_daqp_directly():
    """A held set that fails its check, then a DAQP failure (an iteration limit of 1 with three
    bounds to activate): the realization has neither a held nor a moved set to try, so the next
    step calls DAQP even though its old set (none active) is optimal again."""
    qp = box(n=3)
    step(qp, [0.5, 0.5, 0.5])  # DAQP: no bound active, held
    assert qp.held[0]
    qp.configure(iter_limit=1)
    _, status, _ = step(qp, [-5.0, 5.0, -5.0])
    assert status[0] == SolverStatus.ITERATION_LIMIT
    assert not qp.held[0] and not qp.moves[0]
    qp.configure(iter_limit=1000)
    X, status, iterations = step(qp, [0.5, 0.5, 0.5])
    assert status[0] == SolverStatus.OPTIMAL and iterations[0] > 0
    np.testing.assert_array_equal(X[0], [-0.5, -0.5, -0.5])


class _Clock:
    """A stand-in for ``time.perf_counter`` that advances by one second at every reading."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        self.now += 1.0
        return self.now


def test_each_realization_s_time_is_its_share_of_the_check_plus_its_own_daqp_call(monkeypatch):
    """With a clock that advances 1 s per reading, the batch's check reads it twice (1 s shared by
    the realizations solved) and each DAQP call twice more (1 s its own): one realization alone
    by DAQP takes 1 + 1 s; of two, one checked and one by DAQP, 0.5 s and 0.5 + 1 s."""
    import toolbox.controllers.parametric_qp as module

    qp = box(batch=2, n=1)
    monkeypatch.setattr(module.time, "perf_counter", _Clock())
    _, _, iterations, times = qp.solve(np.array([[0.5], [0.0]]), rows=[0])
    assert iterations[0] > 0 and times[0] == 2.0 and np.isnan(times[1])
    step_two = qp.solve(np.array([[0.4], [0.0]]))  # row 0 held: the check; row 1 new: DAQP
    np.testing.assert_array_equal(step_two[2], [0, step_two[2][1]])
    assert step_two[2][1] > 0
    np.testing.assert_array_equal(step_two[3], [0.5, 1.5])


class _FlagModel:
    """A stand-in for ``daqp.Model`` whose solve returns a given exit flag."""

    def __init__(self, flag):
        self.flag, self.setups = flag, 0

    def __call__(self):
        return self

    def setup(self, *args):
        self.setups += 1

    def update(self, **kw):
        pass

    def solve(self):
        return np.zeros(1), 0.0, self.flag, {"iterations": 3, "lam": np.zeros(1)}


@pytest.mark.parametrize("flag, status", [(0, SolverStatus.OTHER), (-99, SolverStatus.OTHER),
                                          (-1, SolverStatus.INFEASIBLE), (-4, SolverStatus.ITERATION_LIMIT)])
def test_every_exit_flag_at_or_below_zero_is_a_failure_with_its_status(flag, status):
    """DAQP's ``exitflag <= 0`` is a failure: a flag of 0 or one the table does not know is
    ``OTHER``, the known ones their status; the solution is NaN and the set is not held."""
    qp = box(n=1)
    qp._model = _FlagModel(flag)
    qp.held[0] = True  # no bound active, held: the check fails at theta = -2 and DAQP is called
    X, got, iterations = step(qp, [-2.0])
    assert got[0] == status and iterations[0] == 3 and np.isnan(X[0, 0]) and not qp.held[0]


def test_a_realization_s_daqp_workspace_is_set_up_once_and_reused():
    """The first DAQP call sets up (and factors) the realization's workspace; later calls update
    the same workspace, warm-started: the second cold-looking step takes fewer iterations than a
    fresh workspace needs."""
    qp = box(n=3)
    step(qp, [-5.0, 5.0, -5.0])  # three bounds active
    model = qp.models[0]
    step(qp, [-6.0, 0.5, -5.0])  # the held set fails (z_1 leaves its bound): DAQP, warm-started
    assert qp.models[0] is model
    fresh = box(n=3)
    _, _, cold = step(fresh, [-6.0, 0.5, -5.0])
    again = box(n=3)
    step(again, [-5.0, 5.0, -5.0])
    _, _, warm = step(again, [-6.0, 0.5, -5.0])
    assert warm[0] < cold[0]


def test_an_exact_check_keeps_one_sided_rows_usable():
    """With ``check_tol=0`` a row bounded on one side only (``z <= 1``) keeps its open side open:
    a held working set is still confirmed by the check (0 iterations) and accepts no point
    beyond the bound, however slightly (DAQP then solves, to its own tolerance)."""
    qp = ParametricQP(np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)), [-INF], [1.0], np.zeros((1, 1)),
                      np.eye(1), batch=1, stages=1, check_tol=0.0)
    X, status, iterations = step(qp, [0.5])  # first call: DAQP; no bound active
    assert iterations[0] > 0 and X[0, 0] == -0.5
    X, status, iterations = step(qp, [50.0])  # far down the open side: the held set holds
    assert iterations[0] == 0 and X[0, 0] == -50.0 and status[0] == SolverStatus.OPTIMAL
    X, status, iterations = step(qp, [-1.0 - 2.0**-52])  # a hair above the bound: the check refuses it
    assert iterations[0] > 0 and abs(X[0, 0] - 1.0) <= DAQP_DEFAULTS["primal_tol"]  # DAQP's own tolerance


def test_the_defaults_one_channel_and_a_cache_of_256_working_sets():
    """Without ``channels`` a block's rows are one per stage (row ``i`` moves to ``i + 1``); the
    cache keeps 256 solution maps and drops the first one asked for at the 257th."""
    qp = ParametricQP(np.eye(3), np.eye(3), np.eye(3), np.zeros((3, 3)), -np.ones(3), np.ones(3),
                      np.zeros((3, 3)), np.eye(3), batch=1, stages=3)
    np.testing.assert_array_equal(qp._shift, [1, 2, 2])
    big = box(n=9)
    sets = [np.array([(k // 3**i) % 3 - 1 for i in range(9)], dtype=np.int8) for k in range(257)]
    for s in sets[:256]:
        big.law(s)
    assert len(big.laws) == 256 and sets[0].tobytes() in big.laws
    big.law(sets[256])
    assert len(big.laws) == 256 and sets[0].tobytes() not in big.laws and sets[1].tobytes() in big.laws


def test_solve_and_law_share_the_cache_of_int8_working_sets():
    """The working sets ``solve`` records are ``int8`` signs, the form ``law`` is asked with: after
    a step confirmed by the check, asking ``law`` for that set finds the map already cached."""
    qp = box(n=2)
    step(qp, [-2.0, 0.5])
    step(qp, [-3.0, 0.5])  # DAQP again: (+1, 0) now held
    _, _, iterations = step(qp, [-4.0, 0.5])
    assert iterations[0] == 0 and qp.active.dtype == np.int8
    cached = dict(qp.laws)
    assert qp.law(np.array([1, 0], dtype=np.int8)) is cached[np.array([1, 0], dtype=np.int8).tobytes()]
    assert len(qp.laws) == len(cached)


def test_a_working_set_without_a_map_does_not_stop_the_check_of_the_others():
    """Two realizations held on different sets, the first one's rows dependent (no map): the first
    goes to DAQP, the second is still confirmed by the check with its solution."""
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    qp = ParametricQP(np.eye(2), np.eye(2), A, np.zeros((2, 2)), -np.ones(2), np.ones(2), np.zeros((2, 2)),
                      np.eye(2), batch=2, stages=2)
    qp.active[0], qp.held[:] = (1, 1), True
    X, status, iterations = step(qp, [-2.0, 0.5], [0.5, 0.25])
    assert iterations[0] > 0 and iterations[1] == 0
    np.testing.assert_allclose(X[0], [1.0, -0.5], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(X[1], [-0.5, -0.25])
    assert np.all(status == SolverStatus.OPTIMAL)


def test_the_check_accepts_a_bound_or_a_multiplier_exactly_at_its_tolerance():
    """The tolerances are inclusive: a value exactly at ``high + check_tol (1 + |high|)`` (or at the
    lower one) and a multiplier exactly at ``-check_tol`` (``check_tol = 2**-53``, a multiplier
    of ``-2**-53``: the scale ``1 + 2**-53`` rounds to 1) are confirmed by the check."""
    for side in (1, -1):
        qp = box(n=1)
        step(qp, [0.0])
        step(qp, [0.1])  # held: no bound active
        edge = qp._high_tol[0] if side > 0 else qp._low_tol[0]
        X, _, iterations = step(qp, [-edge])
        assert iterations[0] == 0 and X[0, 0] == edge
    qp = box(n=1, check_tol=2.0**-53)
    step(qp, [-2.0])
    step(qp, [-3.0])  # held: z_0 at its upper bound
    X, _, iterations = step(qp, [-1.0 + 2.0**-53])  # multiplier -(1 + theta) = -2**-53
    assert iterations[0] == 0 and X[0, 0] == 1.0


def test_a_held_set_with_active_bounds_is_refused_when_a_free_variable_breaks_its_bound():
    """With ``z_0`` at its bound (a multiplier of the right sign), a free ``z_1`` that leaves its
    box fails the check: DAQP puts it at its bound."""
    qp = box(n=2)
    step(qp, [-2.0, 0.5])
    step(qp, [-3.0, 0.5])  # held: (+1, 0)
    X, _, iterations = step(qp, [-3.0, -2.0])
    assert iterations[0] > 0
    np.testing.assert_array_equal(X[0], [1.0, 1.0])


def test_each_realization_s_multipliers_are_checked_with_its_own_scale():
    """Two realizations held on the same set (both bounds active): the first has a multiplier of
    the wrong sign, 5e-9, and its largest multiplier is 0.5 (tolerance 1.5e-10): refused, DAQP;
    the second, whose multipliers (2, 99) are right, is confirmed by the check. A scale taken over
    the group (1 + 99) would have accepted the first."""
    qp = box(batch=2, n=2)
    step(qp, [-2.0, -2.0], [-2.0, -2.0])
    step(qp, [-3.0, -3.0], [-3.0, -3.0])  # both held: (+1, +1)
    X, _, iterations = step(qp, [-1.0 + 5e-9, -1.5], [-3.0, -100.0])
    assert iterations[0] > 0 and iterations[1] == 0
    np.testing.assert_array_equal(X[0], [1.0 - 5e-9, 1.0])
    np.testing.assert_array_equal(X[1], [1.0, 1.0])
