"""NMPC's solver layer: the mapped solve against one call per realization, silence, the status map."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import NMPC
from toolbox.controllers.nmpc.law import LTIModel
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.nmpc.solver import BatchSolver, SingleSolver, kkt_function, status_of
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError

BOUNDS = dict(u_min=-4.0, u_max=4.0, du_max=1.0)


@pytest.fixture(scope="module")
def attacked():
    return dataclasses.replace(toolbox.scenarios.paper(disturbance=True), steps=60)


@pytest.mark.parametrize("options", [{}, {"max_iter": 2}], ids=["converged", "rescued"])
def test_the_mapped_sqp_solve_is_one_call_per_realization_bit_for_bit(attacked, options):
    """batch="map" calls one mapped Function (sqpmethod plus the toolbox's own success test);
    batch="loop" calls sqpmethod per realization through its buffer and reads its statistics.
    The same start points and parameters must give the same plans, bit for bit; with two
    iterations the solves fail alike and the IPOPT rescues are the same."""
    runs = [toolbox.simulate(attacked, NMPC.oracle(N=5, batch=batch, solver_options=options, **BOUNDS),
                             seeds=[0, 1]) for batch in ("map", "loop")]
    mapped, looped = runs
    np.testing.assert_array_equal(mapped.u, looped.u)
    for name in ("solver_status", "fallback", "solver_method"):
        np.testing.assert_array_equal(mapped.signals[name], looped.signals[name])
    rescued = (mapped.signals["solver_method"] == 1).sum()
    assert (rescued > 0) == bool(options)


@pytest.mark.parametrize("kw", [dict(solver="sqp"), dict(solver="sqp", batch="loop"), dict(solver="ipopt"),
                                dict(solver="rti"), dict(solver="sqp", solver_options={"max_iter": 1}),
                                dict(solver="sqp", qpsol="qrqp"), dict(solver="rti", qpsol="qrqp"),
                                dict(solver="sqp", qpsol="ipqp")],
                         ids=["sqp", "sqp-loop", "ipopt", "rti", "ipopt-rescue", "qrqp", "rti-qrqp", "ipqp"])
def test_solving_prints_nothing(capfd, kw):
    """No solver writes to stdout or stderr: not IPOPT's banner, not the timings CasADi prints
    unless told not to, not a QP solver's iteration log. (ipqp's own linear solver warns on
    stderr that the paper problem's KKT matrix is singular: its finding, kept visible.)"""
    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=12)
    capfd.readouterr()
    toolbox.simulate(sc, NMPC.oracle(N=4, **BOUNDS, **kw), seeds=[0, 1])
    out, err = capfd.readouterr()
    assert out == ""
    if kw.get("qpsol") != "ipqp":
        assert err == ""


@pytest.mark.parametrize("stats, status", [
    ({"return_status": "Solve_Succeeded", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Solved_To_Acceptable_Level", "success": True}, SolverStatus.INACCURATE),
    ({"return_status": "Maximum_Iterations_Exceeded", "success": False}, SolverStatus.ITERATION_LIMIT),
    ({"return_status": "Infeasible_Problem_Detected"}, SolverStatus.INFEASIBLE),
    ({"return_status": "Invalid_Number_Detected", "success": False}, SolverStatus.NUMERICAL_ERROR),
    # sqpmethod and other plugins have their own strings: their success flag decides.
    ({"return_status": "SUCCESS", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Maximum_Iterations_Exceeded", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Search_Direction_Becomes_Too_Small", "success": False}, SolverStatus.NUMERICAL_ERROR),
    ({"return_status": "some_new_status", "success": False}, SolverStatus.OTHER),
    ({"return_status": "some_new_status"}, SolverStatus.OTHER),
    ({}, SolverStatus.OTHER),
])
def test_the_solver_status_map(stats, status):
    assert status_of(stats) is status


def test_rti_with_batch_loop_is_still_one_qp_per_step(attacked):
    """batch only concerns sqp: rti is the mapped one-QP step whatever batch says."""
    mapped, looped = (toolbox.simulate(attacked, NMPC.oracle(N=5, solver="rti", batch=batch, **BOUNDS), seeds=[0, 1])
                      for batch in ("map", "loop"))
    np.testing.assert_array_equal(mapped.u, looped.u)
    assert np.all(looped.signals["solver_method"][:, 6:] == SolvedBy.PRIMARY)
    assert np.all(looped.signals["solver_iterations"][:, 6:] == 1)  # one QP


def test_a_failed_rti_start_is_rescued_by_ipopt(attacked):
    """rti's converged start (sqpmethod, here allowed one iteration) fails at the first step; IPOPT
    rescues it, and the real-time iteration takes over from that plan."""
    res = toolbox.simulate(attacked, NMPC.oracle(N=5, solver="rti", solver_options={"max_iter": 1}, **BOUNDS),
                           seeds=[0, 1])
    method = res.signals["solver_method"]
    assert np.all(method[:, 5] == SolvedBy.IPOPT)
    assert np.all(method[:, 6:] == SolvedBy.PRIMARY)


def _problem_and_optimum(shooting="single"):
    """A bounded LTI problem whose bounds bind, solved by IPOPT to 1e-12 (x, lam_x, lam_g, p)."""
    import casadi
    import control

    law = NMPC(model=LTIModel(control.tf([0.5, 0.25], [1.0, -1.1, 0.3], True)), N=4, u_min=-0.5, u_max=0.5,
               shooting=shooting, solver="ipopt").law
    pb = law._solvers.pb
    p = np.concatenate([[0.2, 0.1], [0.3], np.full(pb.N, 3.0)])  # y(t), y(t-1); u(t-1); a reference out of reach
    solver = casadi.nlpsol("reference", "ipopt", pb.nlp(), {"ipopt.tol": 1e-12, "ipopt.print_level": 0,
                                                           "print_time": False, "ipopt.sb": "yes"})
    sol = solver(x0=np.zeros(pb.n_x), p=p, lbx=pb.lbx, ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)
    return pb, p, np.array(sol["x"]).ravel(), np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_the_kkt_measures_are_the_bound_violation_and_the_lagrangian_gradient(shooting):
    """kkt_function (the success test of the mapped sqp call): pr = the largest violation of any
    lower or upper bound of x and g; du = |grad f + J' lam_g + lam_x|_inf, 0 at the optimum."""
    pb, p, x, lam_x, lam_g = _problem_and_optimum(shooting)
    kkt = kkt_function(pb)
    assert np.all(x[:pb.N] == pytest.approx(0.5, abs=1e-8)) and np.abs(lam_x[:pb.N]).max() > 0.1  # active
    pr, du = (float(v) for v in kkt(x, p, lam_x, lam_g))
    assert pr < 1e-8 and du < 1e-8
    _, du_flipped = (float(v) for v in kkt(x, p, -lam_x, lam_g))
    assert du_flipped == pytest.approx(2 * np.abs(lam_x).max(), rel=1e-6)  # the bound multipliers enter with +
    if shooting == "single":  # x = U: above u_max by 0.3, below u_min by 0.2
        cases = [(0, 0.3, 0.3), (1, -1.2, 0.2)]
    else:  # the last lifted output, which only its own model residual reads: g above / below 0
        cases = [(2 * pb.N - 1, 0.4, 0.4), (2 * pb.N - 1, -0.25, 0.25)]
    for i, shift, violation in cases:
        moved = x.copy()
        moved[i] += shift
        assert float(kkt(moved, p, lam_x, lam_g)[0]) == pytest.approx(violation, abs=1e-7)


def _batch(solver, B=3):
    """A BatchSolver of a bounded LTI NMPC on random but fixed, feasible parameters (cold starts)."""
    import control

    law = NMPC(model=LTIModel(control.tf([0.5, 0.25], [1.0, -1.1, 0.3], True)), N=4, u_min=-0.5, u_max=0.5,
               du_max=0.2, solver=solver).law
    sv = BatchSolver(law._solvers, B)
    sv.P[:] = np.random.default_rng(7).uniform(-1, 1, sv.P.shape)  # y(t), y(t-1), u(t-1), y*(...)
    sv.P[:, 2] *= 0.3  # u(t-1) within reach of the bounds: every row is feasible
    return law, sv


def _alone(law, sv, b):
    one = BatchSolver(law._solvers, 1)
    one.X0[0], one.P[0], one.LX0[0], one.LG0[0] = sv.X0[b], sv.P[b], sv.LX0[b], sv.LG0[b]
    one.solve()
    return one


@pytest.mark.parametrize("solver", ["sqp", "rti"])
def test_a_mapped_call_that_raises_is_evaluated_row_by_row(solver):
    """A plugin that raises instead of flagging: every row is evaluated again on its own, and each
    gets its own result (not the outputs left in the buffer)."""
    law, sv = _batch(solver)

    def raises():
        raise RuntimeError("a plugin raised")

    sv.call = raises
    sv.solve()
    assert sv.ok.all()
    for b in range(sv.B):
        np.testing.assert_array_equal(sv.X[b], _alone(law, sv, b).X[0])


def test_a_row_whose_own_evaluation_fails_is_marked_failed_and_the_others_keep_theirs():
    """After a failed mapped call, rows are evaluated one by one; the one whose evaluation raises is
    failed (rti: no re-solve), the others succeed with their own results."""
    law, sv = _batch("rti")
    buf, call = sv._row
    count = iter(range(100))

    def second_raises():
        if next(count) == 1:
            raise RuntimeError("row 1 raised")
        call()

    sv._row = (buf, second_raises)
    sv.call = lambda: (_ for _ in ()).throw(RuntimeError("the mapped call raised"))
    sv.solve()
    np.testing.assert_array_equal(sv.ok, [True, False, True])
    np.testing.assert_array_equal(sv.status, [SolverStatus.OPTIMAL, SolverStatus.NUMERICAL_ERROR, SolverStatus.OPTIMAL])
    for b in (0, 2):
        np.testing.assert_array_equal(sv.X[b], _alone(law, sv, b).X[0])


def test_only_a_row_with_a_non_finite_solution_is_solved_again():
    """sqp: a mapped call reports no statistics (iterations -1); a row whose solution came back
    non-finite is solved again on its own and gets its solver's statistics, the others keep -1."""
    law, sv = _batch("sqp")
    mapped = sv.call

    def row_1_nan():
        mapped()
        sv.X[1, 0] = np.nan

    sv.call = row_1_nan
    sv.solve()
    assert sv.ok.all()
    np.testing.assert_array_equal(sv.iterations[[0, 2]], [-1, -1])
    assert sv.iterations[1] >= 0
    np.testing.assert_array_equal(sv.X[1], _alone(law, sv, 1).X[0])


def test_a_single_solve_that_raises_is_a_numerical_error_without_iterations():
    law, _ = _batch("ipopt", B=1)
    single = SingleSolver(law._solvers.nlpsol, law._solvers.pb)

    def raises():
        raise RuntimeError("evaluation failed")

    single.call = raises
    pb = law._solvers.pb
    ok, status, iterations = single.solve(np.zeros(pb.n_x), np.zeros(pb.n_p), np.zeros(pb.n_x), np.zeros(pb.n_g))
    assert (ok, status, iterations) == (False, SolverStatus.NUMERICAL_ERROR, -1)


def test_options_casadi_rejects_are_named_with_its_reason():
    with pytest.raises(ParameterError) as info:
        NMPC.oracle(solver="sqp", solver_options={"no_such_option": 1})
    message = str(info.value)
    assert info.value.name == "solver_options"
    assert message.startswith("invalid solver_options={'no_such_option': 1}: expected options casadi.nlpsol "
                              "accepts (")
    assert "Unknown option: no_such_option" in message and message.endswith(")")


def test_an_option_value_ipopt_rejects_only_when_solving_is_named_at_construction():
    """IPOPT accepts linear_solver="ma27" when it is built and returns Invalid_Option at every
    solve when the HSL library is missing (as with the pip wheels): the construction-time solve
    at zero says so once, by name."""
    options = {"ipopt.linear_solver": "ma27"}
    try:
        NMPC.oracle(solver="ipopt", solver_options=options)
    except ParameterError as err:
        assert err.name == "solver_options"
        assert str(err) == ("invalid solver_options={'ipopt.linear_solver': 'ma27'}: expected option values the "
                            "solver accepts (it returned Invalid_Option; e.g. a linear solver that is not installed)")
    else:
        pytest.skip("this machine has the HSL library: ma27 solves")


class _Buffer:
    """Stands in for a CasADi function buffer: the statistics and the return flag of one call."""

    def __init__(self, stats, flag=0):
        self._stats, self._flag = stats, flag

    def stats(self):
        return self._stats

    def ret(self):
        return self._flag


@pytest.mark.parametrize("stats, flag, x, expected", [
    # a flagged evaluation is a numerical error whatever the statistics claim
    ({"return_status": "Solve_Succeeded", "success": True, "iter_count": 4}, 1, 0.0,
     (False, SolverStatus.NUMERICAL_ERROR, 4)),
    # "succeeded" with a non-finite solution
    ({"return_status": "Solve_Succeeded", "success": True, "iter_count": 3}, 0, np.nan,
     (False, SolverStatus.NUMERICAL_ERROR, 3)),
    # IPOPT that never started (an option it rejects only when solving): no iteration count
    ({"return_status": "Invalid_Option", "success": False, "iter_count": 0, "n_call_nlp_f": 0}, 0, 0.0,
     (False, SolverStatus.OTHER, -1)),
    # statistics without a success flag are no success (and a "solved" status then an error)
    ({"return_status": "Solve_Succeeded", "iter_count": 2}, 0, 0.0, (False, SolverStatus.NUMERICAL_ERROR, 2)),
])
def test_a_single_solve_reads_its_statistics(stats, flag, x, expected):
    law, _ = _batch("ipopt", B=1)
    pb = law._solvers.pb
    single = SingleSolver(law._solvers.nlpsol, pb)
    single.buf = _Buffer(stats, flag)
    single.call = lambda: single.x.fill(x)
    result = single.solve(np.zeros(pb.n_x), np.zeros(pb.n_p), np.zeros(pb.n_x), np.zeros(pb.n_g))
    assert result == expected
