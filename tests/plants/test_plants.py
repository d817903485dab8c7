import math

import casadi
import control
import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ControlSystemPlant, CubicPlant, PaperPlant, StateSpace, TransferFunction


def _hist(columns):
    """Time-major history (rows = time) from a dict {time: value} for a batch of 1."""
    arr = np.zeros((12, 1))
    for k, v in columns.items():
        arr[k] = v
    return arr


def test_paper_plant_first_regime():
    y = _hist({9: -0.4, 10: 0.7})  # y(t-1), y(t) at t = 10
    u = _hist({9: 0.3, 10: 1.1})
    s = 0.5 * (0.7 - 0.4)
    expected = 2.5 * 0.7 * -0.4 / (1 + 0.49 + 0.16) + 0.7 * math.sin(s) * math.cos(s) + 1.2 * 1.1 + 1.4 * 0.3
    assert PaperPlant(switch_time=500).step(10, y, u)[0] == pytest.approx(expected, rel=1e-14)


def test_paper_plant_switches_after_switch_time():
    y = _hist({7: 2.0, 9: 1.0, 10: 3.0})
    u = _hist({8: 5.0, 9: 0.5, 10: 1.0})
    plant = PaperPlant(switch_time=9)
    expected = -0.1 * 3.0 - 0.2 * 1.0 - 0.3 * 2.0 + 1.1 * 1.0 + 1.4 * 0.5 + 0.01 * 5.0
    assert plant.step(10, y, u)[0] == pytest.approx(expected)
    assert PaperPlant(switch_time=10).step(10, y, u)[0] != pytest.approx(expected)


def test_paper_plant_equations_trace_with_casadi():
    y0, y1, u0, u1 = (casadi.SX.sym(n) for n in ("y0", "y1", "u0", "u1"))
    f = casadi.Function("f", [y0, y1, u0, u1], [PaperPlant.regime_one(y0, y1, u0, u1, xp=casadi)])
    assert float(f(0.7, -0.4, 1.1, 0.3)) == pytest.approx(PaperPlant.regime_one(0.7, -0.4, 1.1, 0.3))


def test_cubic_plant():
    y, u = _hist({3: 2.0}), _hist({3: -0.5})
    assert CubicPlant().step(3, y, u)[0] == pytest.approx(2.0 / 5.0 - 0.125)


def test_lti_adapter_matches_the_difference_equation():
    sys = control.tf([0.5], [1, -0.8], dt=True)  # y(t+1) = 0.8 y(t) + 0.5 u(t)
    plant = ControlSystemPlant(sys)
    run = plant.start(2)
    u = np.zeros((12, 2))
    u[1:11] = np.array([[1.0, -2.0]])
    y, expected = np.zeros((12, 2)), np.zeros((12, 2))
    for t in range(1, 11):
        y[t + 1] = run.step(t, y, u)
        expected[t + 1] = 0.8 * expected[t] + 0.5 * u[t]
    np.testing.assert_allclose(y, expected, atol=1e-12)


def test_nonlinear_io_system_adapter():
    sys = control.NonlinearIOSystem(
        lambda t, x, u, params: 0.5 * x + np.sin(u), lambda t, x, u, params: x, inputs=1, outputs=1, states=1, dt=True
    )
    plant = ControlSystemPlant(sys)
    run = plant.start(2)
    u = np.zeros((4, 2))
    u[1] = [0.3, -0.7]
    y = np.zeros((4, 2))
    y[2] = run.step(1, y, u)
    np.testing.assert_allclose(y[2], np.sin([0.3, -0.7]))


def test_adapter_rejects_continuous_systems_without_dt_and_bad_states():
    with pytest.raises(ParameterError, match="dt"):
        ControlSystemPlant(control.tf([1], [1, 1]))
    with pytest.raises(ParameterError, match="x0"):
        ControlSystemPlant(control.tf([1], [1, -0.5], dt=True), x0=[1.0, 2.0])
    with pytest.raises(ParameterError, match="system"):
        ControlSystemPlant("not a system")


# --------------------------------------------------------------------------- the adapter in detail
CS_MESSAGES = [
    (dict(system=3.0), "invalid system='float': expected a python-control system"),
    (dict(system=control.ss(0.5, 1, 1, 0, True), substeps=0), "invalid substeps=0: expected an integer >= 1"),
    (dict(system=control.ss(0.5, 1, 1, 0, True), dt=0), "invalid dt=0: expected > 0"),
    (dict(system=control.ss(-1, 1, 1, 0)),
     "invalid dt=None: expected the sample time of this continuous-time system, > 0 (an LTI system is sampled "
     "with a zero-order hold, a nonlinear one integrated over dt)"),
    (dict(system=control.ss(0.5, 1, 1, 0, 0.1), dt=0.2),
     "invalid dt=0.2: expected the discrete-time system's own sample time 0.1 (or None)"),
    (dict(system=control.ss(0.5, 1, 1, 0, True), dt=2.0),
     "invalid dt=2.0: expected the discrete-time system's own sample time True (or None)"),
    (dict(system=control.ss(0.5, 1, 1, 0, None)),
     "invalid system.dt=None: expected a discrete-time system (dt True or > 0), or a continuous-time one "
     "(dt = 0) with the plant's dt="),
    (dict(system=control.ss(np.eye(2) * 0.5, [[1], [0]], [[1, 0]], 0, True), x0=[1, 2, 3]),
     "invalid x0=(3,): expected a vector of length 2"),
]


@pytest.mark.parametrize("kw, message", CS_MESSAGES)
def test_the_adapter_refuses_with_the_whole_message(kw, message):
    import re

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ControlSystemPlant(**kw)


def test_a_discrete_system_may_repeat_its_own_sample_time():
    """``dt`` of a discrete-time system equal to its own (``True`` counts as 1) is accepted and kept as a float."""
    assert ControlSystemPlant(control.ss(0.5, 1, 1, 0, True), dt=1).sample_time == 1.0
    plant = ControlSystemPlant(control.ss(0.5, 1, 1, 0, 0.1), dt=0.1, substeps=np.int64(3))
    assert plant.sample_time == 0.1 and type(plant.dt) is float and type(plant.substeps) is int
    assert not plant.continuous
    assert ControlSystemPlant(control.ss(0.5, 1, 1, 0, 0.25)).sample_time == 0.25


def test_an_lti_step_by_hand_with_feedthrough_and_an_initial_state():
    """x(t+1) = A x(t) + B u(t), y(t+1) = C x(t+1) + D u(t); before the first step y = C x0."""
    sys = control.ss([[0.5, 0.125], [0.25, 0.375]], [[1.0], [0.5]], [[1.0, 2.0]], [[0.25]], True)
    plant = ControlSystemPlant(sys, x0=[1, -1])
    assert plant.x0.dtype == np.float64
    run = plant.start(2)
    np.testing.assert_array_equal(run.initial_output(0), [-1.0, -1.0])
    u = np.zeros((4, 2))
    u[1] = [1.0, -2.0]
    y = run.step(1, np.zeros((4, 2)), u)
    x1 = np.array([[0.5 - 0.125 + 1.0, 0.25 - 0.375 + 0.5], [0.5 - 0.125 - 2.0, 0.25 - 0.375 - 1.0]])
    np.testing.assert_allclose(run.x, x1, rtol=1e-15)
    np.testing.assert_allclose(y, x1[:, 0] + 2.0 * x1[:, 1] + 0.25 * u[1], rtol=1e-15)


def test_a_nonlinear_system_is_called_with_the_time_in_its_unit():
    """The update at ``t dt`` with u(t), the output at ``(t+1) dt`` with u(t); the initial output
    at ``t dt`` with u = 0."""
    sys = control.NonlinearIOSystem(lambda t, x, u, p: x + t * u, lambda t, x, u, p: x + 10.0 * t + 100.0 * u,
                                    inputs=1, outputs=1, states=1, dt=0.5)
    run = ControlSystemPlant(sys, x0=[2.0]).start(2)
    np.testing.assert_array_equal(run.initial_output(3), [2.0 + 15.0, 2.0 + 15.0])
    u = np.zeros((5, 2))
    u[2] = [1.0, -1.0]
    y = run.step(2, np.zeros((5, 2)), u)
    np.testing.assert_array_equal(run.x[:, 0], [3.0, 1.0])  # x0 + (2 * 0.5) u
    np.testing.assert_array_equal(y, [3.0 + 15.0 + 100.0, 1.0 + 15.0 - 100.0])


def test_a_continuous_nonlinear_system_is_integrated_from_its_time():
    """dx/dt = time: RK4 is exact, x((t+1) dt) = x(t dt) + ((t+1)^2 - t^2) dt^2 / 2."""
    sys = control.NonlinearIOSystem(lambda t, x, u, p: np.array([t + 0.0 * x[0]]), lambda t, x, u, p: x + t,
                                    inputs=1, outputs=1, states=1, dt=0)
    plant = ControlSystemPlant(sys, dt=0.5, substeps=2)
    assert plant.continuous and plant.sample_time == 0.5
    run = plant.start(1)
    np.testing.assert_array_equal(run.initial_output(2), [1.0])  # x0 = 0, at time 2 * 0.5
    y = run.step(2, np.zeros((4, 1)), np.zeros((4, 1)))
    assert run.x[0, 0] == pytest.approx((1.5**2 - 1.0**2) / 2, rel=1e-15)
    assert y[0] == pytest.approx(run.x[0, 0] + 1.5, rel=1e-15)


@pytest.mark.parametrize("make, message", [
    (lambda: StateSpace(A="a", B=[[1.0]], C=[[1.0]]), "invalid A='a': expected a matrix of real numbers"),
    (lambda: StateSpace(A=[[math.nan]], B=[[1.0]], C=[[1.0]]),
     "invalid A=[[nan]]: expected a 2-D matrix of finite real numbers"),
    (lambda: StateSpace(A=np.zeros((1, 1, 1)), B=[[1.0]], C=[[1.0]]),
     "invalid A=array([[[0.]]]): expected a 2-D matrix of finite real numbers"),
    (lambda: StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]], dt=0), "invalid dt=0: expected True (unspecified sample "
                                                                "time) or a sample time > 0"),
    (lambda: StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]], dt=False), "invalid dt=False: expected True (unspecified "
                                                                    "sample time) or a sample time > 0"),
    (lambda: TransferFunction(num=(1.0,), den=(1.0, 0.5), dt="1"), "invalid dt='1': expected True (unspecified "
                                                                  "sample time) or a sample time > 0"),
])
def test_the_data_forms_refuse_with_the_whole_message(make, message):
    import re

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        make()


def test_the_data_forms_hold_floats_and_build_their_systems():
    ss = StateSpace(A=[[0.5]], B=[[1]], C=[[2]], D=3, dt=2)
    assert ss.A.dtype == np.float64 and not ss.A.flags.writeable and ss.D.shape == (1, 1)
    assert ss.dt == 2.0 and type(ss.dt) is float
    assert ss == StateSpace(A=[[0.5]], B=[[1.0]], C=[[2.0]], D=[[3.0]], dt=2.0)
    assert ss != StateSpace(A=[[0.5]], B=[[1.0]], C=[[2.0]], D=[[3.0]], dt=1.0)
    assert ss != StateSpace(A=[[0.25]], B=[[1.0]], C=[[2.0]], D=[[3.0]], dt=2.0)
    built = ss.build()
    assert built.dt == 2.0 and float(built.D[0, 0]) == 3.0
    tf = TransferFunction(num=[1, 2], den=np.array([1, -0.5]), dt=True)
    assert tf.num == (1.0, 2.0) and tf.den == (1.0, -0.5) and tf.dt is True
    assert tf.build().dt is True


def test_system_to_data():
    from toolbox.plants.control_system import system_to_data

    data = system_to_data(control.tf([1.0], [1.0, -0.5], 0.1))
    assert data["kind"] == "StateSpace" and data["dt"] == 0.1 and data["A"] == [[0.5]]
    assert system_to_data(control.ss(0.5, 1, 1, 0, True))["dt"] is True
    nl = control.NonlinearIOSystem(lambda t, x, u, p: x, lambda t, x, u, p: x, inputs=1, outputs=1, states=1,
                                   dt=0.5, params={"k": 1.0})
    got = system_to_data(nl, lambda value, name: name)
    assert got == {"kind": "NonlinearIOSystem", "updfcn": "updfcn", "outfcn": "outfcn", "params": "params",
                   "dt": 0.5, "nstates": 1, "ninputs": 1, "noutputs": 1}
    assert system_to_data(nl)["params"] == repr({"k": 1.0})
    assert system_to_data("not a system") is None


def test_more_of_what_the_adapter_accepts_and_refuses():
    import re

    simo = control.ss(0.5, 1.0, [[1.0], [2.0]], [[0.0], [0.0]], True)
    assert (ControlSystemPlant(simo).ny, ControlSystemPlant(simo).nu) == (2, 1)  # channels are taken as they are
    two = control.ss(np.eye(2) * 0.5, [[1.0], [0.0]], [[1.0, 0.0]], 0.0, True)
    np.testing.assert_array_equal(ControlSystemPlant(two, x0=[[1.0], [2.0]]).x0, [1.0, 2.0])  # a column is a vector
    np.testing.assert_array_equal(ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, True), x0=3.0).x0, [3.0])
    plant = ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, True), dt=1)
    assert plant.dt == 1.0 and type(plant.dt) is float
    with pytest.raises(ParameterError, match="^" + re.escape("invalid num='a': expected a matrix of real numbers")):
        TransferFunction(num="a", den=(1.0, 0.5))
    tf = TransferFunction(num=(1.0,), den=(1.0, 0.5), dt=2)
    assert tf.dt == 2.0 and type(tf.dt) is float


def test_a_continuous_system_sees_the_held_input_in_its_output():
    """y((t+1) dt) = G(x, u(t)): the output of an integrated system reads the input too (0 before the first step)."""
    sys = control.NonlinearIOSystem(lambda t, x, u, p: -x, lambda t, x, u, p: x + 100.0 * u, inputs=1, outputs=1,
                                    states=1, dt=0)
    run = ControlSystemPlant(sys, dt=0.5, x0=[1.0]).start(1)
    np.testing.assert_array_equal(run.initial_output(0), [1.0])
    u = np.zeros((3, 1))
    u[1] = 0.5
    y = run.step(1, np.zeros((3, 1)), u)
    assert y[0] == pytest.approx(run.x[0, 0] + 50.0, rel=1e-15)


def test_system_to_data_records_the_functions_and_a_float_or_absent_sample_time():
    from toolbox.plants.control_system import system_to_data

    nl = control.NonlinearIOSystem(lambda t, x, u, p: x, lambda t, x, u, p: x, inputs=1, outputs=1, states=1, dt=2)
    data = system_to_data(nl)
    assert data["updfcn"] == repr(nl.updfcn) and data["outfcn"] == repr(nl.outfcn)
    assert data["dt"] == 2.0 and type(data["dt"]) is float
    assert type(system_to_data(control.ss(0.5, 1, 1, 0, 2))["dt"]) is float
    assert system_to_data(control.ss(0.5, 1, 1, 0, None))["dt"] is None
