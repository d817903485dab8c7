"""NMPC (CasADi + real IPOPT): tracking, bounds, determinism, warm start, failures, validation."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import toolbox
from toolbox import scenarios
from toolbox.controllers import NMPC, controller_from_mapping
from toolbox.controllers.nmpc.law import FunctionModel, PaperModel
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import ParameterError
from toolbox.network import Receiver
from toolbox.serialization import from_dict, to_dict


def short(scenario, steps=150):
    return dataclasses.replace(scenario, steps=steps)


@pytest.fixture(scope="module")
def ideal_full():
    """The paper's scenario (T = 1000, both regimes) on an ideal network."""
    return scenarios.ideal(scenarios.paper())


@pytest.fixture(scope="module")
def oracle_run(ideal_full):
    return toolbox.simulate(ideal_full, NMPC.oracle(), seeds=[0])


def test_oracle_tracks_the_paper_reference(oracle_run, ideal_full):
    # Measured MAE 0.052 (dominated by the six reference jumps of up to 10); the bound
    # 0.1 leaves room for platform differences in IPOPT's iterates.
    m = oracle_run.metrics()
    assert not oracle_run.diverged.any()
    assert m.mae[0] < 0.1
    # What a model buys and what a wrong one costs: the nominal model (first regime only)
    # on the same run is at least five times worse (measured: about 1.0 against 0.05).
    nominal = toolbox.simulate(ideal_full, NMPC.nominal(), seeds=[0]).metrics()
    assert nominal.mae[0] > 5 * m.mae[0]


def test_every_step_solved_and_recorded(oracle_run):
    s = oracle_run.signals
    first = 5
    assert np.all(s["solver_status"][:, first:] == SolverStatus.OPTIMAL)
    assert np.all(s["fallback"][:, first:] == Fallback.NONE)
    assert np.all(np.isfinite(s["solve_time"][:, first:])) and np.all(s["solve_time"][:, first:] > 0)
    # Before the first computed input nothing is solved.
    assert np.all(s["solver_status"][:, :first] == SolverStatus.NOT_SOLVED)
    assert np.all(np.isnan(s["solve_time"][:, :first])) and np.all(s["solver_iterations"][:, :first] == -1)


def test_inputs_stay_within_active_bounds():
    # Bounds tight enough to be active: y* = -5 needs u near -2.5 in the first regime.
    ctrl = NMPC.oracle(u_min=-2.0, u_max=2.0, du_max=1.0)
    res = toolbox.simulate(short(scenarios.paper()), ctrl, seeds=[0, 1])
    u = res.u[:, 5:]
    du = np.diff(res.u[:, 4:], axis=1)
    assert u.min() == pytest.approx(-2.0) and u.max() == pytest.approx(2.0)  # active
    assert u.min() >= -2.0 and u.max() <= 2.0
    assert np.abs(du).max() <= 1.0 + 1e-12  # one rounding of u(t-1) + du_max
    assert np.abs(du).max() == pytest.approx(1.0)


def test_same_seed_same_results_and_batch_is_per_realization():
    sc, ctrl = short(scenarios.paper(disturbance=True)), NMPC.oracle()
    a = toolbox.simulate(sc, ctrl, seeds=[3, 4])
    b = toolbox.simulate(sc, ctrl, seeds=[3, 4])
    alone = toolbox.simulate(sc, ctrl, seeds=[4])
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.signals["solver_iterations"], b.signals["solver_iterations"])
    # A realization's solves do not depend on the others in the batch.
    np.testing.assert_array_equal(a.u[1], alone.u[0])
    assert not np.array_equal(a.u[0], a.u[1])  # different attack realizations


def test_model_sees_received_measurements():
    # Under DoS with hold-last compensation the received output differs from y, and
    # NMPC's inputs differ from the ideal network's: it uses y_hat, not y.
    sc = short(scenarios.paper())
    res = toolbox.simulate(sc, NMPC.oracle(), seeds=[0])
    ideal = toolbox.simulate(scenarios.ideal(sc), NMPC.oracle(), seeds=[0])
    assert np.any(res.y_received != res.y)
    assert not np.allclose(res.u, ideal.u)


@pytest.mark.parametrize("solver, batch", [("ipopt", "map"), ("sqp", "loop")])
def test_warm_start_cuts_iterations(solver, batch):
    sc = short(scenarios.ideal(scenarios.paper()))
    kw = dict(solver=solver, batch=batch)
    warm = toolbox.simulate(sc, NMPC.oracle(**kw), seeds=[0]).signals["solver_iterations"][0, 5:]
    cold = toolbox.simulate(sc, NMPC.oracle(warm_start=False, **kw), seeds=[0]).signals["solver_iterations"][0, 5:]
    assert np.all(warm >= 0) and np.all(cold >= 0)
    # Measured means: IPOPT 2.2 against 5.3, SQP 0.46 against 0.90 (in steady state the cold
    # guess, u(t-1) and y(t) held, is optimal too: SQP then stops at once either way).
    assert np.mean(warm) < 0.75 * np.mean(cold)


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_single_and_multiple_shooting_agree(solver):
    sc = short(scenarios.ideal(scenarios.paper()))
    ms = toolbox.simulate(sc, NMPC.oracle(shooting="multiple", solver=solver), seeds=[0])
    ss = toolbox.simulate(sc, NMPC.oracle(shooting="single", solver=solver), seeds=[0])
    # Same NLP optimum to the solvers' tolerances (IPOPT 1e-8, SQP 1e-6), through the loop.
    np.testing.assert_allclose(ss.u, ms.u, atol=1e-5)


_NAN_MODEL = FunctionModel(lambda y, u, xp: xp.log(-1.0 - y[0] ** 2) + u[0])


@pytest.mark.parametrize(
    "ctrl, status",
    [
        (NMPC.oracle(solver="ipopt", solver_options={"ipopt.max_iter": 1}), SolverStatus.ITERATION_LIMIT),
        (NMPC(model=_NAN_MODEL, solver="ipopt"), SolverStatus.NUMERICAL_ERROR),
        (NMPC(model=_NAN_MODEL, solver="sqp"), SolverStatus.NUMERICAL_ERROR),  # IPOPT fails too
        (NMPC(model=_NAN_MODEL, solver="rti"), SolverStatus.NUMERICAL_ERROR),
    ],
    ids=["iteration-limit", "nan-model", "nan-model-sqp", "nan-model-rti"],
)
def test_forced_failure_is_recorded_and_held(ctrl, status):
    res = toolbox.simulate(short(scenarios.paper(), 60), ctrl, seeds=[0, 1])
    s = res.signals
    assert not res.diverged.any()
    assert np.all(s["solver_status"][:, 5:] == status)
    assert np.all(s["solver_method"][:, 5:] == -1)  # no plan from any solver
    # No plan ever succeeded, so every fallback holds u(t-1); nothing is missing.
    assert np.all(s["fallback"][:, 5:] == Fallback.HOLD)
    assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.y))
    np.testing.assert_array_equal(res.u[:, 5:], res.u[:, 4:-1])
    assert len(res.metrics()) == 2 and res.metrics()[["mae", "rmse"]].notna().all().all()


def test_fallback_uses_the_previous_plan_then_holds():
    # Drive one run by hand: a NaN in the reference makes every window that sees it fail.
    N, steps, bad = 3, 30, 20
    ctrl = NMPC.oracle(N=N, solver="ipopt")
    run = ctrl.start(1, steps)
    y_star = np.full(steps + N + 2, 1.0)
    y_star[bad] = np.nan
    y = np.zeros((steps + 2, 1))
    u = np.zeros((steps + 2, 1))
    plan = None
    for t in range(5, steps + 1):
        u[t] = run.step(t, y[: steps + 1], np.zeros((steps + 1, 1)), u, y_star)
        if t == bad - N - 1:
            plan = run.plans[0, :N].copy()  # the last good plan before the failures
        y[t + 1] = _plant_step(t, y, u)
    fb = run.signals()["fallback"][:, 0]
    ok = run.signals()["solver_status"][:, 0] == SolverStatus.OPTIMAL
    failing = range(bad - N, bad)  # windows y*(t+1..t+N) that contain index `bad`
    assert not any(ok[t] for t in failing) and ok[bad] and ok[bad - N - 1]
    assert [fb[t] for t in failing] == [Fallback.PLAN, Fallback.PLAN, Fallback.HOLD]
    assert u[bad - N, 0] == pytest.approx(plan[1], abs=1e-12)
    assert u[bad - N + 1, 0] == pytest.approx(plan[2], abs=1e-12)
    assert u[bad - 1, 0] == u[bad - 2, 0]
    assert fb[bad] == Fallback.NONE


def _plant_step(t, y, u):
    return toolbox.plants.PaperPlant().step(t, y, u)


def test_defaults_presets_and_toml():
    assert NMPC().receiver == Receiver.imfapc()
    assert NMPC.nominal().model == PaperModel(switching=False)
    oracle = controller_from_mapping({"kind": "NMPC", "preset": "oracle", "N": 7})
    assert oracle.model == PaperModel(switching=True, switch_time=500) and oracle.N == 7
    assert from_dict(to_dict(oracle)) == oracle
    clone = pickle.loads(pickle.dumps(oracle))  # the built solver is rebuilt
    assert clone == oracle and clone.start(1, 10) is not None


def test_oracle_stage_parameters_switch_after_500():
    np.testing.assert_array_equal(PaperModel(switching=True).stage_parameters(np.array([499, 500, 501]))[:, 0],
                                  [0.0, 0.0, 1.0])


def _branching(y, u, xp):
    return u[0] if y[0] > 0 else -u[0]  # Python branching on a symbol: not traceable


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(N=0), "N"),
        (dict(N=2.5), "N"),
        (dict(N=10**12), "N"),  # above the window cap: refused before the NLP is built
        (dict(q=0.0), "q"),
        (dict(q=-1.0), "q"),
        (dict(w=-0.1), "w"),
        (dict(u_min=1.0, u_max=-1.0), "u_min"),
        (dict(u_min=1.0, u_max=1.0), "u_min"),
        (dict(du_max=0.0), "du_max"),
        (dict(du_max=-1.0), "du_max"),
        (dict(shooting="collocation"), "shooting"),
        (dict(solver="no_such_solver"), "solver"),
        (dict(solver="ipopt", solver_options={"ipopt.no_such_option": 1}), "solver_options"),
        (dict(solver="sqp", solver_options={"no_such_option": 1}), "solver_options"),
        (dict(solver_options=[("ipopt.max_iter", 5)]), "solver_options"),
        (dict(solver="ipopt", solver_options={"ipopt.tol": -1.0}), "solver_options"),
        (dict(qpsol="no_such_qp"), "qpsol"),
        (dict(tol=0.0), "tol"),
        (dict(batch="stacked"), "batch"),
        (dict(threads=0), "threads"),
        (dict(ipopt_fallback="yes"), "ipopt_fallback"),
        (dict(warm_start="yes"), "warm_start"),
        (dict(receiver="hold"), "receiver"),
        (dict(model=lambda y, u, xp: u[0]), "model"),
        (dict(model=FunctionModel(_branching)), "model"),
        (dict(model=FunctionModel(lambda y, u, xp: y[0])), "model"),
        (dict(model=FunctionModel(lambda y, u, xp: xp.vertcat(u[0], u[0]))), "model"),
        (dict(model=FunctionModel(lambda y, u, xp: u[3], input_lags=2)), "model"),
    ],
)
def test_invalid_configuration_names_the_parameter(kwargs, name):
    with pytest.raises(ParameterError) as info:
        NMPC(**kwargs)
    assert info.value.name == name


def test_linear_solver_is_usable_or_rejected_at_construction():
    # MA27 needs the HSL library: without it IPOPT returns Invalid_Option at every solve,
    # which the construction-time probe turns into a ParameterError; with it, it solves.
    try:
        ctrl = NMPC.oracle(solver="ipopt", solver_options={"ipopt.linear_solver": "ma27"})
    except ParameterError as err:
        assert err.name == "solver_options" and "Invalid_Option" in str(err)
    else:
        res = toolbox.simulate(short(scenarios.ideal(scenarios.paper()), 20), ctrl, seeds=[0])
        assert np.all(res.signals["solver_status"][:, 5:] == SolverStatus.OPTIMAL)


@pytest.mark.parametrize(
    "kwargs, name",
    [(dict(function=3.0), "model.function"), (dict(function=abs, output_lags=0), "model.output_lags"),
     (dict(function=abs, input_lags=-1), "model.input_lags")],
)
def test_invalid_function_model(kwargs, name):
    with pytest.raises(ParameterError) as info:
        FunctionModel(**kwargs)
    assert info.value.name == name


def test_invalid_paper_model():
    with pytest.raises(ParameterError, match="model.switch_time"):
        PaperModel(switching=True, switch_time=-1)
    with pytest.raises(ParameterError, match="model.switching"):
        PaperModel(switching="yes")
