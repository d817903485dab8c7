"""StateSpaceModel's validation (every message), its stored types, tracing, and the batched EKF's
handling of rows that overflow or of a failed evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.nmpc.law import StateSpaceModel
from toolbox.controllers.nmpc.statespace import KalmanRun, trace_state_space
from toolbox.errors import ParameterError


def _f(x, u, xp):
    return [0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u]


def _g(x, xp):
    return x[0]


def _model(**kw):
    return StateSpaceModel(**(dict(transition=_f, output=_g, nx=2) | kw))


@pytest.mark.parametrize("kw, message", [
    (dict(nx=0), "invalid model.nx=0: expected an integer >= 1"),
    (dict(x0=[1.0]), "invalid model.x0=[1.0]: expected 2 finite numbers"),
    (dict(x0=[1.0, np.inf]), "invalid model.x0=[1.0, inf]: expected 2 finite numbers"),
    (dict(measurement_noise=0.0), "invalid model.measurement_noise=0.0: expected > 0"),
    (dict(delay=-1), "invalid model.delay=-1: expected an integer >= 0"),
    (dict(initial_covariance=-1.0), "invalid model.initial_covariance=-1.0: expected >= 0"),
    (dict(process_noise=[["a", "b"], ["c", "d"]]),
     "invalid model.process_noise=[['a', 'b'], ['c', 'd']]: expected a number >= 0 or a 2 x 2 matrix"),
    (dict(process_noise=np.eye(3).tolist()), "invalid model.process_noise=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], "
     "[0.0, 0.0, 1.0]]: expected a number >= 0 or a symmetric positive semidefinite 2 x 2 matrix"),
    (dict(process_noise=[[1.0, 2.0], [0.0, 1.0]]), "invalid model.process_noise=[[1.0, 2.0], [0.0, 1.0]]: "
     "expected a number >= 0 or a symmetric positive semidefinite 2 x 2 matrix"),
    (dict(initial_covariance=[[1.0, 2.0], [2.0, 1.0]]), "invalid model.initial_covariance=[[1.0, 2.0], "
     "[2.0, 1.0]]: expected a number >= 0 or a symmetric positive semidefinite 2 x 2 matrix"),
    (dict(output=3.0), "invalid model.output=3.0: expected a callable (or the name of a registered function)"),
    (dict(transition=None), "invalid model.transition=None: expected a callable (or the name of a registered "
     "function)"),
])
def test_each_invalid_parameter_gets_its_whole_message(kw, message):
    with pytest.raises(ParameterError) as info:
        _model(**kw)
    assert str(info.value) == message


def test_stored_values_are_plain_numbers_and_a_flat_state():
    model = _model(delay=np.int64(1), measurement_noise=1, x0=[[0.5], [-0.25]], process_noise=np.int64(2))
    assert type(model.delay) is int and model.delay == 1
    assert type(model.measurement_noise) is float and model.measurement_noise == 1.0
    assert model.x0 == (0.5, -0.25)
    np.testing.assert_array_equal(model.matrix("process_noise"), 2.0 * np.eye(2))


def test_a_transition_may_return_a_casadi_vector():
    as_vector = _model(transition=lambda x, u, xp: xp.vertcat(0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u))
    f_list, _ = trace_state_space(_model())
    f_vector, _ = trace_state_space(as_vector)
    for x, u in [([1.0, 2.0], 0.5), ([-0.3, 0.1], -1.0)]:
        np.testing.assert_array_equal(np.array(f_vector(x, u)), np.array(f_list(x, u)))


@pytest.mark.parametrize("kw, name, message", [
    (dict(transition=lambda x, u, xp: [x[0] / "a", u]), "model", "a model CasADi can trace (tracing failed: "),
    (dict(output=lambda x, xp: xp.vertcat(x[0], x[1])), "model.output", "a scalar expression (got shape (2, 1))"),
    (dict(transition=lambda x, u, xp: [0.5 * x[0], 0.5 * x[1]]), "model",
     "a model whose input reaches its output within nx = 2 steps"),
])
def test_models_casadi_cannot_use_are_named(kw, name, message):
    with pytest.raises(ParameterError) as info:
        trace_state_space(_model(**kw))
    assert info.value.name == name and message in str(info.value)
    assert str(info.value).startswith(f"invalid {name}=")


def _exp_model():
    """x+ = exp(x) + u, y = x: a row fed a large output overflows to inf within a step."""
    return StateSpaceModel(transition=lambda x, u, xp: [xp.exp(x[0]) + u], output=lambda x, xp: x[0], nx=1,
                           x0=[0.1], process_noise=1e-3, measurement_noise=1e-2, initial_covariance=0.1)


def test_a_row_whose_filter_overflows_keeps_its_estimate_and_the_others_go_on():
    model = _exp_model()
    both = KalmanRun(model, *trace_state_space(model), batch=2)
    alone = KalmanRun(model, *trace_state_space(model), batch=1)
    overflowed = False
    for t, y in enumerate([0.1, 0.2, 800.0, 0.3, 0.25]):
        x_both = both.correct(np.zeros(2), np.array([0.2 - 0.01 * t, y])).copy()
        x_alone = alone.correct(np.zeros(1), np.array([0.2 - 0.01 * t])).copy()
        np.testing.assert_array_equal(x_both[0], x_alone[0])  # row 0 as if alone
        np.testing.assert_array_equal(both.innovation[0], alone.innovation[0])
        if np.isnan(both.innovation[1]):
            overflowed = True
            assert np.isfinite(x_both[1]).all()  # the last good estimate is kept
    assert overflowed


class _FailedBuffer:
    """A CasADi buffer whose evaluation reported an error."""

    def ret(self):
        return 1


def test_a_failed_evaluation_keeps_every_estimate_and_reports_no_innovation():
    model = _model()
    ekf = KalmanRun(model, *trace_state_space(model), batch=2)
    ekf.correct(np.zeros(2), np.array([0.3, -0.2]))
    before, covariance = ekf.x.copy(), ekf.P.copy()
    ekf._calls = [(_FailedBuffer(), lambda: None)] * 2
    out = ekf.correct(np.zeros(2), np.array([1.0, 1.0]))
    np.testing.assert_array_equal(out, before)
    np.testing.assert_array_equal(ekf.P, covariance)
    assert np.isnan(ekf.innovation).all()


def test_a_row_with_non_finite_data_keeps_its_estimate():
    """A NaN output (or input) of one row: that row's estimate and covariance stay, its
    innovation is NaN; the other row is filtered as usual."""
    model = _model()
    ekf = KalmanRun(model, *trace_state_space(model), batch=2)
    ekf.correct(np.zeros(2), np.array([0.3, -0.2]))
    before, covariance = ekf.x.copy(), ekf.P.copy()
    for u, y in [(np.zeros(2), np.array([0.4, np.nan])), (np.array([0.0, np.nan]), np.array([0.5, 0.1]))]:
        ekf.correct(u, y)
        np.testing.assert_array_equal(ekf.x[1], before[1])
        np.testing.assert_array_equal(ekf.P[1], covariance[1])
        assert np.isnan(ekf.innovation[1]) and np.isfinite(ekf.innovation[0])
    assert not np.array_equal(ekf.x[0], before[0])


def test_a_positive_semidefinite_covariance_may_be_singular_and_a_scalar_stays_a_number():
    model = _model(process_noise=[[1e-3, 0.0], [0.0, 0.0]], initial_covariance=0.5, nx=np.int64(2))
    assert model.process_noise == ((1e-3, 0.0), (0.0, 0.0))
    assert type(model.initial_covariance) is float and model.initial_covariance == 0.5
    assert type(model.nx) is int


@pytest.mark.parametrize("kw, message", [
    (dict(transition=lambda x, u, xp: [x[0]]), "a function returning 2 values (got shape (1, 1))"),
    (dict(transition=lambda x, u, xp: [0.5 * x[0], 0.5 * x[1]]), "a model whose input reaches its output within "
     "nx = 2 steps"),
    (dict(output=lambda x, xp: xp.vertcat(x[0], x[1])), "a scalar expression (got shape (2, 1))"),
    (dict(transition=lambda x, u, xp: [x[0] / "a", u]), "a model CasADi can trace (tracing failed: "),
])
def test_a_rejected_model_shows_what_was_given(kw, message):
    """The message names the offending object (the model, its transition or its output)."""
    with pytest.raises(ParameterError) as info:
        trace_state_space(_model(**kw))
    text = str(info.value)
    assert message in text and "=None:" not in text
    assert ("lambda" in text) or ("StateSpaceModel" in text)
