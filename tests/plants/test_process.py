"""The process plants (toolbox/plants/process.py) against independent descriptions.

The CSTR is compared with do-mpc's own simulator of its example (CVODES at 1e-10,
tests/fixtures/do_mpc); the quadruple tank with Johansson's linearized model (its time
constants and the matrices of his eq. (2)) and with the sign of its multivariable zero.
"""

import csv

import control
import numpy as np
import pytest
from paths import FIXTURES
from scipy.integrate import solve_ivp

import toolbox
from toolbox.errors import ParameterError
from toolbox.plants import CSTR, QuadrupleTank


def _do_mpc_trajectory():
    with open(FIXTURES / "do_mpc" / "cstr_open_loop.csv") as fh:
        rows = list(csv.DictReader(fh))
    states = np.array([[float(r[c]) for c in ("C_a", "C_b", "T_R", "T_K")] for r in rows])
    inputs = np.array([[float(r["F"]), float(r["Q_dot"])] for r in rows[1:]])
    return states, inputs


def _run(plant, inputs):
    """The plant's states after each held input, one realization."""
    run = plant.start(1)
    u = np.zeros((len(inputs) + 2, 1, plant.nu))
    states = [run.x[:, 0].copy()]
    for t, value in enumerate(inputs, start=1):
        u[t, 0] = value
        run.step(t, None, u)
        states.append(run.x[:, 0].copy())
    return np.array(states)


@pytest.mark.parametrize("substeps, rtol", [(10, 3e-7), (40, 3e-8)])
def test_the_cstr_follows_do_mpcs_own_simulator_of_its_example(substeps, rtol):
    """RK4's error falls as (dt/substeps)^4: over 60 steps the largest relative gap to
    CVODES at 1e-10 was 5.3e-8 with 10 substeps (the default) and 6.4e-9 with 40, where
    the reference's own tolerance starts to show; the bounds are about 5 times those."""
    expected, inputs = _do_mpc_trajectory()
    got = _run(CSTR(substeps=substeps), inputs)
    np.testing.assert_allclose(got, expected, rtol=rtol, atol=0)


def test_the_cstr_outputs_are_the_product_concentration_and_the_reactor_temperature():
    expected, inputs = _do_mpc_trajectory()
    sc = toolbox.Scenario(plant=CSTR(), reference=toolbox.plants.ChannelReference(
        (toolbox.plants.Constant(0.6), toolbox.plants.Constant(135.0))), steps=10, first_step=2)
    run = sc.plant.start(3)
    np.testing.assert_array_equal(run.initial_output(2), np.tile([0.5, 134.14], (3, 1)))
    assert CSTR().initial_input == (0.0, 0.0) and CSTR().sample_time == 0.005


def _jacobian(plant, x, u, h=1e-6):
    def f(x_, u_):
        return plant.derivative(np.asarray(x_).reshape(-1, 1), np.asarray(u_).reshape(1, -1))[:, 0]
    ja = np.array([(f(x + h * e, u) - f(x - h * e, u)) / (2 * h) for e in np.eye(len(x))]).T
    jb = np.array([(f(x, u + h * e) - f(x, u - h * e)) / (2 * h) for e in np.eye(len(u))]).T
    return ja, jb


@pytest.mark.parametrize("point, constants", [("minimum_phase", (62, 90, 23, 30)),
                                              ("non_minimum_phase", (63, 91, 39, 56))])
def test_the_quadruple_tank_linearizes_to_johanssons_model(point, constants):
    """Johansson's eq. (2): A = diag(-1/T_i) plus A3/(A1 T3) and A4/(A2 T4), B from the
    valve splits; his Table II rounds the time constants T_i = A_i/a_i sqrt(2 h_i/g) to
    whole seconds (62.7 s is listed as 62), hence the tolerance on them."""
    plant = QuadrupleTank(operating_point=point)
    p = plant.params
    x0, u0 = np.array(plant.x0), np.array(plant.initial_input)
    ja, jb = _jacobian(plant, x0, u0)
    tau = np.array([p[f"A{i}"] / p[f"a{i}"] * np.sqrt(2 * x0[i - 1] / p["g"]) for i in (1, 2, 3, 4)])
    np.testing.assert_allclose(tau, constants, atol=1.0)  # his table drops the decimals: 62.7 -> 62, 23.9 -> 23
    a = np.diag(-1 / tau)
    a[0, 2], a[1, 3] = p["A3"] / (p["A1"] * tau[2]), p["A4"] / (p["A2"] * tau[3])
    b = np.array([[p["gamma1"] * p["k1"] / p["A1"], 0], [0, p["gamma2"] * p["k2"] / p["A2"]],
                  [0, (1 - p["gamma2"]) * p["k2"] / p["A3"]], [(1 - p["gamma1"]) * p["k1"] / p["A4"], 0]])
    np.testing.assert_allclose(ja, a, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(jb, b, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("point, right_half_plane", [("minimum_phase", False), ("non_minimum_phase", True)])
def test_the_non_minimum_phase_point_has_a_zero_in_the_right_half_plane(point, right_half_plane):
    """det G(s) of the linearized plant changes sign on the positive real axis exactly when
    the multivariable zero is there (Johansson: iff gamma1 + gamma2 < 1)."""
    plant = QuadrupleTank(operating_point=point)
    ja, jb = _jacobian(plant, np.array(plant.x0), np.array(plant.initial_input))
    c = np.zeros((2, 4))
    c[0, 0] = c[1, 1] = plant.params["kc"]
    det = [np.linalg.det(c @ np.linalg.solve(s * np.eye(4) - ja, jb)) for s in np.linspace(1e-4, 0.2, 400)]
    assert (np.min(det) < 0 < np.max(det)) == right_half_plane


def test_the_tank_levels_follow_a_tight_reference_integration():
    plant = QuadrupleTank(operating_point="non_minimum_phase")
    inputs = np.column_stack([3.15 + np.sin(np.arange(120) / 9.0), 3.15 - 0.8 * np.cos(np.arange(120) / 13.0)])
    got = _run(plant, inputs)
    x, ref = np.array(plant.x0), [np.array(plant.x0)]
    for k, u in enumerate(inputs):
        sol = solve_ivp(lambda _, z, u=u: plant.derivative(z.reshape(-1, 1), u.reshape(1, -1))[:, 0], (k, k + 1), x,
                        rtol=1e-12, atol=1e-12, method="DOP853")
        x = sol.y[:, -1]
        ref.append(x)
    np.testing.assert_allclose(got, np.array(ref), rtol=1e-10)  # RK4, 4 substeps of 0.25 s: measured 4.4e-12


def test_the_pumps_saturate_and_an_empty_tank_drains_nothing():
    plant = QuadrupleTank()
    x = np.zeros((4, 1))
    stopped = plant.derivative(x, np.array([[-5.0, -5.0]]))
    np.testing.assert_array_equal(stopped, 0.0)
    full = plant.derivative(x, np.array([[25.0, 25.0]]))
    np.testing.assert_array_equal(full, plant.derivative(x, np.array([[10.0, 10.0]])))


def test_bad_parameters_are_refused_by_name():
    with pytest.raises(ParameterError, match="operating_point"):
        QuadrupleTank(operating_point="upside_down")
    with pytest.raises(ParameterError, match="v_max"):
        QuadrupleTank(v_max=0.0)
    with pytest.raises(ParameterError, match="invalid params='K0'"):
        CSTR(params={"K0": 1.0})
    with pytest.raises(ParameterError, match="inputs0"):
        CSTR(inputs0=(1.0,))


def _step_jacobians(plant, x, u):
    """Central differences of the plant's own one-sample map x(t+1) = F(x(t), u(t)) (RK4 over dt)."""
    def step(x_, u_):
        run = plant.start(1)
        run.x = np.asarray(x_, dtype=float).reshape(-1, 1).copy()
        hist = np.zeros((3, 1, plant.nu))
        hist[1, 0] = u_
        run.step(1, None, hist)
        return run.x[:, 0]
    dx = 1e-4 * np.maximum(1.0, np.abs(x))
    du = 1e-4 * np.maximum(1.0, np.abs(u))
    ja = np.column_stack([(step(x + d * e, u) - step(x - d * e, u)) / (2 * d) for d, e in zip(dx, np.eye(len(x)))])
    jb = np.column_stack([(step(x, u + d * e) - step(x, u - d * e)) / (2 * d) for d, e in zip(du, np.eye(len(u)))])
    return ja, jb


def _steady_state(plant, x_guess, u):
    from scipy.optimize import fsolve

    x, info, ok, msg = fsolve(lambda z: plant.derivative(z.reshape(-1, 1), np.reshape(u, (1, -1)))[:, 0], x_guess,
                              xtol=1e-13, full_output=True)
    assert ok == 1, msg
    return x


@pytest.mark.parametrize("point", ["minimum_phase", "non_minimum_phase"])
def test_the_linearized_tank_samples_the_finite_difference_jacobian_at_the_operating_point(point):
    """linearized(dt) is the ZOH of the Jacobian at Table II's levels and voltages: against
    central differences of rhs there (steps of 1e-6 on values of order 1-10: truncation
    ~1e-12, rounding ~1e-10 relative), sampled by python-control; 1e-7 bounds both."""
    tank = QuadrupleTank(operating_point=point)
    ja, jb = _jacobian(tank, np.array(tank.operating_state), np.array(tank.initial_input))
    want = control.sample_system(control.ss(ja, jb, [[0.5, 0, 0, 0], [0, 0.5, 0, 0]], 0), 5.0, method="zoh")
    got = tank.linearized(5.0)
    assert got.dt == 5.0 and tank.linearized().dt == tank.dt
    for name in "ABCD":
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("point", ["minimum_phase", "non_minimum_phase"])
def test_the_linearization_at_a_steady_state_is_the_jacobian_of_the_plants_own_step(point):
    """Where f(x, u) = 0 the sampled linearization is the Jacobian of the nonlinear plant's
    5-second step (Table II's levels are measured ones, 1 % off the model's steady state, so
    the check is at the model's own). The plant steps with 200 RK4 substeps (h = 0.025 s,
    fastest time constant 23 s: error ~(h/T)^4 ~ 1e-12 relative); central differences with
    relative steps of 1e-4 (truncation ~1e-8 relative, rounding ~1e-12): 1e-6 bounds both.
    Structural zeros (an upper tank does not see a lower one) are exact in both."""
    tank = QuadrupleTank(operating_point=point)
    u = np.array(tank.initial_input)
    x = _steady_state(tank, np.array(tank.operating_state), u)
    sys = toolbox.plants.process.linearize(tank, x, u, 5.0)
    ja, jb = _step_jacobians(QuadrupleTank(operating_point=point, dt=5.0, substeps=200), x, u)
    np.testing.assert_allclose(sys.A, ja, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(sys.B, jb, rtol=1e-6, atol=1e-12)


def test_the_linearized_cstr_is_the_jacobian_of_the_reactors_own_step():
    """At the steady state with the preset's set points' inputs (F = 6.97, Q_dot = -2574). The
    reactor's fastest mode is about 1e-3 h (the jacket), so 400 substeps of 1.25e-5 h put
    RK4's error near 1e-12; relative steps of 1e-4 give truncation errors of order 1e-8 of
    each column's scale: 1e-6 of the column's largest entry."""
    plant = CSTR()
    u = np.array([6.97, -2574.0])
    x = _steady_state(plant, np.array([1.24, 0.6, 130.0, 128.7]), u)
    sys = plant.linearized(x, u)
    assert sys.dt == 0.005
    ja, jb = _step_jacobians(CSTR(substeps=400), x, u)
    for got, want in ((sys.A, ja), (sys.B, jb)):
        assert np.max(np.abs(got - want) / np.abs(want).max(axis=0)) < 1e-6  # measured 5e-9
    np.testing.assert_array_equal(sys.C, [[0, 1, 0, 0], [0, 0, 1, 0]])
    with pytest.raises(ParameterError, match="invalid x="):
        plant.linearized(x[:3], u)
    with pytest.raises(ParameterError, match="invalid u="):
        plant.linearized(x, [1.0, np.nan])
    with pytest.raises(ParameterError, match="dt"):
        plant.linearized(x, u, dt=0.0)
