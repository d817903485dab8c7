"""Direct unit tests of the ODE plant's set-up checks and of one sample of its run: the
stability test at its margin, the points and inputs of the Jacobian estimate, which modes
are checked and up to how many states, where a failing model is said to fail, the test of
one derivative per realization at its tolerance, the stored field types, and a sample's
inputs, checks and conversions."""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ODEPlant
from toolbox.plants.ode import _rk4_factor, _rk4_stable

HANDED_ONE = "(x a list of 1 state, u the array of every realization's input, p the params, xp numpy)"


def _level(x, p, xp):
    return x[0]


def _lin(x, u, p, xp):
    return [-x[0] + u]


def _refused(message, **kw):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ODEPlant(**(dict(rhs=_lin, output=_level, x0=[1.0], dt=1.0) | kw))


# ------------------------------------------------------------------------------- stability test
def test_a_mode_whose_factor_is_exactly_the_margin_is_stable():
    """On the negative real axis, ``z = -2.7852935640685508`` is the double at which the
    factor's Horner form gives ``|R(z)| = 1 + 1e-9`` exactly (found by bisection and a walk
    over neighbouring doubles): the test is ``<=``, so that mode counts as stable, and the
    next double further out, whose factor is above the margin, does not."""
    z = -2.7852935640685508
    assert abs(_rk4_factor(np.array(z))) == 1.0 + 1e-9
    assert _rk4_stable(np.array([z]), 1.0) is True
    beyond = np.nextafter(z, -np.inf)
    assert abs(_rk4_factor(np.array(beyond))) > 1.0 + 1e-9
    assert _rk4_stable(np.array([beyond]), 1.0) is False


def _stiff_states(x, u, p, xp):
    return [-1e4 * v + 0.0 * u for v in x]


STIFF = ("invalid substeps=10: expected >= 3591 at dt = 1: the ODE linearized at x0 has a decaying mode "
         "λ = -1e+04 that RK4 on h = dt / substeps amplifies (stable for h |λ| up to about 2.78; a stiff plant "
         "needs many substeps)")


def test_plants_of_up_to_100_states_are_checked_and_larger_ones_are_not():
    """The Jacobian is estimated for at most 100 states: 100 decoupled states with the mode
    ``-1e4`` (``h |λ| = 1000`` at 10 substeps of ``dt = 1``) are refused with the count the
    mode needs (``1e4 / n <= 2.785`` from ``n = 3591``), 101 such states are not checked."""
    _refused(STIFF, rhs=_stiff_states, x0=[1.0] * 100)
    big = ODEPlant(rhs=_stiff_states, output=_level, x0=[1.0] * 101, dt=1.0)
    assert big.nx == 101 and big.substeps == 10


@dataclasses.dataclass(frozen=True, eq=False)
class _Held(ODEPlant):
    """A plant held at a steady input before the first step (two inputs)."""

    @property
    def initial_input(self):
        return (1, -2)  # integers: handed to the model as floats


def test_the_jacobian_is_taken_at_x0_and_one_forward_step_per_state_with_the_initial_inputs():
    """The check evaluates the model once on ``nx + 1`` columns: ``x0``, then ``x0`` with
    state ``i`` moved by ``1e-6 max(|x0_i|, 1)`` (so ``1e-6`` for ``|x0_i| <= 1``, a relative
    ``1e-6`` above), every column with the plant's initial inputs as floats, one array per
    input with ``nu = 2``."""
    calls = []

    def rhs(x, u, p, xp):
        if len(x[0]) == 3:  # the check's columns (the other set-up calls have 1 or 2)
            calls.append(([np.array(c) for c in x], [np.array(c) for c in u]))
        return [-x[0] + u[0], -x[1] + u[1]]

    _Held(rhs=rhs, output=_level, x0=[0.5, -3.0], dt=1.0, nu=2)
    assert len(calls) == 1
    x, u = calls[0]
    assert len(x) == 2
    np.testing.assert_array_equal(x[0], [0.5, 0.5 + 1e-6, 0.5])
    np.testing.assert_array_equal(x[1], [-3.0, -3.0, -3.0 + 3e-6])
    assert len(u) == 2 and all(c.dtype == np.float64 for c in u)
    np.testing.assert_array_equal(u[0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(u[1], [-2.0, -2.0, -2.0])


def test_a_single_input_held_away_from_zero_is_handed_as_one_array_over_the_columns():
    """With one input the check's columns get the initial input as an array of ``nx + 1``
    floats (as a batch's inputs are)."""
    seen = []

    @dataclasses.dataclass(frozen=True, eq=False)
    class HeldOne(ODEPlant):
        @property
        def initial_input(self):
            return 2

    def rhs(x, u, p, xp):
        if len(x[0]) == 3:
            seen.append(np.array(u))
        return [-x[0] + u, -x[1]]

    HeldOne(rhs=rhs, output=_level, x0=[0.0, 0.0], dt=1.0)
    assert len(seen) == 1 and seen[0].dtype == np.float64
    np.testing.assert_array_equal(seen[0], [2.0, 2.0, 2.0])


def _oscillator(x, u, p, xp):
    return [x[1], -p["w2"] * x[0] + u]


def test_an_undamped_mode_on_the_imaginary_axis_is_checked():
    """``x'' = -900 x``: the modes ``±30i`` have real part exactly 0 (the estimate of this
    linear model is exact up to the last bit of ``-900``, which leaves the eigenvalues on
    the axis). They are checked: RK4 keeps ``|R(iy)| <= 1`` only for ``y <= 2 sqrt 2``, so
    ``h = 0.1`` (``y = 3``) is refused and 11 substeps (``y = 2.73``) are the fewest."""
    _refused("invalid substeps=10: expected >= 11 at dt = 1: the ODE linearized at x0 has a decaying mode "
             "λ = 0+30j that RK4 on h = dt / substeps amplifies (stable for h |λ| up to about 2.78; a stiff "
             "plant needs many substeps)", rhs=_oscillator, x0=[0.0, 0.0], params={"w2": 900.0})
    ODEPlant(rhs=_oscillator, output=_level, x0=[0.0, 0.0], dt=1.0, params={"w2": 900.0}, substeps=11)


def test_a_slowly_growing_mode_is_not_checked():
    """``dx/dt = 0.5 x`` grows under RK4 at any step (``R(z) > 1`` for ``z > 0``), as the
    plant itself does: not a stiffness the substeps could cure (no count of them would make
    it stable), so it is not checked and the plant is built."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [0.5 * x[0] + u], output=_level, x0=[1.0], dt=1.0, substeps=1)
    assert plant.substeps == 1


def test_the_mode_named_is_the_one_rk4_amplifies_most_at_the_plants_step():
    """Two decaying modes, ``-14`` and ``-0.5 ± 14i``, ranked by ``|R(h λ)|`` at ``h = dt /
    substeps = 0.2``: ``|R(-2.8)| = 1.022`` against ``|R(-0.1 + 2.8i)| = 0.76``, so the real
    mode is named, although the pair comes first among the eigenvalues and would rank first
    at ``h = 20`` or ``h = 0.05``; it needs 11 substeps (``14 h <= 2.785``)."""
    def two_modes(x, u, p, xp):
        return [-0.5 * x[0] - 14.0 * x[1], 14.0 * x[0] - 0.5 * x[1], -14.0 * x[2] + u]

    _refused("invalid substeps=10: expected >= 11 at dt = 2: the ODE linearized at x0 has a decaying mode "
             "λ = -14+0j that RK4 on h = dt / substeps amplifies (stable for h |λ| up to about 2.78; a stiff "
             "plant needs many substeps)", rhs=two_modes, x0=[0.0, 0.0, 0.0], dt=2.0)


# ------------------------------------------------------------------------ where a model fails
def test_a_right_hand_side_that_fails_for_two_realizations_is_said_to_fail_there():
    """The second evaluation is a batch of two, inputs 0 and 1: a failure there names it."""
    def rhs(x, u, p, xp):
        if len(x[0]) == 2:
            raise ValueError("pair")
        return [-x[0] + u]

    _refused("invalid rhs='ValueError: pair at x0 = [1.0], u = 0 and 1 (two realizations)': expected a function "
             f"that evaluates at the initial state {HANDED_ONE}", rhs=rhs)


def test_a_right_hand_side_that_fails_at_input_one_is_said_to_fail_there():
    """The third evaluation is one realization with input 1."""
    def rhs(x, u, p, xp):
        if len(x[0]) == 1 and u[0] == 1.0:
            raise ValueError("one")
        return [-x[0] + u]

    _refused("invalid rhs='ValueError: one at x0 = [1.0], u = 1': expected a function that evaluates at the "
             f"initial state {HANDED_ONE}", rhs=rhs)


def test_an_output_that_fails_for_two_realizations_is_named():
    """The output is evaluated on a batch of two as well (at ``u = 0``, where it is set up)."""
    def output(x, p, xp):
        if len(x[0]) == 2:
            raise ValueError("pair")
        return x[0]

    _refused("invalid output='ValueError: pair at x0 = [1.0], u = 0': expected a function that evaluates at the "
             "initial state (x a list of 1 state, p the params, xp numpy)", output=output)


def test_a_failing_model_of_two_states_is_handed_a_list_of_two_states():
    """The plural of the states handed, with ``nx = 2``."""
    _refused("invalid rhs='IndexError: list index out of range at x0 = [1.0, 2.0], u = 0': expected a function "
             "that evaluates at the initial state (x a list of 2 states, u the array of every realization's "
             "input, p the params, xp numpy)", rhs=lambda x, u, p, xp: [x[0], x[2]], x0=[1.0, 2.0])


def test_another_warning_of_the_model_at_set_up_is_shown_not_raised():
    """Only numpy's ComplexWarning is turned into the refusal of complex numbers; a warning
    the model issues itself reaches the user and the plant is built."""
    def rhs(x, u, p, xp):
        warnings.warn("the model's own warning", UserWarning, stacklevel=2)
        return [-x[0] + u]

    with pytest.warns(UserWarning, match="the model's own warning"):
        plant = ODEPlant(rhs=rhs, output=_level, x0=[1.0], dt=1.0)
    assert plant.nx == 1


@pytest.mark.parametrize("c, refused", [(2e-13, False), (1e-11, True)])
def test_one_derivative_per_realization_up_to_round_off(c, refused):
    """``dx/dt = 1 + u + c u[0]``: the derivative of the pair's second realization (input 1,
    ``u[0] = 0``) is 2, alone (``u[0] = 1``) ``2 + c``. A relative difference within ``1e-12``
    (round-off of a model evaluated on another batch) is accepted; ``5e-12`` is a derivative
    that reads another realization's input."""
    def rhs(x, u, p, xp):
        return [1.0 + u + p["c"] * u[0] + 0.0 * x[0]]

    if refused:
        _refused("invalid rhs=\"a derivative that depends on another realization's input\": expected one derivative "
                 "per realization from its own state and input: u is the array of every realization's input (u[0] "
                 "is the first realization's; index u only with nu > 1)", rhs=rhs, params={"c": c})
    else:
        assert ODEPlant(rhs=rhs, output=_level, x0=[1.0], dt=1.0, params={"c": c}).params == {"c": c}


def test_the_counts_of_outputs_and_inputs_are_stored_as_python_ints():
    """``ny`` and ``nu`` given as numpy integers are stored as the ints ``check_int`` returns."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [-x[0] + u[0] + u[1]], output=lambda x, p, xp: [x[0], 2.0 * x[0]],
                     x0=[1.0], dt=1.0, ny=np.int64(2), nu=np.int64(2))
    assert (plant.ny, plant.nu) == (2, 2) and type(plant.ny) is int and type(plant.nu) is int


# ------------------------------------------------------------------------------- one sample
def test_a_sample_with_two_inputs_hands_each_input_as_an_array_over_the_batch():
    """``dx/dt = -x + c``, ``c = u_1 - 2 u_2`` held: ``substeps`` RK4 steps of ``h`` give
    ``c + (x0 - c) R(-h)^substeps`` per realization, each from its own two inputs."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [-x[0] + u[0] - 2.0 * u[1]], output=_level, x0=[1.0], dt=0.5,
                     nu=2, substeps=4)
    u = np.zeros((3, 3, 2))
    u[1] = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.25]]
    run = plant.start(3)
    y = run.step(1, None, u)
    c = np.array([1.0, -2.0, 0.0])
    np.testing.assert_allclose(y, c + (1.0 - c) * _rk4_factor(np.array(-0.5 / 4)) ** 4, rtol=1e-14, atol=1e-15)


def _spy(plant):
    """Record the names ``_checked`` is called with (the plant's own method still does the work)."""
    names, original = [], plant._checked

    def checked(name, value, shape):
        names.append(name)
        return original(name, value, shape)

    object.__setattr__(plant, "_checked", checked)
    return names


def test_a_derivative_that_is_already_a_float_array_of_the_states_shape_skips_the_checks():
    """A list of one ``(B,)`` array per state converts to the ``(nx, B)`` float array: the step
    takes it as it is, without the checks (only the output's are called)."""
    plant = ODEPlant(rhs=_lin, output=_level, x0=[1.0], dt=1.0, substeps=2)
    run = plant.start(2)
    names = _spy(plant)
    run.step(1, None, np.zeros((3, 2)))
    assert names == ["output"]


def test_a_derivative_of_constants_goes_through_the_checks_and_is_broadcast():
    """``[1, 2]`` for two states converts to shape ``(2,)``, not ``(2, B)``: the checks
    broadcast it (once per RK4 stage), and each realization moves by ``dt [1, 2]``."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [1.0, 2.0], output=_level, x0=[0.0, 0.0], dt=0.5, substeps=2)
    run = plant.start(3)
    names = _spy(plant)
    y = run.step(1, None, np.zeros((3, 3)))
    assert names == ["rhs"] * 8 + ["output"]
    np.testing.assert_allclose(run.x, [[0.5] * 3, [1.0] * 3], rtol=1e-15)
    np.testing.assert_allclose(y, [0.5] * 3, rtol=1e-15)


@pytest.mark.parametrize("bad, message", [
    (lambda x: [x[0], 1.0, 2.0], "invalid rhs result='3 derivatives': expected 2, one per state"),
    (lambda x: np.zeros((3, 4)), "invalid rhs result shape=(3, 4): expected (2, 4): 2 derivatives per realization"),
], ids=["ragged-list", "array-shape"])
def test_a_derivative_of_the_wrong_form_during_a_run_is_refused_as_at_set_up(bad, message):
    """A model whose result is right at set-up (batches of 1 to 3) and wrong for a run's
    batch of 4: a ragged list (no array) and an array of the wrong shape get the set-up's
    messages."""
    def rhs(x, u, p, xp):
        return bad(x) if len(x[0]) == 4 else [-x[0] + u, -x[1]]

    run = ODEPlant(rhs=rhs, output=_level, x0=[1.0, 2.0], dt=1.0).start(4)
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        run.step(1, None, np.zeros((3, 4)))


def test_a_derivative_that_turns_complex_during_a_run_keeps_the_state_real():
    """``dx/dt = -x²`` plus an imaginary part for a run's batch of 3 only (set-up refuses
    complex numbers at ``x0``): the conversion to float drops it with numpy's ComplexWarning,
    so the state stays real and equals the run of ``-x²`` alone (an imaginary part kept in
    the state would change the real part through ``x²``)."""
    def rhs(x, u, p, xp):
        return [-x[0] * x[0] + u + (1j if len(x[0]) == 3 else 0.0)]

    run = ODEPlant(rhs=rhs, output=_level, x0=[1.0], dt=1.0, substeps=2).start(3)
    real = ODEPlant(rhs=lambda x, u, p, xp: [-x[0] * x[0] + u], output=_level, x0=[1.0], dt=1.0,
                    substeps=2).start(3)
    u = np.zeros((3, 3))
    with pytest.warns(np.exceptions.ComplexWarning):
        y = run.step(1, None, u)
    assert run.x.dtype == np.float64
    np.testing.assert_array_equal(run.x, real.step(1, None, u).reshape(1, -1))
    np.testing.assert_array_equal(y, run.x[0])


# --------------------------------------------------------------------------- set-up, more
@pytest.mark.parametrize("kw, message", [
    (dict(ny=1001), "invalid ny=1001: expected an integer in [1, 1000]"),
    (dict(nu=0), "invalid nu=0: expected an integer in [1, 1000]"),
    (dict(x0=[1j]), "invalid x0=[1j]: expected a sequence of real numbers (the initial state)"),
], ids=["ny-above", "nu-below", "x0-complex"])
def test_the_other_ends_of_the_counts_and_a_complex_initial_state_are_refused(kw, message):
    """``ny`` above 1000 and ``nu`` below 1 (the other sides of the ranges checked elsewhere),
    and an initial state of complex numbers, which do not convert to floats."""
    _refused(message, **kw)


@pytest.mark.parametrize("kw, message", [
    (dict(rhs=lambda x, u, p, xp: [xp.log(x[0] - 1.0)], x0=[0.5]),
     "invalid rhs='[nan] at x0 = [0.5], u = 0': expected finite values at the initial state"),
    (dict(output=lambda x, p, xp: xp.log(x[0] - 1.0), x0=[0.5]),
     "invalid output='[nan] at x0 = [0.5], u = 0': expected finite values at the initial state"),
], ids=["rhs", "output"])
def test_a_model_undefined_at_x0_is_refused_as_not_finite_even_with_warnings_as_errors(kw, message):
    """numpy's invalid-value warning is silenced around the model, so under an error filter
    the refusal is still the one that names the non-finite value (not the warning raised
    as the model's failure)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _refused(message, **kw)


def test_a_derivative_undefined_at_input_one_is_not_taken_for_one_that_reads_another_input():
    """``sqrt(0.5 - u)`` is NaN at ``u = 1`` for the pair's second realization and alone
    alike: non-finite values are not compared, so the plant is built (a NaN compared with a
    NaN would look like a derivative of another realization's input)."""
    plant = ODEPlant(rhs=lambda x, u, p, xp: [-x[0] + xp.sqrt(0.5 - u)], output=_level, x0=[1.0], dt=1.0)
    assert plant.derivative(np.array([[1.0, 1.0]]), np.array([0.0, 1.0]))[0, 0] == pytest.approx(np.sqrt(0.5) - 1.0)


@pytest.mark.parametrize("rhs", [
    lambda x, u, p, xp: [-x[0] + xp.sqrt(0.5 - u[0])],  # NaN alone (u[0] = 1), finite in the pair (u[0] = 0)
    lambda x, u, p, xp: [-x[0] + xp.sqrt(0.5 - u + u[0])],  # NaN in the pair, finite alone
], ids=["nan-alone", "nan-in-the-pair"])
def test_a_derivative_that_reads_another_input_is_refused_where_one_evaluation_is_nan(rhs):
    """A model that reads ``u[0]`` (the first realization's input) and is undefined in one of
    the two evaluations of input 1, the pair's second realization or the realization alone:
    a NaN against a number is still a derivative that depends on the batch, refused."""
    _refused("invalid rhs=\"a derivative that depends on another realization's input\": expected one derivative "
             "per realization from its own state and input: u is the array of every realization's input (u[0] "
             "is the first realization's; index u only with nu > 1)", rhs=rhs)
