"""Small direct checks of NMPC's solvers (toolbox/controllers/nmpc/solver.py), without a
closed loop: what each method builds, which batches are mapped, and one real-time
iteration step on a linear problem, where the Gauss-Newton step is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.nmpc.models import LTIModel
from toolbox.controllers.nmpc.problem import build_problem
from toolbox.controllers.nmpc.solver import BatchSolver, Solvers, kkt_function, rti_step

control = pytest.importorskip("control")

#: A second-order system with a zero: y(t+1) = 1.1 y(t) - 0.3 y(t-1) + 0.5 u(t) + 0.25 u(t-1).
SYSTEM = ([0.5, 0.25], [1.0, -1.1, 0.3])


def _problem(multiple=False, **bounds):
    tuning = dict(u_min=-0.5, u_max=0.5, du_max=0.2) | bounds
    return build_problem(LTIModel(control.tf(*SYSTEM, True)), N=4, q=1.0, w=0.1, multiple=multiple, **tuning)


def _solvers(pb, method, fallback=True):
    return Solvers(pb, method, qpsol="daqp", tol=1e-8, options={}, warm_start=True, ipopt_fallback=fallback)


@pytest.mark.parametrize("method, own, mapped, dense", [
    ("sqp", "Sqpmethod", True, False),
    ("rti", "Sqpmethod", True, False),
    ("dense", "Sqpmethod", False, True),
    ("ipopt", "IpoptInterface", False, False),
])
def test_each_method_builds_its_own_solvers(method, own, mapped, dense):
    """rti and dense keep sqpmethod as their own nlpsol (rti's converged starts, dense's option
    check); only sqp and rti have a per-realization solve to map; only dense has the condensed
    QP; sqp, rti and dense get the IPOPT fallback when asked for, an nlpsol plugin never."""
    pb = _problem()
    with_fallback, without = _solvers(pb, method), _solvers(pb, method, fallback=False)
    assert with_fallback.nlpsol.class_name() == own and with_fallback.method == method
    assert (with_fallback.primary is not None) == mapped
    assert (with_fallback.dense is not None) == dense
    if dense:
        assert with_fallback.dense["H"].shape == (pb.N, pb.N)  # one row per input move of the horizon
    assert without.ipopt is None
    if method == "ipopt":
        assert with_fallback.ipopt is None
    else:
        assert with_fallback.ipopt.class_name() == "IpoptInterface" and with_fallback.ipopt.name() == "nmpc_fallback"


@pytest.mark.parametrize("method, mode, mapped", [
    ("sqp", "map", True), ("sqp", "loop", False), ("rti", "map", True), ("rti", "loop", True),
    ("ipopt", "map", False), ("dense", "map", False),
])
def test_a_batch_is_mapped_for_sqp_and_always_for_rti(method, mode, mapped):
    """batch="loop" solves sqp's realizations one by one; rti is one QP per step and is mapped
    either way; a method without a per-realization solve is never mapped. The buffers have one
    row per realization and start unsolved."""
    pb = _problem()
    sv = BatchSolver(_solvers(pb, method, fallback=False), 3, mode=mode)
    assert sv.mapped == mapped and sv.B == 3 and sv.method == method
    assert sv.X0.shape == sv.X.shape == (3, pb.n_x) and sv.P.shape == (3, pb.n_p) and sv.LG.shape == (3, pb.n_g)
    assert not sv.ok.any() and (sv.iterations == -1).all()


def _lagrangian_gradient(pb, x, p, lam_x, lam_g):
    """``grad f + J' lam_g + lam_x`` of the NLP at a point, per variable."""
    import casadi

    grad = casadi.gradient(pb.f, pb.x) + casadi.mtimes(casadi.jacobian(pb.g, pb.x).T, casadi.DM(lam_g))
    return np.asarray(casadi.Function("grad", [pb.x, pb.p], [grad])(x, p)).ravel() + lam_x


def _step(pb, x0, p, lam_x0=None, lam_g0=None):
    lam_x0 = np.zeros(pb.n_x) if lam_x0 is None else lam_x0
    lam_g0 = np.zeros(pb.n_g) if lam_g0 is None else lam_g0
    return [np.asarray(v).ravel() for v in rti_step(pb, "daqp")(x0, p, lam_x0, lam_g0)]


@pytest.mark.parametrize("multiple", [False, True])
def test_one_rti_step_of_a_linear_problem_is_its_optimum_from_any_start(multiple):
    """The Gauss-Newton Hessian of a linear least-squares problem is its exact Hessian, so one
    step reaches the NLP's KKT point (bound violation and Lagrangian gradient zero with the
    step's multipliers) whatever the start, also one outside the bounds: the QP is in the
    step dx, its bounds shifted by the start. A reference out of reach holds every input at u_max = 0.5 (u(t-1) = 0.3 is
    within du_max = 0.2 of it); the QP's own residual is zero there."""
    pb = _problem(multiple)
    p = np.concatenate([[0.2, 0.1], [0.3], np.full(pb.N, 3.0)])  # y(t), y(t-1); u(t-1); y*(t+1 ... t+N)
    # inside the input bounds; outside them on both sides, with moves beyond du_max either way
    starts = [np.zeros(pb.n_x), np.linspace(-0.4, 0.3, pb.n_x), np.resize([0.8, -0.6], pb.n_x)]
    steps = [_step(pb, x0, p) for x0 in starts] + [_step(pb, starts[1], p, np.full(pb.n_x, 0.5),
                                                         np.full(pb.n_g, -0.5))]
    for x, lam_x, lam_g, res in steps:
        np.testing.assert_allclose(x[:pb.N], 0.5, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x, steps[0][0], rtol=0, atol=1e-12)
        assert lam_x[:pb.N].min() > 1.0  # every input's upper bound active
        pr, du = (float(v) for v in kkt_function(pb)(x, p, lam_x, lam_g))
        assert pr < 1e-12 and du < 1e-12 and float(res[0]) < 1e-12
    if multiple:  # the lifted outputs: the model's predictions from y(t), y(t-1), u(t-1) and the plan
        y = [0.1, 0.2]
        for u_prev, u in zip([0.3, 0.5, 0.5, 0.5], [0.5] * pb.N):
            y.append(1.1 * y[-1] - 0.3 * y[-2] + 0.5 * u + 0.25 * u_prev)
        np.testing.assert_allclose(steps[0][0][pb.N:], y[2:], rtol=0, atol=1e-12)


def test_a_non_finite_linearization_fails_the_step_with_an_infinite_residual():
    """A NaN measurement makes the linearization non-finite: its entries are replaced by zeros
    so that the QP still runs (a mapped call then goes on for the other realizations), and
    the residual is infinite, the step failed. The same step with a finite measurement is
    solved."""
    pb = _problem(multiple=True)
    p = np.concatenate([[0.2, 0.1], [0.3], np.full(pb.N, 3.0)])
    x, lam_x, lam_g, res = _step(pb, np.zeros(pb.n_x), np.where(np.arange(pb.n_p) == 0, np.nan, p))
    assert res[0] == np.inf
    assert np.isfinite(x).all() and np.isfinite(lam_x).all() and np.isfinite(lam_g).all()
    assert float(_step(pb, np.zeros(pb.n_x), p)[3][0]) < 1e-12


def _two_input_state_space_problem():
    from toolbox.controllers.nmpc.statespace import StateSpaceModel

    model = StateSpaceModel(transition=lambda x, u, xp: [0.9 * x[0] + 0.5 * u[0], 0.7 * x[1] + 0.2 * x[0] + 0.4 * u[1]],
                            output=lambda x, xp: x[1], nx=2, n_inputs=2)
    return build_problem(model, N=3, q=1.0, w=0.1, u_min=-1.0, u_max=1.0, du_max=np.inf, multiple=True)


def test_rti_regularizes_only_the_lifted_states_of_a_state_space_model():
    """A state-space model in multiple shooting: the output sees the states only through
    ``y = x_2``, so the Gauss-Newton Hessian is singular along the states and the step adds
    RTI_STATE_REGULARIZATION on their diagonal, after the ``N n_inputs`` inputs (two inputs
    here). The step is then the NLP's stationary point up to that term: the Lagrangian
    gradient (linear in the step) is zero on the inputs and ``-1e-8 dx`` on every lifted
    state, from a start at zero. A history model
    (the linear problem above, in multiple shooting) gets no such term."""
    from toolbox.controllers.nmpc.solver import RTI_STATE_REGULARIZATION

    pb = _two_input_state_space_problem()
    assert (pb.N, pb.n_inputs, pb.n_x, pb.state_space) == (3, 2, 12, True)
    p = np.zeros(pb.n_p)
    p[:2] = [0.3, -0.2]  # x_hat(t)
    p[pb.ref_slice] = 0.5
    x, lam_x, lam_g, res = _step(pb, np.zeros(pb.n_x), p)
    grad = _lagrangian_gradient(pb, x, p, lam_x, lam_g)
    inputs = pb.N * pb.n_inputs
    np.testing.assert_allclose(grad[:inputs], 0.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(grad[inputs:], -RTI_STATE_REGULARIZATION * x[inputs:], rtol=1e-5, atol=1e-16)
    assert np.abs(x[inputs:]).min() > 0.05  # every state moved: each lifted entry carries the term
    history = _problem(multiple=True, du_max=np.inf, u_max=np.inf)
    p = np.concatenate([[0.2, 0.1], [0.3], np.full(history.N, 0.6)])
    x, lam_x, lam_g, _ = _step(history, np.zeros(history.n_x), p)
    np.testing.assert_allclose(_lagrangian_gradient(history, x, p, lam_x, lam_g), 0.0, rtol=0, atol=1e-12)
    assert np.abs(x[history.N:]).min() > 0.05
