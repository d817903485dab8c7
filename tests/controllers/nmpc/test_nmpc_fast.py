"""NMPC's fast paths: SQP and RTI against IPOPT, batched solving, the warm start, the fallbacks."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import toolbox
from toolbox import scenarios
from toolbox.controllers import NMPC
from toolbox.controllers.nmpc.law import FunctionModel
from toolbox.controllers.nmpc.problem import shift_indices
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.nmpc.solver import BatchSolver
from toolbox.controllers.solvers import Fallback, SolverStatus


def short(scenario, steps=120):
    return dataclasses.replace(scenario, steps=steps)


@pytest.fixture(scope="module")
def disturbed():
    return short(scenarios.paper(disturbance=True))


@pytest.fixture(scope="module")
def ipopt_run(disturbed):
    return toolbox.simulate(disturbed, NMPC.oracle(solver="ipopt"), seeds=[0, 1, 2])


def cost(res, w=0.1):
    e = res.y_star[:, 6:] - res.y[:, 6:]
    du = np.diff(res.u[:, 4:], axis=1)
    return (e**2).sum(axis=1) + w * (du**2).sum(axis=1)


@pytest.mark.parametrize("kw", [dict(solver="sqp"), dict(solver="sqp", qpsol="qrqp"), dict(solver="sqp", batch="loop")],
                         ids=["daqp", "qrqp", "loop"])
def test_sqp_reaches_ipopts_closed_loop(disturbed, ipopt_run, kw):
    res = toolbox.simulate(disturbed, NMPC.oracle(**kw), seeds=[0, 1, 2])
    # Measured: |u - u_ipopt| <= 1e-7 here (3.9e-4 at one transient step in 20 000 of the study,
    # another local solution); the closed-loop cost equal to 1e-6.
    np.testing.assert_allclose(res.u, ipopt_run.u, atol=1e-4)
    np.testing.assert_allclose(cost(res), cost(ipopt_run), rtol=1e-6)
    s = res.signals
    assert np.all(s["solver_method"][:, 5:] == SolvedBy.PRIMARY)  # no IPOPT rescue was needed
    assert np.all(s["solver_status"][:, 5:] == SolverStatus.OPTIMAL)
    assert np.all(s["fallback"][:, 5:] == Fallback.NONE)
    iterations = s["solver_iterations"][:, 5:]
    if kw.get("batch") == "loop":
        assert iterations.min() >= 0 and iterations.max() <= 5
    else:
        assert np.all(iterations == -1)  # a mapped sqpmethod reports none


def test_rti_is_one_qp_per_step_after_a_converged_start(disturbed, ipopt_run):
    res = toolbox.simulate(disturbed, NMPC.oracle(solver="rti"), seeds=[0, 1, 2])
    s = res.signals
    assert np.all(s["solver_method"][:, 5] == SolvedBy.START)
    assert np.all(s["solver_method"][:, 6:] == SolvedBy.PRIMARY)
    assert np.all(s["solver_iterations"][:, 6:] == 1)
    # One QP per step lags the converged solution at the jumps: measured 0.034 in u at most,
    # and a closed-loop cost within 0.02 % of IPOPT's on these runs.
    gap = np.abs(res.u - ipopt_run.u).max()
    assert 1e-4 < gap < 0.1
    np.testing.assert_allclose(cost(res), cost(ipopt_run), rtol=2e-3)


@pytest.mark.parametrize("kw", [dict(solver="sqp"), dict(solver="sqp", threads=2), dict(solver="sqp", batch="loop"),
                                dict(solver="rti"), dict(solver="ipopt")],
                         ids=["sqp-map", "sqp-threads", "sqp-loop", "rti", "ipopt"])
def test_batch_equals_each_realization_alone_bit_for_bit(disturbed, kw):
    seeds = [0, 1, 2, 3]
    ctrl = NMPC.oracle(**kw)
    batch = toolbox.simulate(disturbed, ctrl, seeds=seeds)
    alone = [toolbox.simulate(disturbed, ctrl, seeds=[s]) for s in seeds]
    np.testing.assert_array_equal(batch.u, np.vstack([r.u for r in alone]))
    for name in ("solver_status", "solver_iterations", "fallback", "solver_method"):
        np.testing.assert_array_equal(batch.signals[name], np.vstack([r.signals[name] for r in alone]))
    assert not np.array_equal(batch.u[0], batch.u[1])  # different attack realizations


def test_failed_solves_are_rescued_by_ipopt(disturbed):
    # One SQP iteration is too few at the reference jumps: those rows go to IPOPT.
    res = toolbox.simulate(disturbed, NMPC.oracle(solver="sqp", solver_options={"max_iter": 1}), seeds=[0, 1])
    by, fb = res.signals["solver_method"][:, 5:], res.signals["fallback"][:, 5:]
    assert (by == SolvedBy.IPOPT).sum() >= 4 and (by == SolvedBy.PRIMARY).sum() > 100
    assert np.all((by == SolvedBy.IPOPT) | (by == SolvedBy.PRIMARY)) and np.all(fb == Fallback.NONE)
    plain = toolbox.simulate(disturbed, NMPC.oracle(solver="sqp", solver_options={"max_iter": 1},
                                                    ipopt_fallback=False), seeds=[0, 1])
    failed = plain.signals["solver_status"][:, 5:] == SolverStatus.ITERATION_LIMIT
    assert failed.any() and np.isin(plain.signals["fallback"][:, 5:][failed], [Fallback.PLAN, Fallback.HOLD]).all()


def test_rows_with_nan_do_not_get_stale_results():
    """A serial map stops at a failing instance and leaves later columns with the previous
    call's outputs: the batch solver must re-solve row by row."""
    model = FunctionModel(lambda y, u, xp: 0.5 * y[0] + u[0] + 1e-9 * xp.log(3.0 - y[1]), output_lags=2, input_lags=1)
    for solver in ("sqp", "rti"):
        law = NMPC(model=model, N=5, w=0.1, u_min=-10, u_max=10, solver=solver).law
        sv = BatchSolver(law._solvers, 6)
        sv.P[:] = np.random.default_rng(1).uniform(-1, 1, sv.P.shape)
        sv.solve()
        sv.P[[1, 4], 1] = 5.0  # log(3 - 5): NaN in rows 1 and 4 only
        sv.P[:, 2] += 0.5
        sv.solve()
        np.testing.assert_array_equal(sv.ok, [True, False, True, True, False, True])
        one = BatchSolver(law._solvers, 1)
        for b in (0, 2, 3, 5):
            one.X0[0], one.P[0], one.LX0[0], one.LG0[0] = sv.X0[b], sv.P[b], sv.LX0[b], sv.LG0[b]
            one.solve()
            np.testing.assert_array_equal(one.X[0], sv.X[b])


def _drive(ctrl, steps, y_star, after=None):
    """Run a law by hand on the paper plant; ``after(t, run, u)`` is called after each step."""
    run = ctrl.start(1, steps)
    y, u = np.zeros((steps + 2, 1)), np.zeros((steps + 2, 1))
    for t in range(5, steps + 1):
        u[t] = run.step(t, y[: steps + 1], np.zeros((steps + 1, 1)), u, y_star)
        if after is not None:
            after(t, run, u)
        y[t + 1] = toolbox.plants.PaperPlant().step(t, y, u)
    return run, u


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_the_start_point_is_the_previous_plan_shifted(solver):
    """After a solved step the next start is the plan moved one stage ahead, the last stage
    repeated (inputs and predicted outputs alike); after a failed step, two stages."""
    N, steps, bad = 4, 40, 30
    y_star = np.where(np.arange(steps + N + 2) < 20, 2.0, -1.0)
    y_star[bad] = np.nan  # every window that contains it fails
    seen = {}

    def record(t, run, u):
        seen[t] = (run.plans[0].copy(), run.start_point[0].copy(), run.age[0])

    ctrl = NMPC.oracle(N=N, solver=solver, ipopt_fallback=False)
    _drive(ctrl, steps, y_star, record)
    for t in (12, 20, 21, bad - N):
        plan, start = seen[t - 1][0], seen[t][1]
        np.testing.assert_array_equal(start[:N - 1], plan[1:N])  # the inputs, then the predicted outputs
        np.testing.assert_array_equal(start[N - 1], plan[N - 1])
        np.testing.assert_array_equal(start[N:2 * N - 1], plan[N + 1:2 * N])
        assert not np.allclose(start, plan)  # the shift moved something
    # bad - N failed (the plan is one step old): the start of bad - N + 1 is shifted twice.
    assert seen[bad - N][2] == 1
    plan = seen[bad - N - 1][0]
    np.testing.assert_array_equal(seen[bad - N + 1][1], plan[shift_indices(plan.size, N)[2]])
    np.testing.assert_array_equal(seen[bad - N + 1][1][:N - 2], plan[2:N])


@pytest.mark.parametrize("solver", ["sqp", "ipopt", "rti"])
def test_the_raw_solution_keeps_du_max(solver):
    """The NLP holds |Δu| <= du_max itself: the plans as solved (before any clip) keep it."""
    du_max, N, steps = 0.5, 6, 60
    y_star = np.where(np.arange(steps + N + 2) < 30, 3.0, -3.0)
    worst = []

    def record(t, run, u):
        if run.signals()["solver_status"][t, 0] == SolverStatus.OPTIMAL:
            steps_ = np.diff(np.concatenate([u[t - 1], run.plans[0, :N]]))
            worst.append(np.abs(steps_).max())

    _drive(NMPC.oracle(N=N, du_max=du_max, solver=solver), steps, y_star, record)
    assert len(worst) == steps - 4
    assert max(worst) <= du_max + 1e-6
    assert max(worst) >= du_max - 1e-6  # the bound is active: without it in the NLP it would be broken


@pytest.mark.parametrize("solver", ["sqp", "ipopt", "rti"])
def test_the_hold_fallback_keeps_the_bounds(solver):
    """u(4) = 0 lies below u_min = 1 by more than du_max = 0.1: the first NLP is infeasible and
    the hold moves u into [u_min, u_max] (the absolute bounds win over the rate limit)."""
    sc = short(scenarios.ideal(scenarios.paper()), 30)
    res = toolbox.simulate(sc, NMPC.nominal(u_min=1.0, u_max=2.0, du_max=0.1, N=3, solver=solver), seeds=[0])
    applied = res.u[0, sc.first_step:]
    assert np.all(applied >= 1.0 - 1e-9) and np.all(applied <= 2.0 + 1e-9)
    s = res.signals
    assert s["fallback"][0, 5] == Fallback.HOLD and not SolverStatus(s["solver_status"][0, 5]).solved
    assert np.all(s["fallback"][0, 6:] == Fallback.NONE)  # feasible from then on


def test_pickled_controllers_rebuild_their_solvers(disturbed):
    ctrl = NMPC.oracle(solver="sqp", N=5)
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone == ctrl
    a = toolbox.simulate(short(disturbed, 30), ctrl, seeds=[0])
    b = toolbox.simulate(short(disturbed, 30), clone, seeds=[0])
    np.testing.assert_array_equal(a.u, b.u)
