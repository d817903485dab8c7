"""NMPC with several inputs and outputs: history and state-space models of two-input
two-output plants, weight matrices, per-input bounds, the dense path against IPOPT, and bad
input.

Two references. A history model that is a coupled plant's exact equation makes NMPC the
exact-model linear MPC of ``tests/mimo_lti.py`` (DAQP on the condensed QP); measured over
120 steps, with every bound acting: the dense path 2e-15 free and bounded, IPOPT
(``tol = 1e-12``, ``bound_relax_factor = 0``) 1.8e-15 free and 6.6e-10 bounded. On the
coupled plant with a direct feed-through, a linear state-space model (its state and the
last input) with its Kalman estimate: the dense path and IPOPT 1.2e-15 apart free, 7.9e-10
bounded.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from mimo_lti import ExactMIMOMPCLaw, MIMOPlant, lti_output, lti_transition, state_space_model

import toolbox
from toolbox.controllers import NMPCLaw
from toolbox.controllers.nmpc.models import FunctionModel
from toolbox.controllers.nmpc.statespace import StateSpaceModel
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError
from toolbox.network import Network, Receiver
from toolbox.plants import ChannelReference, Constant, SquareWave

RECEIVER = Receiver("hold", "none")
TIGHT = {"ipopt.tol": 1e-12, "ipopt.bound_relax_factor": 0.0}
BOUNDS = dict(u_min=(-1.0, -np.inf), u_max=(1.0, 0.8), du_max=(0.5, 0.3))
WEIGHTS = dict(q=(1.0, 2.0), w=(0.1, 0.05))
REFERENCE = ChannelReference((SquareWave(1.0, 40.0), SquareWave(0.5, 30.0)))

#: y(t+1) = AY y(t) + BY u(t): a coupled plant whose state is its output.
AY, BY = ((0.6, 0.1), (0.05, 0.7)), ((0.5, 0.1), (0.2, 0.4))
HISTORY_PLANT = MIMOPlant(A=AY, B=BY, C=((1.0, 0.0), (0.0, 1.0)), D=((0.0, 0.0), (0.0, 0.0)))


def coupled(y, u, xp):
    return [AY[r][0] * y[0][0] + AY[r][1] * y[0][1] + BY[r][0] * u[0][0] + BY[r][1] * u[0][1] for r in range(2)]


HISTORY_MODEL = FunctionModel(coupled, n_outputs=2, n_inputs=2)


STATE_MODEL = state_space_model()


def scenario(plant, steps=120, reference=REFERENCE):
    return toolbox.Scenario(plant=plant, reference=reference, network=Network(), steps=steps)


def nmpc(model, **kw):
    return toolbox.Controller(NMPCLaw(model=model, **({"N": 10} | WEIGHTS | kw)), receiver=RECEIVER)


def exact(**kw):
    return toolbox.Controller(ExactMIMOMPCLaw(plant=HISTORY_PLANT, T_ini=1, **({"N": 10} | WEIGHTS | kw)),
                              receiver=RECEIVER)


# --------------------------------------------------------------------------- the exact model
@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
@pytest.mark.parametrize("solver, tol", [("dense", 1e-13), ("ipopt", 1e-9)])
def test_nmpc_with_the_exact_history_model_is_exact_model_mpc(bounds, solver, tol):
    options = dict(shooting="single") if solver == "dense" else dict(solver_options=TIGHT)
    sc = scenario(HISTORY_PLANT)
    n = toolbox.simulate(sc, nmpc(HISTORY_MODEL, solver=solver, **options, **bounds), seeds=[0])
    m = toolbox.simulate(sc, exact(**bounds), seeds=[0])
    assert np.all(n.solver_status[0, 5:] == SolverStatus.OPTIMAL) and np.all(m.mpc_success[0, 5:] == 1)
    if bounds:  # every bound acts
        assert np.all(np.sum(np.isclose(m.u[0], [1.0, 0.8], atol=1e-12), axis=0) >= 1)
        assert np.all(np.sum(np.isclose(np.abs(np.diff(m.u[0], axis=0)), [0.5, 0.3], atol=1e-12), axis=0) >= 3)
    assert np.max(np.abs(n.u - m.u)) < (tol if bounds else 1e-13)
    assert np.all(np.max(np.abs(n.u[0]), axis=0) > 0.3)


def test_weight_matrices_weigh_the_channels_together():
    # Q and R with off-diagonal terms: the cost is sum e_k' Q e_k + sum Δu_k' R Δu_k, as the reference's.
    Q, R = ((2.0, 0.6), (0.6, 1.0)), ((0.1, 0.02), (0.02, 0.05))
    sc = scenario(HISTORY_PLANT, steps=80)
    n = toolbox.simulate(sc, nmpc(HISTORY_MODEL, solver="dense", shooting="single", q=Q, w=R, **BOUNDS), seeds=[0])
    m = toolbox.simulate(sc, exact(q=Q, w=R, **BOUNDS), seeds=[0])
    d = toolbox.simulate(sc, exact(**BOUNDS), seeds=[0])  # the diagonal weights plan otherwise
    assert np.max(np.abs(n.u - m.u)) < 1e-12 and np.max(np.abs(d.u - m.u)) > 1e-2


def test_a_weight_per_channel_is_the_diagonal_matrix():
    sc = scenario(HISTORY_PLANT, steps=60)
    a = toolbox.simulate(sc, nmpc(HISTORY_MODEL, solver="dense", shooting="single", **BOUNDS), seeds=[0])
    b = toolbox.simulate(sc, nmpc(HISTORY_MODEL, solver="dense", shooting="single", q=np.diag([1.0, 2.0]),
                                  w=np.diag([0.1, 0.05]), **BOUNDS), seeds=[0])
    assert np.max(np.abs(a.u - b.u)) < 1e-12


# --------------------------------------------------------------------------- a state-space model with its filter
@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
def test_the_dense_path_equals_ipopt_with_channels(bounds):
    sc = scenario(MIMOPlant(), steps=80)
    dense = toolbox.simulate(sc, nmpc(STATE_MODEL, solver="dense", **bounds), seeds=[0])
    ipopt = toolbox.simulate(sc, nmpc(STATE_MODEL, solver="ipopt", solver_options=TIGHT, **bounds), seeds=[0])
    assert np.all(dense.solver_status[0, 5:] == SolverStatus.OPTIMAL)
    assert np.all(ipopt.solver_status[0, 5:] == SolverStatus.OPTIMAL)
    assert dense.ekf_innovation.shape == (1, 81, 2)
    assert np.max(np.abs(dense.u - ipopt.u)) < 1e-8
    if bounds:
        assert np.all(dense.u[0] <= np.array([1.0, 0.8]) + 1e-12) and np.all(dense.u[0, :, 0] >= -1.0 - 1e-12)
        assert np.all(np.abs(np.diff(dense.u[0], axis=0)) <= np.array([0.5, 0.3]) + 1e-12)


def test_nmpc_tracks_steps_on_both_outputs():
    ref = ChannelReference((SquareWave(1.0, 60.0), Constant(-0.5)))
    r = toolbox.simulate(scenario(MIMOPlant(), steps=180, reference=ref), nmpc(STATE_MODEL, **BOUNDS), seeds=[0])
    err = np.abs(r.y[0] - r.y_star[0])
    for end in (59, 119, 179):  # the last samples of each plateau of output 1; output 2 is constant
        assert np.all(err[end - 4 : end + 1] < 1e-3), (end, err[end - 4 : end + 1])


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, name, expected", [
    (dict(q=(1.0, 2.0, 3.0)), "q", "shape (2,); got shape (3,)"),
    (dict(q=((1.0, 2.0), (2.0, 1.0))), "q", "symmetric positive definite 2 × 2 matrix"),
    (dict(q=(1.0, 0.0)), "q[1]", "> 0"),
    (dict(w=np.eye(3)), "w", "got shape (3, 3)"),
    (dict(w=((0.1, 0.0), (0.1, 0.1))), "w", "symmetric positive semidefinite"),
    (dict(u_max=(1.0, 2.0, 3.0)), "u_max", "shape (2,); got shape (3,)"),
    (dict(du_max=(0.5, 0.0)), "du_max[1]", "> 0"),
    (dict(u_min=(0.0, 1.0), u_max=(1.0, 1.0)), "u_min", "on every input"),
])
def test_weights_and_bounds_of_the_wrong_size_are_refused(kw, name, expected):
    with pytest.raises(ParameterError, match=rf"(?s)invalid {re.escape(name)}=.*{re.escape(expected)}"):
        NMPCLaw(model=HISTORY_MODEL, N=5, solver="dense", shooting="single", **kw)


def test_a_model_whose_channels_differ_from_the_plants_is_refused_before_the_first_step():
    with pytest.raises(ParameterError, match=r"plant channels.*the model's channels, 2 output\(s\) and 2 input"):
        toolbox.simulate(toolbox.scenarios.paper(), nmpc(HISTORY_MODEL), seeds=[0])
    with pytest.raises(ParameterError, match=r"plant channels.*the model's channels, 1 output\(s\) and 1 input"):
        toolbox.simulate(scenario(HISTORY_PLANT, steps=10), toolbox.controllers.NMPC.nominal(), seeds=[0])


@pytest.mark.parametrize("make, name, expected", [
    (lambda: FunctionModel(lambda y, u, xp: y[0][0] + u[0][0], n_outputs=2, n_inputs=2), "model",
     "2 values, one per output (n_outputs) (got shape (1, 1))"),
    (lambda: FunctionModel(abs, n_outputs=0), "model.n_outputs", "an integer >= 1"),
    (lambda: StateSpaceModel(transition=lti_transition, output=lambda x, xp: x[0], nx=6, n_inputs=2, n_outputs=2),
     "model.output", "2 values, one per output (n_outputs) (got shape (1, 1))"),
    (lambda: StateSpaceModel(transition=lti_transition, output=lti_output, nx=6, n_inputs=2, n_outputs=2,
                             measurement_noise=(1e-4, 1e-4, 1e-4)), "model.measurement_noise",
     "shape (2,); got shape (3,)"),
])
def test_models_whose_outputs_are_not_their_declared_channels_are_refused(make, name, expected):
    with pytest.raises(ParameterError, match=rf"(?s)invalid {re.escape(name)}=.*{re.escape(expected)}"):
        NMPCLaw(model=make(), N=5)


def test_the_model_of_a_python_control_system_is_the_hand_written_one():
    import control
    from mimo_lti import A2, B2, C2, D2

    model = StateSpaceModel.from_lti(control.ss(A2, B2, C2, D2, True), process_noise=1e-6, measurement_noise=1e-4)
    assert (model.nx, model.n_inputs, model.n_outputs) == (6, 2, 2)
    sc = scenario(MIMOPlant(), steps=60)
    a = toolbox.simulate(sc, nmpc(model, solver="dense", **BOUNDS), seeds=[0])
    b = toolbox.simulate(sc, nmpc(STATE_MODEL, solver="dense", **BOUNDS), seeds=[0])
    assert np.max(np.abs(a.u - b.u)) < 1e-12 and np.max(np.abs(a.u)) > 0.5
    with pytest.raises(ParameterError, match="model.system"):
        StateSpaceModel.from_lti(control.ss(A2, B2, C2, D2))  # continuous time



@pytest.mark.parametrize("solver", ["sqp", "rti"])
def test_the_iterative_solvers_take_channels(solver):
    # On a linear model sqpmethod stops at its KKT tolerance (tol = 1e-6) and the real-time iteration's one
    # Gauss-Newton step is exact but for its 1e-8 state regularization: both within 1e-4 of the dense optimum
    # (measured: sqp 4e-6, rti below it).
    sc = scenario(MIMOPlant(), steps=40)
    dense = toolbox.simulate(sc, nmpc(STATE_MODEL, solver="dense", **BOUNDS), seeds=[0])
    other = toolbox.simulate(sc, nmpc(STATE_MODEL, solver=solver, **BOUNDS), seeds=[0])
    assert other.u.shape == (1, 41, 2) and np.all(other.fallback[0, 5:] == 0)
    assert np.max(np.abs(other.u - dense.u)) < 1e-4
