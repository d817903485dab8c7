"""NMPC's run around its solves: realizations with non-finite data, cold starts, the fallbacks
on every shooting mode, and the solve-time records (with a clock that ticks one second per read)."""

from __future__ import annotations

import itertools
import types

import numpy as np
import pytest

import toolbox.controllers.nmpc.run as nmpc_run
from toolbox.controllers import NMPC
from toolbox.controllers.nmpc.law import FunctionModel, LTIModel
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.solvers import Fallback, SolverStatus

control = pytest.importorskip("control")

N = 3
#: A second-order model (ny = 2: the run checks two received outputs and one input for finiteness)
#: and a first-order one (ny = 1: one output and one input).
MODELS = {
    "second-order": LTIModel(control.tf([0.5, 0.25], [1.0, -1.1, 0.3], True)),
    "first-order": FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0], output_lags=1, input_lags=1),
}


def _drive(ctrl, rows, steps, y_star, received=lambda t, y: y, after=None):
    """Drive a run by hand from t = 5. The received output follows y(t+1) = 0.8 y(t) + 0.1 u(t)
    per row, then ``received(t, y)`` may change it; ``after(t, run)`` is called after each step.
    Returns the run, the inputs, the received outputs and the start point of every step."""
    run = ctrl.start(rows, steps)
    y_hat, u, y = np.zeros((steps + 1, rows)), np.zeros((steps + 2, rows)), np.zeros(rows)
    starts = {}
    for t in range(5, steps + 1):
        y_hat[t] = received(t, y.copy())
        u[t] = run.step(t, y_hat, np.zeros_like(y_hat), u, y_star)
        starts[t] = run.start_point.copy()
        if after is not None:
            after(t, run)
        y = 0.8 * y + 0.1 * u[t]
    return run, u, y_hat, starts


@pytest.mark.parametrize("model", MODELS.values(), ids=MODELS.keys())
def test_a_realization_with_non_finite_data_is_skipped_and_held_and_the_others_are_untouched(model):
    ctrl = NMPC(model=model, N=N, q=2.0, w=0.3, solver="ipopt")  # IPOPT reports its iterations
    bad_from, steps = 12, 25
    y_star = np.where(np.arange(steps + N + 3) < 15, 1.0, -1.0)

    def row_1_lost(t, y):
        if t >= bad_from:
            y[1] = np.nan
        return y

    run, u, _, _ = _drive(ctrl, 2, steps, y_star, row_1_lost)
    alone, u_alone, _, _ = _drive(ctrl, 1, steps, y_star)
    s = run.signals()
    np.testing.assert_array_equal(u[:, 0], u_alone[:, 0])  # the healthy row: as if alone
    lost, before = slice(bad_from, steps + 1), slice(5, bad_from)
    assert np.all(s["solver_status"][lost, 1] == SolverStatus.SKIPPED)
    assert np.all(s["fallback"][lost, 1] == Fallback.HOLD)
    assert np.all(np.isnan(s["solve_time"][lost, 1])) and np.all(s["solver_iterations"][lost, 1] == -1)
    assert np.all(s["solver_method"][lost, 1] == SolvedBy.NONE)
    assert np.all(u[lost, 1] == u[bad_from - 1, 1])  # held
    assert np.all(s["solver_status"][before, 1] == SolverStatus.OPTIMAL)
    assert np.all(s["fallback"][before, 1] == Fallback.NONE)
    assert np.all(s["solver_iterations"][5:, 0] >= 1)  # the live row keeps its own count
    np.testing.assert_array_equal(s["solver_iterations"][5:, 0], alone.signals()["solver_iterations"][5:, 0])


@pytest.mark.parametrize("shooting", ["multiple", "single"])
def test_a_start_without_a_plan_is_the_clipped_input_and_the_measurement_held(shooting):
    """A NaN in y* makes the N windows that contain it fail: the plan's next inputs for N - 1
    steps, then a hold; the first solve and the one after the hold start cold, every input
    u(t-1) clipped into the bounds and (multiple shooting) every lifted output y_hat(t)."""
    steps, lo, hi, bad = 30, 0.2, 0.9, 16
    ctrl = NMPC(model=MODELS["second-order"], N=N, q=2.0, w=0.3, u_min=lo, u_max=hi, du_max=0.3,
                shooting=shooting, solver="ipopt", ipopt_fallback=False)
    y_star = np.full(steps + N + 3, 0.5)
    y_star[bad] = np.nan
    plans = {}
    run, u, y_hat, starts = _drive(ctrl, 1, steps, y_star, received=lambda t, y: np.full(1, 0.3 + 0.01 * t),
                                   after=lambda t, run: plans.__setitem__(t, run.plans[0, :N].copy()))
    starts = {t: start[0] for t, start in starts.items()}
    fb = run.signals()["fallback"][:, 0]
    assert [fb[t] for t in range(bad - N, bad)] == [Fallback.PLAN] * (N - 1) + [Fallback.HOLD]
    last_plan = plans[bad - N - 1]
    np.testing.assert_array_equal(u[bad - N:bad - 1, 0], np.clip(last_plan[1:N], lo, hi))
    assert u[bad - 1, 0] == u[bad - 2, 0]
    assert fb[bad] == Fallback.NONE
    for t in (5, bad):  # the first step (u(4) = 0 is clipped up to 0.2) and the step after the hold
        np.testing.assert_array_equal(starts[t][:N], np.full(N, np.clip(u[t - 1, 0], lo, hi)))
        np.testing.assert_array_equal(starts[t][N:], np.full(starts[t].size - N, y_hat[t, 0]))
    assert starts[5][0] == lo
    assert starts[5].size == (2 * N if shooting == "multiple" else N)


class _Clock:
    """time.perf_counter for nmpc_run: one second later at every read."""

    def __init__(self):
        self.reads = itertools.count(100.0)

    def perf_counter(self):
        return float(next(self.reads))


@pytest.mark.parametrize("model", MODELS.values(), ids=MODELS.keys())
def test_the_solve_time_is_the_batched_calls_time_shared_by_the_live_realizations(monkeypatch, model):
    """sqp (no rescue needed): the step reads the clock twice around the one batched call, 1 s
    apart, shared by the live rows; a row with non-finite data gets no share (NaN), and the one
    live row left gets the whole second."""
    monkeypatch.setattr(nmpc_run, "time", types.SimpleNamespace(perf_counter=_Clock().perf_counter))
    ctrl = NMPC(model=model, N=N, q=2.0, w=0.3, solver="sqp")
    steps, bad_from = 12, 9
    y_star = np.full(steps + N + 3, 0.5)

    def row_1_lost(t, y):
        if t >= bad_from:
            y[1] = np.nan
        return y

    run, *_ = _drive(ctrl, 2, steps, y_star, row_1_lost)
    s = run.signals()
    assert np.all(s["solver_method"][5:, 0] == SolvedBy.PRIMARY)
    np.testing.assert_array_equal(s["solve_time"][5:bad_from], np.full((bad_from - 5, 2), 0.5))
    np.testing.assert_array_equal(s["solve_time"][bad_from:, 0], np.full(steps + 1 - bad_from, 1.0))
    assert np.isnan(s["solve_time"][bad_from:, 1]).all()


def test_the_solve_time_of_an_rti_start_adds_its_converged_solve(monkeypatch):
    """rti: the first step of each row is solved to convergence by sqpmethod after the batched
    call (one more second each on this clock); the steps after it are one shared call."""
    monkeypatch.setattr(nmpc_run, "time", types.SimpleNamespace(perf_counter=_Clock().perf_counter))
    ctrl = NMPC(model=MODELS["second-order"], N=N, q=2.0, w=0.3, solver="rti")
    run, *_ = _drive(ctrl, 2, 8, np.full(8 + N + 3, 0.5))
    s = run.signals()
    np.testing.assert_array_equal(s["solver_method"][5], [SolvedBy.START, SolvedBy.START])
    np.testing.assert_array_equal(s["solve_time"][5], [0.5 + 1.0, 0.5 + 1.0])
    np.testing.assert_array_equal(s["solver_method"][6:], np.full((3, 2), SolvedBy.PRIMARY))
    np.testing.assert_array_equal(s["solve_time"][6:], np.full((3, 2), 0.5))


def test_a_rescued_solve_adds_its_own_time_to_its_share(monkeypatch):
    """sqp limited to one iteration does not converge on the (nonlinear) paper model: IPOPT
    re-solves every row (one more clock second each, added to the row's share of the batched call)."""
    monkeypatch.setattr(nmpc_run, "time", types.SimpleNamespace(perf_counter=_Clock().perf_counter))
    ctrl = NMPC.nominal(N=N, u_min=-4.0, u_max=4.0, solver="sqp", solver_options={"max_iter": 1})
    y_star = np.where(np.arange(20 + N + 3) < 10, 1.0, -1.0)
    run, *_ = _drive(ctrl, 2, 20, y_star)
    s = run.signals()
    assert np.all(s["solver_method"][5:] == SolvedBy.IPOPT)
    np.testing.assert_array_equal(s["solve_time"][5:], np.full((16, 2), 0.5 + 1.0))


def test_a_solution_outside_the_bounds_is_projected_and_recorded():
    """IPOPT told to relax its bounds by 5 % returns inputs just outside [u_min, u_max]: the run
    applies them clipped onto the bound and records PROJECTED; inside the bounds, NONE."""
    lo, hi = -0.5, 0.5
    ctrl = NMPC(model=MODELS["second-order"], N=N, q=2.0, w=0.3, u_min=lo, u_max=hi, solver="ipopt",
                solver_options={"ipopt.bound_relax_factor": 0.05})
    y_star = np.where(np.arange(30 + N + 3) < 18, 3.0, 0.0)  # saturating, then inside the bounds
    raw = {}  # the first planned input as solved, before the clip
    run, u, *_ = _drive(ctrl, 1, 30, y_star, after=lambda t, run: raw.__setitem__(t, run.plans[0, 0]))
    fb = run.signals()["fallback"][:, 0]
    outside = {t for t in raw if raw[t] > hi + 1e-6 or raw[t] < lo - 1e-6}
    assert outside and len(outside) < len(raw)
    for t in raw:
        if t in outside:
            assert fb[t] == Fallback.PROJECTED and u[t, 0] == np.clip(raw[t], lo, hi)
        else:
            assert fb[t] == Fallback.NONE and lo <= u[t, 0] <= hi


def _shifted(v, k):
    """v, a sequence of blocks of N stages, with every block started k stages later (the last
    stage repeated): a plan moved k steps ahead."""
    blocks = np.asarray(v).reshape(-1, N)
    return blocks[:, np.minimum(np.arange(N) + k, N - 1)].reshape(-1)


@pytest.mark.parametrize("solver", ["ipopt", "rti"])
def test_each_row_starts_from_its_own_plan_and_multipliers_shifted_by_its_own_age(solver):
    """Two rows; after t = 10 row 1's previous input is pushed to u = 5 (outside u_max = 0.9 by
    more than du_max) for four steps, so its NLPs are infeasible: plan, plan, hold, then cold
    starts, while row 0 keeps solving. Every start point (primal and both multipliers) is the
    row's last plan shifted by its age + 1, or the cold start (u(t-1) clipped, y_hat(t) held,
    multipliers 0); rti solves the cold rows to convergence while row 0 keeps its one-QP steps, and
    row 0's inputs are bit for bit those of a run of row 0 alone."""
    lo, hi, du = -0.9, 0.9, 0.3
    ctrl = NMPC(model=MODELS["second-order"], N=N, q=2.0, w=0.3, u_min=lo, u_max=hi, du_max=du, solver=solver,
                ipopt_fallback=False)
    steps = 20
    y_star = np.where(np.arange(steps + N + 3) < 8, 3.0, -3.0)  # out of reach: the input bounds bind

    def drive(rows):
        run = ctrl.start(rows, steps)
        sv = run.sv
        y_hat, u, y = np.zeros((steps + 1, rows)), np.zeros((steps + 2, rows)), np.zeros(rows)
        seen = {}
        for t in range(5, steps + 1):
            y_hat[t] = y
            age_before = run.age.copy()
            u[t] = run.step(t, y_hat, np.zeros_like(y_hat), u, y_star)
            seen[t] = dict(age=age_before, X0=sv.X0.copy(), LX0=sv.LX0.copy(), LG0=sv.LG0.copy(),
                           plans=run.plans.copy(), lam_x=run.lam_x.copy(), lam_g=run.lam_g.copy())
            y = 0.8 * y + 0.1 * u[t]
            if rows > 1 and 10 <= t <= 13:
                u[t, 1] = 5.0
        return run, sv, y_hat, u, seen

    run, sv, y_hat, u, seen = drive(2)
    np.testing.assert_array_equal(u[:, 0], drive(1)[3][:, 0])
    fb = run.signals()["fallback"]
    assert list(fb[11:16, 1]) == [Fallback.PLAN, Fallback.PLAN, Fallback.HOLD, Fallback.HOLD, Fallback.NONE]
    assert np.all(fb[5:, 0] == Fallback.NONE)
    n_starts = {"warm": 0, "cold": 0}
    for t in range(6, steps + 1):
        prev = seen[t - 1]
        for b in range(2):
            age = seen[t]["age"][b]
            if age >= 0:
                k = age + 1
                expected = (_shifted(prev["plans"][b], k), _shifted(prev["lam_x"][b], k), _shifted(prev["lam_g"][b], k))
                n_starts["warm"] += 1
            else:
                cold_u = np.clip(u[t - 1, b], lo, hi)
                expected = (np.concatenate([np.full(N, cold_u), np.full(N, y_hat[t, b])]), 0.0, 0.0)
                n_starts["cold"] += 1
            np.testing.assert_array_equal(seen[t]["X0"][b], expected[0])
            np.testing.assert_array_equal(seen[t]["LX0"][b], np.broadcast_to(expected[1], sv.LX0[b].shape))
            np.testing.assert_array_equal(seen[t]["LG0"][b], np.broadcast_to(expected[2], sv.LG0[b].shape))
    assert n_starts["cold"] == 2 and seen[12]["age"].tolist() == [0, 1]  # mixed ages and cold rows were met
    for name in ("LX0", "LG0"):  # the multipliers handed on are those of binding bounds
        assert max(np.abs(seen[t][name][0]).max() for t in seen) > 1e-3


def test_the_records_have_their_documented_types_and_shapes():
    """Time-major (steps + 1, B) records: int8 status, fallback and solver method, int32
    iterations, float solve time; the state-space run adds its float innovations."""
    from toolbox.controllers.nmpc.law import StateSpaceModel

    model = StateSpaceModel(transition=lambda x, u, xp: [0.8 * x[0] + 0.1 * u], output=lambda x, xp: x[0], nx=1)
    for ctrl in (NMPC(model=MODELS["first-order"], N=N), NMPC(model=model, N=N)):
        run, *_ = _drive(ctrl, 2, 9, np.full(9 + N + 3, 0.5))
        s = run.signals()
        types_ = {k: v.dtype for k, v in s.items()}
        assert types_ | {"ekf_innovation": np.float64} == {
            "solver_status": np.int8, "fallback": np.int8, "solver_method": np.int8, "solver_iterations": np.int32,
            "solve_time": np.float64, "ekf_innovation": np.float64}
        assert all(v.shape == (10, 2) for v in s.values())
    assert np.isnan(s["ekf_innovation"][:5]).all() and np.isfinite(s["ekf_innovation"][5:]).all()


def test_the_ipopt_rescue_starts_where_the_failed_solve_started():
    """The rescue gets the failed solve's start: its primal point, parameters and both shifted
    multipliers (warm-starting IPOPT's bound multipliers matters when bounds are active)."""
    ctrl = NMPC.nominal(N=N, u_min=-1.0, u_max=1.0, du_max=0.5, solver="sqp", solver_options={"max_iter": 1})
    run = ctrl.start(2, 12)
    calls = []
    solve = run.rescue.solve

    def spy(x0, p, lam_x0, lam_g0):
        calls.append((x0.copy(), p.copy(), np.array(lam_x0, dtype=float), np.array(lam_g0, dtype=float),
                      run.sv.X0.copy(), run.sv.P.copy(), run.sv.LX0.copy(), run.sv.LG0.copy()))
        return solve(x0, p, lam_x0, lam_g0)

    run.rescue.solve = spy
    y_hat, u = np.zeros((13, 2)), np.zeros((14, 2))
    y_star = np.full(12 + N + 3, 3.0)
    for t in range(5, 13):
        y_hat[t] = [0.1 * t, -0.1 * t]
        u[t] = run.step(t, y_hat, np.zeros_like(y_hat), u, y_star)
    assert len(calls) == 2 * 8  # every row, every step (one sqp iteration never converges here)
    for i, (x0, p, lx, lg, X0, P, LX0, LG0) in enumerate(calls):
        b = i % 2
        np.testing.assert_array_equal(x0, X0[b])
        np.testing.assert_array_equal(p, P[b])
        np.testing.assert_array_equal(lx, LX0[b])
        np.testing.assert_array_equal(lg, LG0[b])
    assert np.abs(calls[-1][6]).max() > 0  # the bound multipliers it hands on are not all zero


@pytest.mark.parametrize("warm_start", [True, False])
def test_the_ipopt_rescue_is_ipopt_with_the_laws_warm_start_setting(warm_start):
    """Each rescued plan is, bit for bit, what IPOPT built with the toolbox's options for the law's
    warm_start setting returns from the same start (with warm_start: IPOPT_WARM_START's
    warm_start_init_point, bound pushes and mu_init)."""
    from toolbox.controllers.nmpc.solver import SingleSolver, build_nlpsol

    ctrl = NMPC.nominal(N=N, u_min=-1.0, u_max=1.0, du_max=0.5, solver="sqp", solver_options={"max_iter": 1},
                        warm_start=warm_start)
    pb = ctrl.law._solvers.pb
    reference = SingleSolver(build_nlpsol(pb, "ipopt", qpsol="daqp", tol=1e-6, warm_start=warm_start, options={}), pb)
    run = ctrl.start(1, 10)
    rescued = []
    solve = run.rescue.solve

    def check(x0, p, lam_x0, lam_g0):
        out = solve(x0, p, lam_x0, lam_g0)
        reference.solve(x0, p, lam_x0, lam_g0)
        rescued.append(np.array_equal(run.rescue.x, reference.x))
        return out

    run.rescue.solve = check
    y_hat, u = np.zeros((11, 1)), np.zeros((12, 1))
    for t in range(5, 11):
        y_hat[t] = 0.1 * t
        u[t] = run.step(t, y_hat, np.zeros_like(y_hat), u, np.full(10 + N + 3, 3.0))
    assert len(rescued) == 6 and all(rescued)
