"""Mistakes in a continuous-time plant, named when it is made, and integrations that fail
during a run, recorded in the results: never a silent wrong trajectory."""

from __future__ import annotations

import dataclasses
import re

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import MFAC
from toolbox.errors import ParameterError
from toolbox.plants import Constant, ControlSystemPlant, ODEPlant


def level(x, p, xp):
    return x[0]


def lin(x, u, p, xp):
    return [-x[0] + u]


def _message(**kw):
    args = dict(rhs=lin, output=level, x0=[1.0], dt=1.0) | kw
    with pytest.raises(ParameterError) as info:
        ODEPlant(**args)
    return str(info.value)


HANDED_ONE = "(x a list of 1 state, u the array of every realization's input, p the params, xp numpy)"

MESSAGES = [
    # no sample time: a continuous-time plant has no default one
    (dict(dt=None), "invalid dt=None: expected the sample time of this continuous-time plant, > 0, in its time "
     "unit (the ODE is integrated over each sample with the input held)"),
    # the user's function fails at x0: what it raised, and what it is handed
    (dict(rhs=lambda x, u, p, xp: [-p["a"] * x[0]]),
     f"invalid rhs=\"KeyError: 'a' at x0 = [1.0], u = 0\": expected a function that evaluates at the initial "
     f"state {HANDED_ONE}"),
    (dict(rhs=lambda x, u, p, xp: [-x[1]]),
     "invalid rhs='IndexError: list index out of range at x0 = [1.0], u = 0': expected a function that "
     f"evaluates at the initial state {HANDED_ONE}"),
    (dict(rhs=lambda x, u, p, xp: [-x[0] + 1.5 * u], nu=2),
     "invalid rhs=\"TypeError: can't multiply sequence by non-int of type 'float' at x0 = [1.0], u = 0\": "
     "expected a function that evaluates at the initial state (x a list of 1 state, u a list of 2 inputs, "
     "p the params, xp numpy)"),
    (dict(output=lambda x, p, xp: x[2]),
     "invalid output='IndexError: list index out of range at x0 = [1.0], u = 0': expected a function that "
     "evaluates at the initial state (x a list of 1 state, p the params, xp numpy)"),
    # u[0] with one input is the first realization's input, handed to every realization
    (dict(rhs=lambda x, u, p, xp: [-x[0] + u[0]]),
     "invalid rhs=\"a derivative that depends on another realization's input\": expected one derivative per "
     "realization from its own state and input: u is the array of every realization's input (u[0] is the first "
     "realization's; index u only with nu > 1)"),
    # shapes: a scalar for two states, a count of outputs other than ny
    (dict(rhs=lambda x, u, p, xp: 0.0, x0=[1.0, 2.0]),
     "invalid rhs result shape=(): expected (2, 1): 2 derivatives per realization"),
    (dict(ny=2), "invalid output result shape=(1,): expected (2, 1): 2 outputs per realization"),
    (dict(output=lambda x, p, xp: [x[0], x[0], x[0]], ny=2),
     "invalid output result='3 outputs': expected 2, one per output"),
    # complex numbers would lose their imaginary part without a word
    (dict(rhs=lambda x, u, p, xp: [x[0] * 1j]),
     "invalid rhs result='complex numbers at x0 = [1.0], u = 0': expected real numbers"),
    (dict(output=lambda x, p, xp: x[0] * 1j),
     "invalid output result='complex numbers at x0 = [1.0], u = 0': expected real numbers"),
    # a stiff plant: RK4 on h = 0.1 amplifies the mode -1e4 by |R(-1000)| ~ 4e10 a substep
    (dict(rhs=lambda x, u, p, xp: [-1e4 * x[0]], substeps=10),
     "invalid substeps=10: expected >= 3591 at dt = 1: the ODE linearized at x0 has a decaying mode λ = -1e+04 "
     "that RK4 on h = dt / substeps amplifies (stable for h |λ| up to about 2.78; a stiff plant needs many "
     "substeps)"),
]


@pytest.mark.parametrize("kw, message", MESSAGES)
def test_a_mistake_in_the_model_is_named_at_set_up(kw, message):
    assert re.fullmatch(re.escape(message), _message(**kw)), _message(**kw)


def test_a_missing_sample_time_is_a_parameter_error_not_a_type_error():
    with pytest.raises(ParameterError, match=r"^invalid dt=None: expected the sample time"):
        ODEPlant(rhs=lin, output=level, x0=[1.0])


@pytest.mark.parametrize("rhs, kind", [
    (lambda x, u, p, xp: __import__("casadi").vertcat(-x[0], -x[1]), "DM"),
    (lambda x, u, p, xp: [-__import__("casadi").sqrt(x[0]), -x[1]], "list of DM, ndarray"),
    (lambda x, u, p, xp: [__import__("casadi").SX.sym("a"), -x[1]], "list of SX, ndarray"),
])
def test_a_casadi_result_points_to_the_math_namespace(rhs, kind):
    """CasADi functions applied to the plant's arrays return CasADi matrices (a symbol becomes NaN,
    a matrix of the batch has the batch's shape, not (nx, B)): named with the fix, xp."""
    message = _message(rhs=rhs, x0=[1.0, 2.0])
    assert message.startswith(f"invalid rhs result='{kind}': expected real numbers of shape (2, ")
    assert message.endswith("(CasADi objects: write the model with xp's functions; the plant hands xp = numpy)")


def test_a_single_output_may_be_a_list_of_one():
    listed = ODEPlant(rhs=lin, output=lambda x, p, xp: [2.0 * x[0]], x0=[1.0], dt=0.5)
    plain = ODEPlant(rhs=lin, output=lambda x, p, xp: 2.0 * x[0], x0=[1.0], dt=0.5)
    u = np.random.default_rng(0).standard_normal((5, 3))
    a, b = listed.start(3), plain.start(3)
    np.testing.assert_array_equal(a.initial_output(0), b.initial_output(0))
    for t in range(1, 4):
        np.testing.assert_array_equal(a.step(t, None, u), b.step(t, None, u))


@pytest.mark.parametrize("rate, substeps, stable", [
    (27.8, 10, True),   # h λ = -2.78, inside RK4's interval [-2.785, 0]
    (27.9, 10, False),  # h λ = -2.79, outside: 11 substeps bring it to -2.54
    (27.9, 11, True),
    (-50.0, 10, True),  # a growing mode grows under RK4 too: the plant's own instability, not refused
])
def test_the_stability_check_is_rk4_s_interval_on_the_real_axis(rate, substeps, stable):
    def decay(x, u, p, xp):
        return [-p["r"] * x[0] + u]

    make = dict(rhs=decay, output=level, x0=[1.0], dt=1.0, params={"r": rate}, substeps=substeps)
    if stable:
        ODEPlant(**make)
    else:
        with pytest.raises(ParameterError, match=r"^invalid substeps=10: expected >= 11 at dt = 1: .* λ = -27\.9 "):
            ODEPlant(**make)


def test_a_lightly_damped_fast_oscillation_inside_rk4_s_region_is_accepted():
    """x'' = -1e4 x - x' at h = 0.01: h λ = -0.005 ± 1.0i, inside RK4's region (|R| < 1 there),
    so the check, which looks at every mode in the complex plane, lets it through."""
    def oscillator(x, u, p, xp):
        return [x[1], -1e4 * x[0] - x[1] + u]

    plant = ODEPlant(rhs=oscillator, output=level, x0=[1.0, 0.0], dt=0.1, substeps=10)
    y = plant.start(1).step(1, None, np.zeros((3, 1)))
    assert np.abs(y).max() <= 1.0


def test_the_stability_check_uses_the_plant_s_initial_input():
    """dx/dt = -(1 + 1e4 u^2) x: stiff only where the input is held away from 0."""
    @dataclasses.dataclass(frozen=True, eq=False)
    class Held(ODEPlant):
        @property
        def initial_input(self):
            return 1.0

    def stiff_in_u(x, u, p, xp):
        return [-(1.0 + 1e4 * u * u) * x[0]]

    ODEPlant(rhs=stiff_in_u, output=level, x0=[1.0], dt=1.0)  # at u = 0, λ = -1
    with pytest.raises(ParameterError, match=r"^invalid substeps=10: expected >= 3591 at dt = 1"):
        Held(rhs=stiff_in_u, output=level, x0=[1.0], dt=1.0)


# ------------------------------------------------------------------------------------ during a run
def _scenario(plant, steps=40):
    base = toolbox.scenarios.ideal(toolbox.scenarios.paper())
    return dataclasses.replace(base, plant=plant, reference=Constant(1.0), steps=steps)


MFAC_LAW = MFAC(eta=0.5, mu=1.0, lam=0.1, rho=1.0, phi0=1.0, eps=1e-5)


def test_a_plant_that_turns_stiff_mid_run_is_a_diverged_realization_with_its_time():
    """dx/dt = -(1 + 1e4 u^2) x + u passes the check at u = 0 (λ = -1). MFAC's first input,
    u(5) = rho phi (y* - y) / (lam + phi^2) = 1 / 1.1, makes λ about -8300: RK4 on h = 0.05
    multiplies x by about (h λ)^4 / 24 = 1e9 a substep, so y(6) leaves the bound 1e6 and the
    realization is stopped at step 6, time 6 dt = 3 (the plant's unit)."""
    def stiff_in_u(x, u, p, xp):
        return [-(1.0 + 1e4 * u * u) * x[0] + u]

    plant = ODEPlant(rhs=stiff_in_u, output=level, x0=[0.0], dt=0.5)
    scenario = _scenario(plant)
    res = toolbox.simulate(scenario, MFAC_LAW, seeds=[0, 1])
    first = scenario.first_step
    np.testing.assert_array_equal(res.diverged_at, [first + 1] * 2)
    np.testing.assert_array_equal(res.t[res.diverged_at], [(first + 1) * 0.5] * 2)
    assert np.all(np.abs(res.y[:, first + 1]) > scenario.divergence_bound)  # the value that left the bound
    assert np.all(np.isfinite(res.y[:, : first + 1])) and np.all(np.isnan(res.y[:, first + 2:]))
    table = res.metrics()
    assert table["diverged"].all() and (table["diverged_at"] == first + 1).all()


def test_a_nan_in_a_state_the_output_does_not_read_is_a_diverged_realization():
    """x2 = 1.1 - s (s the time since the first step) under sqrt turns NaN in the fifth sample
    (s in (1, 1.25] for dt = 0.25); the output reads only x1, which stays finite. The plant makes
    that realization's output NaN, so the loop stops it at step first + 5, not later or never."""
    def hidden(x, u, p, xp):
        return [-x[0] + u, -1.0 + 0.0 * xp.sqrt(x[1])]

    plant = ODEPlant(rhs=hidden, output=level, x0=[0.0, 1.1], dt=0.25)
    scenario = _scenario(plant)
    res = toolbox.simulate(scenario, MFAC_LAW, seeds=[0])
    first = scenario.first_step
    assert res.diverged_at[0] == first + 5
    assert res.t[res.diverged_at[0]] == (first + 5) * 0.25
    assert np.all(np.isfinite(res.y[0, : first + 5])) and np.isnan(res.y[0, first + 5])


def test_a_nan_from_the_right_hand_side_mid_run_is_a_diverged_realization():
    """dx/dt = -1 + 0 log(x): x = 1.1 - s turns negative in the fifth sample and log(x) NaN,
    which the output reads."""
    def falling(x, u, p, xp):
        return [-1.0 + 0.0 * xp.log(x[0]) + 0.0 * u]

    plant = ODEPlant(rhs=falling, output=level, x0=[1.1], dt=0.25)
    res = toolbox.simulate(_scenario(plant), MFAC_LAW, seeds=[3])
    assert res.diverged_at[0] == _scenario(plant).first_step + 5


def test_a_realization_that_diverges_leaves_the_others_of_its_batch_as_they_are():
    """Only realizations whose state is lost get NaN outputs: a batch of a stiff row (u = 1)
    and a quiet row (u = 0) keeps the quiet row's numbers, those of a batch of it alone."""
    def stiff_in_u(x, u, p, xp):
        return [-(1.0 + 1e4 * u * u) * x[0] + u]

    plant = ODEPlant(rhs=stiff_in_u, output=level, x0=[1.0], dt=0.5)
    both, alone = plant.start(2), plant.start(1)
    u = np.zeros((6, 2))
    u[1:5, 0] = 1.0
    for t in range(1, 5):  # x0 times about 1e94 a sample: an overflow in the fourth
        y_both, y_alone = both.step(t, None, u), alone.step(t, None, u[:, 1:])
        assert y_both[1] == y_alone[0]
    assert np.isnan(y_both[0]) and not np.all(np.isfinite(both.x[:, 0]))


def test_a_continuous_nonlinear_system_without_dt_says_how_to_sample_it():
    sys = control.nlsys(lambda t, x, u, p: -x + u, lambda t, x, u, p: x, states=1, inputs=1, outputs=1, dt=0)
    message = ("invalid dt=None: expected the sample time of this continuous-time nonlinear system, > 0: "
               "ControlSystemPlant(system, dt=...) integrates it over each sample with the input held (RK4, "
               "substeps=), one realization at a time; the same ODE as a toolbox.plants.ODEPlant(rhs, output, "
               "x0, dt) integrates the whole batch at once")
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ControlSystemPlant(sys)
    assert ControlSystemPlant(sys, dt=0.1).sample_time == 0.1  # with dt= it runs
