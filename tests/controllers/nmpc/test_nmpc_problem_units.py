"""NMPC's problem builder checked directly, without a solve (toolbox/controllers/nmpc/problem.py):
the record's defaults, the batched solver's buffers, a problem without constraint rows, and a
history model's shooting rows at points that are not a simulated trajectory (where every row
reads its own stage's values).

The expected numbers are written from the problem statement (the module docs), not read from
the code; each is exact or a few roundings of a short sum (rtol 1e-14).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from toolbox.controllers.nmpc.law import StateSpaceModel  # noqa: E402
from toolbox.controllers.nmpc.models import FunctionModel  # noqa: E402
from toolbox.controllers.nmpc.problem import Problem, allocate_batch, build_problem  # noqa: E402
from toolbox.controllers.solvers import SolverStatus  # noqa: E402

INF = math.inf


def _eval(pb, expr, x, p):
    return np.asarray(casadi.Function("e", [pb.x, pb.p], [expr])(x, p)).ravel()


def _record(n_x, n_g, n_z, **kw):
    """A Problem of the given sizes (symbols only; the builder is not involved)."""
    x, p = casadi.SX.sym("x", n_x), casadi.SX.sym("p", 4)
    g = casadi.SX.sym("g", n_g)
    return Problem(x=x, p=p, f=casadi.sumsqr(x), g=g, r=x, lbx=np.zeros(n_x), ubx=np.zeros(n_x),
                   lbg=np.zeros(n_g), ubg=np.zeros(n_g), N=2, delay=0, n_meas=1, nu_past=1, n_stage=0,
                   n_z=n_z, state_space=True, **kw)


def test_a_problem_record_without_cold_blocks_starts_each_lifted_block_at_its_own_entry():
    """Without ``cold_blocks`` lifted block i starts at measurement entry i (none without lifted
    blocks); given ones are kept as they are."""
    assert _record(8, 0, 3).cold_blocks == (0, 1, 2)
    assert _record(2, 0, 0).cold_blocks == ()
    assert _record(8, 0, 3, cold_blocks=(1, 0, -1)).cold_blocks == (1, 0, -1)


def test_allocate_batch_gives_each_realization_zeroed_buffers_and_an_unsolved_outcome():
    """Per realization: start, parameters, multipliers and solution rows of zeros sized by the
    problem (n_x, n_p, n_g), ``ok`` False (a boolean mask), status NOT_SOLVED (int8) and -1
    iterations (int32), the values a row keeps until a solve reports."""
    pb = _record(5, 3, 1)

    class Holder:
        pass

    solver = Holder()
    allocate_batch(solver, pb, 4)
    for name, cols in (("X0", 5), ("LX0", 5), ("X", 5), ("LX", 5), ("P", 4), ("LG0", 3), ("LG", 3)):
        a = getattr(solver, name)
        assert a.shape == (4, cols) and a.dtype == np.float64, name
        np.testing.assert_array_equal(a, 0.0)
    assert solver.ok.dtype == np.bool_ and solver.ok.shape == (4,) and not solver.ok.any()
    assert solver.status.dtype == np.int8 and solver.status.tolist() == [SolverStatus.NOT_SOLVED] * 4
    assert solver.iterations.dtype == np.int32 and solver.iterations.tolist() == [-1] * 4


def test_a_single_shooting_problem_without_bounds_on_moves_or_states_has_no_rows():
    """Single shooting, no finite du_max and no state bounds: the constraint vector is the
    empty 0 x 1 column, and so are its bounds."""
    model = StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + u], output=lambda x, xp: x[0], nx=1)
    pb = build_problem(model, N=3, q=1.0, w=0.1, u_min=-1.0, u_max=1.0, du_max=INF, multiple=False)
    assert pb.g.shape == (0, 1) and pb.n_g == 0
    assert pb.lbg.shape == (0,) and pb.ubg.shape == (0,)
    assert pb.lbg.dtype == np.float64 and pb.ubg.dtype == np.float64


def _lagged(y, u, xp):  # y(t+1) = 0.5 y(t) - 0.2 y(t-1) + u(t-d) + 0.3 u(t-d-1)
    return 0.5 * y[0] - 0.2 * y[1] + u[0] + 0.3 * u[1]


@pytest.mark.parametrize("delay", [0, 1])
def test_a_history_models_shooting_rows_read_the_lifted_outputs_of_their_own_stages(delay):
    """Multiple shooting, one channel, two lags of each: one row per planned stage, row k =
    Z_k - f(the two outputs before it, the two inputs acting), where the outputs before stage 0
    are measured (after ``delay`` predictions from data), later ones the lifted Z; at an
    arbitrary point (not a trajectory) every row differs, so a row reading another stage shows.
    The cost weighs the lifted outputs against the reference and the moves."""
    N, d = 3, delay
    model = FunctionModel(function=_lagged, output_lags=2, input_lags=2, delay=d)
    pb = build_problem(model, N=N, q=2.0, w=0.1, u_min=-INF, u_max=INF, du_max=INF, multiple=True)
    assert (pb.n_meas, pb.nu_past, pb.n_z, pb.n_x, pb.n_g) == (2, d + 1, 1, 2 * N, N)
    rng = np.random.default_rng(7)
    U, Z = rng.normal(size=N), rng.normal(size=N)
    y_t, y_t1 = 0.4, -0.3
    u_past = rng.normal(size=d + 1)  # u(t-1), ..., u(t-d-1)
    ref = rng.normal(size=N)
    p = np.concatenate([[y_t, y_t1], u_past, ref])
    u = {-(i + 1): u_past[i] for i in range(d + 1)} | {k: U[k] for k in range(N)}  # u(t + j)
    y = {0: y_t, -1: y_t1}
    for k in range(d):  # the predictions from data alone
        y[k + 1] = _lagged([y[k], y[k - 1]], [u[k - d], u[k - d - 1]], np)
    rows = []
    for k in range(N):  # stage d + k predicts y(t + d + k + 1), the lifted Z_k
        s = d + k
        rows.append(Z[k] - _lagged([y[s], y[s - 1]], [u[s - d], u[s - d - 1]], np))
        y[s + 1] = Z[k]
    z = np.concatenate([U, Z])
    np.testing.assert_allclose(_eval(pb, pb.g, z, p), rows, rtol=1e-14, atol=1e-15)
    dU = np.diff(np.concatenate([[u_past[0]], U]))
    expected = 2.0 * np.sum((ref - Z) ** 2) + 0.1 * np.sum(dU ** 2)
    assert _eval(pb, pb.f, z, p)[0] == pytest.approx(expected, rel=1e-13)
    r = _eval(pb, pb.r, z, p)
    np.testing.assert_allclose(r, np.concatenate([math.sqrt(2.0) * (ref - Z), math.sqrt(0.1) * dU]), rtol=1e-14)


def _chain(x, u, xp):  # a stable 2-state chain, the input entering the second state
    return [0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u]


def _chain_rhs(x, u, xp):  # its continuous-time form for collocation
    return [-x[0] + x[1], -2.0 * x[1] + u]


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_each_collocation_row_sits_in_the_block_of_its_point_and_state(scheme):
    """Multiple shooting with two collocation points of two states: g is nx + 2 nx blocks of N
    rows. Row k of state block i is Z_i(k) - (the state the collocation reaches), so it moves
    one for one with its own lifted state; row k of block nx + j nx + i is point j's equation
    of state i, which reads that point's own variable (block nx + j nx + i, stage k) and no
    variable of a later stage. At an arbitrary point, by the Jacobian."""
    N, nx = 2, 2
    model = StateSpaceModel(transition=_chain, output=lambda x, xp: x[0], nx=nx, x0=(0.0, 0.0), rhs=_chain_rhs,
                            dt=0.1, collocation=scheme, collocation_degree=2)
    pb = build_problem(model, N=N, q=1.0, w=0.1, u_min=-INF, u_max=INF, du_max=INF, multiple=True)
    blocks = nx + 2 * nx
    assert (pb.n_z, pb.n_g) == (blocks, blocks * N)
    rng = np.random.default_rng(11)
    z, p = rng.normal(size=pb.n_x), rng.normal(size=pb.n_p)
    J = np.asarray(casadi.Function("J", [pb.x, pb.p], [casadi.jacobian(pb.g, pb.x)])(z, p))
    for b in range(blocks):
        for k in range(N):
            row, own = J[b * N + k], N + b * N + k  # the inputs' N columns first
            if b < nx:
                assert row[own] == 1.0, (b, k)
            else:
                assert abs(row[own]) > 1e-6, (b, k)
            later = [N + c * N + m for c in range(blocks) for m in range(k + 1, N)] + list(range(k + 1, N))
            np.testing.assert_array_equal(row[later], 0.0, err_msg=f"block {b}, stage {k}")


def _two_inputs(x, u, xp):
    return [0.5 * x[0] + u[0] - 0.5 * u[1]]


def test_a_matrix_move_weight_weighs_each_stages_moves_of_both_inputs_together():
    """w an nu x nu matrix R: the move cost is Σ_k Δu_k' R Δu_k over the stages (Δu_k the two
    inputs' moves at stage k), and the Gauss-Newton residuals carry it (f = r'r)."""
    N = 3
    model = StateSpaceModel(transition=_two_inputs, output=lambda x, xp: x[0], nx=1, n_inputs=2)
    R = np.array([[0.4, 0.1], [0.1, 0.2]])
    pb = build_problem(model, N=N, q=0.0, q_x=0.0, q_x_terminal=1.0, w=tuple(map(tuple, R)), u_min=-INF,
                       u_max=INF, du_max=INF, multiple=False)
    rng = np.random.default_rng(5)
    U, u_prev, x0 = rng.normal(size=(N, 2)), np.array([0.3, -0.6]), 0.25
    x = x0
    for k in range(N):
        x = _two_inputs([x], U[k], np)[0]
    dU = np.diff(np.vstack([u_prev, U]), axis=0)
    expected = sum(dU[k] @ R @ dU[k] for k in range(N)) + x ** 2  # the terminal state weight on x(N)
    p = np.concatenate([[x0], u_prev, np.zeros(N)])
    assert _eval(pb, pb.f, U.T.ravel(), p)[0] == pytest.approx(expected, rel=1e-12)
    r = _eval(pb, pb.r, U.T.ravel(), p)
    assert r @ r == pytest.approx(expected, rel=1e-12)


def _three_inputs(x, u, xp):
    return [0.5 * x[0] + u[0] + 0.2 * u[2], 0.8 * x[1] + u[1]]


def test_three_inputs_moves_and_one_weight_per_output():
    """Three inputs: the Δu rows are one block of N per input, each u_c(k) - u_c(k-1) from that
    input's u_c(t-1); two outputs weighed one weight each: Σ_c q_c Σ_k (y*_c - y_c)² + w Σ Δu²."""
    N = 2
    model = StateSpaceModel(transition=_three_inputs, output=lambda x, xp: [x[0], x[1]], nx=2, n_inputs=3,
                            n_outputs=2)
    q = (2.0, 0.5)
    pb = build_problem(model, N=N, q=q, w=0.1, u_min=-INF, u_max=INF, du_max=1.0, multiple=False)
    rng = np.random.default_rng(9)
    U, u_prev, x0, ref = rng.normal(size=(N, 3)), np.array([0.3, -0.6, 0.9]), np.array([0.2, -0.1]), \
        rng.normal(size=(N, 2))
    x, ys = x0, []
    for k in range(N):
        x = np.array(_three_inputs(x, U[k], np))
        ys.append(x)
    dU = np.diff(np.vstack([u_prev, U]), axis=0)  # (N, 3)
    p = np.concatenate([x0, u_prev, ref.T.ravel()])
    z = U.T.ravel()
    assert pb.n_g == 3 * N
    np.testing.assert_allclose(_eval(pb, pb.g, z, p), dU.T.ravel(), rtol=1e-14, atol=1e-15)
    e = ref - np.array(ys)
    expected = sum(q[c] * np.sum(e[:, c] ** 2) for c in range(2)) + 0.1 * np.sum(dU ** 2)
    assert _eval(pb, pb.f, z, p)[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("v", [(1.0, 2.0, 3.0), (0.3, -1.2, 0.7), (2.0, 0.5, -1.5)])
def test_a_singular_move_weight_gives_finite_residuals_and_its_cost(v):
    """A rank-one move weight R = v v' is positive semidefinite; eigh computes its zero
    eigenvalues as ±1e-16, and the residuals' factor clips them at 0 rather than taking the
    square root of a negative number (NaN residuals): the cost is Σ_k Δu_k' R Δu_k and the
    Gauss-Newton residuals are finite and carry it."""
    N = 2
    model = StateSpaceModel(transition=_three_inputs, output=lambda x, xp: [x[0], x[1]], nx=2, n_inputs=3,
                            n_outputs=2)
    R = np.outer(v, v)
    pb = build_problem(model, N=N, q=0.0, w=tuple(map(tuple, R)), u_min=-INF, u_max=INF, du_max=INF,
                       multiple=False)
    rng = np.random.default_rng(11)
    U, u_prev, x0 = rng.normal(size=(N, 3)), np.array([0.3, -0.6, 0.9]), np.array([0.2, -0.1])
    dU = np.diff(np.vstack([u_prev, U]), axis=0)
    expected = sum(dU[k] @ R @ dU[k] for k in range(N))
    p = np.concatenate([x0, u_prev, np.zeros(2 * N)])
    r = _eval(pb, pb.r, U.T.ravel(), p)
    assert np.all(np.isfinite(r))
    assert r @ r == pytest.approx(expected, rel=1e-12)
    assert _eval(pb, pb.f, U.T.ravel(), p)[0] == pytest.approx(expected, rel=1e-12)
