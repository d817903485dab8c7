"""The constrained IMFAPC step (docs/theory.md, docs/constraints.md): the QP against law (22), a scipy reference,
and the closed loop on the paper's scenarios."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy import optimize

import toolbox
from toolbox.controllers import IMFAPC, ConstrainedIMFAPC, ConstrainedPredictiveLaw, controller_from_mapping
from toolbox.controllers.mfac.prediction import predictive_increments
from toolbox.controllers.mfac.qp import PredictiveQP
from toolbox.controllers.solvers import Fallback, SolverStatus, clip_to_feasible
from toolbox.errors import ParameterError
from toolbox.scenarios import paper
from toolbox.serialization import from_dict, to_dict

HYPO = settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
#: Clarabel's default tolerances are 1e-8; these are what the tests allow.
LAW_TOL = 1e-6  # QP vs law (22) when no bound is active (docs/constraints.md: "within 1e-6")
#: On degenerate instances (a bound active with a zero multiplier, e.g. the law's own step
#: lands exactly on it) an interior-point solution is accurate only to ~sqrt(1e-8) in ΔU while
#: its cost is accurate to ~1e-8; so costs are compared to COST_TOL (relative, 1e-7 absolute)
#: and ΔU through strong convexity: lam ||ΔU - ΔU*||^2 <= cost gap.
COST_TOL = 1e-7


def assert_minimiser(inst, du, du_star):
    """``du`` solves the QP whose exact minimiser is ``du_star`` (no output bounds), to solver
    tolerance: equal cost to COST_TOL, and ``du`` within the distance strong convexity allows."""
    cost, best = qp_cost(inst, du, 0.0), qp_cost(inst, du_star, 0.0)
    assert cost == pytest.approx(best, rel=COST_TOL, abs=1e-8)
    gap = abs(cost - best) + 1e-8 * (1 + abs(best))
    assert np.linalg.norm(du - du_star) <= math.sqrt(gap / inst["lam"]) + 1e-9
BOUND_TOL = 1e-7  # how far a solution may sit outside a hard bound


def law22(G, E, lam):
    return predictive_increments(G[None], E[None], lam)[0]


# -- random instances -------------------------------------------------------------------------
@st.composite
def instances(draw, output_bounds=None):
    nu = draw(st.integers(1, 5))
    n = draw(st.integers(nu, 6))
    real = st.floats(-3.0, 3.0, allow_nan=False)
    G = np.array(draw(st.lists(real, min_size=n * nu, max_size=n * nu))).reshape(n, nu)
    E = np.array(draw(st.lists(st.floats(-10.0, 10.0), min_size=n, max_size=n)))
    lam = draw(st.floats(0.1, 20.0))
    u_prev = draw(st.floats(-2.0, 2.0))
    # Bounds that keep u(t-1) feasible (so the QP is feasible); each may be absent.
    u_min = draw(st.one_of(st.just(-math.inf), st.floats(-5.0, u_prev)))
    u_max = draw(st.one_of(st.just(math.inf), st.floats(max(u_prev, u_min + 0.01), 5.0)))
    du_max = draw(st.one_of(st.just(math.inf), st.floats(0.05, 3.0)))
    with_y = draw(st.booleans()) if output_bounds is None else output_bounds
    y = dict(y_hat=0.0, y_min=-math.inf, y_max=math.inf, w=1.0)
    if with_y:
        y_min = draw(st.floats(-10.0, 0.0))
        y = dict(y_hat=draw(st.floats(-5.0, 5.0)), y_min=y_min, y_max=draw(st.floats(y_min + 0.1, 10.0)),
                 w=draw(st.floats(1.0, 100.0)))
    return dict(G=G, E=E, lam=lam, u_prev=u_prev, u_min=u_min, u_max=u_max, du_max=du_max, **y)


def build(inst, solver="CLARABEL"):
    n, nu = inst["G"].shape
    return PredictiveQP(
        n, nu, inst["lam"], u_min=inst["u_min"], u_max=inst["u_max"], du_max=inst["du_max"],
        y_min=inst["y_min"], y_max=inst["y_max"], slack_weight=inst["w"], solver=solver,
    )


def scipy_reference(inst):
    """The same QP solved through its dual by scipy's L-BFGS-B: independent of cvxpy and its solvers.

    Primal: min 1/2 x'Hx + f'x s.t. A x <= b (hard rows) and soft rows with the L1 slack, whose
    dual multipliers are boxed by the slack weight. Dual: min_{0 <= mu <= ub} 1/2 mu'Q mu + c'mu
    with Q = A H^-1 A', c = b + A H^-1 f; then x = -H^-1 (f + A' mu).
    """
    G, E, lam, up = inst["G"], inst["E"], inst["lam"], inst["u_prev"]
    n, nu = G.shape
    H = 2 * (G.T @ G + lam * np.eye(nu))
    f = -2 * G.T @ E
    L = np.tril(np.ones((nu, nu)))
    rows, rhs, ub = [], [], []

    def add(a, b, upper):
        if math.isfinite(b):
            rows.append(a), rhs.append(b), ub.append(upper)

    for j in range(nu):
        add(L[j], inst["u_max"] - up, np.inf)
        add(-L[j], up - inst["u_min"], np.inf)
        add(np.eye(nu)[j], inst["du_max"], np.inf)
        add(-np.eye(nu)[j], inst["du_max"], np.inf)
    for r in range(n):
        add(G[r], inst["y_max"] - inst["y_hat"], inst["w"])
        add(-G[r], inst["y_hat"] - inst["y_min"], inst["w"])
    if not rows:
        x = np.linalg.solve(H, -f)
    else:
        A, b = np.array(rows), np.array(rhs)
        Hinv_At = np.linalg.solve(H, A.T)
        Q = A @ Hinv_At
        c = b + A @ np.linalg.solve(H, f)
        top = np.array(ub)
        tol = 1e-8 * (1 + np.abs(c).max())

        def projected_gradient(mu):
            g = Q @ mu + c
            return np.abs(np.where(mu <= 0, np.minimum(g, 0), np.where(mu >= top, np.maximum(g, 0), g))).max()

        mu = np.zeros(len(b))
        for _ in range(20):  # L-BFGS-B may stop early on this degenerate dual: restart it
            res = optimize.minimize(lambda m: (0.5 * m @ Q @ m + c @ m, Q @ m + c), mu, jac=True, method="L-BFGS-B",
                                    bounds=list(zip(np.zeros(len(b)), ub)),
                                    options=dict(ftol=1e-16, gtol=1e-13, maxiter=20000, maxcor=30))
            mu = res.x
            if projected_gradient(mu) <= tol:
                break
        # Polish: with the active set L-BFGS-B found, solve the reduced stationarity equations exactly.
        at_top = mu >= top - 1e-9
        free = (mu > 1e-9) & ~at_top
        exact = np.where(at_top, top, 0.0)
        fixed = ~free
        exact[free] = np.linalg.lstsq(Q[np.ix_(free, free)], -(c[free] + Q[np.ix_(free, fixed)] @ exact[fixed]),
                                      rcond=None)[0]
        if np.all(exact >= 0) and np.all(exact <= top) and projected_gradient(exact) <= projected_gradient(mu):
            mu = exact
        # The reference must have converged: the projected gradient of the dual vanishes.
        assert projected_gradient(mu) <= tol, res.message
        x = -np.linalg.solve(H, f + A.T @ mu)
    p = inst["y_hat"] + G @ x
    slack = np.maximum(0.0, np.maximum(p - inst["y_max"], inst["y_min"] - p)).sum()
    return x, qp_cost(inst, x, slack)


def qp_cost(inst, du, slack):
    r = inst["E"] - inst["G"] @ du
    return r @ r + inst["lam"] * du @ du + inst["w"] * slack


def check_hard_bounds(inst, du):
    u = inst["u_prev"] + np.cumsum(du)
    assert np.all(u <= inst["u_max"] + BOUND_TOL)
    assert np.all(u >= inst["u_min"] - BOUND_TOL)
    assert np.all(np.abs(du) <= inst["du_max"] + BOUND_TOL)


# -- the step against its references --------------------------------------------------------
# Found by Hypothesis: a soft lower bound 3e-9 below y_hat, on an output no input reaches.
# Clarabel's primal residual stalls at 6.6e-10 (its tolerance is 1e-10): "AlmostSolved",
# optimal_inaccurate, with the move 3.5e-9 from the reference. The step applies inaccurate
# solutions (see test_qp_records.py), so the check is the move's, not the status string's.
DEGENERATE_SOFT_BOUND = {
    "G": np.array([[0.0], [0.0], [0.0], [1.0], [-2.0]]), "E": np.array([0.0, 0.0, 0.0, -1.0, 0.0]), "lam": 1.0,
    "u_prev": 0.0, "u_min": -math.inf, "u_max": math.inf, "du_max": math.inf, "y_hat": 0.0,
    "y_min": -2.9360611551985095e-09, "y_max": 1.0, "w": 3.0,
}


@HYPO
@given(instances())
@example(DEGENERATE_SOFT_BOUND)
def test_qp_matches_scipy_reference_and_respects_hard_bounds(inst):
    res = build(inst).solve(inst["G"], inst["E"], inst["u_prev"], inst["y_hat"])
    assert res.solved and res.status in ("optimal", "optimal_inaccurate")
    check_hard_bounds(inst, res.du)
    ref_du, ref_cost = scipy_reference(inst)
    cost = qp_cost(inst, res.du, res.slack)
    assert cost == pytest.approx(ref_cost, rel=COST_TOL, abs=1e-7)
    # The cost is lam-strongly convex in dU: the minimiser is unique and
    # lam ||dU - dU_ref||^2 <= |cost gap| + both solvers' tolerance.
    gap = abs(cost - ref_cost) + COST_TOL * (1 + abs(ref_cost))
    assert np.linalg.norm(res.du - ref_du) <= math.sqrt(gap / inst["lam"]) + 1e-9


@settings(max_examples=15, deadline=None, database=None)
@given(instances(output_bounds=False))
def test_osqp_agrees_with_clarabel(inst):
    a = build(inst, "CLARABEL").solve(inst["G"], inst["E"], inst["u_prev"])
    b = build(inst, "OSQP").solve(inst["G"], inst["E"], inst["u_prev"])
    assert a.status == b.status == "optimal"
    # OSQP's eps_abs = eps_rel = 1e-5 (cvxpy's defaults), polished: allow 1e-4 relative.
    np.testing.assert_allclose(b.du, a.du, atol=1e-4 * max(1.0, np.abs(a.du).max()))


@HYPO
@given(instances(output_bounds=False), st.floats(0.1, 2.0))
def test_no_active_bound_gives_law_22(inst, margin):
    law = law22(inst["G"], inst["E"], inst["lam"])
    u = inst["u_prev"] + np.cumsum(law)
    inst |= dict(u_min=u.min() - margin, u_max=u.max() + margin, du_max=np.abs(law).max() + margin,
                 y_hat=1.0, y_min=-1e3, y_max=1e3, w=10.0)  # soft output bounds present but slack
    res = build(inst).solve(inst["G"], inst["E"], inst["u_prev"], inst["y_hat"])
    assert res.status == "optimal"
    np.testing.assert_allclose(res.du, law, atol=LAW_TOL)
    assert res.slack == pytest.approx(0.0, abs=1e-6)


@HYPO
@given(instances(output_bounds=False))
def test_nu1_is_law_22_clipped_into_the_feasible_interval(inst):
    inst = dict(inst, G=inst["G"][:, :1])
    law = law22(inst["G"], inst["E"], inst["lam"])[0]
    res = build(inst).solve(inst["G"], inst["E"], inst["u_prev"])
    expected = clip_to_feasible(inst["u_prev"] + law, inst["u_prev"], inst["u_min"], inst["u_max"], inst["du_max"])
    assert res.status == "optimal"
    assert_minimiser(inst, res.du, np.array([float(expected) - inst["u_prev"]]))


def test_bounds_bind_in_the_nu1_check():
    """A fixed case where the clip is not the identity (so the property above has teeth)."""
    G, E = np.full((5, 1), 1.5), np.full(5, 5.0)
    law = law22(G, E, 1.0)[0]
    qp = PredictiveQP(5, 1, 1.0, u_min=-1.0, u_max=1.0, du_max=0.25)
    res = qp.solve(G, E, 0.9)
    assert law > 0.5
    assert 0.9 + res.du[0] == pytest.approx(1.0, abs=LAW_TOL)
    res = qp.solve(G, E, -0.9)
    assert -0.9 + res.du[0] == pytest.approx(-0.65, abs=LAW_TOL)


def test_soft_output_bound_is_exact_with_a_large_weight():
    """The L1 penalty is exact: with enough weight the predicted outputs meet a reachable bound."""
    G, E = np.tril(np.ones((5, 3))) * 1.5, np.full(5, 5.0)
    res = PredictiveQP(5, 3, 1.0, y_max=2.0, slack_weight=1e4).solve(G, E, 0.0, y_hat=0.0)
    predicted = 0.0 + G @ res.du
    assert predicted.max() <= 2.0 + 1e-6
    assert res.slack == pytest.approx(0.0, abs=1e-6)
    free = law22(G, E, 1.0)
    assert (G @ free).max() > 2.5  # unconstrained, the bound would have been broken


def test_problem_is_dpp_and_built_once():
    qp = PredictiveQP(5, 3, 18.0, u_min=-4, u_max=4, du_max=1.0, y_min=-6, y_max=6)
    assert qp.problem.is_dpp()
    problem = qp.problem
    G = np.tril(np.ones((5, 3)))
    for k in range(3):
        qp.solve(G * (1 + k), np.full(5, 1.0 + k), 0.1 * k, 0.5)
    assert qp.problem is problem


# -- configuration -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(u_min=1.0, u_max=-1.0), "u_min"),
        (dict(du_max=0.0), "du_max"),
        (dict(du_max=-1.0), "du_max"),
        (dict(y_min=2.0, y_max=1.0), "y_min"),
        (dict(slack_weight=-1.0), "slack_weight"),
        (dict(slack_weight=0.0), "slack_weight"),
        (dict(solver="SCS"), "solver"),
        (dict(max_iter=0), "max_iter"),
    ],
)
def test_contradictory_or_invalid_settings_raise(kwargs, name):
    with pytest.raises(ParameterError) as info:
        ConstrainedIMFAPC.paper(**kwargs)
    assert info.value.name == name


def test_the_constrained_step_has_no_step_factor():
    with pytest.raises(ParameterError, match="rho"):
        ConstrainedIMFAPC.paper(rho=0.5)
    assert "rho" not in ConstrainedIMFAPC.keywords()


def test_config_from_toml_table_and_round_trip():
    ctrl = controller_from_mapping(
        dict(kind="ConstrainedIMFAPC", preset="paper", Nu=3, u_min=-4.0, u_max=4.0, du_max=1.0, solver="OSQP")
    )
    assert isinstance(ctrl.law, ConstrainedPredictiveLaw) and ctrl.label == "ConstrainedIMFAPC"
    assert (ctrl.lam, ctrl.N, ctrl.Nu, ctrl.solver) == (18.0, 5, 3, "OSQP")
    assert ctrl.receiver == toolbox.network.Receiver.imfapc()
    assert from_dict(to_dict(ctrl)) == ctrl
    assert "ConstrainedIMFAPC" in toolbox.controllers.__all__


# -- closed loop ----------------------------------------------------------------------------------
BOUNDS = dict(u_min=-4.0, u_max=4.0, du_max=1.0)


@pytest.mark.parametrize("qp_path", ["dense", "cvxpy"])
@pytest.mark.parametrize("disturbance", [False, True])
@pytest.mark.parametrize("Nu", [1, 3])
def test_closed_loop_never_breaks_a_hard_bound(disturbance, Nu, qp_path):
    scenario = paper(disturbance=disturbance)
    res = toolbox.simulate(scenario, ConstrainedIMFAPC.paper(Nu=Nu, qp_path=qp_path, **BOUNDS), seeds=[0, 1])
    first = scenario.first_step
    s = res.signals
    assert not res.diverged.any()
    assert np.all(s["solver_status"][:, first:] == SolverStatus.OPTIMAL)  # every step
    assert np.all(s["fallback"][:, first:] == Fallback.NONE)  # the raw QP move was applied every step
    u = res.u
    du = np.diff(u, axis=1)
    assert u.max() <= BOUNDS["u_max"] + BOUND_TOL and u.min() >= BOUNDS["u_min"] - BOUND_TOL
    assert np.abs(du).max() <= BOUNDS["du_max"] + BOUND_TOL
    assert np.nanmax(s["qp_violation"]) <= BOUND_TOL
    # The bounds do bind (otherwise this test would prove nothing): the Δu bound is reached ...
    assert np.abs(du).max() >= BOUNDS["du_max"] - 1e-6
    # ... and unconstrained IMFAPC breaks both bounds on the same realizations.
    free = toolbox.simulate(scenario, IMFAPC.paper(Nu=Nu), seeds=[0, 1])
    assert np.abs(free.u).max() > BOUNDS["u_max"] and np.abs(np.diff(free.u, axis=1)).max() > BOUNDS["du_max"]
    for name in ("solve_time", "qp_step_time", "qp_compile_time", "solver_iterations"):
        assert s[name].shape == res.y.shape
        if qp_path == "cvxpy":
            assert np.all(s[name][:, first:] > 0)
    if qp_path == "dense":  # no cvxpy problem; DAQP's iterations where it ran, 0 where law (22) or the clip did
        assert np.all(s["solve_time"][:, first:] > 0) and np.all(s["qp_step_time"][:, first:] > 0)
        assert np.isnan(s["qp_compile_time"]).all()
        assert np.all(s["solver_iterations"][:, first:] >= 0)
        assert (s["solver_iterations"][:, first:] > 0).any() == (Nu > 1)  # one variable: never DAQP


def short(scenario, steps=40):
    return dataclasses.replace(scenario, steps=steps)


def test_infeasible_start_is_recorded_with_its_fallback():
    """u(4) = 0 lies below u_min = 0.5 by more than du_max = 0.1: the first QP is infeasible."""
    ctrl = ConstrainedIMFAPC.paper(Nu=3, u_min=0.5, u_max=4.0, du_max=0.1)
    res = toolbox.simulate(short(paper()), ctrl, seeds=[0])
    t0 = 5
    s = res.signals
    assert s["solver_status"][0, t0] == SolverStatus.INFEASIBLE
    assert s["fallback"][0, t0] == Fallback.LAW
    assert 0.5 <= res.u[0, t0] <= 4.0  # the absolute bounds win ...
    assert s["qp_violation"][0, t0] == pytest.approx(res.u[0, t0] - 0.1)  # ... and the Δu breach is recorded
    assert np.all(s["solver_status"][0, t0 + 1 :] == SolverStatus.OPTIMAL)  # feasible again from then on
    assert np.all(np.isfinite(res.y))


@pytest.mark.parametrize("solver", ["CLARABEL", "OSQP"])
def test_failing_solves_fall_back_to_the_clipped_law(solver):
    ctrl = ConstrainedIMFAPC.paper(Nu=3, solver=solver, max_iter=1, qp_path="cvxpy", **BOUNDS)
    res = toolbox.simulate(short(paper()), ctrl, seeds=[0, 1])
    s = res.signals
    status, fb = s["solver_status"][:, 5:], s["fallback"][:, 5:]
    failed = status == SolverStatus.ITERATION_LIMIT
    assert failed.any()
    assert np.all(fb[failed] == Fallback.LAW)
    assert np.all(fb[status == SolverStatus.OPTIMAL] != Fallback.LAW)
    u, du = res.u, np.diff(res.u, axis=1)
    assert u.max() <= 4.0 + BOUND_TOL and u.min() >= -4.0 - BOUND_TOL and np.abs(du).max() <= 1.0 + BOUND_TOL


def test_non_finite_data_holds_the_input():
    ctrl = ConstrainedIMFAPC.paper(Nu=1, **BOUNDS)
    run = ctrl.start(batch=2, steps=10)
    y_hat = np.zeros((11, 2))
    y_hat[5, 1] = np.nan
    u = np.zeros((12, 2))
    u[4] = [0.3, 0.7]
    out = run.step(5, y_hat, np.zeros((11, 2)), u, np.full(20, 5.0))
    s = run.signals()
    assert s["solver_status"][5, 1] == SolverStatus.SKIPPED and s["fallback"][5, 1] == Fallback.HOLD
    assert out[1] == 0.7
    assert s["solver_status"][5, 0] == SolverStatus.OPTIMAL and s["fallback"][5, 0] == Fallback.NONE


def test_saturated_imfapc_is_the_naive_comparison():
    """IMFAPC(u_min, u_max) clips law (22)'s output: it reaches the bound, and breaks no Δu bound
    it does not know about only by chance (here it does break du_max = 1)."""
    sat = toolbox.simulate(short(paper(), 300), IMFAPC.paper(u_min=-4.0, u_max=4.0), seeds=[0])
    assert np.abs(sat.u).max() == pytest.approx(4.0)
    assert np.abs(np.diff(sat.u, axis=1)).max() > 1.0


# -- constraint metrics (toolbox.constraint_metrics) -----------------------------------------------
def test_constraint_metrics_count_time_at_bound_and_violations():
    from toolbox.metrics import constraint_metrics

    u = np.array([[0.0, 1.0, 2.0, 2.0, 4.5, 4.0],  # Δu: 1, 1, 0, 2.5, 0.5
                  [0.0, 0.5, 0.5, 0.5, 0.5, 0.5]])
    m = constraint_metrics(u, u_min=-4.0, u_max=4.0, du_max=1.0)
    # row 0 over t = 1..5: at/beyond a bound at t = 1 (Δu = 1), 2 (Δu = 1), 4 (u = 4.5, Δu = 2.5), 5 (u = 4)
    assert m["time_at_bound"][0] == pytest.approx(4 / 5)
    assert m["violations"][0] == 1 and m["max_violation"][0] == pytest.approx(1.5)
    assert m["time_at_bound"][1] == 0 and m["violations"][1] == 0 and m["max_violation"][1] == 0
    u[1, 3] = np.nan
    assert np.isnan(constraint_metrics(u, u_max=4.0)["violations"][1])
    with pytest.raises(ParameterError):
        constraint_metrics(u, u_min=1.0, u_max=0.0)


@pytest.mark.parametrize(
    "kwargs, name",
    [(dict(Nu=6), "Nu"), (dict(lam=0.0), "lam"), (dict(u_min=2.0, u_max=1.0), "u_min"), (dict(du_max=0.0), "du_max"),
     (dict(y_min=1.0, y_max=1.0), "y_min"), (dict(slack_weight=-1.0), "slack_weight"), (dict(solver="ECOS"), "solver")],
)
def test_predictive_qp_validates_its_arguments(kwargs, name):
    args = dict(N=5, Nu=1, lam=1.0) | kwargs
    with pytest.raises(ParameterError) as info:
        PredictiveQP(args.pop("N"), args.pop("Nu"), args.pop("lam"), **args)
    assert info.value.name == name


def test_records_survive_save_and_load(tmp_path):
    res = toolbox.simulate(short(paper(), 30), ConstrainedIMFAPC.paper(Nu=3, **BOUNDS), seeds=[0, 1])
    back = toolbox.Results.load(res.save(tmp_path / "qp.npz"))
    for name in ("solver_status", "fallback", "solver_iterations", "qp_step_time", "qp_violation"):
        np.testing.assert_array_equal(back.signals[name], res.signals[name])
    assert back.signals["solver_status"].dtype == np.int8
    assert back.metadata["controller"]["label"] == "ConstrainedIMFAPC"
    assert back.metadata["controller"]["law"]["kind"] == "ConstrainedPredictiveLaw"
