"""The shared parts of optimizer-based laws: codes, records and the clip into the bounds."""

import numpy as np
import pytest

from toolbox.controllers.solvers import SIGNALS, Fallback, SolverRecords, SolverStatus, clip_to_feasible


def test_clip_respects_both_bounds_when_the_feasible_set_is_not_empty():
    # u_prev = 1.5, |du| <= 0.2, 1 <= u <= 2: the feasible interval is [1.3, 1.7].
    u = np.array([0.0, 1.4, 5.0])
    np.testing.assert_array_equal(clip_to_feasible(u, 1.5, 1.0, 2.0, 0.2), [1.3, 1.4, 1.7])


def test_clip_of_a_held_input_moves_it_into_the_bounds_at_the_rate_limit():
    # Holding u(t-1) = 0 outside 1 <= u <= 2: the nearest input the rate limit allows is 0.1
    # while the set is empty (0 is more than du_max away), so the absolute bounds win: 1.
    assert clip_to_feasible(0.0, 0.0, 1.0, 2.0, 0.1) == 1.0
    assert clip_to_feasible(0.95, 0.95, 1.0, 2.0, 0.1) == 1.0  # reachable: 1.0 is in [0.85, 1.05]
    assert clip_to_feasible(0.95, 0.95, 1.0, 2.0, 0.01) == 1.0  # not reachable: absolute bounds win


def test_clip_without_bounds_is_the_identity():
    u = np.array([-3.0, 0.5, 7.0])
    np.testing.assert_array_equal(clip_to_feasible(u, np.zeros(3), -np.inf, np.inf, np.inf), u)


def test_records_start_as_no_solve_and_use_the_shared_names():
    rec = SolverRecords(batch=3, steps=4)
    s = rec.signals()
    assert tuple(s) == SIGNALS
    assert s["solver_status"].shape == (5, 3) and s["solver_status"].dtype == np.int8
    assert np.all(s["solver_status"] == SolverStatus.NOT_SOLVED) and np.all(s["fallback"] == Fallback.NONE)
    assert np.all(s["solver_iterations"] == -1) and np.all(np.isnan(s["solve_time"]))


@pytest.mark.parametrize("status, solved", [(SolverStatus.OPTIMAL, True), (SolverStatus.INACCURATE, True),
                                            (SolverStatus.INFEASIBLE, False), (SolverStatus.NOT_SOLVED, False)])
def test_solved_statuses(status, solved):
    assert status.solved is solved


def test_solver_options_are_judged_by_a_trial_solve_whose_output_is_kept_out_of_the_terminal(capfd):
    from toolbox.controllers.solvers import check_solver_options
    from toolbox.errors import ParameterError

    check_solver_options("OSQP", {"eps_abs": 1e-6})  # accepted: nothing raised
    check_solver_options("CLARABEL", {})  # nothing to check
    with pytest.raises(ParameterError) as err:
        check_solver_options("OSQP", {"max_iter": 0}, {"eps_abs": 1e-8})
    assert err.value.name == "solver_options" and err.value.value == {"max_iter": 0}
    assert "expected options the cvxpy solver OSQP accepts; it refused them" in str(err.value)
    assert "max_iter must be positive" in str(err.value)  # OSQP's C code says why on stdout: captured
    with pytest.raises(ParameterError, match=r"unknown: nope; allowed: .*tol_feas") as err:
        check_solver_options("CLARABEL", {"nope": 1}, name="qp_options")
    assert err.value.name == "qp_options"
    out, errors = capfd.readouterr()
    assert out == "" and errors == ""
