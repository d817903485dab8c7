"""The constrained step's dense path piece by piece (toolbox/controllers/mfac/qp_dense.py), on QPs small
enough to work by hand: the rows kept for the bounded inputs, the normal equations with one weight or one
per column, the clip of one variable at each of its bounds, the check that keeps law (22)'s move when it
meets every bound (closed: a move exactly at a bound is kept), and what is handed to DAQP and recorded from
it, through a stand-in that records its arguments. No closed loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.mfac.qp_bounds import channel_bounds
from toolbox.controllers.mfac.qp_dense import DenseConstrainedQP
from toolbox.controllers.parametric_qp import DAQP_DEFAULTS
from toolbox.controllers.solvers import SolverStatus

INF = np.inf


def _qp(batch=1, N=2, Nu=2, lam=1.0, u_min=-1.0, u_max=1.0, du_max=0.5, nu=1, **kw):
    bounds = channel_bounds(u_min, u_max, du_max, -INF, INF, 1, nu)
    return DenseConstrainedQP(batch, N, Nu, lam, bounds, nu=nu, **kw)


class _RecordingDAQP:
    """Stands in for daqp.solve: records its arguments and returns a chosen answer."""

    def __init__(self, x, flag=1, iterations=7):
        self.x, self.flag, self.iterations, self.calls = np.asarray(x, dtype=float), flag, iterations, []

    def __call__(self, H, f, A, bupper, blower, **settings):
        self.calls.append(dict(H=H.copy(), f=f.copy(), A=A.copy(), bupper=bupper.copy(), blower=blower.copy(),
                               settings=settings))
        return self.x, 0.0, self.flag, {"iterations": self.iterations}


def test_output_bounds_are_refused_with_the_whole_message():
    """Output bounds belong to the cvxpy path: the dense one refuses them at construction, saying so."""
    bounds = channel_bounds(-1.0, 1.0, 0.5, -INF, 2.0, 1, 1)
    with pytest.raises(ValueError) as info:
        DenseConstrainedQP(1, 2, 1, 1.0, bounds)
    assert str(info.value) == "DenseConstrainedQP takes no output bounds (the cvxpy path does)"


def test_the_cumulative_rows_are_those_of_moves_one_on_of_the_inputs_bounded_on_some_side():
    """Nu = 3, nu = 3: input 0 bounded below only, input 1 not at all, input 2 above only. Row of move k of
    input i sums the columns i, i + nu, ..., i + k nu; move 0's rows are the simple bounds (not rows)."""
    qp = _qp(N=3, Nu=3, nu=3, u_min=(-1.0, -INF, -INF), u_max=(INF, INF, 2.0), du_max=(0.5, 0.25, 1.0))
    assert (qp.B, qp.N, qp.Nu, qp.ny, qp.nu, qp.C) == (1, 3, 3, 1, 3, 9)
    rows = np.zeros((4, 9))
    rows[0, [0, 3]] = rows[1, [2, 5]] = rows[2, [0, 3, 6]] = rows[3, [2, 5, 8]] = 1.0
    np.testing.assert_array_equal(qp.A, rows)
    assert qp.A.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(qp._row_input, [0, 2, 0, 2])
    assert [c.tolist() for c in qp._row_columns] == [[0, 3], [2, 5], [0, 3, 6], [2, 5, 8]]
    np.testing.assert_array_equal(qp._du_high, [0.5, 0.25, 1.0] * 3)
    np.testing.assert_array_equal(qp._du_low, [-0.5, -0.25, -1.0] * 3)
    np.testing.assert_array_equal(qp.u_min, [-1.0, -INF, -INF])
    np.testing.assert_array_equal(qp.u_max, [INF, INF, 2.0])


def test_unbounded_inputs_have_no_rows_and_the_settings_override_daqps_defaults():
    """Inputs free on both sides give no cumulative row; ``settings`` replace DAQP_DEFAULTS' entries and keep
    the rest."""
    qp = _qp(Nu=3, u_min=-INF, u_max=INF, settings={"iter_limit": 5})
    assert qp.A.shape == (0, 3)
    assert qp.settings == DAQP_DEFAULTS | {"iter_limit": 5}
    assert _qp().settings == DAQP_DEFAULTS


def test_no_rows_to_solve_leave_everything_unsolved():
    """An empty ``rows`` returns at once: NaN moves and times, NOT_SOLVED, -1 iterations, in the documented
    dtypes."""
    qp = _qp(batch=2)
    du, status, iterations, times = qp.solve(np.ones((2, 2, 2)), np.ones((2, 2)), np.zeros(2), np.array([], int))
    assert np.isnan(du).all() and du.shape == (2, 2)
    np.testing.assert_array_equal(status, [0, 0])
    np.testing.assert_array_equal(iterations, [-1, -1])
    assert np.isnan(times).all()
    assert status.dtype == np.int8 and iterations.dtype == np.int32


@pytest.mark.parametrize("E, u_prev, want", [
    (0.4, 0.0, 0.2),  # inside: law (22)'s move z = G E / (G^2 + lam) = 0.2
    (4.0, 0.0, 0.5),  # z = 2: clipped to du_max
    (-4.0, 0.0, -0.5),  # to -du_max
    (0.8, 0.8, 0.2),  # z = 0.4: clipped to u_max - u(t-1) = 0.2
    (-0.8, -0.9, -0.1),  # z = -0.4: clipped to u_min - u(t-1) = -0.1
])
def test_one_variable_is_law_22s_move_clipped_into_its_interval(E, u_prev, want):
    """N = 1, Nu = 1, G = 1, lam = 1: H = 2, g = E; the move E / 2 clipped into
    [max(-du_max, u_min - u(t-1)), min(du_max, u_max - u(t-1))]. No DAQP call."""
    qp = _qp(N=1, Nu=1)
    qp._daqp = _RecordingDAQP([0.0])
    du, status, iterations, times = qp.solve(np.ones((1, 1, 1)), np.full((1, 1), E), np.array([u_prev]),
                                             np.array([0]))
    assert du[0, 0] == pytest.approx(want, abs=1e-15)
    assert status[0] == SolverStatus.OPTIMAL and iterations[0] == 0 and times[0] >= 0.0
    assert qp._daqp.calls == []


def test_the_normal_equations_sum_over_the_prediction_rows_with_one_weight_per_column():
    """G = [[1, 0], [1, 2], [0, 1]], E = (1, 2, 3): G'G = [[2, 2], [2, 5]], G'E = (3, 7); lam = (1, 3):
    H = [[3, 2], [2, 8]], z = H^-1 (3, 7) = (5/10, 3/4) (det 20). Loose bounds: the move is z."""
    qp = _qp(N=3, Nu=2, lam=np.array([1.0, 3.0]), u_min=-10.0, u_max=10.0, du_max=10.0)
    G = np.array([[[1.0, 0.0], [1.0, 2.0], [0.0, 1.0]]])
    du, status, iterations, _ = qp.solve(G, np.array([[1.0, 2.0, 3.0]]), np.zeros(1), np.array([0]))
    np.testing.assert_allclose(du[0], [10.0 / 20.0, 15.0 / 20.0], rtol=0, atol=1e-15)
    assert iterations[0] == 0 and status[0] == SolverStatus.OPTIMAL
    one = _qp(N=3, Nu=2, lam=2.0, u_min=-10.0, u_max=10.0, du_max=10.0)
    du = one.solve(G, np.array([[1.0, 2.0, 3.0]]), np.zeros(1), np.array([0]))[0]
    np.testing.assert_allclose(du[0], np.linalg.solve([[4.0, 2.0], [2.0, 7.0]], [3.0, 7.0]), rtol=0, atol=1e-15)


def _identity_case(E, u_prev, **kw):
    """N = Nu = 2, G = I, lam = 1: H = 2 I, g = E, law (22)'s move z = E / 2 exactly."""
    qp = _qp(batch=2, **kw)
    qp._daqp = _RecordingDAQP([0.125, 0.25], iterations=3)
    G = np.broadcast_to(np.eye(2), (2, 2, 2)).copy()
    return qp, qp.solve(G, np.asarray(E, dtype=float), np.asarray(u_prev, dtype=float), np.array([0, 1]))


def test_a_move_exactly_at_its_bounds_is_law_22s_move_without_daqp():
    """z = (0.5, 0.25): its first move is at du_max = 0.5, its cumulative move 0.75 at u_max - u(t-1) (row 0);
    the lower bounds likewise for row 1. The check is closed: no DAQP call."""
    qp, (du, status, iterations, _) = _identity_case([[1.0, 0.5], [-1.0, -0.5]], [0.25, -0.25])
    np.testing.assert_array_equal(du, [[0.5, 0.25], [-0.5, -0.25]])
    np.testing.assert_array_equal(iterations, [0, 0])
    assert qp._daqp.calls == []


@pytest.mark.parametrize("E, u_prev, why", [
    ([1.2, 0.0], 0.0, "first move above du_max"),
    ([-1.2, 0.0], 0.0, "first move below -du_max"),
    ([0.0, 1.2], 0.0, "second move above du_max"),
    ([0.8, 0.8], 0.3, "cumulative move above u_max - u(t-1)"),
    ([-0.8, -0.8], -0.3, "cumulative move below u_min - u(t-1)"),
    ([0.8, 0.0], 0.7, "first move above u_max - u(t-1)"),
    ([-0.8, 0.0], -0.7, "first move below u_min - u(t-1)"),
])
def test_a_move_breaking_one_bound_goes_to_daqp_with_the_whole_problem(E, u_prev, why):
    """Realization 1 (E = 0) keeps every bound; realization 0 breaks one: only it is handed to DAQP, with
    its H, -g, the cumulative row and the bounds [simple..., row] from above and below; DAQP's answer and
    iteration count are recorded."""
    qp, (du, status, iterations, times) = _identity_case([E, [0.0, 0.0]], [u_prev, 0.0])
    assert len(qp._daqp.calls) == 1, why
    call = qp._daqp.calls[0]
    np.testing.assert_array_equal(call["H"], 2.0 * np.eye(2))
    np.testing.assert_array_equal(call["f"], -np.asarray(E))
    np.testing.assert_array_equal(call["A"], [[1.0, 1.0]])
    np.testing.assert_allclose(call["bupper"], [min(0.5, 1.0 - u_prev), 0.5, 1.0 - u_prev], rtol=0, atol=1e-15)
    np.testing.assert_allclose(call["blower"], [max(-0.5, -1.0 - u_prev), -0.5, -1.0 - u_prev], rtol=0, atol=1e-15)
    assert call["settings"] == DAQP_DEFAULTS
    np.testing.assert_array_equal(du, [[0.125, 0.25], [0.0, 0.0]])
    np.testing.assert_array_equal(iterations, [3, 0])
    np.testing.assert_array_equal(status, [SolverStatus.OPTIMAL] * 2)
    assert np.all(times >= 0.0)


@pytest.mark.parametrize("flag, want", [(-1, SolverStatus.INFEASIBLE), (-4, SolverStatus.ITERATION_LIMIT),
                                        (-2, SolverStatus.NUMERICAL_ERROR), (0, SolverStatus.OTHER),
                                        (-99, SolverStatus.OTHER)])
def test_a_daqp_failure_leaves_nan_and_its_status(flag, want):
    """A DAQP flag <= 0 leaves the move NaN (the run falls back) with DAQP_STATUS's status, OTHER for a flag it
    does not list, 0 included; the other realization is unaffected."""
    qp = _qp(batch=2)
    qp._daqp = _RecordingDAQP([9.0, 9.0], flag=flag, iterations=11)
    G = np.broadcast_to(np.eye(2), (2, 2, 2)).copy()
    du, status, iterations, _ = qp.solve(G, np.array([[3.0, 0.0], [0.2, 0.0]]), np.zeros(2), np.array([0, 1]))
    assert np.isnan(du[0]).all()
    np.testing.assert_array_equal(du[1], [0.1, 0.0])
    np.testing.assert_array_equal(status, [want, SolverStatus.OPTIMAL])
    np.testing.assert_array_equal(iterations, [11, 0])


def test_only_the_rows_asked_for_are_solved_and_by_their_own_data():
    """Rows 2 and 0 of a batch of 3, the inputs before as (B, nu): the others stay NaN / NOT_SOLVED / -1,
    each solved row's move is that of its own G, E and u(t-1) (row 2 against its bound, row 0 inside)."""
    qp = _qp(batch=3, N=1, Nu=1, nu=1)
    G = np.array([[[1.0]], [[5.0]], [[1.0]]])
    E = np.array([[0.4], [100.0], [0.4]])
    du, status, iterations, times = qp.solve(G, E, np.array([[0.0], [0.0], [0.9]]), np.array([2, 0]))
    np.testing.assert_allclose(du[[0, 2], 0], [0.2, 0.1], rtol=0, atol=1e-15)
    assert np.isnan(du[1]).all() and np.isnan(times[1]) and not np.isnan(times[[0, 2]]).any()
    np.testing.assert_array_equal(status, [SolverStatus.OPTIMAL, SolverStatus.NOT_SOLVED, SolverStatus.OPTIMAL])
    np.testing.assert_array_equal(iterations, [0, -1, 0])


def test_two_inputs_with_several_moves_check_each_inputs_cumulative_row():
    """nu = 2, Nu = 2, G = I (4 columns), lam = 1: z = E / 2 = (0.2, 0.1, 0.2, 0.3); u(t-1) = (0.5, 0.5):
    input 0's cumulative move 0.4 keeps u_max - u(t-1) = 0.5, input 1's 0.4 breaks 0.3 (u_max 0.8): DAQP,
    with rows [1, 0, 1, 0] and [0, 1, 0, 1]."""
    qp = _qp(N=2, Nu=2, nu=2, u_min=-1.0, u_max=(1.0, 0.8), du_max=0.5)
    qp._daqp = _RecordingDAQP([0.0, 0.0, 0.0, 0.0])
    z = np.array([0.2, 0.1, 0.2, 0.3])
    qp.solve(np.eye(4)[None], 2.0 * z[None], np.array([[0.5, 0.5]]), np.array([0]))
    assert len(qp._daqp.calls) == 1
    call = qp._daqp.calls[0]
    np.testing.assert_array_equal(call["A"], [[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    np.testing.assert_allclose(call["bupper"], [0.5, 0.3, 0.5, 0.5, 0.5, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(call["blower"], [-0.5, -0.5, -0.5, -0.5, -1.5, -1.5], rtol=0, atol=1e-15)
    qp._daqp.calls.clear()
    qp.solve(np.eye(4)[None], 2.0 * z[None], np.array([[0.5, 0.4]]), np.array([0]))  # 0.4 = 0.8 - 0.4: kept
    assert qp._daqp.calls == []


class _Clock:
    """A clock that reads the given times in turn (the module's ``time.perf_counter``)."""

    def __init__(self, *readings):
        self.readings = list(readings)

    def perf_counter(self):
        return self.readings.pop(0)


def test_each_solved_row_records_its_share_of_the_batch_and_its_own_daqp_call(monkeypatch):
    """Clock readings 100 and 104 around the batch's work, shared by its two rows (2 s each), then 200 and
    203 around realization 0's DAQP call: its time is 2 + 3 = 5, the other's 2."""
    import toolbox.controllers.mfac.qp_dense as qp_dense

    monkeypatch.setattr(qp_dense, "time", _Clock(100.0, 104.0, 200.0, 203.0))
    qp, (_, _, iterations, times) = _identity_case([[1.2, 0.0], [0.0, 0.0]], [0.0, 0.0])
    np.testing.assert_array_equal(iterations, [3, 0])
    np.testing.assert_array_equal(times, [5.0, 2.0])
    monkeypatch.setattr(qp_dense, "time", _Clock(10.0, 16.0))  # one variable: the share only, no DAQP call
    times = _qp(batch=3, N=1, Nu=1).solve(np.ones((3, 1, 1)), np.zeros((3, 1)), np.zeros(3), np.array([0, 2]))[3]
    np.testing.assert_array_equal(times[[0, 2]], [3.0, 3.0])
    assert np.isnan(times[1])
