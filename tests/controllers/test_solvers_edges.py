"""The shared clip and projection of the optimizer-based laws at their edges, by hand.

``project`` decides what an NMPC or QP step applies when its solution breaks a hard bound;
the suite's closed loops rarely take that branch (the solvers keep the bounds), so these
cases check it directly (the tolerance comparison, each argument of the clip, the default of
``clip_always``, the mix of clipped and raw entries). The offsets are the tolerance
itself, computed the same way as in the module, so the comparisons are exact.
"""

import numpy as np

from toolbox.controllers.solvers import BOUND_TOLERANCE, Fallback, SolverRecords, clip_to_feasible, project


def test_records_have_the_documented_dtypes():
    rec = SolverRecords(batch=2, steps=3)
    s = rec.signals()
    assert s["solver_status"].dtype == np.int8
    assert s["solver_iterations"].dtype == np.int32
    assert s["solve_time"].dtype == np.float64
    assert s["fallback"].dtype == np.int8 and np.all(s["fallback"] == Fallback.NONE)


def test_clip_into_a_one_point_feasible_set():
    # u_prev = 0, 0.5 <= u <= 2, |du| <= 0.5: the feasible interval is the point [0.5, 0.5] (not empty).
    np.testing.assert_array_equal(clip_to_feasible(np.array([-1.0, 0.5, 3.0]), 0.0, 0.5, 2.0, 0.5), [0.5, 0.5, 0.5])


def test_clip_with_an_empty_feasible_set_keeps_both_absolute_bounds():
    # u_prev = 10 far above 0 <= u <= 2 with |du| <= 1: interval [9, 2] is empty; the absolute bounds win.
    np.testing.assert_array_equal(clip_to_feasible(np.array([10.0, -5.0, 1.0]), 10.0, 0.0, 2.0, 1.0), [2.0, 0.0, 1.0])


# u_prev = 1.5, 1 <= u <= 2, |du| <= 0.2: the feasible interval is [1.3, 1.7].
U_PREV, BOUNDS = 1.5, (1.0, 2.0, 0.2)
LOW, HIGH = max(1.0, U_PREV - 0.2), min(2.0, U_PREV + 0.2)


def test_project_clips_only_what_breaks_the_interval_by_more_than_the_tolerance():
    u = np.array([0.0, 1.4, 5.0, HIGH + BOUND_TOLERANCE / 2, LOW - 2 * BOUND_TOLERANCE])
    applied, projected = project(u, U_PREV, *BOUNDS)
    np.testing.assert_array_equal(projected, [True, False, True, False, True])
    # the projected entries clipped (rate bound: 1.3 and 1.7, not the absolute 1 and 2), the others as they are
    np.testing.assert_array_equal(applied, [LOW, 1.4, HIGH, HIGH + BOUND_TOLERANCE / 2, LOW])


def test_project_with_clip_always_clips_every_entry():
    u = np.array([0.0, 1.4, HIGH + BOUND_TOLERANCE / 2])
    applied, projected = project(u, U_PREV, *BOUNDS, clip_always=True)
    np.testing.assert_array_equal(projected, [True, False, False])
    np.testing.assert_array_equal(applied, [LOW, 1.4, HIGH])


def test_project_leaves_a_solution_within_the_tolerance_alone_by_default():
    u = np.array([HIGH + BOUND_TOLERANCE / 2])  # nothing is projected: applied exactly as it is
    applied, projected = project(u, U_PREV, *BOUNDS)
    assert not projected.any() and applied[0] == HIGH + BOUND_TOLERANCE / 2


def test_project_boundaries_are_inclusive():
    # exactly on the interval's ends, and exactly the tolerance outside them: kept
    u = np.array([LOW, HIGH, LOW - BOUND_TOLERANCE, HIGH + BOUND_TOLERANCE])
    applied, projected = project(u, U_PREV, *BOUNDS)
    assert not projected.any()
    np.testing.assert_array_equal(applied, u)
    # one bound alone (no rate bound): the absolute bounds are the interval
    u = np.array([1.0 - BOUND_TOLERANCE, 2.0 + BOUND_TOLERANCE, 2.5])
    applied, projected = project(u, U_PREV, 1.0, 2.0, np.inf)
    np.testing.assert_array_equal(projected, [False, False, True])
    np.testing.assert_array_equal(applied, [1.0 - BOUND_TOLERANCE, 2.0 + BOUND_TOLERANCE, 2.0])


def test_project_with_an_empty_interval_projects_every_entry_into_the_absolute_bounds():
    # u_prev = 0 below 1 <= u <= 2 by more than du_max = 0.1: every input counts as projected
    applied, projected = project(np.array([1.05, 3.0]), 0.0, 1.0, 2.0, 0.1)
    assert projected.all()
    np.testing.assert_array_equal(applied, [1.05, 2.0])


def test_project_returns_floats_for_integer_input():
    applied, projected = project(np.array([1, 2]), 1, 0, 3, 5)
    assert applied.dtype == np.float64 and not projected.any()
    np.testing.assert_array_equal(applied, [1.0, 2.0])
