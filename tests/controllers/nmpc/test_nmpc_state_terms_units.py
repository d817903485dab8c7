"""NMPC's state terms checked directly, without a solve: the NLP's bounds, constraint rows,
scaling and cost at hand-chosen points (toolbox/controllers/nmpc/problem.py), the law's checks
of the state terms and what it stores (law.py), the run's use of a scaled plan and of state
feedback (run.py), and the state-space model's full-state and LTI constructors (statespace.py).

Every value here is exact or a few roundings of a short sum (rtol 1e-12): the expected numbers
are written from the problem statement, not read from the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from toolbox.controllers.nmpc.law import NMPCLaw, StateSpaceModel, _is_default  # noqa: E402
from toolbox.controllers.nmpc.problem import build_problem  # noqa: E402
from toolbox.errors import ParameterError  # noqa: E402

INF = math.inf


def _f(x, u, xp):  # a stable 2-state chain, the input entering the second state
    return [0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u]


def _g(x, xp):
    return x[0]


def _rhs(x, u, xp):  # a continuous-time chain for collocation (its transition is not used by the NLP)
    return [-x[0] + x[1], -2.0 * x[1] + u]


def _model(**kw):
    return StateSpaceModel(**(dict(transition=_f, output=_g, nx=2, x0=(0.0, 0.0)) | kw))


def _problem(model=None, N=3, multiple=True, **kw):
    base = dict(q=1.0, w=0.1, u_min=-INF, u_max=INF, du_max=INF)
    return build_problem(_model() if model is None else model, N=N, multiple=multiple, **(base | kw))


def _eval(pb, expr, x, p):
    return np.asarray(casadi.Function("e", [pb.x, pb.p], [expr])(x, p)).ravel()


def _simulate(x0, U):
    """The chain's states after each input of ``U``, (len(U), 2)."""
    x, out = np.asarray(x0, dtype=float), []
    for u in U:
        x = np.array(_f(x, u, np))
        out.append(x)
    return np.array(out)


# -- the NLP's bounds and rows ---------------------------------------------------------------

def test_hard_state_bounds_bound_each_states_block_and_nothing_else():
    """Multiple shooting: x_min / x_max of state i are the bounds of the N variables of state i's
    block; the inputs keep theirs; no constraint row is added."""
    pb = _problem(u_min=-1.0, u_max=2.0, x_min=(-3.0, -INF), x_max=(INF, 0.5))
    plain = _problem(u_min=-1.0, u_max=2.0)
    np.testing.assert_array_equal(pb.lbx, [-1.0] * 3 + [-3.0] * 3 + [-INF] * 3)
    np.testing.assert_array_equal(pb.ubx, [2.0] * 3 + [INF] * 3 + [0.5] * 3)
    assert (pb.n_g, pb.n_slack, pb.n_z, pb.cold_blocks, pb.x_scale) == (plain.n_g, 0, 2, (0, 1), None)


def test_single_shooting_bounds_each_bounded_state_by_one_row_per_stage():
    """Single shooting: a bounded state gets N rows, its predicted states, with its bounds as
    lbg / ubg (an unbounded state none); the rows evaluate to the simulated trajectory."""
    N, x0, U = 3, np.array([0.4, -0.3]), np.array([0.5, -1.0, 2.0])
    pb = _problem(N=N, multiple=False, x_max=(INF, 0.6))
    assert (pb.n_x, pb.n_g) == (N, N)
    np.testing.assert_array_equal(pb.lbg, [-INF] * N)
    np.testing.assert_array_equal(pb.ubg, [0.6] * N)
    p = np.concatenate([x0, [0.0], np.zeros(N)])
    np.testing.assert_allclose(_eval(pb, pb.g, U, p), _simulate(x0, U)[:, 1], rtol=1e-14)
    both = _problem(N=N, multiple=False, x_min=(-1.0, -2.0), x_max=(1.0, INF))
    np.testing.assert_array_equal(both.lbg, [-1.0] * N + [-2.0] * N)
    np.testing.assert_array_equal(both.ubg, [1.0] * N + [INF] * N)
    np.testing.assert_allclose(_eval(both, both.g, U, p), _simulate(x0, U).T.ravel(), rtol=1e-14)


def test_soft_bounds_add_one_slack_block_per_state_and_side_with_its_own_penalty():
    """Upper sides first, then lower: each a block of N slacks >= 0 (cold start 0), a row
    x - ε <= hi (x + ε >= lo) per stage, and the cost ρ_i Σ ε on top of the rest."""
    N, x0 = 3, np.array([0.4, -0.3])
    kw = dict(x_soft_max=(INF, 0.5), x_soft_min=(-0.2, -INF), soft_penalty=(3.0, 5.0))
    pb, plain = _problem(**kw), _problem()
    assert (pb.n_slack, pb.n_z, pb.n_x) == (2, 4, 5 * N)
    assert pb.cold_blocks == (0, 1, -1, -1)
    np.testing.assert_array_equal(pb.lbx[3 * N:], 0.0)
    np.testing.assert_array_equal(pb.ubx[3 * N:], INF)
    n0 = plain.n_g  # the shooting residuals come first
    np.testing.assert_array_equal(pb.lbg[n0:], [-INF] * N + [-0.2] * N)
    np.testing.assert_array_equal(pb.ubg[n0:], [0.5] * N + [INF] * N)
    rng = np.random.default_rng(1)
    z, p = rng.normal(size=pb.n_x), np.concatenate([x0, [0.1], rng.normal(size=N)])
    Z, E = z[N:3 * N].reshape(2, N), z[3 * N:].reshape(2, N)
    rows = _eval(pb, pb.g, z, p)[n0:]
    np.testing.assert_allclose(rows, np.concatenate([Z[1] - E[0], Z[0] + E[1]]), rtol=1e-14)
    cost, base = _eval(pb, pb.f, z, p)[0], _eval(plain, plain.f, z[:3 * N], p)[0]
    assert cost == pytest.approx(base + 5.0 * E[0].sum() + 3.0 * E[1].sum(), rel=1e-12)
    np.testing.assert_allclose(pb.cold_start(np.array([[0.3]]), p[None])[0, 3 * N:], 0.0)


def test_single_shooting_soft_bounds_read_the_substituted_states():
    """Without lifted states the soft rows are the predicted states minus the slack; the
    slacks are the only variables after the inputs."""
    N, x0, U = 2, np.array([0.4, -0.3]), np.array([0.5, -1.0])
    pb = _problem(N=N, multiple=False, x_soft_max=(INF, 0.2))
    assert (pb.n_x, pb.n_z, pb.n_slack, pb.cold_blocks) == (2 * N, 1, 1, (-1,))
    eps = np.array([0.25, 0.75])
    p = np.concatenate([x0, [0.0], np.zeros(N)])
    np.testing.assert_allclose(_eval(pb, pb.g, np.concatenate([U, eps]), p), _simulate(x0, U)[:, 1] - eps,
                               rtol=1e-14)
    np.testing.assert_array_equal(pb.ubg, [0.2] * N)


# -- a horizon of one -----------------------------------------------------------------------------

@pytest.mark.parametrize("multiple", [True, False])
def test_a_horizon_of_one_has_one_move_u_minus_u_prev(multiple):
    """N = 1, one input: the move is u(t) - u(t-1) alone, in the cost (w Δu²) and as the one
    Δu row of a finite du_max (bounds ±du_max); a solve with a far reference moves by du_max."""
    from toolbox.controllers.nmpc.law import PaperModel

    def law(shooting):
        return NMPCLaw(model=PaperModel(), N=1, q=1.0, w=0.1, du_max=0.5, shooting=shooting, solver="ipopt",
                       solver_options={"ipopt.tol": 1e-12})

    lifted = law("multiple")._solvers.pb
    pb = lifted if multiple else law("single")._solvers.pb
    n_model = 1 if multiple else 0  # the one shooting residual comes first
    assert pb.n_g == n_model + 1
    np.testing.assert_array_equal(pb.lbg, [0.0] * n_model + [-0.5])
    np.testing.assert_array_equal(pb.ubg, [0.0] * n_model + [0.5])
    u, u1, ref = 1.7, 0.4, 2.0
    p = np.zeros(pb.n_p)
    p[:2], p[pb.n_meas], p[pb.ref_slice] = (0.3, -0.2), u1, ref
    y = 0.9 - _eval(lifted, lifted.g, [u, 0.9], p)[0]  # the model's prediction: the residual is Z - prediction
    z = np.array([u, y])[:pb.n_x]
    assert _eval(pb, pb.g, z, p)[-1] == pytest.approx(u - u1, rel=1e-15)
    f = _eval(pb, pb.f, z, p)[0]
    assert f == pytest.approx((ref - y) ** 2 + 0.1 * (u - u1) ** 2, rel=1e-12)
    r = _eval(pb, pb.r, z, p)
    assert r.size == 2 and r @ r == pytest.approx(f, rel=1e-12)
    sol = law("multiple" if multiple else "single")._solvers
    x = sol.nlpsol(x0=np.zeros(pb.n_x), p=p, lbx=pb.lbx, ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)["x"]
    assert sol.nlpsol.stats()["success"]
    assert float(x[0]) - u1 == pytest.approx(0.5, abs=1e-7)  # the move bound binds (the reference far above)


# -- the state cost -----------------------------------------------------------------------------

@pytest.mark.parametrize("N", [1, 2, 3])
def test_stage_and_terminal_state_weights_split_at_the_last_stage(N):
    """q_x weighs stages 1 ... N-1 and q_x_terminal stage N (none of the stages when N = 1), both
    against x_ref; the Gauss-Newton residuals carry them: f = r'r."""
    x0, U, xr = np.array([0.4, -0.3]), np.array([0.5, -1.0, 2.0])[:N], np.array([0.1, -0.2])
    qx, qT = np.array([2.0, 0.5]), np.array([[1.0, 0.3], [0.3, 4.0]])
    states = _simulate(x0, U)
    p = np.concatenate([x0, [0.2], np.zeros(N)])
    dU = np.diff(np.concatenate([[0.2], U]))
    base = np.sum(states[:, 0] ** 2) + 0.1 * np.sum(dU ** 2)
    e = states - xr
    stage = sum(e[k] @ np.diag(qx) @ e[k] for k in range(N - 1))
    terminal = e[-1] @ qT @ e[-1]
    for kw, expected in [(dict(q_x=qx, q_x_terminal=qT), base + stage + terminal),
                         (dict(q_x=qx, q_x_terminal=0.0), base + stage),
                         (dict(q_x=0.0, q_x_terminal=qT), base + terminal),
                         (dict(q_x=qx), base + stage + e[-1] @ np.diag(qx) @ e[-1])]:
        pb = _problem(N=N, multiple=False, x_ref=tuple(xr), **kw)
        assert _eval(pb, pb.f, U, p)[0] == pytest.approx(expected, rel=1e-12)
        r = _eval(pb, pb.r, U, p)
        assert r @ r == pytest.approx(expected, rel=1e-12)


def test_zero_state_weights_add_no_residual():
    """Both state weights zero: the residuals are the output and move terms only (N + N)."""
    pb = _problem(N=3, x_ref=(1.0, 2.0), q_x=0.0, q_x_terminal=0.0)
    assert pb.r.numel() == 6


def test_an_output_weight_of_zero_leaves_the_state_cost_alone():
    """q = 0 with a state weight: no output term and no output residual."""
    N, x0, U = 2, np.array([0.4, -0.3]), np.array([0.5, -1.0])
    pb = _problem(N=N, multiple=False, q=0.0, q_x=(0.0, 1.0))
    p = np.concatenate([x0, [0.0], np.full(N, 7.0)])  # a reference that would weigh if q counted
    states = _simulate(x0, U)
    expected = 0.1 * np.sum(np.diff(np.concatenate([[0.0], U])) ** 2) + np.sum(states[:, 1] ** 2)
    assert _eval(pb, pb.f, U, p)[0] == pytest.approx(expected, rel=1e-12)
    r = _eval(pb, pb.r, U, p)
    assert r.size == N + 2 * N and r @ r == pytest.approx(expected, rel=1e-12)  # moves, then every stage's states


# -- scaling ------------------------------------------------------------------------------------

def test_scaled_variables_their_bounds_and_the_move_weight_on_scaled_inputs():
    """u_scale s and x_scale: the variables are value / scale, their bounds too (slacks
    unscaled); the move weight acts on Δ(u / s); the cost at a scaled point is the unscaled
    cost at the physical point."""
    N, s, xs = 2, 4.0, (10.0, 0.5)
    kw = dict(N=N, u_min=-2.0, u_max=6.0, x_min=(-5.0, -INF), x_max=(INF, 1.0), x_soft_max=(3.0, INF))
    pb = _problem(u_scale=s, x_scale=xs, **kw)
    np.testing.assert_array_equal(pb.x_scale, [s] * N + [10.0] * N + [0.5] * N + [1.0] * N)
    np.testing.assert_array_equal(pb.lbx, [-0.5] * N + [-0.5] * N + [-INF] * N + [0.0] * N)
    np.testing.assert_array_equal(pb.ubx, [1.5] * N + [INF] * N + [2.0] * N + [INF] * N)
    plain = _problem(**kw)
    rng = np.random.default_rng(3)
    z, p = rng.normal(size=pb.n_x), rng.normal(size=pb.n_p)
    scaled = _eval(pb, pb.f, z / pb.x_scale, p)[0]
    U, u_prev = z[:N], p[2]
    move = np.sum(np.diff(np.concatenate([[u_prev], U])) ** 2)
    assert scaled == pytest.approx(_eval(plain, plain.f, z, p)[0] + 0.1 * move * (1.0 / s ** 2 - 1.0), rel=1e-12)
    np.testing.assert_allclose(_eval(pb, pb.g, z / pb.x_scale, p), _eval(plain, plain.g, z, p), rtol=1e-12,
                               atol=1e-15)


def test_a_unit_scale_leaves_the_variables_unscaled():
    """u_scale 1 and x_scale 1 (numbers or per state): no scale vector, the same NLP."""
    plain = _problem()
    for kw in (dict(u_scale=1.0), dict(x_scale=(1.0, 1.0)), dict(u_scale=1, x_scale=1)):
        pb = _problem(**kw)
        assert pb.x_scale is None and str(pb.f) == str(plain.f)
    # single shooting has no lifted state to scale: x_scale leaves it as it is
    single = _problem(multiple=False, x_scale=(10.0, 0.5))
    assert single.x_scale is None and str(single.f) == str(_problem(multiple=False).f)


def test_only_the_input_scale_gives_a_scale_vector_of_ones_for_the_states():
    pb = _problem(N=2, u_scale=3.0)
    np.testing.assert_array_equal(pb.x_scale, [3.0, 3.0, 1.0, 1.0, 1.0, 1.0])
    pb = _problem(N=2, x_scale=(1.0, 2.0))
    np.testing.assert_array_equal(pb.x_scale, [1.0, 1.0, 1.0, 1.0, 2.0, 2.0])


def test_a_scaled_cold_start_holds_the_scaled_measurement():
    """A cold start is value / scale: inputs u_start / s, each state's block x_hat_i / x_scale_i."""
    pb = _problem(N=2, u_scale=4.0, x_scale=(10.0, 0.5))
    p = np.concatenate([[3.0, -1.0], [0.0], np.zeros(2)])
    np.testing.assert_allclose(pb.cold_start(np.array([[2.0]]), p[None])[0], [0.5, 0.5, 0.3, 0.3, -2.0, -2.0],
                               rtol=1e-15)


def test_collocation_points_take_their_states_bounds_scale_and_cold_start():
    """Each collocation block (after the nx state blocks, point j of state i at nx + j nx + i)
    has state i's bounds, scale and cold-start entry."""
    model = _model(rhs=_rhs, dt=0.1, collocation="radau", collocation_degree=2)
    N = 2
    pb = _problem(model, N=N, x_min=(-1.0, -2.0), x_max=(1.0, 2.0), x_scale=(10.0, 0.5))
    assert pb.n_z == 2 + 2 * 2 and pb.cold_blocks == (0, 1, 0, 1, 0, 1)
    scale = np.repeat([1.0, 10.0, 0.5, 10.0, 0.5, 10.0, 0.5], N)
    np.testing.assert_array_equal(pb.x_scale, scale)
    np.testing.assert_array_equal(pb.lbx * scale, np.repeat([-INF, -1.0, -2.0, -1.0, -2.0, -1.0, -2.0], N))
    np.testing.assert_array_equal(pb.ubx * scale, np.repeat([INF, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0], N))
    p = np.concatenate([[3.0, -1.0], [0.0], np.zeros(N)])
    np.testing.assert_allclose(pb.cold_start(np.array([[0.0]]), p[None])[0] * scale,
                               np.repeat([0.0, 3.0, -1.0, 3.0, -1.0, 3.0, -1.0], N), rtol=1e-15)


# -- the law's checks and what it stores --------------------------------------------------------

def _law(**kw):
    return NMPCLaw(**(dict(model=_model(), N=3, q=1.0, w=0.1, solver="ipopt") | kw))


def _message(**kw):
    with pytest.raises(ParameterError) as info:
        _law(**kw)
    return str(info.value)


def test_the_law_stores_the_checked_state_terms():
    """Mappings become one float per state with the field's default elsewhere; numbers stay."""
    law = _law(x_min={1: -1}, x_max=(2, INF), x_soft_min=-3, x_soft_max={0: 4}, soft_penalty={1: 6},
               x_ref=(1, 2), x_scale={0: 5}, q_x=[1, 0], q_x_terminal=np.array([[2, 0], [0, 1]]))
    assert law.x_min == (-INF, -1.0) and law.x_max == (2.0, INF)
    assert law.x_soft_min == -3.0 and law.x_soft_max == (4.0, INF)
    assert law.soft_penalty == (1.0, 6.0) and law.x_ref == (1.0, 2.0) and law.x_scale == (5.0, 1.0)
    assert all(type(v) is float for v in law.x_min + law.x_soft_max + law.soft_penalty + law.x_ref + law.x_scale)
    assert law.q_x == (1.0, 0.0) and type(law.q_x) is tuple  # weights as plain, hashable data
    assert law.q_x_terminal == ((2.0, 0.0), (0.0, 1.0)) and type(law.q_x_terminal) is tuple
    assert type(_law(q_x=np.int64(2)).q_x) is float
    default = _law()
    assert (default.x_min, default.x_max, default.soft_penalty, default.q_x_terminal) == (-INF, INF, 1.0, None)


@pytest.mark.parametrize("kw, message", [
    (dict(x_min=(0.0, 1.0), x_max=(1.0, 1.0)),
     "invalid x_min=(0.0, 1.0): expected < x_max = (1.0, 1.0) (on every state)"),
    (dict(x_soft_min={0: 2.0}, x_soft_max=2.0),
     "invalid x_soft_min=(2.0, -inf): expected < x_soft_max = 2.0 (on every state)"),
    (dict(x_scale={1: -1.0}), "invalid x_scale[1]=-1.0: expected > 0"),
    (dict(x_soft_max=(1.0, math.nan)), "invalid x_soft_max[1]=nan: expected a finite real number"),
    (dict(q_x_terminal=(1.0, 2.0, 3.0)), "q_x_terminal"),
])
def test_each_state_term_message_is_whole(kw, message):
    got = _message(**kw)
    assert got.startswith(message) if message.startswith("invalid") else f"invalid {message}" in got, got


def test_a_state_weight_lets_the_output_weight_be_zero_a_terminal_one_too():
    """q = 0 is allowed when q_x or q_x_terminal is nonzero (and refused with both zero)."""
    assert _law(q=0.0, q_x=(0.0, 1.0)).q == 0.0
    assert _law(q=0.0, q_x_terminal=(1.0, 0.0)).q == 0.0
    assert "invalid q=0.0" in _message(q=0.0, q_x=0.0, q_x_terminal=0.0)
    assert _law(q=0.0, q_x=(1.0, 0.0), q_x_terminal=0.0).q == 0.0  # stage weights alone


def test_a_history_models_state_terms_are_named_with_their_default_and_the_model():
    from toolbox.controllers.nmpc.law import PaperModel

    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=PaperModel(), N=3, solver="ipopt", x_scale=2.0)
    assert str(info.value) == ("invalid x_scale=2.0: expected its default (1.0): PaperModel has no state (use a "
                               "StateSpaceModel)")
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=PaperModel(), N=3, solver="ipopt", q_x_terminal=0.0)
    assert str(info.value).startswith("invalid q_x_terminal=0.0: expected its default (None)")
    # the defaults, given explicitly (also as ints), are accepted
    NMPCLaw(model=PaperModel(), N=3, solver="ipopt", x_min=-INF, soft_penalty=1, q_x=0, x_scale=1.0, q_x_terminal=None)


def test_is_default_compares_numbers_and_none_only():
    """A number equal to the default (of any numeric type, not a bool), or None for None."""
    assert _is_default(1, 1.0) and _is_default(np.float32(0.0), 0.0) and _is_default(np.int64(1), 1.0)
    assert _is_default(-INF, -INF) and _is_default(None, None)
    assert not _is_default(True, 1.0) and not _is_default(False, 0.0)
    assert not _is_default(2.0, 1.0) and not _is_default((1.0, 1.0), 1.0) and not _is_default({0: 1.0}, 1.0)
    assert not _is_default(None, 1.0) and not _is_default(0.0, None) and not _is_default("1.0", 1.0)


def test_the_options_that_do_not_combine_are_named_whole():
    model = _model(rhs=_rhs, dt=0.1, collocation="radau")
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=model, N=3, solver="ipopt", shooting="single")
    assert str(info.value) == ("invalid shooting='single': expected 'multiple' with a collocation model (its "
                               "collocation points are NLP variables)")
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=model, N=3, solver="dense")
    assert str(info.value).startswith("invalid shooting=\"single (solver='dense')\": expected 'multiple' with a "
                                      "collocation model")
    for kw in (dict(x_min=-1.0), dict(x_max={0: 1.0}), dict(x_soft_min=-1.0), dict(x_soft_max=1.0)):
        with pytest.raises(ParameterError) as info:
            _law(solver="dense", **kw)
        assert str(info.value) == ("invalid solver='dense': expected 'sqp', 'ipopt' or 'rti' with state bounds (the "
                                   "condensed QP takes input bounds only)")
    assert _law(solver="dense", q_x=1.0, soft_penalty=2.0).solver == "dense"  # no bound: the QP takes it
    assert _law(model=model, N=3, shooting="multiple").shooting == "multiple"


def test_the_built_problem_has_the_laws_state_terms():
    """The law hands every state term to the problem: bounds, slacks and scales as set."""
    law = _law(u_min=-1.0, u_max=1.0, u_scale=2.0, x_min={0: -3.0}, x_soft_max={1: 0.5}, soft_penalty=7.0,
               x_scale=(1.0, 4.0), q_x=(1.0, 0.0), x_ref=(0.5, 0.0), q_x_terminal=(0.0, 2.0))
    pb = law._solvers.pb
    assert pb.n_slack == 1
    np.testing.assert_array_equal(pb.x_scale, [2.0] * 3 + [1.0] * 3 + [4.0] * 3 + [1.0] * 3)
    np.testing.assert_array_equal(pb.lbx, [-0.5] * 3 + [-3.0] * 3 + [-INF] * 3 + [0.0] * 3)
    rng = np.random.default_rng(2)
    z, p = rng.normal(size=pb.n_x), rng.normal(size=pb.n_p)
    Z, E = (z * pb.x_scale)[3:9].reshape(2, 3), z[9:]
    U = (z * pb.x_scale)[:3]
    dU = np.diff(np.concatenate([[p[2]], U])) / 2.0
    expected = (np.sum((p[3:6] - Z[0]) ** 2) + 0.1 * np.sum(dU ** 2) + np.sum((Z[0, :2] - 0.5) ** 2)
                + 2.0 * Z[1, 2] ** 2 + 7.0 * E.sum())
    assert _eval(pb, pb.f, z, p)[0] == pytest.approx(expected, rel=1e-12)


# -- state-space models: full state, LTI systems, the continuous-time rhs --------------------------

def _decay(x, u, p, xp):  # dx/dt = -a x + b u, one state per input
    return [-p["a"] * x[0] + p["b"] * u]


def _ode_plant(output, ny=1):
    from toolbox.plants import ODEPlant

    return ODEPlant(rhs=_decay, output=output, x0=(0.5,), dt=0.1, params=dict(a=2.0, b=3.0), ny=ny, nu=1)


def test_a_full_state_model_of_one_state_outputs_the_state_itself():
    """State feedback on a one-state plant: the model's output is x[0] (a scalar), one output
    channel; its transition is the plant's RK4 sample."""
    plant = _ode_plant(lambda x, p, xp: x[0])
    model = StateSpaceModel.from_ode(plant, state_feedback=True)
    assert (model.nx, model.n_outputs, model.n_inputs, model.state_feedback) == (1, 1, 1, True)
    from toolbox.controllers.nmpc.statespace import trace_state_space

    f, g = trace_state_space(model)
    assert float(g(0.7)) == 0.7
    run = plant.start(1)
    run.x[:] = 0.7
    u = np.full((2, 1), 0.4)
    run.step(0, None, u)
    assert float(f(0.7, 0.4)) == pytest.approx(float(run.x[0, 0]), rel=1e-14)


def test_a_full_state_model_of_several_states_outputs_each_state():
    from toolbox.controllers.nmpc.do_mpc_example import full_state_plant
    from toolbox.controllers.nmpc.statespace import trace_state_space
    from toolbox.plants import CSTR

    model = StateSpaceModel.from_ode(full_state_plant(CSTR()), state_feedback=True)
    x = np.array([0.8, 0.5, 134.0, 130.0])
    np.testing.assert_array_equal(np.asarray(trace_state_space(model)[1](x)).ravel(), x)


def _state_of(x, p, xp):
    return x[0]


_decay.__fingerprint__, _state_of.__fingerprint__ = "decay-1", "state-1"


def test_an_ode_models_functions_carry_the_plants_fingerprints():
    """The RK4 sample and the output are told apart by the plant's functions, numbers, dt and
    substeps; the full-state output by its own tag; collocation's rhs by the ODE's."""
    plant = _ode_plant(_state_of)
    tag = f"rk4(decay-1, state-1, params=[('a', 2.0), ('b', 3.0)], dt=0.1, substeps={plant.substeps})"
    model = StateSpaceModel.from_ode(plant)
    assert model.transition.__fingerprint__ == model.output.__fingerprint__ == tag
    assert StateSpaceModel.from_ode(plant, state_feedback=True).output.__fingerprint__ == "full-state"
    radau = StateSpaceModel.from_ode(plant, discretization="radau", degree=3, elements=2)
    assert radau.rhs.__fingerprint__ == "ode(decay-1, params=[('a', 2.0), ('b', 3.0)])"
    assert (radau.dt, radau.collocation, radau.collocation_degree, radau.collocation_elements) == (0.1, "radau", 3, 2)
    assert StateSpaceModel.from_ode(plant).collocation is None
    bare = StateSpaceModel.from_ode(_ode_plant(lambda x, p, xp: x[0]))
    assert not hasattr(bare.transition, "__fingerprint__")


def test_from_ode_refuses_what_is_not_an_ode_plant_or_a_bool_whole():
    with pytest.raises(ParameterError) as info:
        StateSpaceModel.from_ode(object())
    assert str(info.value) == "invalid plant='object': expected a toolbox.plants.ODEPlant"
    with pytest.raises(ParameterError) as info:
        StateSpaceModel.from_ode(_ode_plant(lambda x, p, xp: x[0]), state_feedback=1)
    assert str(info.value) == "invalid state_feedback=1: expected True or False"
    with pytest.raises(ParameterError) as info:
        StateSpaceModel.from_ode(_ode_plant(lambda x, p, xp: 2.0 * x[0]), state_feedback=True)
    assert str(info.value) == ("invalid state_feedback=True: expected False, or a plant whose outputs are its 1 states "
                               "(ny = 1; output(x) = x); e.g. the same ODEPlant with an output function returning "
                               "the state")


def test_the_model_fields_that_do_not_combine_are_named_whole():
    with pytest.raises(ParameterError) as info:
        _model(collocation="radau", dt=0.1)
    assert str(info.value) == ("invalid model.collocation='radau': expected None for a model without rhs and dt "
                               "(collocation discretizes the continuous-time rhs; see from_ode)")
    with pytest.raises(ParameterError) as info:
        _model(collocation="radau", rhs=_rhs)
    assert "expected None for a model without rhs and dt" in str(info.value)
    with pytest.raises(ParameterError) as info:
        _model(collocation="legendre", rhs=_rhs, dt=0.1, delay=2)
    assert str(info.value) == ("invalid model.collocation='legendre': expected None for a model with an input delay "
                               "(delay = 2); collocation takes delay = 0")
    with pytest.raises(ParameterError) as info:
        _model(state_feedback=1)
    assert str(info.value) == "invalid model.state_feedback=1: expected True or False"
    with pytest.raises(ParameterError) as info:
        _model(state_feedback=True)
    assert str(info.value) == ("invalid model.state_feedback=True: expected False, or n_outputs = nx = 2 (the plant "
                               "measures the full state); the model has n_outputs = 1")
    with pytest.raises(ParameterError, match="invalid model.dt=0.0: expected > 0"):
        _model(rhs=_rhs, dt=0.0)
    model = _model(rhs=_rhs, dt=np.int64(1), collocation="radau", collocation_degree=3, collocation_elements=2)
    assert type(model.dt) is float and model.dt == 1.0
    scheme = model.collocation_scheme
    assert (scheme.scheme, scheme.degree, scheme.elements) == ("radau", 3, 2)
    assert _model(rhs=_rhs, dt=0.1).collocation_scheme is None


def test_the_traced_rhs_is_the_rhs_and_a_wrong_one_is_named():
    from toolbox.controllers.nmpc.statespace import trace_rhs

    f = trace_rhs(_model(rhs=_rhs, dt=0.1))
    np.testing.assert_array_equal(np.asarray(f([0.5, -1.0], 2.0)).ravel(), [-1.5, 4.0])
    vector = trace_rhs(_model(rhs=lambda x, u, xp: xp.vertcat(-x[0], u), dt=0.1))
    np.testing.assert_array_equal(np.asarray(vector([0.5, -1.0], 2.0)).ravel(), [-0.5, 2.0])
    two = StateSpaceModel(transition=lambda x, u, xp: [x[0] + u[0], x[1] + u[1]], output=lambda x, xp: x[0], nx=2,
                          n_inputs=2, rhs=lambda x, u, xp: [u[0] - x[0], u[1]], dt=0.1)
    np.testing.assert_array_equal(np.asarray(trace_rhs(two)([1.0, 2.0], [3.0, 4.0])).ravel(), [2.0, 4.0])
    with pytest.raises(ParameterError) as info:
        trace_rhs(_model(rhs=lambda x, u, xp: [x[0]], dt=0.1))
    assert str(info.value).endswith(": expected a function returning 2 derivatives (got shape (1, 1))")
    assert str(info.value).startswith("invalid model.rhs=")
    with pytest.raises(ParameterError) as info:
        trace_rhs(_model(rhs=lambda x, u, xp: [x[0] / "a", u], dt=0.1))
    assert str(info.value).startswith("invalid model.rhs=") and "a function CasADi can trace (tracing failed: " in \
        str(info.value)


def _lti(D=0.0):
    import control

    A, B, C = np.array([[0.9, 0.2], [0.0, 0.7]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.5]])
    return control.ss(A, B, C, np.array([[D]]), 0.1)


def test_an_lti_model_without_feedthrough_is_its_matrices():
    from toolbox.controllers.nmpc.statespace import trace_state_space

    model = StateSpaceModel.from_lti(_lti(), x0=(1.0, -1.0))
    assert (model.nx, model.n_inputs, model.n_outputs, model.x0) == (2, 1, 1, (1.0, -1.0))
    f, g = trace_state_space(model)
    x, u = np.array([0.3, -0.4]), 0.6
    np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), [0.9 * 0.3 + 0.2 * -0.4, 0.7 * -0.4 + u], rtol=1e-15)
    assert float(g(x)) == pytest.approx(0.3 + 0.5 * -0.4, rel=1e-15)
    assert model.transition.__fingerprint__ == ("lti(A=[[0.9, 0.2], [0.0, 0.7]], B=[[0.0], [1.0]], C=[[1.0, 0.5]], "
                                                "D=[[0.0]])")


def test_an_lti_model_with_feedthrough_carries_the_last_input_in_its_state():
    """D != 0: the state is [x; u(t-1)], the output C x + D u(t-1), x0 padded with 0."""
    from toolbox.controllers.nmpc.statespace import trace_state_space

    model = StateSpaceModel.from_lti(_lti(D=2.0), x0=(1.0, -1.0))
    assert (model.nx, model.x0) == (3, (1.0, -1.0, 0.0))
    f, g = trace_state_space(model)
    x, u = np.array([0.3, -0.4, 0.25]), 0.6
    np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), [0.9 * 0.3 + 0.2 * -0.4, 0.7 * -0.4 + u, u], rtol=1e-15)
    assert float(g(x)) == pytest.approx(0.3 + 0.5 * -0.4 + 2.0 * 0.25, rel=1e-15)
    assert StateSpaceModel.from_lti(_lti(D=2.0)).x0 == (0.0, 0.0, 0.0)


def test_an_lti_model_of_two_channels_and_a_transfer_function():
    import control

    from toolbox.controllers.nmpc.statespace import trace_state_space

    A, B = np.array([[0.5, 0.0], [0.1, 0.6]]), np.array([[1.0, 0.0], [0.0, 2.0]])
    C, D = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[0.0, 0.0], [0.0, 3.0]])
    model = StateSpaceModel.from_lti(control.ss(A, B, C, D, 1.0))
    assert (model.nx, model.n_inputs, model.n_outputs) == (4, 2, 2)
    f, g = trace_state_space(model)
    x, u = np.array([0.2, -0.3, 0.4, 0.5]), np.array([0.7, -0.1])
    np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), np.concatenate([A @ x[:2] + B @ u, u]), rtol=1e-15)
    np.testing.assert_allclose(np.asarray(g(x)).ravel(), C @ x[:2] + D @ x[2:], rtol=1e-15)
    tf = StateSpaceModel.from_lti(control.tf([1.0], [1.0, -0.5], 1.0))
    assert (tf.nx, tf.n_inputs, tf.n_outputs) == (1, 1, 1)
    for system in (control.ss(A, B, C, D), control.ss([], [], [], [[1.0]], 1.0), "A"):
        with pytest.raises(ParameterError) as info:
            StateSpaceModel.from_lti(system)
        assert str(info.value).endswith(": expected a discrete-time python-control LTI system with at least one state")


# -- the run: a scaled plan applied in the inputs' units ------------------------------------------

def _one_step(law, t=1):
    """One step of a one-realization run from x_hat = x0 with u(t-1) = 0.2 and reference 1."""
    run = law.start(1, 4)
    y_hat, u = np.zeros((5, 1)), np.zeros((5, 1))
    u[t - 1] = 0.2
    return run, u, run.step(t, y_hat, y_hat, u, np.ones(12))


def test_a_scaled_run_applies_and_falls_back_on_the_plans_physical_inputs():
    """With u_scale s the plan holds u / s: the applied input, and the plan's next input of a
    fallback, are plan · s, the same as the unscaled law's (w / s² on Δu is the same problem)."""
    s, opts = 4.0, {"ipopt.tol": 1e-12}
    model = _model(process_noise=0.0, initial_covariance=0.0)  # the filter keeps x0: the same start
    plain = NMPCLaw(model=model, N=3, q=1.0, w=0.1 / s ** 2, solver="ipopt", solver_options=opts)
    scaled = NMPCLaw(model=model, N=3, q=1.0, w=0.1, u_scale=s, solver="ipopt", solver_options=opts)
    run_p, u, applied_p = _one_step(plain)
    run_s, _, applied_s = _one_step(scaled)
    np.testing.assert_allclose(run_s.plans[0, :3] * s, run_p.plans[0, :3], atol=1e-8)
    np.testing.assert_allclose(applied_s, run_s.plans[0, 0] * s, rtol=1e-15)
    np.testing.assert_allclose(applied_p, run_p.plans[0, 0], rtol=1e-15)
    assert abs(run_p.plans[0, 0]) > 0.1  # a move, so that a wrong scale shows
    # the fallback at t = 2 (as if the solve failed): the plan's second input, in the inputs' units
    got_s = run_s._fall_back(2, np.array([0]), u[1][:, None])
    got_p = run_p._fall_back(2, np.array([0]), u[1][:, None])
    np.testing.assert_allclose(got_s, got_p, atol=1e-8)
    np.testing.assert_allclose(got_p, run_p.plans[0, 1], rtol=1e-15)


def test_a_plant_of_other_channels_than_the_models_is_refused_whole():
    """check_channels compares (ny, nu) with the model's (n_outputs, n_inputs) and names both."""
    law = _law()
    law.check_channels(1, 1)
    for ny, nu in ((2, 1), (1, 2)):
        with pytest.raises(ParameterError) as info:
            law.start(1, 3, ny, nu)
        assert str(info.value) == (f"invalid plant channels='{ny} output(s), {nu} input(s)': expected the model's "
                                   "channels, 1 output(s) and 1 input(s) (StateSpaceModel's n_outputs and n_inputs)")
    two = NMPCLaw(model=StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + u[0] + u[1]],
                                        output=lambda x, xp: x[0], nx=1, n_inputs=2), N=2, solver="ipopt")
    two.check_channels(1, 2)
    with pytest.raises(ParameterError, match="expected the model's channels, 1 output\\(s\\) and 2 input\\(s\\)"):
        two.check_channels(1, 1)
    assert law.horizon == 3 and _law(model=_model(delay=2)).horizon == 5


def test_a_pickled_law_rebuilds_its_problem_with_the_state_terms():
    """The pickled state has no solvers; unpickling builds them again, the same NLP."""
    import pickle

    law = _law(x_max=(INF, 0.6), x_soft_min={0: -1.0}, u_scale=2.0, x_scale=(3.0, 1.0), q_x=(0.0, 1.0))
    assert "_solvers" not in law.__getstate__() and "_solvers" in law.__dict__
    back = pickle.loads(pickle.dumps(law))
    a, b = law._solvers.pb, back._solvers.pb
    assert back._solvers is not law._solvers  # (the model compares by identity: eq=False)
    assert (back.x_max, back.x_soft_min, back.u_scale, back.x_scale) == (law.x_max, law.x_soft_min, 2.0, (3.0, 1.0))
    np.testing.assert_array_equal(b.lbx, a.lbx)
    np.testing.assert_array_equal(b.ubx, a.ubx)
    np.testing.assert_array_equal(b.x_scale, a.x_scale)
    assert str(b.f) == str(a.f) and str(b.g) == str(a.g)


def test_each_inputs_scale_multiplies_its_own_plan_entries():
    """Two inputs with scales (2, 5) and a scaled state: the run applies input c's first plan
    entry (at c N) times its own scale, also in the plan fallback."""
    model = StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + u[0] - 0.3 * u[1]], output=lambda x, xp: x[0],
                            nx=1, n_inputs=2, process_noise=0.0, initial_covariance=0.0)
    law = NMPCLaw(model=model, N=3, q=1.0, w=(0.1, 0.2), u_scale=(2.0, 5.0), x_scale=7.0, solver="ipopt",
                  solver_options={"ipopt.tol": 1e-12})
    run = law.start(1, 4, 1, 2)
    np.testing.assert_array_equal(run._u_scale, [2.0, 5.0])
    y_hat, u = np.zeros((5, 1, 1)), np.zeros((5, 1, 2))
    applied = run.step(1, y_hat, y_hat, u, np.ones((12, 1)))
    plan = run.plans[0]
    np.testing.assert_allclose(applied[0], [plan[0] * 2.0, plan[3] * 5.0], rtol=1e-15)
    assert np.abs(applied).min() > 1e-2  # both inputs move, so that each scale shows
    np.testing.assert_allclose(run._fall_back(2, np.array([0]), u[1]), [[plan[1] * 2.0, plan[4] * 5.0]],
                               rtol=1e-15)


def test_a_plant_whose_outputs_equal_its_state_only_at_x0_is_refused():
    """The full-state check looks at x0 and at a second point away from it: outputs that are the
    constant x0 pass the first and fail the second."""
    from toolbox.plants import ODEPlant

    def rhs(x, u, p, xp):
        return [-x[0] + u, -x[1]]

    const = ODEPlant(rhs=rhs, output=lambda x, p, xp: [0.0 * x[0] + 0.5, 0.0 * x[1] - 0.25], x0=(0.5, -0.25),
                     dt=0.1, ny=2)
    with pytest.raises(ParameterError, match="invalid state_feedback=True: expected False, or a plant whose outputs "
                                             "are its 2 states \\(ny = 2; output\\(x\\) = x\\)"):
        StateSpaceModel.from_ode(const, state_feedback=True)
    full = ODEPlant(rhs=rhs, output=lambda x, p, xp: [x[0], x[1]], x0=(0.5, -0.25), dt=0.1, ny=2)
    assert StateSpaceModel.from_ode(full, state_feedback=True).n_outputs == 2
    one = ODEPlant(rhs=rhs, output=lambda x, p, xp: x[0], x0=(0.5, -0.25), dt=0.1)
    with pytest.raises(ParameterError, match="its 2 states \\(ny = 1; "):
        StateSpaceModel.from_ode(one, state_feedback=True)


@pytest.mark.parametrize("name, value, got", [("u_min", (-1.0, -2.0), 2), ("u_max", [1.0, 2.0, 3.0], 3),
                                              ("du_max", (0.5, 0.5), 2), ("u_scale", (1.0, 2.0), 2)])
def test_an_input_bound_or_scale_of_another_length_is_named_whole(name, value, got):
    with pytest.raises(ParameterError) as info:
        _law(**{name: value})
    assert str(info.value) == (f"invalid {name}={tuple(float(v) for v in value)}: expected a real number or a "
                               f"sequence of 1 (one per input), shape (1,); got shape ({got},)")


def test_input_bounds_and_scales_of_one_per_input_are_stored_as_tuples_of_floats():
    law = _law(u_min=[-1], u_max=(2,), du_max=[0.5], u_scale=(3,))
    assert (law.u_min, law.u_max, law.du_max, law.u_scale) == ((-1.0,), (2.0,), (0.5,), (3.0,))
    assert all(type(v) is float for v in law.u_min + law.u_max + law.du_max + law.u_scale)
    assert _law(u_min=-1, u_scale=2).u_min == -1.0 and type(_law(u_scale=2).u_scale) is float


# -- two inputs and two outputs: the channel-major layout ----------------------------------------------

def _mimo(x, u, xp):
    return [0.9 * x[0] + 0.2 * x[1] + u[0], 0.7 * x[1] + 0.5 * u[1]]


def _mimo_out(x, xp):
    return [x[0], x[0] + x[1]]


@pytest.mark.parametrize("multiple", [True, False])
def test_two_channels_cost_bounds_and_move_rows_channel_by_channel(multiple):
    """U is one block of N per input, the reference one block per output; the cost is
    Σ_k e_k' Q e_k + Σ_k Δu_k' R Δu_k (Q a matrix, R one weight per input, Δu scaled per
    input), the Δu rows one block per input with ±du_max of that input, the input bounds
    per input."""
    N = 3
    model = StateSpaceModel(transition=_mimo, output=_mimo_out, nx=2, n_inputs=2, n_outputs=2)
    Q, R, s = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([0.1, 0.3]), np.array([1.0, 2.0])
    pb = build_problem(model, N=N, q=tuple(map(tuple, Q)), w=tuple(R), u_min=(-1.0, -2.0), u_max=(1.0, 3.0),
                       du_max=(0.5, INF), multiple=multiple, u_scale=tuple(s))
    assert pb.first_inputs.tolist() == [0, N] and pb.ref_slice == slice(4, 4 + 2 * N)
    n_model = 2 * N if multiple else 0
    assert pb.n_g == n_model + 2 * N
    np.testing.assert_array_equal(pb.lbg[n_model:], [-0.5] * N + [-INF] * N)
    np.testing.assert_array_equal(pb.ubg[n_model:], [0.5] * N + [INF] * N)
    np.testing.assert_array_equal(pb.lbx[:2 * N] * s.repeat(N), [-1.0] * N + [-2.0] * N)
    np.testing.assert_array_equal(pb.ubx[:2 * N] * s.repeat(N), [1.0] * N + [3.0] * N)
    rng = np.random.default_rng(4)
    U = rng.normal(size=(N, 2))  # U[k, c]
    x0, u_prev, ref = np.array([0.4, -0.3]), np.array([0.2, -0.1]), rng.normal(size=(N, 2))
    x, states, outputs = x0, [], []
    for k in range(N):
        x = np.array(_mimo(x, U[k], np))
        states.append(x)
        outputs.append(np.array(_mimo_out(x, np)))
    states, outputs = np.array(states), np.array(outputs)
    z = np.concatenate([U.T.ravel() / s.repeat(N)] + ([states.T.ravel()] if multiple else []))
    p = np.concatenate([x0, u_prev, ref.T.ravel()])
    dU = np.diff(np.vstack([u_prev, U]), axis=0)
    e = ref - outputs
    expected = sum(e[k] @ Q @ e[k] for k in range(N)) + sum((dU[k] / s) @ np.diag(R) @ (dU[k] / s) for k in range(N))
    assert _eval(pb, pb.f, z, p)[0] == pytest.approx(expected, rel=1e-12)
    r = _eval(pb, pb.r, z, p)
    assert r @ r == pytest.approx(expected, rel=1e-12)
    g = _eval(pb, pb.g, z, p)
    np.testing.assert_allclose(g[n_model:], dU.T.ravel(), rtol=1e-14, atol=1e-15)
    if multiple:
        np.testing.assert_allclose(g[:n_model], 0.0, atol=1e-14)  # the simulated states solve the model rows
    cold = pb.cold_start(np.array([[0.5, -1.0]]), p[None])[0]
    np.testing.assert_allclose(cold[:2 * N] * s.repeat(N), [0.5] * N + [-1.0] * N, rtol=1e-15)


def test_the_measurement_noise_of_several_outputs_as_a_matrix():
    """A number is R times the identity, one variance per output the diagonal, a matrix itself."""
    def two(noise):
        return StateSpaceModel(transition=_mimo, output=_mimo_out, nx=2, n_inputs=2, n_outputs=2,
                               measurement_noise=noise)

    np.testing.assert_array_equal(two(0.5).matrix("measurement_noise"), 0.5 * np.eye(2))
    np.testing.assert_array_equal(two((0.5, 2.0)).matrix("measurement_noise"), np.diag([0.5, 2.0]))
    R = [[2.0, 0.5], [0.5, 1.0]]
    np.testing.assert_array_equal(two(R).matrix("measurement_noise"), R)
    assert two([1, 2]).measurement_noise == (1.0, 2.0)
    with pytest.raises(ParameterError) as info:
        two((1.0, 0.0))
    assert str(info.value) == "invalid model.measurement_noise[1]=0.0: expected > 0"


def test_the_kalman_filter_of_two_inputs_and_outputs_is_the_linear_kalman_filter():
    """On a linear model the EKF is the Kalman filter: the first call corrects the prior, the
    next predicts with A, B and Q and corrects (gain P C' S⁻¹, Joseph form), written with numpy."""
    from toolbox.controllers.nmpc.statespace import KalmanRun, trace_state_space

    A, B, C = np.array([[0.9, 0.2], [0.0, 0.7]]), np.array([[1.0, 0.0], [0.0, 0.5]]), np.array([[1.0, 0.0],
                                                                                                [1.0, 1.0]])
    Q, R, P0 = np.diag([1e-2, 2e-2]), np.array([[0.3, 0.1], [0.1, 0.2]]), np.array([[1.0, 0.2], [0.2, 0.5]])
    model = StateSpaceModel(transition=_mimo, output=_mimo_out, nx=2, n_inputs=2, n_outputs=2, x0=(0.5, -0.5),
                            process_noise=Q, measurement_noise=R, initial_covariance=P0)
    kalman = KalmanRun(model, *trace_state_space(model), 2)

    def update(x, P, y):
        S = C @ P @ C.T + R
        K = P @ C.T @ np.linalg.inv(S)
        I_KC = np.eye(2) - K @ C
        return x + K @ (y - C @ x), I_KC @ P @ I_KC.T + K @ R @ K.T, y - C @ x

    y0, y1, u0 = np.array([[0.4, 0.1], [0.6, -0.2]]), np.array([[0.9, 0.3], [0.2, 0.0]]), np.array([[0.3, -0.6],
                                                                                                     [0.0, 1.0]])
    kalman.correct(np.zeros((2, 2)), y0)
    for b in range(2):
        x, P, innov = update(np.array([0.5, -0.5]), P0, y0[b])
        np.testing.assert_allclose(kalman.x[b], x, rtol=1e-12)
        np.testing.assert_allclose(kalman.P[b].reshape(2, 2, order="F"), P, rtol=1e-12)
        np.testing.assert_allclose(kalman.innovation[b], innov, rtol=1e-12)
    prev = kalman.x.copy(), kalman.P.copy()
    kalman.correct(u0, y1)
    for b in range(2):
        P_pred = A @ prev[1][b].reshape(2, 2, order="F") @ A.T + Q
        x, P, innov = update(A @ prev[0][b] + B @ u0[b], P_pred, y1[b])
        np.testing.assert_allclose(kalman.x[b], x, rtol=1e-12)
        np.testing.assert_allclose(kalman.P[b].reshape(2, 2, order="F"), P, rtol=1e-12)
        np.testing.assert_allclose(kalman.innovation[b], innov, rtol=1e-12)
    kept = kalman.x[1].copy()
    kalman.correct(np.array([[0.0, 0.0], [0.0, np.nan]]), y1)  # a row with a non-finite input keeps its estimate
    np.testing.assert_array_equal(kalman.x[1], kept)
    assert np.isnan(kalman.innovation[1]).all() and np.isfinite(kalman.innovation[0]).all()


def _two_by_two(y, u, xp):  # y = [y(t), y(t-1)], u = [u(t-d), u(t-d-1)], each a list of two channels
    return [0.5 * y[0][0] + 0.1 * y[1][1] + u[0][0] + 0.3 * u[1][1],
            0.2 * y[0][1] - 0.4 * y[1][0] + 0.7 * u[0][1] + 0.2 * u[1][0]]


@pytest.mark.parametrize("multiple", [True, False])
def test_a_two_channel_history_model_with_a_delay_reads_each_past_sample_by_channel(multiple):
    """Two outputs, two inputs, two lags of each, delay 1: the measurement and the past inputs
    are time-major (y(t)'s channels, then y(t-1)'s), the lifted outputs channel-major; at the
    outputs simulated by hand every model row is 0 and the cost is theirs."""
    from toolbox.controllers.nmpc.models import FunctionModel

    N, d = 2, 1
    model = FunctionModel(function=_two_by_two, output_lags=2, input_lags=2, delay=d, n_outputs=2, n_inputs=2)
    pb = build_problem(model, N=N, q=1.0, w=0.1, u_min=-INF, u_max=INF, du_max=INF, multiple=multiple)
    assert (pb.n_meas, pb.nu_past) == (4, 2)
    y_t, y_t1 = np.array([0.4, -0.3]), np.array([0.2, 0.6])
    u_t1, u_t2 = np.array([0.5, -0.5]), np.array([-0.2, 0.9])
    U = np.array([[0.3, -0.7], [1.1, 0.4]])  # U[k, c]: u(t + k)
    inputs = {-2: u_t2, -1: u_t1, 0: U[0], 1: U[1]}
    ys = {0: y_t, -1: y_t1}
    for k in range(N + d):  # stage k predicts y(t + k + 1) with u(t + k - d), u(t + k - d - 1)
        ys[k + 1] = np.array(_two_by_two([ys[k], ys[k - 1]], [inputs[k - d], inputs[k - d - 1]], np))
    predicted = np.array([ys[d + 1 + k] for k in range(N)])  # the weighted outputs, (N, 2)
    ref = np.array([[1.0, -1.0], [0.5, 2.0]])
    p = np.concatenate([y_t, y_t1, u_t1, u_t2, ref.T.ravel()])
    z = np.concatenate([U.T.ravel()] + ([predicted.T.ravel()] if multiple else []))
    if multiple:
        np.testing.assert_allclose(_eval(pb, pb.g, z, p), 0.0, atol=1e-14)
    dU = np.diff(np.vstack([u_t1, U]), axis=0)
    expected = np.sum((ref - predicted) ** 2) + 0.1 * np.sum(dU ** 2)
    assert _eval(pb, pb.f, z, p)[0] == pytest.approx(expected, rel=1e-12)
    cold = pb.cold_start(np.array([[0.5, -1.0]]), p[None])[0]
    np.testing.assert_array_equal(cold[2 * N:], np.repeat(y_t, N) if multiple else [])


def test_a_two_input_state_space_model_with_a_delay_reads_the_past_inputs_by_channel():
    """Delay 2 with two inputs: stage 0 moves the state with u(t-2)'s channels, stage 1 with
    u(t-1)'s (the second sample of the past-input section), then the plan."""
    N, d = 2, 2
    model = StateSpaceModel(transition=_mimo, output=_mimo_out, nx=2, n_inputs=2, n_outputs=2, delay=d)
    pb = build_problem(model, N=N, q=1.0, w=0.1, u_min=-INF, u_max=INF, du_max=INF, multiple=False)
    x0, u_t1, u_t2 = np.array([0.4, -0.3]), np.array([0.5, -0.5]), np.array([-0.2, 0.9])
    U = np.array([[0.3, -0.7], [1.1, 0.4]])
    x = x0
    for u in (u_t2, u_t1):
        x = np.array(_mimo(x, u, np))
    outputs = []
    for u in U:
        x = np.array(_mimo(x, u, np))
        outputs.append(_mimo_out(x, np))
    ref = np.zeros((N, 2))
    p = np.concatenate([x0, u_t1, u_t2, ref.T.ravel()])
    dU = np.diff(np.vstack([u_t1, U]), axis=0)
    expected = np.sum(np.array(outputs) ** 2) + 0.1 * np.sum(dU ** 2)
    assert _eval(pb, pb.f, U.T.ravel(), p)[0] == pytest.approx(expected, rel=1e-12)


def test_both_soft_sides_of_one_state_each_bound_one_side_only():
    """A state softened from above and below: its upper rows are x - ε <= hi (no lower bound),
    its lower rows x + ε >= lo (no upper bound), upper side first."""
    N = 2
    pb, plain = _problem(N=N, x_soft_min=(-0.2, -INF), x_soft_max=(0.5, INF), soft_penalty=(3.0, 1.0)), _problem(N=N)
    n0 = plain.n_g
    assert pb.n_slack == 2
    np.testing.assert_array_equal(pb.lbg[n0:], [-INF] * N + [-0.2] * N)
    np.testing.assert_array_equal(pb.ubg[n0:], [0.5] * N + [INF] * N)


def test_a_bad_rhs_or_element_count_is_named_even_without_collocation():
    """The rhs is checked as a function when given; the collocation fields are checked when the
    model predicts with its transition too (a bad value is named at once)."""
    with pytest.raises(ParameterError) as info:
        _model(rhs=3.0)
    assert str(info.value) == "invalid model.rhs=3.0: expected a callable (or the name of a registered function)"
    with pytest.raises(ParameterError) as info:
        _model(collocation_elements=0)
    assert str(info.value) == "invalid collocation.elements=0: expected an integer in [1, 100]"
