"""Errors cross process boundaries intact: a worker's ParameterError reaches the caller
as itself, not as joblib's BrokenProcessPool."""

import functools
import pickle

import pytest

from toolbox.errors import ConfigurationError, ParameterError
from toolbox.validation import check_int


def test_parameter_error_survives_pickling():
    err = ParameterError("lam", -1.0, "> 0")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ParameterError
    assert (back.name, back.value, back.allowed, str(back)) == ("lam", -1.0, "> 0", str(err))


def test_parameter_error_with_an_unpicklable_value_keeps_its_message():
    err = ParameterError("model.function", lambda y: y, "a registered function")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.name == "model.function"


def test_configuration_error_survives_pickling():
    back = pickle.loads(pickle.dumps(ConfigurationError("study: no scenarios")))
    assert type(back) is ConfigurationError and str(back) == "study: no scenarios"


def test_a_worker_side_parameter_error_reaches_the_caller_on_joblib():
    pytest.importorskip("joblib")
    from toolbox.studies.backends import run_tasks

    fail = functools.partial(check_int, "workers", low=1)
    with pytest.raises(ParameterError, match=r"invalid workers=0: expected an integer >= 1"):
        list(run_tasks(fail, [3, 0], backend="joblib", workers=2))


def test_an_unbounded_real_says_only_what_it_expects():
    from toolbox.validation import check_real

    with pytest.raises(ParameterError) as err:
        check_real("offset", float("nan"))
    assert err.value.allowed == "a finite real number"
    with pytest.raises(ParameterError) as err:
        check_real("offset", "x")
    assert err.value.allowed == "a real number"
    with pytest.raises(ParameterError) as err:
        check_real("mu", float("nan"), low=0.0, low_open=True)
    assert err.value.allowed == "a finite real number > 0"
