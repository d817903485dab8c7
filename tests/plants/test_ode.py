"""Continuous-time plants: RK4 over each sample against a tight adaptive reference, its
fourth order, the batch kept apart, python-control's continuous systems sampled or
integrated, and every bad input named."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

import toolbox
from toolbox.controllers import MFAC
from toolbox.errors import ParameterError
from toolbox.plants import Constant, ControlSystemPlant, ODEPlant

TANK = {"k": 3.3, "a": 0.07, "A": 28.0, "g": 981.0}


def tank(x, u, p, xp):
    """One tank of Johansson's quadruple tank: A dh/dt = k u - a sqrt(2 g h)."""
    return [(p["k"] * u - p["a"] * xp.sqrt(2.0 * p["g"] * xp.fmax(x[0], 0.0))) / p["A"]]


def level(x, p, xp):
    return x[0]


def pendulum(x, u, p, xp):
    return [x[1], -p["w2"] * xp.sin(x[0]) - p["c"] * x[1] + u]


def angle(x, p, xp):
    return x[0]


def _reference(rhs, x0, u_seq, dt, params):
    """y(k + 1) after each held input, from solve_ivp at rtol = atol = 1e-12."""
    x, out = np.asarray(x0, float), []
    for u in u_seq:
        def held(t, s, u=u):
            return np.asarray(rhs(list(s), u, params, np), dtype=float)

        sol = solve_ivp(held, (0.0, dt), x, method="DOP853", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x[0])
    return np.array(out)


def _plant_outputs(plant, u_seq):
    run = plant.start(1)
    u = np.zeros((len(u_seq) + 2, 1))
    u[1:-1, 0] = u_seq
    return np.array([run.step(t, None, u)[0] for t in range(1, len(u_seq) + 1)])


U_SEQ = np.random.default_rng(3).uniform(-1.0, 1.0, 40)


@pytest.mark.parametrize("substeps, bound", [(10, 1.5e-7), (40, 6e-10)])
def test_rk4_matches_a_tight_adaptive_reference(substeps, bound):
    params = {"w2": 4.0, "c": 0.3}
    plant = ODEPlant(rhs=pendulum, output=angle, x0=[0.5, 0.0], dt=0.2, params=params, substeps=substeps)
    error = np.abs(_plant_outputs(plant, U_SEQ) - _reference(pendulum, [0.5, 0.0], U_SEQ, 0.2, params)).max()
    # Truncation error, not round-off, so it is the same on every machine: measured 6.2e-8 at
    # 10 substeps and 2.4e-10 at 40 (256 = 4**4 apart); the bounds are 2.5 times those.
    assert error < bound


def test_rk4_is_fourth_order():
    params = {"w2": 4.0, "c": 0.3}
    reference = _reference(pendulum, [0.5, 0.0], U_SEQ, 0.2, params)
    errors = [np.abs(_plant_outputs(ODEPlant(rhs=pendulum, output=angle, x0=[0.5, 0.0], dt=0.2, params=params,
                                              substeps=n), U_SEQ) - reference).max() for n in (2, 4)]
    assert 11.0 < errors[0] / errors[1] < 23.0  # halving the step divides the error by about 2**4


def test_each_realization_is_integrated_on_its_own():
    toolbox.check_plant(ODEPlant(rhs=tank, output=level, x0=[12.0], dt=1.0, params=TANK))
    toolbox.check_plant(ODEPlant(rhs=pendulum, output=angle, x0=[0.2, 0.0], dt=0.1, params={"w2": 4.0, "c": 0.3}))


def _tank_scenario(plant, steps=200):
    base = toolbox.scenarios.ideal(toolbox.scenarios.paper())
    return dataclasses.replace(base, plant=plant, reference=Constant(14.0), steps=steps)


def test_a_closed_loop_on_an_ode_plant_reports_time_in_the_plant_unit():
    plant = ODEPlant(rhs=tank, output=level, x0=[12.0], dt=2.0, params=TANK)
    res = toolbox.simulate(_tank_scenario(plant), MFAC(eta=0.5, mu=1.0, lam=1.0, rho=0.5, phi0=0.2, eps=1e-5),
                           seeds=[0, 1])
    np.testing.assert_array_equal(res.t, 2.0 * np.arange(201))
    assert res.y[0, 0] == 12.0 and not res.diverged.any()
    m = res.metrics()
    e = np.abs(res.y_star - res.y)[:, 1:]  # k = 1 ... T
    np.testing.assert_allclose(m["iae"], 2.0 * e.sum(axis=1), rtol=1e-12)


def test_a_state_that_blows_up_mid_run_is_a_diverged_realization():
    def explosive(x, u, p, xp):
        return [x[0] * x[0] + u]

    plant = ODEPlant(rhs=explosive, output=level, x0=[0.0], dt=1.0)
    res = toolbox.simulate(_tank_scenario(plant, steps=60), MFAC(eta=0.5, mu=1.0, lam=0.1, rho=1.0, phi0=1.0,
                                                                  eps=1e-5), seeds=[0])
    assert res.diverged.all()


def test_a_continuous_lti_system_is_sampled_with_a_zero_order_hold():
    A, B, C, D = [[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]
    plant = ControlSystemPlant(control.ss(A, B, C, D), dt=0.25, x0=[0.3, 0.0])
    Ad, Bd, Cd, Dd, _ = cont2discrete((np.array(A), np.array(B), np.array(C), np.array(D)), 0.25, method="zoh")
    np.testing.assert_allclose(plant.system.A, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(plant.system.B, Bd, rtol=1e-12, atol=1e-14)
    assert plant.sample_time == 0.25


def test_a_continuous_nonlinear_system_is_integrated_like_the_same_ode():
    params = {"w2": 4.0, "c": 0.3}
    sys = control.nlsys(lambda t, x, u, p: np.asarray(pendulum(list(x), u[0], params, np)),
                        lambda t, x, u, p: x[:1], states=2, inputs=1, outputs=1, dt=0)
    ode = ODEPlant(rhs=pendulum, output=angle, x0=[0.5, 0.0], dt=0.2, params=params)
    adapter = ControlSystemPlant(sys, dt=0.2, x0=[0.5, 0.0])
    np.testing.assert_allclose(_plant_outputs(adapter, U_SEQ), _plant_outputs(ode, U_SEQ), rtol=1e-13, atol=1e-15)
    assert adapter.sample_time == 0.2


@pytest.mark.parametrize("make, name", [
    (lambda: ControlSystemPlant(control.tf([1.0], [1.0, 1.0])), "dt"),
    (lambda: ControlSystemPlant(control.tf([1.0], [1.0, 1.0]), dt=-0.1), "dt"),
    (lambda: ControlSystemPlant(control.tf([1.0], [1.0, -0.5], dt=0.1), dt=0.2), "dt"),
    (lambda: ODEPlant(rhs=tank, output=level, x0=[1.0], dt=0.0, params=TANK), "dt"),
    (lambda: ODEPlant(rhs=tank, output=level, x0=[1.0], dt=1.0, params=TANK, substeps=0), "substeps"),
    (lambda: ODEPlant(rhs=tank, output=level, x0=[], dt=1.0, params=TANK), "x0"),
    (lambda: ODEPlant(rhs=tank, output=level, x0=[np.nan], dt=1.0, params=TANK), "x0"),
    (lambda: ODEPlant(rhs=3.0, output=level, x0=[1.0], dt=1.0), "rhs"),
    (lambda: ODEPlant(rhs=lambda x, u, p, xp: [x[0], x[0]], output=level, x0=[1.0], dt=1.0), "rhs result"),
    (lambda: ODEPlant(rhs=tank, output=lambda x, p, xp: [x[0], x[0]], x0=[1.0], dt=1.0, params=TANK),
     "output result"),
    (lambda: ODEPlant(rhs=lambda x, u, p, xp: [xp.log(x[0] - 1.0)], output=level, x0=[0.5], dt=1.0), "rhs"),
    (lambda: ODEPlant(rhs=tank, output=level, x0=[1.0], dt=1.0, params=[1, 2]), "params"),
])
def test_bad_input_is_named(make, name):
    with pytest.raises(ParameterError) as info:
        make()
    assert info.value.name == name or info.value.name.startswith(name), info.value


def test_an_unknown_function_name_is_a_configuration_error():
    from toolbox.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="unknown function 'no_such_function'"):
        ODEPlant(rhs="no_such_function", output=level, x0=[1.0], dt=1.0)


def _lin(x, u, p, xp):
    return [-p.get("a", 1.0) * x[0] + u]


ODE_MESSAGES = [
    (dict(dt=0.0), "invalid dt=0.0: expected > 0"),
    (dict(substeps=0), "invalid substeps=0: expected an integer >= 1"),
    (dict(x0=[]), "invalid x0=[]: expected a non-empty sequence of finite numbers"),
    (dict(x0=[np.nan]), "invalid x0=[nan]: expected a non-empty sequence of finite numbers"),
    (dict(x0="ab"), "invalid x0='ab': expected a sequence of real numbers (the initial state)"),
    (dict(params=[1, 2]), "invalid params=[1, 2]: expected a mapping of parameter names to values"),
    (dict(rhs=lambda x, u, p, xp: [x[0], x[0]]), "invalid rhs result='2 derivatives': expected 1, one per state"),
    (dict(output=lambda x, p, xp: [x[0], x[0]]),
     "invalid output result='2 outputs': expected 1, as ny = 1 (a plant of several outputs declares ny)"),
    (dict(rhs=lambda x, u, p, xp: [xp.log(x[0] - 1.0)], x0=[0.5]),
     "invalid rhs='[nan] at x0 = [0.5], u = 0': expected finite values at the initial state"),
    (dict(output=lambda x, p, xp: xp.log(x[0] - 1.0), x0=[0.5]),
     "invalid output='[nan] at x0 = [0.5], u = 0': expected finite values at the initial state"),
    (dict(rhs=lambda x, u, p, xp: "a"), "invalid rhs result='str': expected real numbers of shape (1, 1)"),
    (dict(rhs=lambda x, u, p, xp: np.zeros((2, 1))),
     "invalid rhs result shape=(2, 1): expected (1, 1): 1 derivative per realization"),
    (dict(output=lambda x, p, xp: "a"), "invalid output result='str': expected real numbers of shape (1,)"),
]


@pytest.mark.parametrize("kw, message", ODE_MESSAGES)
def test_bad_input_gets_its_whole_message(kw, message):
    import re

    args = dict(rhs=_lin, output=level, x0=[1.0], dt=1.0) | kw
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ODEPlant(**args)


def test_the_plant_keeps_its_parameters_as_checked():
    params = {"a": 2.0}
    plant = ODEPlant(rhs=_lin, output=level, x0=np.array([1, 2])[:1], dt=1, params=params, substeps=np.int64(4))
    assert plant.x0 == (1.0,) and type(plant.x0[0]) is float
    assert type(plant.dt) is float and type(plant.substeps) is int and plant.sample_time == 1.0
    params["a"] = 5.0  # the plant holds its own copy
    assert plant.params == {"a": 2.0} and plant.nx == 1


def test_a_sample_is_substeps_rk4_steps_of_dt_over_substeps():
    """dx/dt = -a x + u with u held: each sample is ``substeps`` RK4 steps of ``dt / substeps``
    (one RK4 step of h multiplies x by 1 - ah + (ah)^2/2 - (ah)^3/6 + (ah)^4/24 when u = 0)."""
    plant = ODEPlant(rhs=_lin, output=level, x0=[1.0], dt=0.5, params={"a": 2.0}, substeps=4)
    run = plant.start(2)
    np.testing.assert_array_equal(run.initial_output(0), [1.0, 1.0])
    y = run.step(1, None, np.zeros((3, 2)))
    z = 2.0 * 0.5 / 4
    factor = 1 - z + z**2 / 2 - z**3 / 6 + z**4 / 24
    np.testing.assert_allclose(y, [factor**4] * 2, rtol=1e-14)


def test_rk4_steps_from_its_start_time():
    """dx/dt = t^3 is integrated exactly by RK4: x(t0 + n h) = x + ((t0 + n h)^4 - t0^4) / 4."""
    from toolbox.plants.ode import rk4_step

    x = rk4_step(lambda t, x: np.full_like(x, t**3), np.array([1.0]), 0.25, 3, t0=2.0)
    assert x[0] == pytest.approx(1.0 + (2.75**4 - 2.0**4) / 4, rel=1e-14)
    assert rk4_step(lambda t, x: -x, np.array([1.0]), 0.1, 0)[0] == 1.0  # no step: the state as given


def test_rk4_starts_at_time_zero_by_default():
    from toolbox.plants.ode import rk4_step

    x = rk4_step(lambda t, x: np.full_like(x, t), np.array([0.0]), 0.5, 2)  # x(1) = 1 / 2 from t = 0
    assert x[0] == pytest.approx(0.5, rel=1e-15)


def test_the_output_sees_the_parameters_and_the_math_namespace():
    plant = ODEPlant(rhs=_lin, output=lambda x, p, xp: p["c"] * xp.sqrt(x[0]), x0=[4.0], dt=1.0, params={"c": 3.0})
    np.testing.assert_array_equal(plant.start(2).initial_output(0), [6.0, 6.0])


def test_no_floating_point_warning_from_the_model_at_set_up_or_in_a_step():
    """A model that is undefined at x0 is refused with the ParameterError alone; a state that
    overflows in a step gives inf (the loop flags the realization), not a RuntimeWarning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError):
            ODEPlant(rhs=lambda x, u, p, xp: [xp.log(x[0] - 1.0)], output=level, x0=[0.5], dt=1.0)
        with pytest.raises(ParameterError):
            ODEPlant(rhs=_lin, output=lambda x, p, xp: xp.log(x[0] - 1.0), x0=[0.5], dt=1.0)
        huge = ODEPlant(rhs=lambda x, u, p, xp: [1e308 + 0.0 * x[0]], output=level, x0=[0.0], dt=1.0, substeps=1)
        y = huge.start(1).step(1, None, np.zeros((3, 1)))  # RK4's 2 k2 overflows
        assert not np.isfinite(y[0])
        plant = ODEPlant(rhs=lambda x, u, p, xp: [xp.exp(x[0])], output=level, x0=[0.0], dt=1.0, substeps=1)
        assert not np.all(np.isfinite(plant.derivative(np.array([[800.0]]), np.zeros(1))))  # exp(800) overflows


def test_a_constant_derivative_is_broadcast_over_the_batch():
    """``rhs`` may return a plain number for a component (here dx2/dt = 1): it holds for every realization."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [x[1], 1.0], output=level, x0=[0.0, 0.0], dt=1.0, substeps=1)
    np.testing.assert_array_equal(plant.derivative(np.zeros((2, 3)), np.zeros(3)), [[0.0] * 3, [1.0] * 3])
    y = plant.start(3).step(1, None, np.zeros((3, 3)))
    np.testing.assert_allclose(y, [0.5] * 3, rtol=1e-15)  # x1 = t^2 / 2 after one sample


def test_a_constant_or_integer_output_is_a_float_per_realization():
    plant = ODEPlant(rhs=_lin, output=lambda x, p, xp: 2, x0=[0.0], dt=1.0)
    y = plant.start(3).initial_output(0)
    assert y.dtype == np.float64 and y.tolist() == [2.0, 2.0, 2.0]
    integer = ODEPlant(rhs=lambda x, u, p, xp: np.zeros((1, len(u)), dtype=int), output=level, x0=[1.0], dt=1.0)
    assert integer.derivative(np.ones((1, 2)), np.zeros(2)).dtype == np.float64


def test_functions_given_by_their_registered_names_are_resolved():
    toolbox.register(_lin, name="_test_ode_lin")
    toolbox.register(level, name="_test_ode_level")
    try:
        plant = ODEPlant(rhs="_test_ode_lin", output="_test_ode_level", x0=[1.0], dt=0.5)
        assert plant.rhs is _lin and plant.output is level
        assert plant.start(1).initial_output(0)[0] == 1.0
    finally:
        toolbox.registry.unregister("function", "_test_ode_lin")
        toolbox.registry.unregister("function", "_test_ode_level")


@pytest.mark.parametrize("name", ["rhs", "output"])
def test_a_function_that_is_not_callable_is_named(name):
    import re

    args = dict(rhs=_lin, output=level, x0=[1.0], dt=1.0) | {name: 3.0}
    message = f"invalid {name}=3.0: expected a callable (or the name of a registered function)"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ODEPlant(**args)


@pytest.mark.parametrize("x0, stored", [(2.0, (2.0,)), ([[1.0], [2.0]], (1.0, 2.0)), ((1, 2), (1.0, 2.0))])
def test_the_initial_state_is_flattened_to_a_tuple_of_floats(x0, stored):
    plant = ODEPlant(rhs=lambda x, u, p, xp: [0.0 * v for v in x], output=level, x0=x0, dt=1.0)
    assert plant.x0 == stored and all(type(v) is float for v in plant.x0)


@pytest.mark.parametrize("rhs, message", [
    (lambda x, u, p, xp: [x[0], x[0], x[1]], "invalid rhs result='3 derivatives': expected 2, one per state"),
    (lambda x, u, p, xp: np.zeros((3, len(u))),
     "invalid rhs result shape=(3, 1): expected (2, 1): 2 derivatives per realization"),
])
def test_a_wrong_count_of_derivatives_names_the_count_of_states(rhs, message):
    import re

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ODEPlant(rhs=rhs, output=level, x0=[1.0, 2.0], dt=1.0)
