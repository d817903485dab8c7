"""DeePC: data alignment, the reduced formulation, and its equivalence with exact-model MPC.

The trust test: on a noise-free LTI plant over an ideal network, with persistently
exciting data and ``lambda_g = lambda_y = 0``, DeePC's applied inputs equal those of MPC
given the exact model, with the same N, weights and bounds. Two references:

* ``ExactMPCLaw`` (``tests/exact_mpc.py``): the condensed QP of the true ``(A, B, C, D)``
  solved by an active-set method (DAQP), exact at the vertex. Measured over 120 steps
  with 24 to 34 steps at an active bound: without bounds <= 1e-14 on both paths; with
  bounds 1.3e-14 on the dense path (the default), and on the cvxpy path 4.5e-11 at
  Clarabel's default tolerance 1e-12, 4.5e-13 at 1e-14, 5.7e-15 with the active-set
  polish. Bounds: 1e-13 unbounded, dense or polished, 1e-11 at tolerance 1e-14.
* ``NMPC`` with a :class:`~toolbox.controllers.nmpc.models.FunctionModel` (the plant's
  difference equation) solved by IPOPT: 4.7e-15 without bounds; with bounds 3.4e-6 at
  IPOPT's defaults, 1.8e-10 with ``tol = 1e-12`` and ``bound_relax_factor = 0`` (IPOPT
  relaxes bounds by 1e-8 by default). Bounds: 1e-12 and 1e-9.
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from exact_mpc import ExactMPCLaw, prediction_matrices

import toolbox
from toolbox.controllers import DeePC, Experiment, NMPCLaw, RecordedData
from toolbox.controllers.classic.lti import state_space
from toolbox.controllers.deepc.data import HankelData, hankel, persistency_of_excitation, reduce_formulation
from toolbox.controllers.deepc.law import DeePCLaw
from toolbox.controllers.nmpc.models import FunctionModel
from toolbox.controllers.presets import controller_from_mapping
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, Receiver
from toolbox.plants import ControlSystemPlant, SquareWave, StateSpace, TransferFunction
from toolbox.plants.base import HistoryPlant
from toolbox.serialization import from_dict, to_dict

TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-14)
POLES3 = np.poly([0.9, 0.6 + 0.3j, 0.6 - 0.3j]).real
SYS3 = TransferFunction(num=(0.2, 0.1, 0.05), den=tuple(POLES3), dt=1)  # n = 3
SYS2D = StateSpace(A=[[0.8, 0.3], [-0.2, 0.7]], B=[[1.0], [0.5]], C=[[1.0, 0.0]], D=[[0.4]])  # n = 2, D != 0
BOUNDS = dict(u_min=-0.4, u_max=0.4, du_max=0.15)
RECEIVER = Receiver("hold", "none")


def scenario(system, steps=120, network=None):
    return toolbox.Scenario(plant=ControlSystemPlant(system), reference=SquareWave(1.0, 40.0),
                            network=network or Network(), steps=steps)


def experiment(system, **kw):
    return Experiment(plant=ControlSystemPlant(system), **({"signal": "prbs", "length": 300, "seed": 1} | kw))


def deepc(system, **kw):
    return DeePC(data=kw.pop("data", experiment(system)), receiver=RECEIVER, **kw)


def exact(system, **kw):
    return toolbox.Controller(law=ExactMPCLaw(system=system, **kw), receiver=RECEIVER)


# --------------------------------------------------------------------------- data
def test_hankel_layout():
    x = np.arange(7.0)
    H = hankel(x, 3)
    assert H.shape == (3, 5) and all(H[i, j] == x[i + j] for i in range(3) for j in range(5))


@pytest.mark.parametrize("system", [SYS3, SYS2D], ids=["tf", "ss with D"])
def test_experiment_pairs_u_k_with_y_k_plus_1(system):
    u_d, y_d = experiment(system, length=50).samples()
    A, B, C, D = state_space(system)
    x = np.zeros(A.shape[0])
    for k in range(50):  # x(t+1) = A x(t) + B u(t), y(t+1) = C x(t+1) + D u(t)
        x = A @ x + B[:, 0] * u_d[k]
        assert y_d[k] == pytest.approx(C[0] @ x + D[0, 0] * u_d[k], abs=1e-13)


def test_experiment_is_plain_data_and_deterministic():
    a, b = experiment(SYS3).samples(), experiment(SYS3).samples()
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], experiment(SYS3, seed=2).samples()[0])
    assert set(np.unique(a[0])) == {-1.0, 1.0}
    data = to_dict(experiment(SYS3))
    assert data["kind"] == "Experiment" and data["plant"]["system"]["kind"] == "StateSpace"
    sc = scenario(SYS3)
    assert Experiment.from_scenario(sc, length=77).plant is sc.plant


def test_persistency_of_excitation():
    u_d, _ = experiment(SYS3).samples()
    assert persistency_of_excitation(u_d, 3 + 10 + 3)[1]
    assert not persistency_of_excitation(np.ones(300), 16)[1]
    assert not persistency_of_excitation(u_d[:20], 16)[1]  # too short for order 16
    with pytest.warns(UserWarning, match="persistently exciting"):
        DeePCLaw(data=RecordedData(u=np.ones(300) + 1e-3 * np.arange(300) % 2, y=np.ones(300)), order=3)


@pytest.mark.parametrize("system, n", [(SYS3, 3), (SYS2D, 2)])
def test_hankel_rank_is_L_plus_n(system, n):
    hd = HankelData.from_data(*experiment(system).samples(), n + 2, 10)
    s = np.linalg.svd(hd.H, compute_uv=False)
    assert int(np.sum(s > 1e-10 * s[0])) == hd.L + n
    assert s[hd.L + n] < 1e-12 * s[0]  # a clean gap: the numerical rank is unambiguous


@pytest.mark.parametrize("system, n, T_ini", [(SYS3, 3, 3), (SYS3, 3, 6), (SYS2D, 2, 4)])
def test_reduced_rows_are_the_exact_model(system, n, T_ini):
    # The kept hard rows fix y = F x(t) + G u for consistent (u_ini, y_ini); the dropped rows vanish on them.
    N = 10
    red = reduce_formulation(HankelData.from_data(*experiment(system).samples(), T_ini, N))
    assert red.A_x.shape[0] == N and red.consistency.shape[0] == T_ini - n
    A, B, C, D = state_space(system)
    F, G = prediction_matrices(A, B, C, D, N)
    rng = np.random.default_rng(3)
    x = rng.standard_normal(A.shape[0])
    u_ini = rng.standard_normal(T_ini)
    y_ini = []
    for k in range(T_ini):
        x = A @ x + B[:, 0] * u_ini[k]
        y_ini.append(C[0] @ x + D[0, 0] * u_ini[k])
    u = rng.standard_normal(N)
    theta = np.concatenate([u_ini, y_ini, np.zeros(N), [0.0]])
    assert np.max(np.abs(red.consistency @ theta), initial=0.0) < 1e-12
    sl = red.slices()
    y = np.linalg.solve(red.A_x[:, sl["y"]], -red.A_theta @ theta - red.A_x[:, sl["u"]] @ u)
    assert np.max(np.abs(y - (F @ x + G @ u))) < 1e-11


def test_the_reference_mpc_is_the_closed_form_without_bounds():
    # (checks the test's reference itself)
    law = ExactMPCLaw(system=SYS3, T_ini=3, N=10)
    run = law.start(1, 20)
    rng = np.random.default_rng(1)
    y_hat, u = rng.standard_normal((21, 1)), rng.standard_normal((22, 1))
    y_star = rng.standard_normal(40)
    got = run.step(10, y_hat, None, u, y_star)[0]
    m = law._m
    x = m["K_u"] @ u[7:10, 0] + m["K_y"] @ y_hat[8:11, 0]
    f = -2.0 * m["G"].T @ (y_star[11:21] - m["F"] @ x)
    f[0] -= 2.0 * 0.1 * u[9, 0]
    assert got == pytest.approx(np.linalg.solve(m["H"], -f)[0], abs=1e-13)


# --------------------------------------------------------------------------- the trust test
CASES = [(SYS3, 3), (SYS3, 6), (SYS2D, 2), (SYS2D, 5)]  # T_ini = n, and T_ini > n (redundant rows)


@pytest.mark.parametrize("system, T_ini", CASES, ids=["n3-T3", "n3-T6", "n2D-T2", "n2D-T5"])
@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
@pytest.mark.parametrize("how, tol", [("dense", 1e-13), ("tight", 1e-11), ("polish", 1e-13)])
def test_deepc_equals_exact_model_mpc(system, T_ini, bounds, how, tol):
    options = {"dense": dict(qp="dense"), "tight": dict(qp="cvxpy", solver_options=TIGHT),
               "polish": dict(qp="cvxpy", polish=True)}[how]
    sc = scenario(system)
    d = toolbox.simulate(sc, deepc(system, T_ini=T_ini, N=10, q=1.0, w=0.1, **options, **bounds), seeds=[0])
    m = toolbox.simulate(sc, exact(system, T_ini=T_ini, N=10, q=1.0, w=0.1, **bounds), seeds=[0])
    assert np.all(d.solver_status[0, 5:] == SolverStatus.OPTIMAL) and np.all(m.mpc_success[0, 5:] == 1)
    if bounds:  # the bounds really act
        assert np.sum(np.isclose(np.abs(np.diff(m.u[0])), 0.15, atol=1e-12)) >= 5
        assert np.sum(np.isclose(np.abs(m.u[0]), 0.4, atol=1e-12)) >= 3
    assert np.max(np.abs(d.u - m.u)) < (tol if bounds else 1e-13)
    assert np.max(np.abs(d.u)) > 0.3


@pytest.mark.parametrize("bounds, tol", [({}, 1e-12), (BOUNDS, 1e-9)], ids=["free", "bounded"])
def test_deepc_equals_nmpc_with_the_exact_difference_equation(bounds, tol):
    def model(y, u, xp):
        return -POLES3[1] * y[0] - POLES3[2] * y[1] - POLES3[3] * y[2] + 0.2 * u[0] + 0.1 * u[1] + 0.05 * u[2]

    exact_model = FunctionModel(model, output_lags=3, input_lags=3)
    nmpc = toolbox.Controller(law=NMPCLaw(model=exact_model, N=10, q=1.0, w=0.1, solver="ipopt",
                                          solver_options={"ipopt.tol": 1e-12, "ipopt.bound_relax_factor": 0.0},
                                          **bounds), receiver=RECEIVER)
    sc = scenario(SYS3)
    d = toolbox.simulate(sc, deepc(SYS3, T_ini=3, N=10, polish=True, **bounds), seeds=[0])
    n = toolbox.simulate(sc, nmpc, seeds=[0])
    assert np.max(np.abs(d.u - n.u)) < tol


def test_incremental_deepc_equals_exact_model_mpc():
    sc = scenario(SYS3)
    d = toolbox.simulate(sc, deepc(SYS3, T_ini=4, N=10, incremental=True, polish=True, **BOUNDS), seeds=[0])
    m = toolbox.simulate(sc, exact(SYS3, T_ini=4, N=10, **BOUNDS), seeds=[0])
    assert np.max(np.abs(d.u - m.u)) < 1e-11


def test_projection_regularizer_vanishes_on_exact_data_but_the_norm_does_not():
    sc = scenario(SYS3, steps=80)
    m = toolbox.simulate(sc, exact(SYS3, T_ini=4, N=10, **BOUNDS), seeds=[0])
    common = dict(T_ini=4, N=10, lambda_g=10.0, polish=True, **BOUNDS)
    proj = toolbox.simulate(sc, deepc(SYS3, regularizer="projection", **common), seeds=[0])
    norm = toolbox.simulate(sc, deepc(SYS3, regularizer="norm", **common), seeds=[0])
    assert np.max(np.abs(proj.u - m.u)) < 1e-11
    assert np.max(np.abs(norm.u - m.u)) > 1e-3  # ||g||^2 pulls the prediction towards 0


def test_misaligned_data_break_the_equivalence():
    # The classic bug: pairing u(k) with y(k) while y_ini ends at y_hat(t).
    u_d, y_d = experiment(SYS3).samples()
    sc = scenario(SYS3, steps=80)
    m = toolbox.simulate(sc, exact(SYS3, T_ini=5, N=10), seeds=[0])
    bad = toolbox.simulate(sc, deepc(SYS3, data=RecordedData(u=u_d[1:], y=y_d[:-1]), T_ini=5, N=10), seeds=[0])
    good = toolbox.simulate(sc, deepc(SYS3, data=RecordedData(u=u_d, y=y_d), T_ini=5, N=10), seeds=[0])
    assert np.max(np.abs(bad.u - m.u)) > 1e-2 and np.nanmax(bad.deepc_consistency) > 1e-3
    assert np.max(np.abs(good.u - m.u)) < 1e-13 and np.nanmax(good.deepc_consistency) < 1e-10


# --------------------------------------------------------------------------- batching, records, fallbacks
def test_batched_equals_one_problem_per_realization():
    sc = scenario(SYS3, steps=60, network=Network(attack=BernoulliDoS(0.7)))  # hold-last: y_ini inconsistent
    common = dict(data=experiment(SYS3, noise_std=0.01), T_ini=4, N=10, lambda_g=1.0, lambda_y=100.0,
                  solver_options=TIGHT, qp="cvxpy", **BOUNDS)
    rb = toolbox.simulate(sc, deepc(SYS3, batched=True, **common), seeds=range(4))
    rl = toolbox.simulate(sc, deepc(SYS3, batched=False, **common), seeds=range(4))
    assert not np.allclose(rb.u[0], rb.u[1])
    assert np.max(np.abs(rb.u - rl.u)) < 1e-9
    assert np.all(rb.deepc_slack[:, 5:] > 0)  # the slack is used


@pytest.mark.parametrize("qp", ["dense", "cvxpy"])
def test_records_follow_the_optimizer_conventions(qp):
    res = toolbox.simulate(scenario(SYS3, steps=30), deepc(SYS3, T_ini=3, qp=qp, **BOUNDS), seeds=range(2))
    s = res.signals
    assert s["solver_status"].dtype == np.int8 and s["fallback"].dtype == np.int8
    assert np.all(s["solver_status"][:, :5] == SolverStatus.NOT_SOLVED) and np.all(s["solver_iterations"][:, :5] == -1)
    assert np.all(s["solver_status"][:, 5:] == SolverStatus.OPTIMAL)
    assert np.all(np.isfinite(s["solve_time"][:, 5:])) and np.all(np.isnan(s["solve_time"][:, :5]))
    assert np.all(s["fallback"] == Fallback.NONE)
    assert np.all(s["solver_iterations"][:, 5:] >= 0) and s["solver_iterations"].dtype == np.int32
    if qp == "dense":  # DAQP where the working set changed (here the first steps), 0 where it was confirmed
        assert np.any(s["solver_iterations"][:, 5:] > 0) and np.any(s["solver_iterations"][:, 5:] == 0)


def test_a_failed_solve_falls_back_to_the_plan_then_holds():
    # One interior-point iteration cannot solve the problem: every step fails after the first good one.
    law = DeePCLaw(data=experiment(SYS3), T_ini=3, qp="cvxpy", **BOUNDS)
    run = law.start(1, 40)
    y_hat, u = np.zeros((41, 1)), np.zeros((42, 1))
    y_star = np.ones(60)
    u[5] = run.step(5, y_hat, None, u, y_star)
    assert run.records.fallback[5, 0] == Fallback.NONE
    plan = run.plan[0].copy()
    run.problems[0].options["max_iter"] = 1
    for t in range(6, 6 + law.N + 1):
        u[t] = run.step(t, y_hat, None, u, y_star)
    assert not SolverStatus(run.records.status[6, 0]).solved
    assert np.all(run.records.fallback[6:15, 0] == Fallback.PLAN)
    np.testing.assert_allclose(u[6:15, 0], plan[1:10], atol=1e-12)  # the old plan's inputs, in order
    assert run.records.fallback[15, 0] == Fallback.HOLD and u[15, 0] == u[14, 0]


def test_the_problem_is_dpp_and_compiled_once():
    law = DeePCLaw(data=experiment(SYS3), T_ini=4, lambda_g=1.0, lambda_y=10.0, qp="cvxpy", **BOUNDS)
    prob = law.problem(5)
    assert prob.problem.is_dpp()
    theta = np.zeros((5, law.reduced.n_theta))
    assert prob.solve(theta).solved
    theta[:, law.reduced.slices()["ref"]] = 1.0
    second = prob.solve(theta)
    assert second.solved and np.all(second.u[:, 0] > 0)
    assert prob.problem.compilation_time < 0.05  # the second solve only applies the parameters


def test_polish_recovers_the_vertex_when_two_bounds_coincide():
    # u(t) = u_max and u(t) - u(t-1) = du_max active together at the reference steps.
    sc = scenario(SYS2D, steps=70)
    b = dict(u_min=-0.6014, u_max=0.6014, du_max=0.448)
    m = toolbox.simulate(sc, exact(SYS2D, T_ini=2, N=10, **b), seeds=[0])
    loose = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    raw = toolbox.simulate(sc, deepc(SYS2D, T_ini=2, solver_options=loose, qp="cvxpy", **b), seeds=[0])
    pol = toolbox.simulate(sc, deepc(SYS2D, T_ini=2, solver_options=loose, polish=True, qp="cvxpy", **b), seeds=[0])
    dense = toolbox.simulate(sc, deepc(SYS2D, T_ini=2, **b), seeds=[0])  # DAQP keeps one of the two rows
    assert np.max(np.abs(raw.u - m.u)) > 1e-12
    assert np.all(pol.deepc_polished[0, 5:] == 1)
    assert np.max(np.abs(pol.u - m.u)) < 1e-13
    assert np.max(np.abs(dense.u - m.u)) < 1e-13 and np.all(dense.deepc_polished == 0)


# --------------------------------------------------------------------------- configuration
@pytest.mark.parametrize("kw, name", [
    ({"data": None}, "data"),
    ({"data": "x"}, "data"),
    ({"T_ini": 0}, "T_ini"),
    ({"N": 0}, "N"),
    ({"q": 0.0}, "q"),
    ({"w": -1.0}, "w"),
    ({"lambda_g": -1.0}, "lambda_g"),
    ({"lambda_y": -1.0}, "lambda_y"),
    ({"regularizer": "l1"}, "regularizer"),
    ({"slack_norm": "huber"}, "slack_norm"),
    ({"u_min": 1.0, "u_max": 1.0}, "u_min"),
    ({"du_max": 0.0}, "du_max"),
    ({"incremental": 1}, "incremental"),
    ({"solver": "SCS"}, "solver"),
    ({"polish": True, "lambda_y": 1.0, "slack_norm": "l1"}, "polish"),
    ({"rank": 0}, "rank"),
    ({"rank": 10**6}, "rank"),  # above the data matrix's numerical rank: not a truncation
    ({"rank_tol": 0.0}, "rank_tol"),
    ({"row_tol": -1.0}, "row_tol"),
    ({"order": 0}, "order"),
    ({"T_ini": 2.5}, "T_ini"),
    ({"T_ini": 10**12}, "T_ini"),  # above the window cap
    ({"N": 1001}, "N"),
    ({"u_max": math.nan}, "u_max"),
    ({"polish": 2}, "polish"),
    ({"batched": "yes"}, "batched"),
    ({"solver_options": 3}, "solver_options"),
    ({"qp": "daqp"}, "qp"),
    ({"qp": "dense", "lambda_y": 1.0, "slack_norm": "l1"}, "qp"),  # not a QP
    ({"qp": "dense", "w": 0.0, "data": experiment(SYS3, noise_std=0.01)}, "qp"),  # u in no term of the cost
    ({"T_ini": 100, "N": 100}, "data"),  # 300 samples are too few for L = 200
])
def test_bad_parameters(kw, name):
    kw = {"data": experiment(SYS3)} | kw
    with pytest.raises(ParameterError) as err:
        DeePCLaw(**kw)
    assert err.value.name == name


@pytest.mark.parametrize("solver, options, reason", [
    ("CLARABEL", {"nope_option": 1}, "unknown: nope_option; allowed: "),
    ("CLARABEL", {"max_iter": "a"}, "Incorrect type for setting 'max_iter'"),
    ("CLARABEL", {"max_iter": -1}, "out of range"),
    ("OSQP", {"nope_option": 1}, "Unrecognized settings ['nope_option']"),
    ("OSQP", {"max_iter": 0}, "max_iter must be positive"),  # printed by OSQP's C code, captured
])
def test_solver_options_the_solver_refuses_fail_when_the_law_is_made(solver, options, reason):
    with pytest.raises(ParameterError) as err:
        DeePCLaw(data=experiment(SYS3), solver=solver, solver_options=options)
    assert err.value.name == "solver_options" and err.value.value == options
    assert f"expected option names the cvxpy solver {solver} accepts" in str(err.value) or \
        f"expected options the cvxpy solver {solver} accepts" in str(err.value)
    assert reason in str(err.value)


def test_the_paper_preset_refuses_an_unknown_solver_option_and_accepts_known_ones():
    with pytest.raises(ParameterError, match=r"invalid solver_options=\{'nope_option': 1\}: expected option names "
                                             r"the cvxpy solver CLARABEL accepts; unknown: nope_option; allowed: .*"
                                             r"max_iter"):
        DeePC.paper(solver_options={"nope_option": 1})
    assert DeePC.paper(solver_options={"max_iter": 50}).law.solver_options == {"max_iter": 50}
    assert DeePC.paper(solver="OSQP", solver_options={"eps_abs": 1e-6}).law.solver == "OSQP"


@pytest.mark.parametrize("kw, name", [
    ({"signal": "chirp"}, "data.signal"),
    ({"length": 1}, "data.length"),
    ({"amplitude": 0.0}, "data.amplitude"),
    ({"seed": -1}, "data.seed"),
    ({"plant": 3}, "data.plant"),
    ({"offset": math.inf}, "data.offset"),
    ({"hold": 0}, "data.hold"),
    ({"noise_std": -1.0}, "data.noise_std"),
    ({"t0": 0}, "data.t0"),
    ({"length": 10**13}, "data.length"),  # more memory than any machine: refused before the experiment runs
    ({"t0": 10**13}, "data.t0"),
])
def test_bad_experiments(kw, name):
    with pytest.raises(ParameterError) as err:
        Experiment(**({"plant": ControlSystemPlant(SYS3)} | kw))
    assert err.value.name == name
    with pytest.raises(ParameterError) as err:
        RecordedData(u=[1.0, 2.0, 3.0], y=[1.0, 2.0])
    assert err.value.name == "data.y"


def test_window_and_data_sizes_say_the_cap_or_the_memory():
    with pytest.raises(ParameterError, match=r"^invalid N=1001: expected an integer in \[1, 1000\] \(a window"):
        DeePCLaw(data=experiment(SYS3), N=1001)
    with pytest.raises(ParameterError) as err:
        Experiment(plant=ControlSystemPlant(SYS3), length=10**13)
    assert err.value.name == "data.length" and err.value.value == 10**13
    assert "expected a size that fits in memory: an experiment of 10000000000000 samples" in str(err.value)
    assert "more than this machine's" in str(err.value) and str(err.value).endswith("lower data.length")


def test_a_data_matrix_whose_reduction_would_not_fit_is_refused(monkeypatch):
    import toolbox.validation

    # The reduction's SVD forms a square factor of the data matrix's column count (here 400 - (T_ini + N) + 1 = 387):
    # on a machine of 1 MiB that does not fit.
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 2**20)
    with pytest.raises(ParameterError) as err:
        DeePCLaw(data=RecordedData(u=np.ones(400), y=np.ones(400)))
    assert err.value.name == "data" and err.value.value == "400 samples"
    assert "the reduction of a data matrix with 387 columns (its SVD) would take at least" in str(err.value)
    assert "more than this machine's 1.0 MiB; lower the data's length" in str(err.value)


def test_study_files_name_it_and_it_round_trips():
    table = {"kind": "DeePC", "T_ini": 3, "lambda_g": 10.0, "label": "D",
             "data": {"kind": "Experiment", "length": 200, "seed": 4,
                      "plant": {"kind": "ControlSystemPlant",
                                "system": {"kind": "TransferFunction", "num": [0.5], "den": [1.0, -0.8]}}}}
    ctl = controller_from_mapping(table)
    assert ctl.label == "D" and ctl.law.data.length == 200 and ctl.law.reduced.rank > 0
    assert to_dict(from_dict(to_dict(ctl))) == to_dict(ctl)
    paper = controller_from_mapping({"kind": "DeePC", "preset": "paper"})
    assert paper.law.incremental and paper.law.data.amplitude == 3.0 and paper.law.u_max == 10.0


def test_pickling_redoes_the_offline_work(short_paper):
    # (A python-control system does not pickle in control 0.10, so the experiment runs on the paper plant.)
    law = DeePCLaw(data=Experiment.from_scenario(short_paper, signal="uniform", length=120, amplitude=3.0), T_ini=3,
                   N=5, incremental=True, lambda_g=100.0)
    back = pickle.loads(pickle.dumps(law))
    np.testing.assert_array_equal(back.reduced.R_x, law.reduced.R_x)
    sc = toolbox.scenarios.ideal(dataclasses.replace(short_paper, steps=40))
    a = toolbox.simulate(sc, toolbox.Controller(law=law), [0])
    b = toolbox.simulate(sc, toolbox.Controller(law=back), [0])
    assert np.array_equal(a.u, b.u) and np.ptp(a.u) > 1.0


def test_paper_preset_tracks_both_regimes(short_paper):
    # Data from regime one only; the incremental form tracks without offset. Measured over 300 steps of the
    # ideal network: MAE 0.136. (T = 1000: ideal 0.124, attacked 0.153 over 5 seeds; docs/baselines.md.)
    res = toolbox.simulate(toolbox.scenarios.ideal(short_paper), DeePC.paper(), seeds=[0])
    assert np.all(res.solver_status[0, 5:] == SolverStatus.OPTIMAL)
    assert res.metrics().mae[0] < 0.2
    assert math.isfinite(res.metrics().tv_u[0])


def test_the_reduced_problem_matches_the_literal_one_and_solves_where_it_is_degenerate():
    # The textbook problem with g and lambda_g = lambda_y = 0: with T_ini = n it agrees with the reduced problem
    # (3e-12 at Clarabel tolerance 1e-12). With T_ini > n, H g = w has rank-deficient rows that are consistent only
    # to rounding; Clarabel 0.11 stops with a solver error there (measured at tolerances 1e-8 and 1e-12) while the
    # reduced problem solves. A solver that does solve it must agree.
    import cvxpy as cp

    A, B, C, D = state_space(SYS3)
    x, us, ys = np.zeros(3), np.r_[np.zeros(5), 0.3 * np.ones(20)], []
    for v in us:
        x = A @ x + B[:, 0] * v
        ys.append(C[0] @ x + D[0, 0] * v)
    outcome = {}
    for T_ini in (3, 6):
        law = DeePCLaw(data=experiment(SYS3), T_ini=T_ini, N=10, polish=True, **BOUNDS)
        ui, yi = us[-T_ini:], np.array(ys[-T_ini:])
        reduced = law.problem(1).solve(np.concatenate([ui, yi, np.ones(10), [us[-1]]])[None, :])
        g, u, y = cp.Variable(law.hankel.H.shape[1]), cp.Variable(10), cp.Variable(10)
        du = cp.hstack([u[0] - us[-1], u[1:] - u[:-1]])
        cons = [law.hankel.H @ g == cp.hstack([ui, yi, u, y]), cp.abs(u) <= 0.4, cp.abs(du) <= 0.15]
        literal = cp.Problem(cp.Minimize(cp.sum_squares(1.0 - y) + 0.1 * cp.sum_squares(du)), cons)
        try:
            literal.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
            outcome[T_ini] = (literal.status, float(np.max(np.abs(u.value - reduced.u[0]))))
        except cp.error.SolverError:
            outcome[T_ini] = ("solver_error", math.nan)
        assert reduced.solved
    assert outcome[3][0] == "optimal" and outcome[3][1] < 1e-10
    assert outcome[6][0] != "optimal" or outcome[6][1] < 1e-6


class _LaggedPlant(HistoryPlant):
    """``y(t+1) = 0.5 y(t) + u(t) + 0.25 u(t-1)`` with ``y = 2`` and ``u = -1`` before the
    first input: a plant whose data depend on the histories the experiment starts from."""

    initial_input = -1.0

    def initial_output(self, t):
        return 2.0

    def step(self, t, y, u):
        return 0.5 * y[t] + u[t] + 0.25 * u[t - 1]


def test_experiment_starts_from_the_plant_s_initial_output_and_input_as_the_loop_does():
    """The data's first outputs follow from the plant's initial output and input (as
    :func:`toolbox.simulate` starts its histories), not from zeros."""
    u_d, y_d = Experiment(plant=_LaggedPlant(), length=20, seed=4, t0=3).samples()
    y_prev, u_prev = 2.0, -1.0
    for k in range(20):
        y_next = 0.5 * y_prev + u_d[k] + 0.25 * u_prev
        assert y_d[k] == y_next
        y_prev, u_prev = y_next, u_d[k]
