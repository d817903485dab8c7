"""NMPC on a user's own model: python-control LTI systems, input delay, state-space models with an EKF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import NMPC, Controller, Law, LawRun, controller_from_mapping
from toolbox.controllers.nmpc.law import FunctionModel, LTIModel, StateSpaceModel
from toolbox.controllers.nmpc.models import difference_equation
from toolbox.controllers.nmpc.statespace import KalmanRun, trace_state_space
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.plants import ControlSystemPlant
from toolbox.plants.control_system import StateSpace, TransferFunction
from toolbox.plants.references import ArrayReference
from toolbox.serialization import from_dict, to_dict

control = pytest.importorskip("control")

#: A stable 3-state system with a direct feed-through (b_0 = CB + D != 0).
A3 = [[0.5, 0.2, 0.0], [-0.1, 0.7, 0.1], [0.0, 0.3, 0.4]]
B3, C3, D3 = [[1.0], [0.5], [-0.2]], [[1.0, -0.3, 0.5]], [[0.2]]


def _plant_outputs(system, x0, u):
    """y(t+1) of ControlSystemPlant for the inputs u(t), t = 1 ... len(u) - 2 (one realization)."""
    plant = ControlSystemPlant(system, x0=x0)
    T = len(u) - 2
    y, uu = np.zeros((T + 2, 1)), np.asarray(u, dtype=float).reshape(-1, 1)
    run = plant.start(1)
    for t in range(1, T + 1):
        y[t + 1] = run.step(t, y, uu)
    return y[:, 0]


@pytest.mark.parametrize("D", [D3, [[0.0]]], ids=["feedthrough", "strictly-proper"])
def test_difference_equation_reproduces_the_plant_exactly(D):
    sys = control.ss(A3, B3, C3, D, True)
    u = np.random.default_rng(0).normal(size=62)
    y = _plant_outputs(sys, [1.0, -2.0, 0.5], u)
    a, b, d = difference_equation(sys)
    n = len(a)
    assert d == 0 and b[0] == pytest.approx(np.dot(np.array(C3)[0], np.array(B3)[:, 0]) + D[0][0])
    for t in range(n + 1, 61):
        pred = -a @ y[t - np.arange(n)] + b @ u[t - d - np.arange(b.size)]
        assert pred == pytest.approx(y[t + 1], abs=1e-12)


def test_state_space_and_transfer_function_give_the_same_equation():
    ss = control.ss(A3, B3, C3, D3, True)
    tf = control.tf(ss)
    for other in (tf, StateSpace(A3, B3, C3, D3), TransferFunction(tf.num[0][0], tf.den[0][0])):
        a, b, d = difference_equation(other)
        a0, b0, d0 = difference_equation(ss)
        np.testing.assert_allclose(a, a0, atol=1e-12)
        np.testing.assert_allclose(b, b0, atol=1e-12)
        assert d == d0


def test_relative_degree_two_is_a_delay_of_one():
    # C B + D = 0: u(t) first reaches y(t+2).
    A, B, C = [[0.6, 1.0], [0.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.0]]
    a, b, d = difference_equation(control.ss(A, B, C, 0.0, True))
    assert d == 1 and b[0] != 0
    model = LTIModel(control.ss(A, B, C, 0.0, True))
    assert model.delay == 1 and NMPC(model=model, N=6).law.horizon == 7


def _ideal(plant, reference, steps):
    sc = toolbox.scenarios.ideal(toolbox.scenarios.paper())
    return dataclasses.replace(sc, plant=plant, reference=reference, disturbance=toolbox.plants.NoDisturbance(),
                               steps=steps)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Spy(Law):
    """Wraps an NMPC law; its run records the first weighted predicted output, y(t+d+1)."""

    inner: Law
    runs: list = dataclasses.field(default_factory=list, compare=False)

    @property
    def horizon(self):
        return self.inner.horizon

    def start(self, batch, steps):
        run = _SpyRun(self.inner.start(batch, steps), self.inner.N)
        self.runs.append(run)
        return run


class _SpyRun(LawRun):
    def __init__(self, inner, N):
        self.inner, self.N, self.predicted = inner, N, {}

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        out = self.inner.step(t, y_hat, dy_hat, u, y_star)
        self.predicted[t] = self.inner.plans[0, self.N]  # Z[0]: y(t + d + 1) as planned
        return out

    def signals(self):
        return self.inner.signals()


def _first_move(res):
    moved = np.flatnonzero(np.abs(res.u[0]) > 1e-9)
    return int(moved[0]) if moved.size else None


@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_exact_lti_model_predicts_the_plant_and_reads_the_right_reference(delay, solver):
    """With the exact model on an ideal network: (a) the first predicted output the cost weighs,
    y(t+d+1), equals the plant's; (b) the controller first moves when the jump at t = 40 enters
    its window y*(t+d+1 ... t+d+N), i.e. at t = 40 - d - N; (c) it tracks the new level."""
    N, jump, steps = 5, 40, 90
    base = control.ss([[0.7, 0.2], [0.0, 0.5]], [[1.0], [0.4]], [[1.0, 0.5]], [[0.0]], True)
    system = base * control.tf([1], [1] + [0] * delay, True) if delay else base  # z^-d: a pure delay
    a, b, d = difference_equation(system)
    assert d == delay
    values = np.where(np.arange(steps + N + delay + 3) < jump, 0.0, 1.0)
    sc = _ideal(ControlSystemPlant(system), ArrayReference(values), steps)
    spy = _Spy(inner=NMPC(model=LTIModel(system), N=N, w=0.01, solver=solver).law)
    res = toolbox.simulate(sc, Controller(law=spy), seeds=[0])
    predicted = spy.runs[0].predicted
    y = res.y[0]
    for t in range(10, steps - delay - 1):
        assert predicted[t] == pytest.approx(y[t + delay + 1], abs=1e-6)
    assert _first_move(res) == jump - delay - N
    assert abs(y[-1] - 1.0) < 1e-3
    assert np.all(res.signals["solver_status"][0, 5:] == SolverStatus.OPTIMAL)


def test_a_hand_written_delayed_model_is_the_lti_model():
    system = control.ss([[0.6, 1.0], [0.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.0]], 0.0, True)
    a, b, d = difference_equation(system)
    by_hand = FunctionModel(lambda y, u, xp: -a[0] * y[0] - a[1] * y[1] + b[0] * u[0] + b[1] * u[1] if b.size > 1
                            else -a[0] * y[0] - a[1] * y[1] + b[0] * u[0], output_lags=2, input_lags=b.size, delay=d)
    sc = _ideal(ControlSystemPlant(system), toolbox.plants.SquareWave(1.0, 20.0), 60)
    x = toolbox.simulate(sc, NMPC(model=LTIModel(system), N=6, w=0.1, solver="sqp"), seeds=[0])
    h = toolbox.simulate(sc, NMPC(model=by_hand, N=6, w=0.1, solver="sqp"), seeds=[0])
    np.testing.assert_allclose(h.u, x.u, atol=1e-9)


def test_an_undeclared_delay_is_rejected():
    with pytest.raises(ParameterError, match="delay") as info:
        NMPC(model=FunctionModel(lambda y, u, xp: 0.5 * y[0] + 0.0 * u[0] + u[1], output_lags=1, input_lags=2))
    assert info.value.name == "model"


def test_lti_model_in_a_study_file_round_trips():
    table = {"kind": "NMPC", "N": 6, "solver": "sqp",
             "model": {"kind": "LTIModel", "system": {"kind": "TransferFunction", "num": [0.5, 0.2],
                                                       "den": [1.0, -0.9, 0.2], "dt": 1}}}
    ctrl = controller_from_mapping(table)
    assert isinstance(ctrl.model, LTIModel) and ctrl.model.delay == 0
    assert to_dict(ctrl.model)["system"]["kind"] == "StateSpace"  # recorded by its matrices
    assert from_dict(to_dict(ctrl)) == ctrl


# -- state-space models and the EKF ---------------------------------------------------------------
def _transition(x, u, xp):
    """A damped pendulum-like plant: relative degree 2 (u moves x2, y = x1)."""
    return [x[0] + 0.2 * x[1], x[1] - 0.2 * xp.sin(x[0]) - 0.1 * x[1] + 0.2 * u]


def _output(x, xp):
    return x[0]


def _numpy_plant(x0, u):
    xs, x = [], np.array(x0, dtype=float)
    for ut in u:
        xs.append(x.copy())
        x = np.array(_transition(x, ut, np), dtype=float)
    return np.array(xs)


def test_the_ekf_recovers_the_state_from_outputs_alone():
    model = StateSpaceModel(transition=_transition, output=_output, nx=2, x0=[0.0, 0.0],
                            process_noise=1e-6, measurement_noise=1e-4, initial_covariance=1.0)
    truth = _numpy_plant([0.8, -0.5], np.sin(0.3 * np.arange(60)))  # the filter starts from 0, 0
    u = np.sin(0.3 * np.arange(60))
    ekf = KalmanRun(model, *trace_state_space(model), batch=2)
    errors = []
    for t in range(60):
        y = np.array([truth[t, 0], truth[t, 0]])
        x_hat = ekf.correct(np.full(2, u[t - 1] if t else 0.0), y)
        errors.append(np.abs(x_hat[0] - truth[t]).max())
        np.testing.assert_array_equal(x_hat[0], x_hat[1])  # the same data, the same filter
    assert errors[0] > 0.3 and max(errors[40:]) < 1e-3


def _pendulum_plant():
    sys = control.nlsys(lambda t, x, u, params: np.array(_transition(x, u[0], np)),
                        lambda t, x, u, params: np.array([_output(x, np)]), states=2, inputs=1, outputs=1, dt=True)
    return ControlSystemPlant(sys)


def test_nmpc_on_a_state_space_model_tracks_a_nonlinear_plant():
    """The exact model from the plant's true initial state: the filter's innovations stay 0 and
    the output settles on each level (measured 2.6e-6 before the controller sees the next jump,
    which it anticipates N = 10 steps ahead)."""
    model = StateSpaceModel(transition=_transition, output=_output, nx=2, measurement_noise=1e-4)
    sc = _ideal(_pendulum_plant(), toolbox.plants.SquareWave(0.5, 60.0), 150)  # y* flips at t = 31, 91, 151
    res = toolbox.simulate(sc, NMPC(model=model, N=10, w=0.05, u_min=-3, u_max=3, solver="sqp"), seeds=[0])
    e = np.abs(res.error[0])
    assert np.all(res.signals["solver_status"][0, 5:] == SolverStatus.OPTIMAL)
    assert max(e[70:79].max(), e[130:139].max()) < 1e-4
    assert e[85:90].max() > 0.05  # anticipation: it leaves the level before the jump
    assert np.nanmax(np.abs(res.signals["ekf_innovation"][0, 5:])) < 1e-9


def test_state_space_model_validation_and_study_files():
    toolbox.register(_transition, name="_test_pendulum_f")
    toolbox.register(_output, name="_test_pendulum_g")
    try:
        table = {"kind": "NMPC", "solver": "sqp", "N": 5,
                 "model": {"kind": "StateSpaceModel", "transition": "_test_pendulum_f", "output": "_test_pendulum_g",
                           "nx": 2, "x0": [0.1, 0.0], "process_noise": [[1e-4, 0.0], [0.0, 1e-3]]}}
        ctrl = controller_from_mapping(table)
        assert ctrl.model.transition is _transition and ctrl.model.x0 == (0.1, 0.0)
        assert to_dict(ctrl.model)["transition"] == "_test_pendulum_f"
        with pytest.raises(ConfigurationError, match="no_such_function"):
            controller_from_mapping(table | {"model": table["model"] | {"output": "no_such_function"}})
    finally:
        toolbox.registry.unregister("function", "_test_pendulum_f")
        toolbox.registry.unregister("function", "_test_pendulum_g")
    for kwargs, name in [(dict(nx=0), "model.nx"), (dict(x0=[1.0]), "model.x0"),
                         (dict(measurement_noise=0.0), "model.measurement_noise"),
                         (dict(process_noise=[[1.0, 2.0], [2.0, 1.0]]), "model.process_noise"),
                         (dict(initial_covariance=-1.0), "model.initial_covariance"), (dict(delay=-1), "model.delay"),
                         (dict(output=3.0), "model.output")]:
        with pytest.raises(ParameterError) as info:
            StateSpaceModel(**(dict(transition=_transition, output=_output, nx=2) | kwargs))
        assert info.value.name == name
    for bad, name in [(lambda x, u, xp: [x[0]], "model.transition"), (lambda x, u, xp: [x[0], x[1]], "model")]:
        with pytest.raises(ParameterError) as info:
            NMPC(model=StateSpaceModel(transition=bad, output=_output, nx=2))
        assert info.value.name == name


def _ode_pendulum(x, u, p, xp):
    return [x[1], -p["w2"] * xp.sin(x[0]) - p["c"] * x[1] + u]


def _ode_angle(x, p, xp):
    return x[0]


def _ode_plant():
    return toolbox.plants.ODEPlant(rhs=_ode_pendulum, output=_ode_angle, x0=[0.0, 0.0], dt=0.2,
                                   params={"w2": 4.0, "c": 0.3}, substeps=4)


def test_the_model_of_an_ode_plant_steps_as_the_plant_does():
    """One ODE, two uses: the traced RK4 map equals the plant's numpy one to round-off."""
    plant = _ode_plant()
    f, g = trace_state_space(StateSpaceModel.from_ode(plant))
    run = plant.start(1)
    u = np.zeros((42, 1))
    u[1:41, 0] = np.sin(0.7 * np.arange(40))
    for t in range(1, 41):
        x_before = run.x[:, 0].copy()
        y_next = run.step(t, None, u)
        np.testing.assert_allclose(np.asarray(f(x_before, u[t, 0])).ravel(), run.x[:, 0], rtol=1e-13, atol=1e-15)
        assert float(g(run.x[:, 0])) == pytest.approx(y_next[0], abs=1e-15)


def test_nmpc_with_the_exact_ode_model_tracks_the_continuous_plant():
    """The exact model: the filter's innovations stay 0, and the output settles on each level
    (measured 2.5e-5 in the steps before the next jump, which NMPC anticipates N = 10 steps ahead)."""
    plant = _ode_plant()
    model = StateSpaceModel.from_ode(plant, measurement_noise=1e-4)
    sc = _ideal(plant, toolbox.plants.SquareWave(0.5, 60.0), 150)
    res = toolbox.simulate(sc, NMPC(model=model, N=10, w=0.05, u_min=-3, u_max=3, solver="sqp"), seeds=[0])
    e = np.abs(res.error[0])
    assert np.all(res.signals["solver_status"][0, 5:] == SolverStatus.OPTIMAL)
    assert max(e[70:79].max(), e[130:139].max()) < 1e-4
    assert np.nanmax(np.abs(res.signals["ekf_innovation"][0, 5:])) < 1e-9
    np.testing.assert_array_equal(res.t, 0.2 * np.arange(151))


def test_a_model_from_an_ode_carries_a_fingerprint_only_when_its_functions_declare_one():
    plant = _ode_plant()
    assert not hasattr(StateSpaceModel.from_ode(plant).transition, "__fingerprint__")
    _ode_pendulum.__fingerprint__, _ode_angle.__fingerprint__ = "pendulum-1", "angle-1"
    try:
        model = StateSpaceModel.from_ode(plant)
        assert "pendulum-1" in model.transition.__fingerprint__ and "dt=0.2" in model.output.__fingerprint__
    finally:
        del _ode_pendulum.__fingerprint__, _ode_angle.__fingerprint__
    with pytest.raises(ParameterError, match="ODEPlant"):
        StateSpaceModel.from_ode(_pendulum_plant())
