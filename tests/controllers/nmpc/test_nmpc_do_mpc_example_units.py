"""do-mpc's CSTR example in the toolbox (toolbox/controllers/nmpc/do_mpc_example.py), its pieces checked
without a closed loop: do-mpc's objective on a trajectory worked by hand (every term, the soft bound's
penalty included, which do-mpc's own closed loop never reaches), its shape checks, the cut of the
results to do-mpc's indexing, the full-state plant's fields, and the scenario and law the example sets up.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from toolbox.controllers.nmpc.do_mpc_example import (
    DO_MPC_CSTR,
    DO_MPC_CSTR_SOLVER,
    closed_loop_cost,
    do_mpc_cstr,
    full_state_plant,
    ode_full_state,
    trajectory,
)
from toolbox.controllers.nmpc.statespace import StateSpaceModel
from toolbox.errors import ParameterError
from toolbox.plants import CSTR, ODEPlant

#: Two steps: C_b = 0.5, 0.9 at the stages, 0.8 at the end; T_R 141 (1 above the soft bound) at stage 0,
#: 139 at stage 1 and 150 at the end (the end's T_R is not penalized).
X = np.array([[0.8, 0.5, 141.0, 130.0], [0.7, 0.9, 139.0, 130.0], [0.6, 0.8, 150.0, 130.0]])
U = np.array([[10.0, -2000.0], [30.0, -2000.0]])


def test_the_objective_is_do_mpcs_sum_worked_by_hand():
    """Δu / (100, 2000) = (0.1, -1), (0.2, 0): move costs 0.1 * 0.01 + 1e-3 * 1 = 0.002 and 0.1 * 0.04 = 0.004;
    stages (0.5 - 0.6)^2 + 0.002 + 100 * 1 and (0.9 - 0.6)^2 + 0.004; terminal (0.8 - 0.6)^2."""
    want = (0.01 + 0.002 + 100.0) + (0.09 + 0.004) + 0.04
    assert closed_loop_cost(X, U) == pytest.approx(want, rel=1e-14)
    assert type(closed_loop_cost(X, U)) is float


def test_the_first_move_is_taken_from_the_input_before():
    """u_before = (5, -1000): the first move is (5, -1000) / (100, 2000) = (0.05, -0.5), costing
    0.1 * 0.0025 + 1e-3 * 0.25 = 0.0005."""
    want = (0.01 + 0.0005 + 100.0) + (0.09 + 0.004) + 0.04
    assert closed_loop_cost(X, U, u_before=(5.0, -1000.0)) == pytest.approx(want, rel=1e-14)
    assert closed_loop_cost(X.tolist(), U.tolist(), [0, 0]) == pytest.approx(closed_loop_cost(X, U), rel=1e-15)


@pytest.mark.parametrize("x, u", [
    (X[0], U),  # x not 2-D
    (X, U[0]),  # u not 2-D
    (X[:, :3], U),  # three states
    (X, U[:, :1]),  # one input
    (X[:2], U),  # as many states as inputs
    (X, U[:1]),  # two more states than inputs
])
def test_a_trajectory_of_other_shapes_is_refused_with_both_shapes(x, u):
    """x must be (K + 1, 4) and u (K, 2): each wrong shape is refused, the message giving both shapes."""
    with pytest.raises(ParameterError) as info:
        closed_loop_cost(x, u)
    assert str(info.value) == (f"invalid x, u={(np.shape(x), np.shape(u))!r}: expected shapes (K + 1, 4) and "
                               "(K, 2)")


def test_the_trajectory_starts_at_the_first_step_and_holds_one_state_more_than_inputs():
    """Results of K + 3 = 6 rows (the example runs steps + 2 and has the state after the last): x is
    rows 2 ... 5 of realization 0, u rows 2 ... 4."""
    y = np.arange(2 * 6 * 4).reshape(2, 6, 4)
    u = np.arange(2 * 6 * 2).reshape(2, 6, 2)
    x_got, u_got = trajectory(types.SimpleNamespace(y=y, u=u))
    np.testing.assert_array_equal(x_got, y[0, 2:])
    np.testing.assert_array_equal(u_got, u[0, 2:5])
    assert x_got.dtype == np.float64 and u_got.dtype == np.float64


def test_the_full_state_output_is_the_state():
    """The registered output function returns the state as a list, one state as a number (an output function's
    form for one output)."""
    assert ode_full_state([1.0, 2.0, 3.0], None, np) == [1.0, 2.0, 3.0]
    assert ode_full_state((1.0, 2.0), None, np) == [1.0, 2.0]
    assert ode_full_state(np.array([4.0]), None, np) == 4.0  # one state: a number, as an output function's


def test_the_full_state_plant_is_the_same_ode_measuring_its_state():
    """Only the output changes: the same rhs, start, sample time, parameters and substeps, ny = nx; a non-ODE
    plant is refused."""
    plant = CSTR(substeps=7)
    full = full_state_plant(plant)
    assert isinstance(full, ODEPlant)
    assert (full.rhs, full.x0, full.dt, full.params, full.substeps) == (
        plant.rhs, plant.x0, plant.dt, plant.params, 7)
    assert (full.nx, full.ny, full.nu) == (4, 4, 2)
    assert full.output is ode_full_state
    with pytest.raises(ParameterError) as info:
        full_state_plant("CSTR")
    assert str(info.value) == "invalid plant='str': expected a toolbox.plants.ODEPlant"


def test_the_example_runs_steps_plus_two_from_step_two_on_an_ideal_network():
    """The scenario and law of do-mpc's example: steps + 2 steps from step 2, ideal network, zero reference, the
    tuning of DO_MPC_CSTR and Radau collocation of degree 2 on one element with state feedback."""
    scenario, controller = do_mpc_cstr(steps=5, substeps=3)
    assert (scenario.steps, scenario.first_step, scenario.divergence_bound) == (7, 2, 1e6)
    assert scenario.plant.substeps == 3 and scenario.plant.ny == 4 and scenario.plant.output is ode_full_state
    assert scenario.network.attack.__class__.__name__ == "NoAttack" and scenario.network.quantizer is None
    assert controller.label == "NMPC (do-mpc's CSTR)"
    np.testing.assert_array_equal(scenario.reference.values(5), np.zeros((5, 4)))  # one zero per state
    law = controller.law
    for name, value in DO_MPC_CSTR.items():
        if name == "x_soft_max":  # {state index: bound}: the other states unbounded
            value = (np.inf, np.inf, 140.0, np.inf)
        assert getattr(law, name) == (tuple(value) if isinstance(value, tuple) else value), name
    model = law.model
    assert isinstance(model, StateSpaceModel) and model.state_feedback is True
    assert (model.collocation, model.collocation_degree, model.collocation_elements) == ("radau", 2, 1)
    assert (model.dt, model.nx, model.n_outputs, model.n_inputs) == (scenario.plant.dt, 4, 4, 2)


def test_by_default_the_example_is_do_mpcs_50_steps_on_a_plant_of_10_rk4_substeps():
    """do-mpc's closed loop has 50 steps; the plant integrates each sample in 10 RK4 substeps."""
    scenario, _ = do_mpc_cstr()
    assert (scenario.steps, scenario.plant.substeps) == (52, 10)


def test_the_example_takes_overrides_and_a_model_of_its_own():
    """``model=`` replaces the collocated model and the other keywords replace the law's fields; the rest stays
    the example's. A ``solver=`` of its own leaves out all of the preset's solver settings (IPOPT would refuse
    sqpmethod's ``convexify_strategy``); without one they all apply."""
    model = StateSpaceModel.from_ode(full_state_plant(CSTR()), discretization="legendre", degree=1,
                                     state_feedback=True)
    scenario, controller = do_mpc_cstr(steps=1, model=model, solver="ipopt", N=4)
    assert controller.law.model is model
    assert (controller.law.solver, controller.law.N, scenario.steps) == ("ipopt", 4, 3)
    assert controller.law.q_x == DO_MPC_CSTR["q_x"]
    assert (controller.law.qpsol, controller.law.batch, controller.law.solver_options) == ("daqp", "map", {})
    _, preset = do_mpc_cstr(steps=1, N=4)
    for name, value in DO_MPC_CSTR_SOLVER.items():
        assert getattr(preset.law, name) == value, name
    assert preset.law.solver_options == {"convexify_strategy": "none"} and preset.law.N == 4
