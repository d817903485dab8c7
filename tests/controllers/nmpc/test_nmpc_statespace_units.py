"""NMPC's state-space models checked directly (toolbox/controllers/nmpc/statespace.py): what the
model's functions are called with, the defaults of ``from_ode``'s collocation, the systems
``from_lti`` refuses, and the measurement noise's checks, each with its whole message.

Every value is exact (a short sum of the given numbers): the expected numbers are written from
the documented model, not read from the code.
"""

from __future__ import annotations

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from toolbox.controllers.nmpc.statespace import StateSpaceModel, trace_rhs, trace_state_space  # noqa: E402
from toolbox.errors import ParameterError  # noqa: E402


def _unpacking_rhs(x, u, xp):  # dx/dt of two states, the two inputs unpacked as the list the docs promise
    u0, u1 = u
    return [-x[0] + u0, -2.0 * x[1] + 3.0 * u1]


def _unpacking_transition(x, u, xp):
    u0, u1 = u
    return [0.5 * x[0] + u0, 0.25 * x[1] + u1]


def test_a_two_input_models_functions_get_the_list_of_the_input_channels():
    """With two inputs the rhs and the transition are called with a list of the channels (a
    function unpacking it works, as documented), not with one CasADi vector."""
    model = StateSpaceModel(transition=_unpacking_transition, output=lambda x, xp: [x[0], x[1]], nx=2, n_inputs=2,
                            n_outputs=2, rhs=_unpacking_rhs, dt=0.1)
    np.testing.assert_array_equal(np.asarray(trace_rhs(model)([1.0, 2.0], [3.0, 4.0])).ravel(), [2.0, 8.0])
    f, g = trace_state_space(model)
    np.testing.assert_array_equal(np.asarray(f([1.0, 2.0], [3.0, 4.0])).ravel(), [3.5, 4.5])
    np.testing.assert_array_equal(np.asarray(g([1.0, 2.0])).ravel(), [1.0, 2.0])


def _decay(x, u, p, xp):
    return [-p["a"] * x[0] + u]


def test_from_ode_collocates_with_two_points_on_one_element_unless_told():
    """``discretization="radau"`` or ``"legendre"`` alone: degree 2, one finite element per sample
    (the documented defaults), the plant's dt; ``"rk4"`` does not collocate."""
    from toolbox.plants import ODEPlant

    plant = ODEPlant(rhs=_decay, output=lambda x, p, xp: x[0], x0=(0.5,), dt=0.2, params=dict(a=2.0))
    for scheme in ("radau", "legendre"):
        model = StateSpaceModel.from_ode(plant, discretization=scheme)
        assert (model.collocation, model.collocation_degree, model.collocation_elements, model.dt) == \
            (scheme, 2, 1, 0.2)
        assert model.collocation_scheme.points == 2
    assert StateSpaceModel.from_ode(plant).collocation_scheme is None


def test_from_lti_refuses_a_system_without_a_discrete_timebase_whole():
    """python-control's unspecified timebase (dt = None) is not a discrete-time system here,
    and neither is a continuous one (dt = 0)."""
    import control

    for dt in (None, 0):
        system = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt)
        with pytest.raises(ParameterError) as info:
            StateSpaceModel.from_lti(system)
        assert str(info.value) == ("invalid model.system='StateSpace': expected a discrete-time python-control LTI "
                                   "system with at least one state")
    assert StateSpaceModel.from_lti(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)).nx == 1


def test_a_measurement_noise_of_another_length_than_the_outputs_is_named_whole():
    """One variance per output channel: three for two outputs is refused, naming the channels."""
    with pytest.raises(ParameterError) as info:
        StateSpaceModel(transition=_unpacking_transition, output=lambda x, xp: [x[0], x[1]], nx=2, n_inputs=2,
                        n_outputs=2, measurement_noise=(1.0, 2.0, 3.0))
    assert str(info.value) == ("invalid model.measurement_noise=(1.0, 2.0, 3.0): expected a real number or a sequence "
                               "of 2 (one per output channel), shape (2,); got shape (3,)")


def _two_state(**kw):
    return StateSpaceModel(**(dict(transition=lambda x, u, xp: [0.5 * x[0] + u, 0.25 * x[1] + x[0]],
                                   output=lambda x, xp: x[1], nx=2) | kw))


@pytest.mark.parametrize("kw, message", [
    (dict(x0=(None, 1.0)), "invalid model.x0=(None, 1.0): expected 2 finite numbers"),
    (dict(n_inputs=0), "invalid model.n_inputs=0: expected an integer >= 1"),
    (dict(n_outputs=0), "invalid model.n_outputs=0: expected an integer >= 1"),
])
def test_a_missing_initial_state_or_no_channel_is_named_whole(kw, message):
    """An x0 entry that is no number is a missing value (refused as not finite); a model of no
    input or no output channel is refused by its field."""
    with pytest.raises(ParameterError) as info:
        _two_state(**kw)
    assert str(info.value) == message


def test_a_one_output_model_whose_output_is_a_list_is_refused():
    """One output: the output function returns a scalar (a sequence only with n_outputs > 1);
    a one-element list is refused when the model is traced, naming the model."""
    with pytest.raises(ParameterError) as info:
        trace_state_space(_two_state(output=lambda x, xp: [x[1]]))
    assert str(info.value).startswith("invalid model=")
    f, g = trace_state_space(_two_state())
    assert float(g([0.3, -0.7])) == -0.7


def _scaled_output(x, p, xp):
    return p["c"] * x[0]


def test_from_ode_hands_the_plants_parameters_to_its_output():
    """The model's output is the plant's output function with the plant's params: y = c x."""
    from toolbox.plants import ODEPlant

    plant = ODEPlant(rhs=_decay, output=_scaled_output, x0=(0.5,), dt=0.2, params=dict(a=2.0, c=3.0))
    _, g = trace_state_space(StateSpaceModel.from_ode(plant))
    assert float(g(0.25)) == 0.75


def test_from_lti_passes_the_other_fields_to_the_model():
    """``from_lti``'s options are the model's fields: the filter's noises and covariance, the delay."""
    import control

    model = StateSpaceModel.from_lti(control.ss([[0.5]], [[1.0]], [[2.0]], [[0.0]], 0.1), process_noise=0.5,
                                     measurement_noise=0.2, initial_covariance=3.0, delay=2)
    assert (model.process_noise, model.measurement_noise, model.initial_covariance, model.delay) == \
        (0.5, 0.2, 3.0, 2)


def test_from_lti_builds_the_toolboxs_plain_data_systems():
    """A toolbox StateSpace or TransferFunction (the plain-data forms) is built first: the same
    model as from the python-control system it stands for."""
    from toolbox.plants.control_system import StateSpace, TransferFunction

    model = StateSpaceModel.from_lti(StateSpace(A=[[0.5, 0.1], [0.0, 0.8]], B=[[0.0], [1.0]], C=[[1.0, 2.0]],
                                                dt=0.1))
    assert (model.nx, model.n_inputs, model.n_outputs) == (2, 1, 1)
    f, g = trace_state_space(model)
    np.testing.assert_allclose(np.asarray(f([1.0, -1.0], 0.5)).ravel(), [0.4, -0.3], rtol=1e-15)
    assert float(g([1.0, -1.0])) == -1.0
    tf = StateSpaceModel.from_lti(TransferFunction(num=[2.0], den=[1.0, -0.5], dt=0.1))
    assert (tf.nx, tf.n_inputs, tf.n_outputs) == (1, 1, 1)


def test_from_lti_flattens_a_column_x0_before_padding_it_with_the_last_input():
    """With feed-through the state is [x; u(t-1)]: an x0 given as a column is the plant's state,
    flattened, followed by u(t-1) = 0."""
    import control

    model = StateSpaceModel.from_lti(control.ss([[0.5, 0.0], [0.0, 0.2]], [[1.0], [1.0]], [[1.0, 1.0]], [[0.5]], 0.1),
                                     x0=[[1.0], [-2.0]])
    assert model.x0 == (1.0, -2.0, 0.0)


def test_a_row_with_a_non_finite_input_or_output_keeps_its_estimate_even_when_the_model_saturates_it():
    """Rows with non-finite data are not filtered, whatever the model makes of the values: a
    saturating transition turns a NaN input into a finite next state, and the row still keeps
    its estimate (and reports no innovation); so does a row with a NaN output. A finite row moves."""
    from toolbox.controllers.nmpc.statespace import KalmanRun

    model = StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + xp.fmax(xp.fmin(u, 1.0), -1.0)],
                            output=lambda x, xp: x[0], nx=1, x0=(0.2,))
    kalman = KalmanRun(model, *trace_state_space(model), 3)
    kalman.correct(np.zeros(3), np.full(3, 0.2))  # the first call: the prior corrected by y = x0
    before = kalman.x.copy(), kalman.P.copy()
    kalman.correct(np.array([np.nan, 0.5, 0.5]), np.array([0.4, np.nan, 0.4]))
    np.testing.assert_array_equal(kalman.x[:2], before[0][:2])
    np.testing.assert_array_equal(kalman.P[:2], before[1][:2])
    assert np.isnan(kalman.innovation[:2]).all() and np.isfinite(kalman.innovation[2])
    assert kalman.x[2, 0] != before[0][2, 0]


def _short_rhs(x, u, xp):  # one derivative for two states
    return [x[0]]


def _untraceable_rhs(x, u, xp):
    return [x[0] / "a", u]


@pytest.mark.parametrize("rhs, message", [
    (_short_rhs, ": expected a function returning 2 derivatives (got shape (1, 1))"),
    (_untraceable_rhs, ": expected a function CasADi can trace (tracing failed: "),
])
def test_a_rejected_rhs_is_shown_in_its_message(rhs, message):
    """The message of a refused rhs shows the function given (not None)."""
    model = StateSpaceModel(transition=_unpacking_transition, output=lambda x, xp: x[0], nx=2, n_inputs=2, rhs=rhs,
                            dt=0.1)
    with pytest.raises(ParameterError) as info:
        trace_rhs(model)
    text = str(info.value)
    assert text.startswith("invalid model.rhs=<function ") and rhs.__name__ in text.split(":")[0], text
    assert message in text


def _two_state_rhs(x, u, p, xp):
    return [-x[0] + u, -x[1]]


def _ode(output, x0, ny):
    from toolbox.plants import ODEPlant

    return ODEPlant(rhs=_two_state_rhs, output=output, x0=x0, dt=0.1, ny=ny)


_NOT_FULL = ("invalid state_feedback=True: expected False, or a plant whose outputs are its 2 states (ny = 2; "
             "output(x) = x); e.g. the same ODEPlant with an output function returning the state")


@pytest.mark.parametrize("output, x0", [
    (lambda x, p, xp: [x[1], x[0]], (0.5, 0.5)),  # the states swapped: equal at x0, told apart beside it
    (lambda x, p, xp: [0.0 * x[0] + 1.0, 0.0 * x[1] - 1.0], (1.0, -1.0)),  # constant outputs, |x0| = 1
])
def test_the_full_state_check_tells_outputs_that_equal_the_state_at_x0_only(output, x0):
    """The second point of the full-state check moves every state away from x0, each by its
    own amount: swapped outputs with equal states at x0 and constant outputs at |x0| = 1 are
    refused."""
    with pytest.raises(ParameterError) as info:
        StateSpaceModel.from_ode(_ode(output, x0, 2), state_feedback=True)
    assert str(info.value) == _NOT_FULL


def test_a_full_state_model_of_two_states_outputs_both_and_starts_where_told():
    """State feedback on a two-state plant: the output is the list of both states; ``x0`` given to
    ``from_ode`` is the filter's start (the plant's otherwise)."""
    plant = _ode(lambda x, p, xp: [x[0], x[1]], (0.5, -0.25), 2)
    model = StateSpaceModel.from_ode(plant, state_feedback=True, x0=(0.1, 0.2))
    assert (model.n_outputs, model.x0) == (2, (0.1, 0.2))
    np.testing.assert_array_equal(np.asarray(trace_state_space(model)[1]([0.3, -0.7])).ravel(), [0.3, -0.7])
    assert StateSpaceModel.from_ode(plant, state_feedback=True).x0 == (0.5, -0.25)


def test_from_ode_hands_casadi_to_the_plants_output_and_names_a_bad_discretization():
    """The output function gets ``xp = casadi`` when traced (its functions work); an unknown
    discretization is refused whole."""
    plant = _ode(lambda x, p, xp: xp.exp(x[0]), (0.5, -0.25), 1)
    _, g = trace_state_space(StateSpaceModel.from_ode(plant))
    assert float(g([0.0, 3.0])) == 1.0
    with pytest.raises(ParameterError) as info:
        StateSpaceModel.from_ode(plant, discretization="euler")
    assert str(info.value) == "invalid discretization='euler': expected one of 'rk4', 'radau', 'legendre'"


def test_a_two_output_model_of_three_output_values_is_named_with_its_count():
    """n_outputs = 2 and an output of three values: the message asks for one value per output."""
    model = StateSpaceModel(transition=_unpacking_transition, output=lambda x, xp: [x[0], x[1], x[0]], nx=2,
                            n_inputs=2, n_outputs=2)
    with pytest.raises(ParameterError) as info:
        trace_state_space(model)
    assert str(info.value).startswith("invalid model.output=<function ")
    assert str(info.value).endswith(": expected 2 values, one per output (n_outputs) (got shape (3, 1))")


def _registered_rhs(x, u, xp):
    return [-x[0] + u]


def test_a_registered_rhs_is_resolved_and_an_unknown_scheme_named_at_once():
    """``rhs`` given by its registered name is stored as the function (and traced); an unknown
    collocation scheme is refused when the model is made, not when NMPC builds its problem."""
    import toolbox

    toolbox.register(_registered_rhs, name="_test_statespace_rhs")
    try:
        model = StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + u], output=lambda x, xp: x[0], nx=1,
                                rhs="_test_statespace_rhs", dt=0.1)
    finally:
        toolbox.registry.unregister("function", "_test_statespace_rhs")
    assert model.rhs is _registered_rhs
    assert float(trace_rhs(model)(2.0, 0.5)) == -1.5
    with pytest.raises(ParameterError) as info:
        StateSpaceModel(transition=lambda x, u, xp: [0.5 * x[0] + u], output=lambda x, xp: x[0], nx=1,
                        rhs=_registered_rhs, dt=0.1, collocation="gauss")
    assert str(info.value) == "invalid collocation.scheme='gauss': expected one of 'radau', 'legendre'"
