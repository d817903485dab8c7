"""Small direct checks of the history models' tracing and former names
(toolbox/controllers/nmpc/models.py).

A model of several inputs or outputs is traced with each sample's channels as a list and
its result stacked one row per output; a result of the wrong size is refused with what
was expected; the former keys ``ny``/``nu`` of a FunctionModel warn with what they now
mean; a model that declares ``output_lags`` is read through them whatever else it has.
"""

import re
import warnings

import numpy as np
import pytest

from toolbox.controllers.nmpc.models import FunctionModel, HistoryModel, history_lengths, trace
from toolbox.errors import ParameterError


def test_a_model_of_two_inputs_is_traced_with_each_samples_channels():
    model = FunctionModel(lambda y, u, xp: 0.5 * y[0] + u[0][0] - 2.0 * u[1][1], input_lags=2, n_inputs=2)
    f = trace(model)
    # u holds u(t) = (3, 4) then u(t-1) = (5, 7), each sample's channels consecutive.
    assert float(f([2.0], [3.0, 4.0, 5.0, 7.0], [])) == 0.5 * 2.0 + 3.0 - 2.0 * 7.0


def test_a_model_of_two_outputs_is_stacked_one_row_per_output():
    model = FunctionModel(lambda y, u, xp: [y[0][1] + u[0], y[0][0] - u[0]], n_outputs=2)
    out = np.asarray(trace(model)([1.0, 10.0], [0.5], [])).ravel()
    np.testing.assert_array_equal(out, [10.5, 0.5])


@pytest.mark.parametrize("outputs, returned, what", [
    (2, lambda y, u, xp: y[0][0] + u[0], "2 values, one per output (n_outputs) (got shape (1, 1))"),
    (1, lambda y, u, xp: [y[0] + u[0], u[0]], "a scalar expression (got shape (2, 1))"),
])
def test_a_result_of_the_wrong_size_says_what_was_expected(outputs, returned, what):
    model = FunctionModel(returned, n_outputs=outputs)
    with pytest.raises(ParameterError) as err:
        trace(model)
    assert err.value.name == "model" and str(err.value).endswith(f": expected {what}")


@pytest.mark.parametrize("old, new, meaning", [("ny", "output_lags", "outputs"), ("nu", "input_lags", "inputs")])
def test_a_former_key_warns_with_what_it_now_means(old, new, meaning):
    message = (f"FunctionModel({old}=...) is deprecated: it is the number of past {meaning} the model reads, "
               f"now {new}= (the channels are n_outputs= and n_inputs=)")
    with pytest.warns(DeprecationWarning, match="^" + re.escape(message) + "$"):
        model = FunctionModel(lambda y, u, xp: y[0] + u[0], **{old: 2})
    assert getattr(model, new) == 2


def test_a_model_that_declares_output_lags_is_read_through_them():
    """An attribute ``ny`` of its own (a channel count, say) does not make it a model of the
    former names when it declares ``output_lags`` and ``input_lags``."""

    class Declared(HistoryModel):
        ny = 5
        nu = 4
        output_lags = 2
        input_lags = 3

        def equation(self, y, u, p, xp):
            return y[0] + u[0]

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert history_lengths(Declared()) == (2, 3)


def test_a_model_with_lags_as_fields_of_its_own_is_read_through_them():
    """Lags as dataclass fields without defaults live on the instance, not the class: they
    still decide, beside a class attribute ``ny``."""
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class Fields(HistoryModel):
        output_lags: int
        input_lags: int
        ny = 5
        nu = 4

        def equation(self, y, u, p, xp):
            return y[0] + u[0]

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert history_lengths(Fields(2, 3)) == (2, 3)


def test_a_model_of_the_former_names_warns_once_from_any_module():
    """The former-names warning, whole, shares one registry wherever it comes from: the same
    model read again from another module (a study or a grid building the law anew) does not
    warn again under the "once" action, where each module's own registry would warn once
    per module."""

    class FormerNamesOnce(HistoryModel):  # a class name no other test uses: its message is its own
        ny, nu = 2, 1

        def equation(self, y, u, p, xp):
            return 0.5 * y[0] + u[0]

    other_module = {"__name__": "another_users_module", "history_lengths": history_lengths,
                    "model": FormerNamesOnce()}
    with warnings.catch_warnings(record=True) as caught:
        warnings.filterwarnings("once", category=DeprecationWarning)
        assert history_lengths(FormerNamesOnce()) == (2, 1)
        exec(compile("lengths = history_lengths(model)", "another_users_module.py", "exec"), other_module)
        assert history_lengths(FormerNamesOnce()) == (2, 1)
    assert other_module["lengths"] == (2, 1)
    shown = [str(w.message) for w in caught if "FormerNamesOnce" in str(w.message)]
    assert shown == ["FormerNamesOnce declares ny and nu: name them output_lags and input_lags (ny and nu are "
                     "deprecated there: they read as channel counts)"]


def test_a_model_that_declares_neither_lags_nor_former_names_is_not_told_to_rename_them():
    """A history model with neither ``output_lags`` nor ``ny`` of its own (only HistoryModel's
    deprecated property) fails on the missing ``output_lags``, without the former-names
    warning: it does not declare ``ny`` and ``nu``."""

    class Undeclared(HistoryModel):
        def equation(self, y, u, p, xp):
            return y[0] + u[0]

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(AttributeError, match="output_lags"):
            history_lengths(Undeclared())
    assert [str(w.message) for w in caught] == []
