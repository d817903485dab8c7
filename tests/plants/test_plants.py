import math

import casadi
import control
import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ControlSystemPlant, CubicPlant, PaperPlant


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
