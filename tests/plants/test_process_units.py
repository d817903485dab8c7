"""``toolbox.plants.process.linearize`` checked directly on small ODE plants whose Jacobians and
zero-order holds are known in closed form: one state and one input (the scalar input and
scalar output forms), two inputs and two outputs, the default and an explicit sample time,
and every message whole.

A scalar ZOH is ``a_d = e^{a T}``, ``b_d = (e^{a T} - 1) b / a``: python-control's matrix
exponential gives it to a few roundings (rtol 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ODEPlant
from toolbox.plants.process import linearize


def _scalar_rhs(x, u, p, xp):  # dx/dt = -a x^2 + b u x: at (x, u) the Jacobians are -2 a x + b u and b x
    return [-p["a"] * x[0] ** 2 + p["b"] * u * x[0]]


def _scalar_out(x, p, xp):  # y = c x^3: C = 3 c x^2
    return p["c"] * x[0] ** 3


def _scalar_plant(dt=0.5):
    return ODEPlant(rhs=_scalar_rhs, output=_scalar_out, x0=(1.0,), dt=dt, params=dict(a=2.0, b=3.0, c=0.5))


def test_one_state_one_input_is_the_zoh_of_the_exact_derivatives():
    """At x = 1.5, u = 0.4: a = -2·2·1.5 + 3·0.4 = -4.8, b = 3·1.5 = 4.5, c = 3·0.5·1.5² = 3.375;
    sampled at the plant's dt (0.5) and at an explicit one (0.2)."""
    a, b, c = -4.8, 4.5, 3.375
    for dt, sys in ((0.5, linearize(_scalar_plant(), [1.5], [0.4])),
                    (0.2, linearize(_scalar_plant(), np.array([[1.5]]), 0.4, dt=0.2))):
        assert sys.dt == dt and sys.nstates == 1 and sys.ninputs == 1 and sys.noutputs == 1
        np.testing.assert_allclose(sys.A, [[math.exp(a * dt)]], rtol=1e-12)
        np.testing.assert_allclose(sys.B, [[(math.exp(a * dt) - 1.0) * b / a]], rtol=1e-12)
        np.testing.assert_allclose(sys.C, [[c]], rtol=1e-15)
        np.testing.assert_array_equal(sys.D, [[0.0]])


def _two_rhs(x, u, p, xp):  # two tanks, two pumps: dx1 = -x1 + 2 u1 + u2 x2, dx2 = x1 u1 - 3 x2
    return [-x[0] + 2.0 * u[0] + u[1] * x[1], x[0] * u[0] - 3.0 * x[1]]


def _two_out(x, p, xp):
    return [x[0] + x[1], 4.0 * x[1]]


def test_two_inputs_two_outputs_have_their_jacobians_in_the_right_places():
    """At x = (1, 2), u = (0.5, -1): A = [[-1, -1], [0.5, -3]], B = [[2, 2], [1, 0]], C = [[1, 1], [0, 4]];
    the ZOH checked as the continuous system's matrix exponential (scipy's expm of the block matrix)."""
    from scipy.linalg import expm

    plant = ODEPlant(rhs=_two_rhs, output=_two_out, x0=(1.0, 2.0), dt=0.1, ny=2, nu=2)
    sys = linearize(plant, (1.0, 2.0), (0.5, -1.0))
    A, B = np.array([[-1.0, -1.0], [0.5, -3.0]]), np.array([[2.0, 2.0], [1.0, 0.0]])
    M = expm(np.block([[A, B], [np.zeros((2, 4))]]) * 0.1)
    np.testing.assert_allclose(sys.A, M[:2, :2], rtol=1e-12)
    np.testing.assert_allclose(sys.B, M[:2, 2:], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(sys.C, [[1.0, 1.0], [0.0, 4.0]])
    np.testing.assert_array_equal(sys.D, np.zeros((2, 2)))
    assert sys.dt == 0.1


@pytest.mark.parametrize("x, u, message", [
    ([1.0, 2.0], [0.4], "invalid x=[1.0, 2.0]: expected 1 finite numbers (the plant's states)"),
    ([math.inf], [0.4], "invalid x=[inf]: expected 1 finite numbers (the plant's states)"),
    ([1.0], [0.4, 0.1], "invalid u=[0.4, 0.1]: expected 1 finite numbers (the plant's inputs)"),
    ([1.0], [math.nan], "invalid u=[nan]: expected 1 finite numbers (the plant's inputs)"),
    ([None], [0.4], "invalid x=[None]: expected 1 finite numbers (the plant's states)"),
    ([1.0], [None], "invalid u=[None]: expected 1 finite numbers (the plant's inputs)"),
])
def test_a_point_of_another_size_or_not_finite_is_named_whole(x, u, message):
    """The point is read as floats first: a missing value (None) is NaN, refused by the same check."""
    with pytest.raises(ParameterError) as info:
        linearize(_scalar_plant(), x, u)
    assert str(info.value) == message


@pytest.mark.parametrize("dt", [0.0, -1.0])
def test_a_sample_time_that_is_not_positive_is_named_whole(dt):
    with pytest.raises(ParameterError) as info:
        linearize(_scalar_plant(), [1.0], [0.0], dt=dt)
    assert str(info.value) == f"invalid dt={dt}: expected > 0"


def test_two_states_one_input_one_output_has_a_one_by_one_feedthrough():
    """nx = 2, nu = ny = 1: B is 2 x 1, C 1 x 2, D the 1 x 1 zero (its shape is ny x nu, not nx x nu)."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [-x[0] + u, x[0] - 2.0 * x[1]], output=lambda x, p, xp: 3.0 * x[1],
                     x0=(0.0, 0.0), dt=0.1)
    sys = linearize(plant, (0.0, 0.0), (0.0,))
    assert (sys.nstates, sys.ninputs, sys.noutputs) == (2, 1, 1)
    np.testing.assert_array_equal(sys.C, [[0.0, 3.0]])
    np.testing.assert_array_equal(sys.D, [[0.0]])
    assert sys.A[0, 0] == pytest.approx(math.exp(-0.1), rel=1e-12) and sys.A[0, 1] == 0.0


def test_an_output_written_with_the_math_namespace_is_traced_with_casadi():
    """The output is called with CasADi as its namespace, as the rhs is: y = exp(x) (xp.exp) at
    x = 0.5 gives C = e^0.5; dx/dt = xp.sin(x) + u gives A = cos(0.5) before the hold."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [xp.sin(x[0]) + u], output=lambda x, p, xp: xp.exp(x[0]), x0=(0.5,),
                     dt=0.1)
    sys = linearize(plant, [0.5], [0.0])
    np.testing.assert_allclose(sys.C, [[math.exp(0.5)]], rtol=1e-15)
    np.testing.assert_allclose(sys.A, [[math.exp(math.cos(0.5) * 0.1)]], rtol=1e-12)
