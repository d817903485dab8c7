"""NMPC's state terms: hard and soft state bounds, state and terminal weights, input scaling.

The cost is checked against its formula at random points of the NLP (exact up to the
rounding of a few hundred additions: rtol 1e-12); bounds by solving one step's problem
with and without them, so that each check can fail.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from toolbox.controllers.nmpc.law import NMPCLaw, PaperModel, StateSpaceModel
from toolbox.controllers.nmpc.problem import build_problem
from toolbox.errors import ParameterError


def _f(x, u, xp):  # a stable 2-state chain, the input entering the second state
    return [0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u]


def _g(x, xp):
    return x[0]


def _model(**kw):
    return StateSpaceModel(**(dict(transition=_f, output=_g, nx=2, x0=(0.0, 0.0)) | kw))


#: IPOPT to 1e-12: the plans below are compared at 1e-6, and the move weight (0.1) is the
#: smallest curvature of the cost in an input, so a solve's input error is about tol / 0.2.
TIGHT = {"ipopt.tol": 1e-12}


def _law(**kw):
    return NMPCLaw(**(dict(model=_model(), N=5, q=1.0, w=0.1, solver="ipopt", solver_options=TIGHT) | kw))


def _solve(law, x_hat, u_prev=0.0, ref=1.0):
    """One step's problem solved by IPOPT: the plan, split into inputs, lifted states and slacks."""
    solvers = law._solvers
    pb = solvers.pb
    p = np.zeros(pb.n_p)
    p[:pb.n_meas] = x_hat
    p[pb.n_meas] = u_prev
    p[pb.ref_slice] = ref
    sol = solvers.nlpsol(x0=np.zeros(pb.n_x), p=p, lbx=pb.lbx, ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)
    assert solvers.nlpsol.stats()["success"]
    x = np.asarray(sol["x"]).ravel()
    if pb.x_scale is not None:  # a scaled problem's variables: back to the inputs and states
        x = x * pb.x_scale
    N = pb.N
    states = x[N:N + 2 * N].reshape(2, N) if pb.n_z - pb.n_slack else None
    return x[:N], states, x[pb.n_x - pb.n_slack * N:]


@pytest.mark.parametrize("kw, name, text", [
    (dict(x_min=(0.0, 0.0, 0.0)), "x_min", "2 numbers (one per state of the model, nx = 2)"),
    (dict(x_max={2: 1.0}), "x_max state index", "an integer in 0 ... 1 (the model has 2 state(s))"),
    (dict(x_soft_max={-1: 1.0}), "x_soft_max state index", "an integer in 0 ... 1"),
    (dict(x_min=1.0, x_max=1.0), "x_min", "< x_max"),
    (dict(x_soft_min=(0.0, 2.0), x_soft_max=(1.0, 1.0)), "x_soft_min", "< x_soft_max"),
    (dict(soft_penalty=0.0), "soft_penalty", "> 0"),
    (dict(soft_penalty={0: -1.0}), "soft_penalty[0]", "> 0"),
    (dict(q_x=(1.0, -1.0)), "q_x[1]", ">= 0"),
    (dict(q_x=np.ones((3, 3))), "q_x", "2 × 2"),
    (dict(q_x_terminal=[[1.0, 2.0], [2.0, 1.0]]), "q_x_terminal", "positive semidefinite"),
    (dict(x_ref=(0.0, math.nan)), "x_ref[1]", "finite"),
    (dict(u_scale=0.0), "u_scale", "> 0"),
    (dict(q=0.0), "q", "> 0"),  # no state weight: the output weight stays required
])
def test_each_bad_state_term_is_named(kw, name, text):
    with pytest.raises(ParameterError) as info:
        _law(**kw)
    assert f"invalid {name}=" in str(info.value) and text in str(info.value)


@pytest.mark.parametrize("name, value", [("x_max", 1.0), ("x_soft_min", 0.0), ("q_x", 1.0), ("x_ref", 1.0),
                                         ("q_x_terminal", 1.0), ("soft_penalty", 2.0)])
def test_a_history_model_has_no_state_to_bound(name, value):
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=PaperModel(), N=3, solver="ipopt", **{name: value})
    assert f"invalid {name}=" in str(info.value) and "has no state" in str(info.value)


def test_state_bounds_do_not_go_with_the_condensed_qp():
    with pytest.raises(ParameterError, match="invalid solver='dense'"):
        _law(solver="dense", shooting="single", x_max=1.0)


def test_the_defaults_add_no_variable_constraint_or_cost_term():
    plain = build_problem(_model(), N=4, q=1.0, w=0.1, u_min=-1.0, u_max=1.0, du_max=math.inf, multiple=True)
    law = _law(N=4, u_min=-1.0, u_max=1.0)
    pb = law._solvers.pb
    assert (pb.n_x, pb.n_g, pb.n_slack) == (plain.n_x, plain.n_g, 0)
    assert str(pb.f) == str(plain.f) and str(pb.g) == str(plain.g)


def test_the_cost_is_its_formula_at_random_points():
    """Output, state (stage and terminal) and scaled move weights and the slack penalty, term by term."""
    N, xr, qx, qT, s, pen = 4, np.array([0.3, -0.2]), np.array([[2.0, 0.5], [0.5, 1.0]]), (0.0, 3.0), 4.0, 7.0
    law = _law(N=N, q=1.5, w=0.2, u_scale=s, q_x=qx, q_x_terminal=qT, x_ref=xr, x_soft_max={1: 0.1},
               soft_penalty=pen)
    pb = law._solvers.pb
    import casadi

    f = casadi.Function("f", [pb.x, pb.p], [pb.f])
    rng = np.random.default_rng(5)
    for _ in range(5):
        x, p = rng.normal(size=pb.n_x), rng.normal(size=pb.n_p)
        U, Z, E = s * x[:N], x[N:3 * N].reshape(2, N), x[3 * N:]  # the NLP's inputs are u / u_scale
        ref, u_prev = p[pb.ref_slice], p[pb.n_meas]
        dU = np.diff(np.concatenate([[u_prev], U])) / s
        e = Z - xr[:, None]
        expected = (1.5 * np.sum((ref - Z[0]) ** 2) + 0.2 * np.sum(dU ** 2)
                    + sum(e[:, k] @ qx @ e[:, k] for k in range(N - 1)) + e[:, -1] @ np.diag(qT) @ e[:, -1]
                    + pen * E.sum())
        np.testing.assert_allclose(float(f(x, p)), expected, rtol=1e-12)


def test_a_hard_state_bound_holds_and_binds():
    free = _solve(_law(), x_hat=(0.0, 0.0), ref=2.0)[1]
    assert free[1].max() > 0.6  # the unbounded plan drives the second state above the bound below
    u, states, _ = _solve(_law(x_max={1: 0.6}), x_hat=(0.0, 0.0), ref=2.0)
    assert states[1].max() <= 0.6 + 1e-8  # IPOPT's bound relaxation and tolerance, 1e-8
    assert states[1].max() > 0.6 - 1e-6  # active


def test_a_hard_state_bound_holds_with_single_shooting_too():
    law = _law(x_max={1: 0.6}, shooting="single")
    u, _, _ = _solve(law, x_hat=(0.0, 0.0), ref=2.0)
    x, top = np.zeros(2), 0.0
    for uk in u:
        x = np.array(_f(x, uk, np))
        top = max(top, x[1])
    assert 0.6 - 1e-6 < top <= 0.6 + 1e-8


def test_a_soft_bound_is_exact_with_a_large_penalty_and_gives_way_with_a_small_one():
    """do-mpc's L1 penalty: above the bound's multiplier the solution is the hard-bounded one;
    below it the state exceeds the bound and each slack is the violation, max(x - ub, 0)."""
    hard = _solve(_law(x_max={1: 0.6}), x_hat=(0.0, 0.0), ref=2.0)
    soft = _solve(_law(x_soft_max={1: 0.6}, soft_penalty=1e3), x_hat=(0.0, 0.0), ref=2.0)
    # 1e-5: the last input sits at the bound with a zero multiplier (nothing pulls it either way),
    # where an interior-point solution approaches the bound as sqrt(mu), about 3e-6 at tol 1e-12
    np.testing.assert_allclose(soft[0], hard[0], atol=1e-5)
    np.testing.assert_allclose(soft[2], 0.0, atol=1e-7)
    u, states, slack = _solve(_law(x_soft_max={1: 0.6}, soft_penalty=1e-3), x_hat=(0.0, 0.0), ref=2.0)
    assert states[1].max() > 0.65
    np.testing.assert_allclose(slack, np.maximum(states[1] - 0.6, 0.0), atol=1e-7)


def test_a_soft_lower_bound_pushes_from_below():
    u, states, slack = _solve(_law(x_soft_min={1: -0.1}, soft_penalty=1e3), x_hat=(0.0, 0.0), ref=-2.0)
    free = _solve(_law(), x_hat=(0.0, 0.0), ref=-2.0)[1]
    assert free[1].min() < -0.3
    assert states[1].min() >= -0.1 - 1e-7 and slack.max() < 1e-7


def test_the_input_scale_divides_the_move_weight():
    """w on Δ(u / s) is w / s² on Δu: the plans of (w, s) and (w / s², 1) are one problem."""
    a = _solve(_law(w=0.4, u_scale=2.0), x_hat=(0.1, -0.2), u_prev=0.3)[0]
    b = _solve(_law(w=0.1), x_hat=(0.1, -0.2), u_prev=0.3)[0]
    np.testing.assert_allclose(a, b, atol=1e-7)
    c = _solve(_law(w=0.4), x_hat=(0.1, -0.2), u_prev=0.3)[0]
    assert np.abs(a - c).max() > 1e-3


def test_scaled_variables_leave_the_plan_and_its_cost_unchanged():
    """x_scale changes the NLP's variables, not its optimum (tight IPOPT: 1e-6)."""
    law = _law(x_max={1: 0.6}, w=0.9, u_scale=3.0)
    scaled = dataclasses.replace(law, x_scale=(10.0, 0.1))
    pb = scaled._solvers.pb
    np.testing.assert_array_equal(pb.x_scale, np.concatenate([np.full(5, 3.0), np.full(5, 10.0), np.full(5, 0.1)]))
    a, sa, _ = _solve(law, x_hat=(0.0, 0.0), ref=2.0)
    b, sb, _ = _solve(scaled, x_hat=(0.0, 0.0), ref=2.0)
    np.testing.assert_allclose(b, a, atol=1e-6)
    np.testing.assert_allclose(sb, sa, atol=1e-6)


def test_a_state_weight_alone_tracks_the_state_reference():
    """q = 0 with a state weight: the plan takes the weighted state to x_ref."""
    law = _law(q=0.0, q_x=(0.0, 1.0), x_ref={1: 0.5}, w=1e-4, N=10)
    _, states, _ = _solve(law, x_hat=(0.0, 0.0))
    assert abs(states[1, -1] - 0.5) < 1e-3
