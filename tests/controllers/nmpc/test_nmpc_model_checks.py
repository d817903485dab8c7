"""NMPC's history models: every validation message, stored types, registered functions, and
which python-control systems LTIModel accepts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers.nmpc.law import FunctionModel, LTIModel, PaperModel, StateSpaceModel
from toolbox.errors import ConfigurationError, ParameterError

control = pytest.importorskip("control")


@pytest.mark.parametrize("make, message", [
    (lambda: PaperModel(switching=1), "invalid model.switching=1: expected True or False"),
    (lambda: PaperModel(switch_time=-1), "invalid model.switch_time=-1: expected an integer >= 0"),
    (lambda: FunctionModel(function=3.0), "invalid model.function=3.0: expected a callable f(y, u, xp)"),
    (lambda: FunctionModel(function=abs, output_lags=0), "invalid model.output_lags=0: expected an integer >= 1"),
    (lambda: FunctionModel(function=abs, input_lags=0), "invalid model.input_lags=0: expected an integer >= 1"),
    (lambda: FunctionModel(function=abs, delay=-1), "invalid model.delay=-1: expected an integer >= 0"),
    (lambda: LTIModel(control.tf([1.0], [1.0, 0.5])),  # continuous time
     "invalid model.system='StateSpace': expected a discrete-time SISO python-control LTI system"),
    (lambda: LTIModel(control.tf([1.0], [1.0, 0.5], None)),  # time base not specified
     "invalid model.system='StateSpace': expected a discrete-time SISO python-control LTI system"),
    (lambda: LTIModel(control.ss(0.5 * np.eye(2), np.eye(2), np.eye(2), 0.0, True)),  # two inputs
     "invalid model.system='StateSpace': expected a discrete-time SISO python-control LTI system"),
    (lambda: LTIModel(control.ss(0.5 * np.eye(2), [[1.0], [0.0]], np.eye(2), 0.0, True)),  # two outputs
     "invalid model.system='StateSpace': expected a discrete-time SISO python-control LTI system"),
    (lambda: LTIModel(3.0), "invalid model.system='float': expected a discrete-time SISO python-control LTI system"),
    (lambda: LTIModel(control.ss([[0.5]], [[0.0]], [[1.0]], [[0.0]], True)),
     "invalid model.system='no path from u to y': expected a system whose input reaches its output"),
])
def test_each_invalid_model_gets_its_whole_message(make, message):
    with pytest.raises(ParameterError) as info:
        make()
    assert str(info.value) == message


@pytest.mark.parametrize("make, field", [
    (lambda: FunctionModel(function="no_such_function"), "model.function"),
    (lambda: StateSpaceModel(transition="no_such_function", output=lambda x, xp: x[0]), "model.transition"),
    (lambda: StateSpaceModel(transition=lambda x, u, xp: [u], output="no_such_function"), "model.output"),
])
def test_an_unknown_function_name_is_reported_under_its_field(make, field):
    with pytest.raises(ConfigurationError) as info:
        make()
    assert str(info.value).startswith(field)


def test_a_registered_function_name_is_resolved_and_sizes_are_plain_ints():
    def first_order(y, u, xp):
        return 0.5 * y[0] + u[0]

    toolbox.register(first_order, name="_test_first_order")
    try:
        model = FunctionModel(function="_test_first_order", output_lags=np.int64(2), input_lags=np.int64(1),
                              delay=np.int64(1))
    finally:
        toolbox.registry.unregister("function", "_test_first_order")
    assert model.function is first_order
    assert (type(model.output_lags), type(model.input_lags), type(model.delay)) == (int, int, int)
    assert (model.output_lags, model.input_lags, model.delay) == (2, 1, 1)
    assert type(PaperModel(switch_time=np.int64(300)).switch_time) is int


@pytest.mark.parametrize("switching", [False, True])
def test_the_paper_model_predicts_the_paper_plant(switching):
    """PaperModel's one-step prediction, evaluated numerically and as the traced CasADi
    function, is the plant's next output: the first regime up to the switch time and (with
    ``switching``) the second after it, from random histories."""
    from toolbox.controllers.nmpc.models import trace
    from toolbox.plants import PaperPlant

    switch, T = 20, 40
    model, plant = PaperModel(switching=switching, switch_time=switch), PaperPlant(switch_time=switch)
    f = trace(model)
    rng = np.random.default_rng(3)
    y, u = rng.uniform(-1.5, 1.5, (T + 2, 1)), rng.uniform(-1.0, 1.0, (T + 2, 1))
    for t in range(3, T + 1):
        ys, us = [y[t - i, 0] for i in range(model.output_lags)], [u[t - i, 0] for i in range(model.input_lags)]
        p = model.stage_parameters(np.array([t]))[0]
        expected = plant.step(t, y, u)[0] if switching or t <= switch else \
            PaperPlant.regime_one(y[t, 0], y[t - 1, 0], u[t, 0], u[t - 1, 0])
        assert model.equation(ys, us, list(p), np) == pytest.approx(expected, abs=1e-12)
        assert float(f(ys, us, p)) == pytest.approx(expected, abs=1e-12)


def test_a_static_gain_is_a_model_without_history():
    model = LTIModel(control.ss([], [], [], [[2.0]], True))
    a, b = model.coefficients
    assert a.size == 0 and b.tolist() == [2.0] and model.delay == 0
    assert model.equation([0.7], [0.25], [], np) == 0.5


def test_what_trace_rejects_is_named():
    from toolbox.controllers.nmpc.models import trace

    ss = StateSpaceModel(transition=lambda x, u, xp: [x[0] + u], output=lambda x, xp: x[0], nx=1)
    vector = FunctionModel(lambda y, u, xp: xp.vertcat(y[0], u[0]))
    untraceable = FunctionModel(lambda y, u, xp: xp.no_such_function(y[0]) + u[0])  # raises while tracing
    for model, allowed in [(ss, "a toolbox.controllers.nmpc.models.HistoryModel"),
                           (vector, "a scalar expression (got shape (2, 1))"),
                           (untraceable, "a model CasADi can trace (tracing failed: ")]:
        with pytest.raises(ParameterError) as info:
            trace(model)
        assert info.value.name == "model" and info.value.value is model
        assert info.value.allowed.startswith(allowed) and str(info.value).startswith("invalid model=")
    for delay, first in [(0, "u(t)"), (2, "u(t-2)")]:
        with pytest.raises(ParameterError) as info:
            trace(FunctionModel(lambda y, u, xp: 0.5 * y[0] + 0.0 * u[0] + u[1], output_lags=1, input_lags=2,
                                delay=delay))
        assert str(info.value).endswith(f": expected a model whose y(t+1) depends on {first} (declare a longer "
                                        "input delay if the input acts later)")
        assert info.value.name == "model" and "FunctionModel" in str(info.value)


def test_stage_parameters_have_one_row_per_time():
    """The base contract: shape (len(times), n_params), also for a model without parameters."""
    model = LTIModel(control.tf([0.5], [1.0, -0.9], True))
    assert model.stage_parameters(np.arange(4)).shape == (4, 0)
    assert PaperModel().stage_parameters(np.arange(3)).shape == (3, 0)
    switching = PaperModel(switching=True, switch_time=1).stage_parameters(np.arange(4))
    assert switching.dtype == float and switching.tolist() == [[0.0], [0.0], [1.0], [1.0]]  # regime two after t = 1


def test_a_high_gain_system_keeps_its_delay():
    """The numerator's round-off (9e-16 here) is judged against its largest coefficient (1e6),
    not an absolute 1e-12: y(t+1) depends on u(t-1), not on a round-off term in u(t)."""
    model = LTIModel(control.tf([1e6], [1.0, -0.5, 0.06], True))
    a, b = model.coefficients
    assert model.delay == 1
    np.testing.assert_allclose(a, [-0.5, 0.06], rtol=1e-12)
    np.testing.assert_allclose(b, [1e6], rtol=1e-12)


def test_lti_models_are_equal_only_with_the_same_delay_and_coefficients():
    base = LTIModel(control.tf([0.5], [1.0, -0.9], True))
    assert base == LTIModel(control.tf([0.5], [1.0, -0.9], True))
    for other in (control.tf([0.5], [1.0, -0.8], True),       # another a
                  control.tf([0.4], [1.0, -0.9], True),       # another b
                  control.tf([0.5], [1.0, -0.9, 0.0], True)):  # one more step of delay
        assert base != LTIModel(other)


def test_the_former_names_of_the_history_lengths_still_work_and_say_the_new_ones():
    with pytest.warns(DeprecationWarning) as record:
        model = FunctionModel(lambda y, u, xp: 0.5 * y[0] + 0.2 * y[1] + u[0], ny=2, nu=1)
    names = [str(w.message).split(" is deprecated")[0] for w in record]
    assert names == ["FunctionModel(ny=...)", "FunctionModel(nu=...)"]
    assert "now output_lags=" in str(record[0].message) and "now input_lags=" in str(record[1].message)
    assert (model.output_lags, model.input_lags, model.n_outputs, model.n_inputs) == (2, 1, 1, 1)
    with pytest.warns(DeprecationWarning, match=r"nu=\.\.\.\) is deprecated.*now input_lags="):
        FunctionModel(lambda y, u, xp: u[0] + u[1], nu=2)
    with pytest.warns(DeprecationWarning, match=r"FunctionModel.ny is deprecated.*now output_lags"):
        assert model.ny == 2
    with pytest.warns(DeprecationWarning), pytest.raises(ParameterError, match=r"invalid model.ny=0: expected an "
                                                                                r"integer >= 1"):
        FunctionModel(function=abs, ny=0)
    assert {"ny", "nu"}.isdisjoint(vars(model)) and "output_lags" in {f.name for f in dataclasses.fields(model)}


def test_a_history_model_written_with_the_former_names_is_read_through_them():
    from toolbox.controllers.nmpc.models import HistoryModel, history_lengths

    class Old(HistoryModel):
        ny, nu = 2, 1

        def equation(self, y, u, p, xp):
            return 0.5 * y[0] + 0.1 * y[1] + u[0]

    with pytest.warns(DeprecationWarning, match="declares ny and nu: name them output_lags and input_lags"):
        assert history_lengths(Old()) == (2, 1)
    assert history_lengths(PaperModel()) == (2, 2)


def test_a_study_file_with_the_former_keys_still_builds_and_warns():
    from toolbox.serialization import from_dict

    with pytest.warns(DeprecationWarning) as record:
        model = from_dict({"kind": "FunctionModel", "function": abs, "ny": 2, "nu": 1})
    assert ["now output_lags=" in str(w.message) for w in record] == [True, False]
    assert (model.output_lags, model.input_lags) == (2, 1)
