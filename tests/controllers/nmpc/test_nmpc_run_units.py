"""NMPC's run (toolbox/controllers/nmpc/run.py) checked one step at a time, without a closed
loop: the parameter rows it hands the solver (the received histories, the past inputs, the
reference window, the stage parameters, a state estimate), the records it writes, and the
start points and fallbacks it computes, on small models whose numbers are written by hand.

The parameter rows are copies of the inputs (exact); the filtered state is compared with an
independent filter fed the same data (exact: the same CasADi function).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from toolbox.controllers.nmpc.law import FunctionModel, NMPCLaw, PaperModel, StateSpaceModel  # noqa: E402
from toolbox.controllers.nmpc.run import SolvedBy  # noqa: E402
from toolbox.controllers.solvers import Fallback, SolverStatus  # noqa: E402


def _two_by_two(y, u, xp):  # y(t+1) from y(t), y(t-1), y(t-2) and u(t-1), u(t-2) (delay 1), two channels each
    return [0.5 * y[0][0] + 0.1 * y[1][1] - 0.05 * y[2][0] + u[0][0] + 0.2 * u[1][1],
            0.4 * y[0][1] + 0.1 * y[2][1] + 0.3 * u[0][1] - 0.1 * u[1][0]]


def _history(steps, B, channels, base):
    """Distinct values per time, row and channel: base + 10 t + row + channel / 10."""
    t = np.arange(steps + 1)[:, None, None]
    b = np.arange(B)[None, :, None]
    c = np.arange(channels)[None, None, :]
    return base + 10.0 * t + b + 0.1 * c


# -- the parameter rows --------------------------------------------------------------------

@pytest.mark.parametrize("t", [1, 4])
def test_the_parameter_rows_of_two_channels_hold_each_rows_histories_and_the_reference(t):
    """Two outputs, two inputs, three output lags, two input lags, delay 1: each row's p is
    y(t), y(t-1), y(t-2) (each sample's two channels; a time before 0 reads time 0), u(t-1),
    u(t-2) (likewise), then y*(t+2 ... t+N+1) channel by channel."""
    N, d, B = 3, 1, 2
    model = FunctionModel(function=_two_by_two, output_lags=3, input_lags=2, delay=d, n_outputs=2, n_inputs=2)
    run = NMPCLaw(model=model, N=N, q=1.0, w=0.1, solver="ipopt").start(B, 8, 2, 2)
    y_hat, u = _history(8, B, 2, 100.0), _history(9, B, 2, 500.0)
    y_star = np.column_stack([np.arange(20.0), -np.arange(20.0) - 0.5])
    run.step(t, y_hat, np.zeros_like(y_hat), u, y_star)
    P = run.sv.P
    assert P.shape == (B, 3 * 2 + 2 * 2 + N * 2)
    for b in range(B):
        ys = [y_hat[max(t - i, 0), b] for i in range(3)]
        us = [u[max(t - 1 - i, 0), b] for i in range(2)]
        ref = [y_star[t + d + 1:t + d + N + 1, c] for c in range(2)]
        np.testing.assert_array_equal(P[b], np.concatenate(ys + us + ref))


def test_the_parameter_rows_of_one_channel_end_with_the_stage_parameters_of_the_window():
    """The switching paper model (four output lags, three input lags, one 0/1 stage parameter per
    stage, 1 after switch_time): at t = 2 p is y(2), y(1), y(0), y(0), u(1), u(0), y*(3 ... 5) and
    the stage parameters of times 2, 3, 4 — 0, 1, 1 with switch_time 2."""
    N, t, B = 3, 2, 2
    law = NMPCLaw(model=PaperModel(switching=True, switch_time=2), N=N, q=1.0, w=0.1, solver="ipopt")
    run = law.start(B, 6)
    y_hat, u = _history(6, B, 1, 0.25)[..., 0], _history(7, B, 1, 0.5)[..., 0] / 100.0
    y_star = 0.01 * np.arange(12.0)
    out = run.step(t, y_hat, np.zeros_like(y_hat), u, y_star)
    assert out.shape == (B,)
    for b in range(B):
        expected = [y_hat[2, b], y_hat[1, b], y_hat[0, b], y_hat[0, b], u[1, b], u[0, b], 0.03, 0.04, 0.05,
                    0.0, 1.0, 1.0]
        np.testing.assert_array_equal(run.sv.P[b], expected)


def _mimo(x, u, xp):  # two states, two inputs: a stable coupled chain
    return [0.8 * x[0] + 0.1 * x[1] + 0.5 * u[0], -0.2 * x[0] + 0.6 * x[1] + 0.3 * u[1] - 0.1 * u[0]]


def _mimo_out(x, xp):
    return [x[0] + 0.5 * x[1], x[1] * x[1]]


def test_a_state_space_models_measurement_is_the_filters_estimate_from_the_input_that_acted():
    """Two states, two outputs, two inputs, delay 1: at each step the measurement section is the
    extended Kalman filter's x_hat(t), corrected with y_hat(t) and predicted with u(t-2) (the
    input that acted with the delay; before time 0, time 0), and the run records the filter's
    innovation with a channel axis, NaN before the first step. The past-input section holds
    u(t-1)."""
    from toolbox.controllers.nmpc.statespace import KalmanRun, trace_state_space

    model = StateSpaceModel(transition=_mimo, output=_mimo_out, nx=2, n_inputs=2, n_outputs=2, delay=1,
                            x0=(0.3, -0.2))
    B, steps = 2, 6
    run = NMPCLaw(model=model, N=2, q=1.0, w=0.1, solver="ipopt").start(B, steps, 2, 2)
    reference = KalmanRun(model, *trace_state_space(model), B)
    y_hat = 0.01 * _history(steps, B, 2, 3.0)
    u = 0.01 * _history(steps + 1, B, 2, -40.0)
    for t in range(1, 5):
        run.step(t, y_hat, np.zeros_like(y_hat), u, np.zeros((steps + 4, 2)))
        x_hat = reference.correct(u[max(t - 2, 0)], y_hat[t]).copy()
        np.testing.assert_array_equal(run.sv.P[:, :2], x_hat)
        np.testing.assert_array_equal(run.sv.P[:, 2:4], u[t - 1])
        np.testing.assert_array_equal(run.innovation[t], reference.innovation)
        assert np.abs(x_hat - np.asarray(model.x0)).min() > 1e-3  # the filter moved: a wrong input would show
    assert run.innovation.shape == (steps + 1, B, 2)
    assert np.isnan(run.innovation[0]).all() and np.isnan(run.innovation[5:]).all()
    assert set(run.signals()) >= {"ekf_innovation"}


def test_with_state_feedback_the_measurement_is_the_received_state_and_no_filter_runs():
    """state_feedback: the measurement section is y_hat(t) itself (the plant's outputs are its
    states); the run keeps no filter and records no innovation."""
    model = StateSpaceModel(transition=_mimo, output=lambda x, xp: [x[0], x[1]], nx=2, n_inputs=2, n_outputs=2,
                            state_feedback=True)
    run = NMPCLaw(model=model, N=2, q=1.0, w=0.1, solver="ipopt").start(2, 5, 2, 2)
    y_hat, u = _history(5, 2, 2, 0.5) / 100.0, _history(6, 2, 2, -0.5) / 100.0
    run.step(3, y_hat, np.zeros_like(y_hat), u, np.zeros((10, 2)))
    np.testing.assert_array_equal(run.sv.P[:, :2], y_hat[3])
    np.testing.assert_array_equal(run.sv.P[:, 2:4], u[2])
    assert run.kalman is None and "ekf_innovation" not in run.signals()


def test_a_step_where_every_row_has_non_finite_data_holds_every_row():
    """No live row: the batched call still runs (on dummy data), nothing is divided by zero
    live rows, and every row holds u(t-1), recorded as skipped and held."""
    law = NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, q=1.0, w=0.1, solver="sqp")
    run = law.start(2, 4)
    y_hat, u = np.full((5, 2), np.nan), np.zeros((6, 2))
    u[1] = (0.25, -0.5)
    out = run.step(2, y_hat, np.zeros_like(y_hat), u, np.ones(10))
    np.testing.assert_array_equal(out, [0.25, -0.5])
    s = run.signals()
    assert (s["solver_status"][2] == SolverStatus.SKIPPED).all() and (s["fallback"][2] == Fallback.HOLD).all()
    assert np.isnan(s["solve_time"][2]).all() and (s["solver_iterations"][2] == -1).all()
    assert (s["solver_method"][2] == SolvedBy.NONE).all()


def test_an_integer_input_history_gives_the_same_float_inputs():
    """u(t-1) is read as floats: with a history of integer zeros the applied input is the float
    one of the same history in floats (not truncated to an integer), held or solved."""
    law = NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, q=1.0, w=0.1, solver="ipopt")
    y_hat = np.array([[0.0], [0.0], [0.1], [np.nan]])
    outs = {}
    for dtype in (int, float):
        run = law.start(1, 3)
        u = np.zeros((5, 1), dtype=dtype)
        outs[dtype] = [run.step(t, y_hat, np.zeros_like(y_hat), u, np.ones(8)) for t in (2, 3)]
    np.testing.assert_array_equal(outs[int], outs[float])
    assert not float(outs[int][0][0]).is_integer() and outs[int][1][0] == 0.0  # a fractional move solved, u(2) held


def test_a_projected_solution_is_recorded_on_its_own_row_only():
    """Two rows; after the batched solve row 0's first planned input is set to 5 (above u_max = 1):
    row 0 applies 1.0 and records PROJECTED, keeping its plan as solved; row 1, inside the bounds,
    applies its own solution and records NONE."""
    law = NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, q=1.0, w=0.1, u_min=-1.0,
                  u_max=1.0, solver="sqp")
    run = law.start(2, 3)
    solve = run.sv.solve

    def solve_then_break_row_0():
        solve()
        run.sv.X[0, 0] = 5.0

    run.sv.solve = solve_then_break_row_0
    y_hat, u = np.array([[0.0, 0.0], [0.0, 0.0], [0.9, 0.95]]), np.zeros((4, 2))
    out = run.step(2, y_hat, np.zeros_like(y_hat), u, np.ones(6))
    assert out[0] == 1.0 and run.plans[0, 0] == 5.0
    assert -1.0 < out[1] < 1.0 and out[1] == run.plans[1, 0] and out[1] != 0.0
    np.testing.assert_array_equal(run.signals()["fallback"][2], [Fallback.PROJECTED, Fallback.NONE])


def test_a_dense_law_runs_its_condensed_qp_for_the_batch():
    """solver="dense" on a linear model: the run solves the batch with the condensed QP's batch
    solver, and each row's applied input is the NLP's optimum (IPOPT at a tight tolerance, to 1e-7),
    one row inside the bounds and one at u_max."""
    from toolbox.controllers.nmpc.dense import DenseBatchSolver

    model = FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * y[1] + 0.5 * u[0], output_lags=2)
    kw = dict(model=model, N=3, q=1.0, w=0.1, u_min=-1.0, u_max=1.0)
    dense = NMPCLaw(solver="dense", **kw).start(2, 3)
    ipopt = NMPCLaw(solver="ipopt", solver_options={"ipopt.tol": 1e-12}, **kw).start(2, 3)
    assert isinstance(dense.sv, DenseBatchSolver) and dense.sv.B == 2
    y_hat, u = np.array([[0.0, 0.0], [0.2, -3.0], [0.3, -2.0]]), np.zeros((4, 2))
    got, expected = (run.step(2, y_hat, np.zeros_like(y_hat), u, np.full(6, 0.5)) for run in (dense, ipopt))
    np.testing.assert_allclose(got, expected, atol=1e-7)
    assert abs(got[0]) < 0.9 and got[1] == 1.0  # one row free, one at its bound
    np.testing.assert_array_equal(dense.signals()["solver_method"][2], [SolvedBy.PRIMARY, SolvedBy.PRIMARY])


class _MapSpy:
    """A CasADi Function standing in for the primary solve: records how it is mapped."""

    def __init__(self, fn):
        self.fn, self.maps = fn, []

    def map(self, *args):
        self.maps.append(args)
        return self.fn.map(*args)

    def buffer(self):
        return self.fn.buffer()


@pytest.mark.parametrize("threads, batch, expected", [(1, 3, [(3, "serial")]), (2, 3, [(3, "thread", 2)]),
                                                       (4, 3, [(3, "thread", 3)]), (2, 1, [])])
def test_the_batch_is_mapped_over_the_laws_threads(threads, batch, expected):
    """sqp maps its solve over the batch: serially with one thread, with CasADi's thread map over
    min(threads, B) threads otherwise, and not at all for one realization."""
    import copy

    from toolbox.controllers.nmpc.run import NMPCRun

    law = NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, solver="sqp", threads=threads)
    solvers = copy.copy(law._solvers)
    solvers.primary = spy = _MapSpy(law._solvers.primary)
    NMPCRun(law, solvers, batch, 3)
    assert spy.maps == expected
