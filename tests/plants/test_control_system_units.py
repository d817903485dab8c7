"""Direct unit tests of the python-control plant adapter: its refusals in full, the data form's
shape checks, and the first outputs of systems of several channels."""

from __future__ import annotations

import re

import control
import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ControlSystemPlant, StateSpace


def _nonlinear_ct():
    return control.NonlinearIOSystem(lambda t, x, u, p: -x + u, lambda t, x, u, p: x, states=1, inputs=1, outputs=1)


@pytest.mark.parametrize("make, message", [
    (lambda: ControlSystemPlant(_nonlinear_ct()),
     "invalid dt=None: expected the sample time of this continuous-time nonlinear system, > 0: "
     "ControlSystemPlant(system, dt=...) integrates it over each sample with the input held (RK4, substeps=), one "
     "realization at a time; the same ODE as a toolbox.plants.ODEPlant(rhs, output, x0, dt) integrates the whole "
     "batch at once"),
    (lambda: ControlSystemPlant(control.ss(-1.0, 1.0, 1.0, 0.0)),
     "invalid dt=None: expected the sample time of this continuous-time system, > 0 (an LTI system is sampled with "
     "a zero-order hold, a nonlinear one integrated over dt)"),
    (lambda: ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, None)),
     "invalid system.dt=None: expected a discrete-time system (dt True or > 0), or a continuous-time one (dt = 0) "
     "with the plant's dt="),
    (lambda: ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, 2.0), dt=1.0),
     "invalid dt=1.0: expected the discrete-time system's own sample time 2.0 (or None)"),
    (lambda: ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, True), dt=2.0),
     "invalid dt=2.0: expected the discrete-time system's own sample time True (or None)"),
    (lambda: ControlSystemPlant(control.ss(0.5 * np.eye(2), np.ones((2, 1)), np.ones((1, 2)), 0.0, 1), x0=[1.0]),
     "invalid x0=(1,): expected a vector of length 2"),
    (lambda: ControlSystemPlant("x"), "invalid system='str': expected a python-control system"),
    (lambda: StateSpace(A=np.ones((2, 3)), B=np.ones((2, 1)), C=np.ones((1, 2))),
     "invalid A=(2, 3): expected a square matrix, n × n"),
    (lambda: StateSpace(A=np.eye(2), B=np.ones((3, 1)), C=np.ones((1, 2))),
     "invalid B=(3, 1): expected one row per state: shape (2, nu)"),
    (lambda: StateSpace(A=np.eye(2), B=np.ones((2, 1)), C=np.ones((1, 3))),
     "invalid C=(1, 3): expected one column per state: shape (ny, 2)"),
    (lambda: StateSpace(A=np.eye(2), B=np.ones((2, 2)), C=np.ones((2, 2)), D=[[1.0, 2.0]]),
     "invalid D=[[1.0, 2.0]]: expected outputs × inputs, shape (2, 2), or 0 (no feed-through)"),
    (lambda: StateSpace(A=np.eye(2), B=np.ones((2, 2)), C=np.ones((1, 2)), D=1.0),
     "invalid D=[[1.0]]: expected outputs × inputs, shape (1, 2), or 0 (no feed-through)"),
], ids=["nonlinear-ct", "lti-ct", "dt-none", "dt-other", "dt-true-other", "x0", "not-a-system", "A", "B", "C", "D",
        "D-scalar"])
def test_refusals_in_full(make, message):
    """Each refusal of the plant and of the state-space data form, whole: a continuous-time
    system without ``dt`` (the nonlinear one pointed to ODEPlant), an unspecified timebase,
    a ``dt`` other than the discrete system's own (``True`` counts as 1), a state of the
    wrong length, matrices of the wrong shapes, a nonzero scalar ``D`` of a MIMO system."""
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        make()


def test_a_discrete_system_with_its_own_dt_repeated_is_taken():
    """``dt`` equal to the system's (``True`` is 1) is accepted and is the sample time."""
    assert ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, True), dt=1.0).sample_time == 1.0
    assert ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, 0.5), dt=0.5).sample_time == 0.5


def test_a_scalar_zero_feedthrough_becomes_the_zero_matrix_of_the_channels():
    """``D = 0`` of a 1-output, 2-input system is the 1 × 2 zero matrix; of a SISO one, 1 × 1."""
    mimo = StateSpace(A=np.eye(2), B=np.ones((2, 2)), C=np.ones((1, 2)), D=0.0)
    assert mimo.D.shape == (1, 2) and not mimo.D.any()
    assert StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]]).D.shape == (1, 1)


def test_the_channels_and_first_outputs_of_a_two_input_system_by_hand():
    """A 1-output, 2-input LTI system from ``x0``: ``ny`` and ``nu`` are ints, the initial
    output is ``C x0`` (``u = 0``, shape ``(B, 1)``), and a step is ``x+ = A x + B u``,
    ``y = C x+ + D u`` per realization."""
    A, B = np.array([[0.5, 0.1], [0.0, 0.3]]), np.array([[1.0, 0.0], [0.2, 1.0]])
    C, D = np.array([[1.0, 0.5]]), np.array([[0.0, 0.2]])
    plant = ControlSystemPlant(control.ss(A, B, C, D, 1), x0=[1.0, 2.0])
    assert (plant.ny, plant.nu) == (1, 2) and type(plant.ny) is int and type(plant.nu) is int
    run = plant.start(3)
    y0 = run.initial_output(0)
    assert y0.shape == (3, 1)
    np.testing.assert_allclose(y0[:, 0], (C @ [1.0, 2.0])[0], rtol=1e-15)
    u = np.zeros((2, 3, 2))
    u[0] = [[1.0, 0.0], [0.0, 1.0], [0.5, -0.5]]
    y1 = run.step(0, None, u)
    x1 = (A @ np.array([1.0, 2.0])[:, None] + B @ u[0].T).T  # (B, n)
    np.testing.assert_allclose(run.x, x1, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(y1, x1 @ C.T + u[0] @ D.T, rtol=1e-15, atol=1e-15)
    assert y1.shape == (3, 1)


def test_the_first_outputs_of_a_nonlinear_system_of_two_outputs():
    """A discrete nonlinear system of two outputs: ``initial_output`` is ``G(t dt, x0, 0)``
    per realization, shape ``(B, 2)``, at the time the loop asks for; a continuous one
    (integrated) the same."""
    seen = []

    def out(t, x, u, p):
        seen.append(t)
        return [x[0] + u[0], 2.0 * x[0]]

    disc = control.NonlinearIOSystem(lambda t, x, u, p: 0.5 * x + u[0], out, states=1, inputs=1, outputs=2, dt=0.5)
    run = ControlSystemPlant(disc, x0=[3.0]).start(2)
    np.testing.assert_array_equal(run.initial_output(4), [[3.0, 6.0], [3.0, 6.0]])
    assert seen == [2.0, 2.0]
    cont = control.NonlinearIOSystem(lambda t, x, u, p: -x + u[0], out, states=1, inputs=1, outputs=2)
    seen.clear()
    run = ControlSystemPlant(cont, x0=[3.0], dt=0.25).start(2)
    np.testing.assert_array_equal(run.initial_output(4), [[3.0, 6.0], [3.0, 6.0]])
    assert seen == [1.0, 1.0]


def test_a_system_without_inputs_is_refused_with_its_counts():
    """A system of no inputs is refused with its counts in the message (value and text whole)."""
    sys = control.nlsys(lambda t, x, u, p: 0.5 * x, lambda t, x, u, p: x, states=1, inputs=0, outputs=1, dt=True)
    with pytest.raises(ParameterError) as err:
        ControlSystemPlant(sys)
    assert str(err.value) == ("invalid system='0 inputs, 1 outputs': expected a system with at least one input "
                              "and one output")


def test_a_zero_feed_through_takes_the_shape_of_two_outputs_and_one_input():
    """``D`` left out of a 2-output, 1-input system is the ``(2, 1)`` zero matrix."""
    ss = StateSpace([[0.5]], [[1.0]], [[1.0], [2.0]])
    np.testing.assert_array_equal(ss.D, np.zeros((2, 1)))


def test_a_system_function_result_becomes_a_flat_float_vector():
    """``_vector`` turns what a system's function returns into a flat float vector: a
    column of integers becomes ``[1.0, 2.0]`` of dtype float64, shape ``(2,)``, and a
    scalar a vector of length 1 (python-control 0.10 flattens its own results, so the
    reshape guards other versions and systems that override ``output``)."""
    from toolbox.plants.control_system import _vector

    v = _vector(np.array([[1], [2]]))
    assert v.dtype == np.float64 and v.shape == (2,)
    np.testing.assert_array_equal(v, [1.0, 2.0])
    s = _vector(3)
    assert s.dtype == np.float64 and s.shape == (1,) and s[0] == 3.0


@pytest.mark.parametrize("dt", [1, None], ids=["discrete", "continuous"])
def test_integer_outputs_of_a_nonlinear_system_are_read_as_floats(dt):
    """A nonlinear system whose output function returns Python integers: the run's initial
    output is float64 (the plant's outputs are real numbers whatever the user's function
    returns), with the values ``[3.0, 6.0]`` per realization, for a discrete system and a
    continuous (integrated) one."""
    def out(t, x, u, p):
        return [3, 6]

    sys = control.NonlinearIOSystem(lambda t, x, u, p: -x, out, states=1, inputs=1, outputs=2, dt=dt or 0)
    y0 = ControlSystemPlant(sys, x0=[1.0], dt=None if dt else 0.5).start(2).initial_output(0)
    assert y0.dtype == np.float64
    np.testing.assert_array_equal(y0, [[3.0, 6.0], [3.0, 6.0]])
