"""python-control systems of several inputs and outputs as plants: the state-space sums, the
realization of a transfer-function matrix, sampling, nonlinear systems, the data form in files."""

from __future__ import annotations

import tomllib

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import Controller, PIDLaw
from toolbox.errors import ParameterError
from toolbox.network import Network, Receiver
from toolbox.plants import ArrayReference, ChannelReference, ControlSystemPlant, StateSpace
from toolbox.serialization import from_dict, to_dict

#: Three states, two inputs, three outputs (not square), a direct feed-through and no symmetry to hide a
#: transposed index.
A3 = np.array([[0.5, 0.1, 0.0], [-0.2, 0.3, 0.2], [0.1, 0.0, 0.4]])
B3 = np.array([[1.0, 0.2], [0.5, -0.3], [0.0, 0.7]])
C3 = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, -1.0], [0.3, 0.3, 0.3]])
D3 = np.array([[0.1, 0.0], [0.0, -0.2], [0.05, 0.05]])


def _drive(plant, u, x0=None):
    """The plant's outputs ``y(2) ... y(T+1)`` under the inputs ``u[1] ... u[T]`` (``u`` time-major)."""
    run = plant.start(u.shape[1])
    y = np.zeros((*u.shape[:2], plant.ny)) if u.ndim == 3 else np.zeros(u.shape[:2])
    for t in range(1, u.shape[0] - 1):
        y[t + 1] = run.step(t, y, u)
    return run, y


def _state_space_reference(A, B, C, D, x0, u):
    """The same outputs by the matrix equations, one realization at a time."""
    steps, batch = u.shape[0], u.shape[1]
    y = np.zeros((steps, batch, C.shape[0]))
    for b in range(batch):
        x = np.array(x0, dtype=float)
        for t in range(1, steps - 1):
            x = A @ x + B @ u[t, b]
            y[t + 1, b] = C @ x + D @ u[t, b]
    return y


def test_the_issues_two_by_two_example_is_a_plant_of_two_channels():
    A = np.array([[0.5, 0.1], [0.0, 0.7]])
    plant = ControlSystemPlant(control.ss(A, np.eye(2), np.eye(2), 0, dt=1))
    assert (plant.ny, plant.nu) == (2, 2)
    u = np.zeros((6, 3, 2))
    u[1:] = [[1.0, 0.0], [0.0, 1.0], [1.0, -2.0]]
    _, y = _drive(plant, u)
    # y(2) = x(2) = B u(1) = u(1); y(3) = A u(1) + u(2)
    np.testing.assert_array_equal(y[2], u[1])
    np.testing.assert_allclose(y[3], u[1] @ A.T + u[2], rtol=0, atol=1e-15)


def test_a_mimo_lti_plant_follows_the_state_space_equations():
    x0 = [0.2, -0.1, 0.3]
    plant = ControlSystemPlant(control.ss(A3, B3, C3, D3, dt=True), x0=x0)
    assert (plant.ny, plant.nu) == (3, 2)
    u = np.random.default_rng(0).uniform(-1, 1, (30, 4, 2))
    _, y = _drive(plant, u)
    expected = _state_space_reference(A3, B3, C3, D3, x0, u)
    np.testing.assert_allclose(y[2:], expected[2:], rtol=1e-13, atol=1e-14)  # sums in another order: ~1e-16
    np.testing.assert_allclose(plant.start(4).initial_output(5), np.tile(C3 @ x0, (4, 1)), rtol=0, atol=1e-15)


def test_two_systems_side_by_side_give_each_channel_its_single_channel_numbers_bit_for_bit():
    # A block-diagonal plant adds zero terms only (0 * x and 0 * u), which leave a sum unchanged: each
    # channel is the SISO plant's run, operation for operation.
    one = control.ss([[0.6, 0.2], [-0.1, 0.5]], [[1.0], [0.3]], [[0.4, 1.1]], [[0.2]], dt=True)
    two = control.ss([[0.9]], [[0.5]], [[2.0]], [[0.0]], dt=True)
    both = ControlSystemPlant(control.ss(np.block([[one.A, np.zeros((2, 1))], [np.zeros((1, 2)), two.A]]),
                                         np.block([[one.B, np.zeros((2, 1))], [np.zeros((1, 1)), two.B]]),
                                         np.block([[one.C, np.zeros((1, 1))], [np.zeros((1, 2)), two.C]]),
                                         np.diag([one.D[0, 0], two.D[0, 0]]), dt=True), x0=[0.3, -0.2, 0.5])
    u = np.random.default_rng(1).uniform(-1, 1, (40, 5, 2))
    _, y = _drive(both, u)
    for k, (system, x0) in enumerate(((one, [0.3, -0.2]), (two, [0.5]))):
        _, alone = _drive(ControlSystemPlant(system, x0=x0), np.ascontiguousarray(u[:, :, k]))
        np.testing.assert_array_equal(y[:, :, k], alone, err_msg=f"channel {k}")


def test_a_transfer_function_matrix_is_realized_element_by_element():
    num = [[[1.0], [0.5, 0.1]], [[0.2], [1.0, -0.3]]]
    den = [[[1.0, -0.5], [1.0, -0.3, 0.02]], [[1.0, -0.4], [1.0, -0.6]]]  # G[1][1] has a feed-through
    matrix = control.tf(num, den, dt=1)
    plant = ControlSystemPlant(matrix)
    assert (plant.ny, plant.nu) == (2, 2) and plant.system.nstates == 1 + 2 + 1 + 1
    # Each output is the sum of its elements' runs, each element a plant of its own.
    u = np.random.default_rng(2).uniform(-1, 1, (25, 3, 2))
    _, y = _drive(plant, u)
    for out in range(2):
        expected = sum(_drive(ControlSystemPlant(control.tf(num[out][inp], den[out][inp], dt=1)),
                              np.ascontiguousarray(u[:, :, inp]))[1] for inp in range(2))
        np.testing.assert_allclose(y[:, :, out], expected, rtol=1e-13, atol=1e-14)


def test_a_continuous_mimo_lti_system_is_sampled_with_a_zero_order_hold():
    from scipy.linalg import expm

    A = np.array([[-1.0, 0.5], [0.0, -2.0]])
    B = np.array([[1.0, 0.0], [0.3, 1.0]])
    plant = ControlSystemPlant(control.ss(A, B, np.eye(2), 0), dt=0.5)
    assert plant.sample_time == 0.5 and (plant.ny, plant.nu) == (2, 2)
    # ZOH: [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)
    big = expm(np.block([[A, B], [np.zeros((2, 4))]]) * 0.5)
    np.testing.assert_allclose(plant.system.A, big[:2, :2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(plant.system.B, big[:2, 2:], rtol=1e-12, atol=1e-14)


def _two_tank_nlsys(dt):
    """Two coupled states, two inputs, two outputs: ``x' = -x + 0.5 [x2, x1] + u``, ``y = [x1, x1 + x2]``."""
    def update(t, x, u, params):
        return -x + 0.5 * x[::-1] + u if dt == 0 else 0.5 * x + 0.2 * x[::-1] + np.sin(u)

    def output(t, x, u, params):
        return np.array([x[0], x[0] + x[1]])

    return control.nlsys(update, output, inputs=2, outputs=2, states=2, dt=dt)


def test_a_discrete_mimo_nonlinear_system_steps_by_its_update_function():
    plant = ControlSystemPlant(_two_tank_nlsys(True), x0=[1.0, -1.0])
    assert (plant.ny, plant.nu) == (2, 2)
    u = np.zeros((4, 2, 2))
    u[1] = [[0.3, -0.7], [0.0, 1.0]]
    _, y = _drive(plant, u)
    x = np.array([0.5 * 1.0 + 0.2 * -1.0, 0.5 * -1.0 + 0.2 * 1.0]) + np.sin(u[1])  # (2 realizations, 2 states)
    np.testing.assert_array_equal(y[2], np.stack([x[:, 0], x[:, 0] + x[:, 1]], axis=1))


def test_a_continuous_mimo_nonlinear_system_is_integrated_over_each_sample():
    # The right-hand side is linear: the exact sampled system is the ZOH one, which RK4 on 10 substeps of 0.05
    # approaches to O(h^4) (measured 7.5e-8 over 20 samples; 4x that is the bound).
    plant = ControlSystemPlant(_two_tank_nlsys(0), dt=0.5, substeps=10)
    exact = ControlSystemPlant(control.ss([[-1.0, 0.5], [0.5, -1.0]], np.eye(2), [[1.0, 0.0], [1.0, 1.0]], 0),
                               dt=0.5)
    u = np.random.default_rng(3).uniform(-1, 1, (22, 3, 2))
    _, y = _drive(plant, u)
    _, y_exact = _drive(exact, u)
    np.testing.assert_allclose(y, y_exact, rtol=0, atol=3e-7)
    assert np.abs(y).max() > 0.1


def test_a_mimo_plant_runs_in_the_closed_loop_with_a_channel_per_output():
    A = np.array([[0.5, 0.1], [0.0, 0.7]])
    plant = ControlSystemPlant(control.ss(A, np.eye(2), np.eye(2), 0, dt=1))
    steps = 120
    reference = ChannelReference((ArrayReference(np.r_[np.zeros(10), np.ones(steps)]),
                                  ArrayReference(np.r_[np.zeros(60), -0.5 * np.ones(steps)])))
    scenario = toolbox.Scenario(plant=plant, reference=reference, network=Network(), steps=steps)
    res = toolbox.simulate(scenario, Controller(PIDLaw(kp=0.5, ki=0.4), receiver=Receiver()), seeds=[0, 1])
    assert res.y.shape == (2, steps + 1, 2) and res.u.shape == (2, steps + 1, 2)
    # integral action, no offset: measured 4e-8 at the end, 3e-10 on output 0 before output 1 steps
    np.testing.assert_allclose(res.y[:, -1], [[1.0, -0.5]] * 2, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.y[:, 55], [[1.0, 0.0]] * 2, rtol=0, atol=1e-8)


def _toml_value(value):
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items() if v is not None) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if not isinstance(value, str) else f'"{value}"'


def test_a_mimo_state_space_system_goes_through_a_toml_file_and_back():
    plant = ControlSystemPlant(StateSpace(A=A3, B=B3, C=C3, D=D3, dt=0.1), x0=[0.1, 0.2, 0.3])
    text = "plant = " + _toml_value(to_dict(plant))
    back = from_dict(tomllib.loads(text)["plant"])
    assert to_dict(back) == to_dict(plant)
    for name, matrix in zip("ABCD", (A3, B3, C3, D3), strict=True):
        np.testing.assert_array_equal(getattr(back.system, name), matrix)
    assert (back.ny, back.nu) == (3, 2) and back.sample_time == 0.1


def test_the_state_space_data_form_takes_d_zero_for_any_shape():
    system = StateSpace(A=A3, B=B3, C=C3)
    np.testing.assert_array_equal(system.D, np.zeros((3, 2)))
    assert system.build().D.shape == (3, 2)


@pytest.mark.parametrize("kw, name", [
    ({"A": [[0.5, 0.1]]}, "A"),
    ({"B": [[1.0, 0.0]] * 2}, "B"),
    ({"C": [[1.0, 0.0]]}, "C"),
    ({"D": [[0.0, 0.0]]}, "D"),
    ({"D": 0.5}, "D"),  # a nonzero number is no matrix of 3 × 2
])
def test_the_state_space_data_form_names_a_matrix_of_the_wrong_shape(kw, name):
    with pytest.raises(ParameterError) as err:
        StateSpace(**({"A": A3, "B": B3, "C": C3, "D": D3} | kw))
    assert err.value.name == name
    assert "shape" in str(err.value) or "square" in str(err.value)


def test_a_mimo_plant_refuses_an_initial_state_of_the_wrong_length():
    with pytest.raises(ParameterError) as err:
        ControlSystemPlant(control.ss(A3, B3, C3, D3, dt=True), x0=[1.0, 2.0])
    assert err.value.name == "x0" and "length 3" in str(err.value)


def test_a_system_without_inputs_is_no_plant():
    with pytest.raises(ParameterError) as err:
        ControlSystemPlant(control.nlsys(lambda t, x, u, p: x, lambda t, x, u, p: x, inputs=0, outputs=1, states=1,
                                         dt=True))
    assert err.value.name == "system" and "at least one input" in str(err.value)
