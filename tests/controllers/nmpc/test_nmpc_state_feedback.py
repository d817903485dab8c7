"""How NMPC gets the state of an ODE model: full state feedback, or the continuous-discrete EKF;
and NMPC on do-mpc's CSTR example against do-mpc's own closed loop (a stored fixture)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import toolbox
from toolbox.controllers.nmpc.do_mpc_example import closed_loop_cost, do_mpc_cstr, full_state_plant, trajectory
from toolbox.controllers.nmpc.law import StateSpaceModel
from toolbox.controllers.nmpc.statespace import KalmanRun, trace_state_space
from toolbox.errors import ParameterError
from toolbox.plants import CSTR, ODEPlant

FIXTURE = Path(__file__).parents[2] / "fixtures" / "do_mpc" / "cstr_closed_loop.csv"


def test_state_feedback_needs_a_plant_that_measures_its_state():
    with pytest.raises(ParameterError, match="invalid state_feedback=True"):
        StateSpaceModel.from_ode(CSTR(), state_feedback=True)  # it measures C_b and T_R only
    swapped = ODEPlant(rhs="cstr_rhs", output=lambda x, p, xp: [x[1], x[0], x[2], x[3]], x0=CSTR().x0, dt=0.005,
                       params=CSTR().params, ny=4, nu=2)
    with pytest.raises(ParameterError, match="invalid state_feedback=True"):
        StateSpaceModel.from_ode(swapped, state_feedback=True)
    model = StateSpaceModel.from_ode(full_state_plant(CSTR()), state_feedback=True)
    assert (model.n_outputs, model.n_inputs, model.state_feedback) == (4, 2, True)
    with pytest.raises(ParameterError, match="invalid model.state_feedback=True"):
        StateSpaceModel.from_ode(CSTR(), n_outputs=2, state_feedback=False).__class__(
            transition=model.transition, output=model.output, nx=4, n_outputs=2, n_inputs=2, state_feedback=True)


def test_with_state_feedback_the_law_plans_from_the_measured_state_and_runs_no_filter():
    scenario, controller = do_mpc_cstr(steps=3, solver="ipopt")
    res = toolbox.simulate(scenario, controller, seeds=1)
    assert "ekf_innovation" not in res.signals
    run = controller.law.start(1, 6, 4, 2)
    y_hat = np.zeros((7, 1, 4))
    y_hat[2] = (0.9, 0.45, 135.0, 131.0)
    u = np.zeros((7, 1, 2))
    run.step(2, y_hat, y_hat, u, np.zeros((30, 4)))
    np.testing.assert_array_equal(run.sv.P[0, :4], y_hat[2, 0])  # x_hat(t) = y_hat(t), exactly


def test_the_ekf_propagates_the_covariance_through_the_integrated_odes_jacobian():
    """Continuous-discrete EKF: P(t|t-1) = F P(t-1|t-1) F' + Q with F the Jacobian of the plant's
    integrated sample map (RK4 over dt) at the estimate, then the discrete update. F here
    by central differences of the plant's own numpy step (step 1e-6 of each state's scale:
    truncation and rounding about 1e-9 relative, so rtol 1e-6)."""
    plant = CSTR()
    Q = np.diag([1e-4, 1e-4, 1e-2, 1e-2])
    model = StateSpaceModel.from_ode(plant, process_noise=Q, measurement_noise=(1e-4, 1e-2),
                                     initial_covariance=np.diag([0.01, 0.01, 1.0, 1.0]))
    kalman = KalmanRun(model, *trace_state_space(model), 1)
    y0 = np.array([[0.52, 134.5]])
    kalman.correct(np.zeros((1, 2)), y0)  # the first step corrects the prior only
    x1, P1 = kalman.x[0].copy(), kalman.P[0].reshape(4, 4, order="F").copy()
    u, y1 = np.array([[20.0, -2000.0]]), np.array([[0.55, 134.0]])
    kalman.correct(u, y1)

    def step(x):
        run = plant.start(1)
        run.x = x.reshape(4, 1).copy()
        run.step(0, None, u[None])
        return run.x[:, 0]

    scale = np.abs(x1) + 1.0
    F = np.column_stack([(step(x1 + 1e-6 * scale[i] * e) - step(x1 - 1e-6 * scale[i] * e)) / (2e-6 * scale[i])
                         for i, e in enumerate(np.eye(4))])
    x_pred, P_pred = step(x1), F @ P1 @ F.T + Q
    H = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    R = np.diag([1e-4, 1e-2])
    K = P_pred @ H.T @ np.linalg.inv(H @ P_pred @ H.T + R)
    A = np.eye(4) - K @ H
    np.testing.assert_allclose(kalman.P[0].reshape(4, 4, order="F"), A @ P_pred @ A.T + K @ R @ K.T, rtol=1e-6,
                               atol=1e-12)
    np.testing.assert_allclose(kalman.x[0], x_pred + K @ (y1[0] - H @ x_pred), rtol=1e-9)


def _fixture():
    data = np.loadtxt(FIXTURE, delimiter=",", skiprows=1)
    return data[:, 1:5], data[:-1, 5:7]


@pytest.mark.parametrize("options", [dict(solver="ipopt"), dict()], ids=["ipopt", "preset-sqp-qrqp"])
def test_nmpc_on_do_mpcs_cstr_example_matches_do_mpcs_closed_loop(options):
    """do-mpc's nominal controller of its CSTR example, set up in the toolbox (IPOPT, as do-mpc),
    against do-mpc's own 50 closed-loop steps (tests/fixtures/do_mpc/cstr_closed_loop.csv).

    Cost within 1 % (the target; measured 1.2e-5). The trajectories differ by the plant's
    integration (RK4 with 10 substeps against CVODES at 1e-10: 1e-5 relative on the open-loop
    fixture) and by the solvers' tolerance along directions the cost hardly sees: Q_dot's move
    weight is 1e-3 on Q_dot / 2000, so a solve at IPOPT's tol 1e-8 leaves Q_dot loose by kW,
    and T_K, T_R follow it. Measured (this machine): our closed loop at tol 1e-8 against tol
    1e-12 differs by up to 0.016 °C (T_K), 9.8 kW (Q_dot), 7e-3 1/h (F), 2e-6 mol/l (C_a);
    do-mpc's (its IPOPT at tol 1e-8) against ours at 1e-12 by 0.029 °C, 19 kW, 0.01 1/h,
    3.7e-6 mol/l, about twice one solve's spread (two solves at 1e-8, one each side). The
    SQP path (the preset's, exact Hessian) against do-mpc: 0.029 °C, 19 kW, 0.010 1/h,
    3.7e-6 mol/l; with the toolbox's Hessian shift, at its tol 1e-6 against tol 1e-9: 0.035 °C,
    21 kW, 0.016 1/h, 4e-6 mol/l, and against do-mpc 0.045 °C, 33 kW, 0.021 1/h, 6e-6 mol/l.
    Tolerances: 2-4× the larger of the measured differences (2e-5 mol/l, 0.1 °C, 0.05 1/h, 80 kW).
    """
    x_ref, u_ref = _fixture()
    scenario, controller = do_mpc_cstr(**options)
    res = toolbox.simulate(scenario, controller, seeds=1)
    x, u = trajectory(res)
    assert (res.signals["fallback"][0, 2:52] == 0).all()  # every step solved (by SQP or its IPOPT rescue)
    cost, cost_ref = closed_loop_cost(x, u), closed_loop_cost(x_ref, u_ref)
    assert abs(cost / cost_ref - 1.0) < 0.01
    np.testing.assert_allclose(x[:, :2], x_ref[:, :2], atol=2e-5)
    np.testing.assert_allclose(x[:, 2:], x_ref[:, 2:], atol=0.1)
    np.testing.assert_allclose(u[:, 0], u_ref[:, 0], atol=0.05)
    np.testing.assert_allclose(u[:, 1], u_ref[:, 1], atol=80.0)
    assert x[:, 2].max() <= 140.0 + 1e-3  # the soft bound T_R <= 140 holds (it is approached, not broken)
    assert x[:, 2].max() > 139.9


def test_a_seeds_closed_loop_with_state_feedback_over_an_attacked_network_does_not_depend_on_its_batch():
    """The state as received (held after a lost packet) under DoS; IPOPT solves each realization
    on its own from its own warm start, so a seed's run is the same bits in any batch."""
    import dataclasses

    from toolbox.network import BernoulliDoS, Network

    scenario, controller = do_mpc_cstr(steps=12, solver="ipopt")
    scenario = dataclasses.replace(scenario, network=Network(attack=BernoulliDoS(0.6)))
    together = toolbox.simulate(scenario, controller, seeds=[0, 1, 2])
    assert not np.array_equal(together.y[0], together.y[1])  # the attacks differ, and with them the runs
    for i, seed in enumerate((0, 1, 2)):
        alone = toolbox.simulate(scenario, controller, seeds=[seed])
        np.testing.assert_array_equal(together.y[i], alone.y[0])
        np.testing.assert_array_equal(together.u[i], alone.u[0])


def _tank(x, u, p, xp):
    return [(3.3 * u - 0.07 * xp.sqrt(xp.fmax(x[0], 0.0))) / 28.0]


def _level(x, p, xp):
    return x[0]


def test_a_single_channel_plant_with_state_feedback_collocation_and_a_soft_bound():
    """One tank, its level measured (the state): the reference 1.5 lies above the soft bound 1.2,
    whose penalty (10) outweighs the tracking gain near it, so the level settles at the bound."""
    plant = ODEPlant(rhs=_tank, output=_level, x0=[1.0], dt=1.0)
    model = StateSpaceModel.from_ode(plant, state_feedback=True, discretization="radau")
    law = toolbox.controllers.nmpc.law.NMPCLaw(model=model, N=5, solver="ipopt", x_soft_max=1.2, soft_penalty=10.0)
    scenario = toolbox.scenarios.Scenario(plant=plant, reference=toolbox.plants.Constant(1.5), steps=20)
    res = toolbox.simulate(scenario, toolbox.Controller(law=law), seeds=1)
    assert res.y.shape == (1, 21) and "ekf_innovation" not in res.signals
    # at rest the collocated model is exact (dx/dt = 0 on the polynomial), so what is left is IPOPT's
    # tolerance (1e-8) on the bound: measured 2.3e-9 below it
    np.testing.assert_allclose(res.y[0, -3:], 1.2, atol=1e-6)
