"""The shared checks of toolbox.validation one by one: every interval check_real can state
with its whole message and its ends (closed ends accepted, open ends refused), the
defaults of its flags, check_choice and check_vector with their whole messages and the
values they return, and the units of format_bytes. Every configuration class words its
errors through these helpers, so a user reads exactly these texts. Then the errors they
raise (toolbox/errors.py): what crosses a process boundary, a contract error's list, and
which frames a warning is attributed past.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

import toolbox.validation as validation
from toolbox.errors import DeprecatedNameWarning, ParameterError
from toolbox.validation import check_choice, check_int, check_memory, check_real, check_vector, format_bytes

INF = math.inf


def _refusal(check, *args, **kw) -> ParameterError:
    with pytest.raises(ParameterError) as err:
        check(*args, **kw)
    return err.value


@pytest.mark.parametrize("kw, value, allowed", [
    (dict(low=0.0), -0.5, ">= 0"),
    (dict(low=0.0, low_open=True), 0.0, "> 0"),
    (dict(high=1.0), 1.5, "<= 1"),
    (dict(high=1.0, high_open=True), 1.0, "< 1"),
    (dict(low=0.0, high=1.0), 2.0, "in [0, 1]"),
    (dict(low=0.0, high=1.0, low_open=True), 0.0, "in (0, 1]"),
    (dict(low=0.0, high=1.0, high_open=True), 1.0, "in [0, 1)"),
    (dict(low=0.0, high=1.0, low_open=True, high_open=True), 1.0, "in (0, 1)"),
    (dict(low=-1.0, nonzero=True), 0.0, ">= -1 and nonzero"),
    (dict(high=2.5, nonzero=True), 0.0, "<= 2.5 and nonzero"),
    (dict(nonzero=True), 0.0, "a nonzero real number"),
])
def test_check_real_states_the_interval_it_refuses_a_value_outside_of(kw, value, allowed):
    """Each combination of ends, openness and ``nonzero`` has its own text (``[`` or ``(``,
    ``>=`` or ``>``, ``and nonzero``); the value refused is one just outside it."""
    err = _refusal(check_real, "gain", value, **kw)
    assert (err.name, err.value, err.allowed) == ("gain", value, allowed)
    assert str(err) == f"invalid gain={value!r}: expected {allowed}"


@pytest.mark.parametrize("kw, real, finite", [
    (dict(), "a real number", "a finite real number"),
    (dict(nonzero=True), "a nonzero real number", "a finite nonzero real number"),
    (dict(low=0.0, low_open=True), "a real number > 0", "a finite real number > 0"),
    (dict(low=0.0, high=1.0, high_open=True), "a real number in [0, 1)", "a finite real number in [0, 1)"),
])
def test_check_real_says_what_it_expects_of_a_non_number_and_of_a_non_finite_one(kw, real, finite):
    """A string or a boolean is not "a real number ..."; NaN and (by default) infinity are
    not "a finite real number ..."; the interval is said once, never "a real number any
    real number"."""
    for value in ("1.0", True):
        err = _refusal(check_real, "gain", value, **kw)
        assert (err.name, err.value, err.allowed) == ("gain", value, real)
    for value in (math.nan, INF, -INF):
        err = _refusal(check_real, "gain", value, **kw)
        assert (err.name, err.allowed) == ("gain", finite)
        assert str(err) == f"invalid gain={value!r}: expected {finite}"


def test_check_real_accepts_its_closed_ends_and_values_inside_its_open_ones():
    """Without ``low_open``/``high_open`` the ends themselves pass (the default is a closed
    interval); with them, a value just inside passes. The value comes back as a float."""
    assert check_real("gain", 0, low=0.0) == 0.0 and type(check_real("gain", 0, low=0.0)) is float
    assert check_real("gain", 1.0, high=1.0) == 1.0
    assert check_real("gain", 0.0, low=0.0, high=1.0) == 0.0
    assert check_real("gain", 1.0, low=0.0, high=1.0) == 1.0
    assert check_real("gain", 0.5, high=1.0, high_open=True) == 0.5
    assert check_real("gain", 1e-300, low=0.0, low_open=True) == 1e-300
    assert check_real("gain", np.float32(0.25), low=0.0, high=1.0, low_open=True, high_open=True) == 0.25
    assert check_real("gain", -3.0, nonzero=True) == -3.0


def test_check_real_takes_an_infinity_only_when_allowed_and_still_checks_its_side():
    """``allow_inf`` is off by default; with it, +inf passes an interval unbounded above and
    -inf is still refused by a lower end."""
    assert _refusal(check_real, "q", INF, low=0.0).allowed == "a finite real number >= 0"
    assert check_real("q", INF, low=0.0, allow_inf=True) == INF
    err = _refusal(check_real, "q", -INF, low=0.0, allow_inf=True)
    assert str(err) == "invalid q=-inf: expected >= 0"
    assert _refusal(check_real, "q", math.nan, allow_inf=True).allowed == "a finite real number"


def test_check_int_refuses_an_empty_range_with_its_whole_message():
    """The message names the check, the empty range and what to do."""
    with pytest.raises(ValueError) as err:
        check_int("first_step", 5, low=2, high=1)
    assert str(err.value) == ("check_int('first_step'): the range [2, 1] is empty; check the parameter that sets "
                              "the bound first")


def test_check_choice_lists_the_choices_in_their_order():
    """The message lists every choice as Python writes it, in the caller's order; a valid
    value comes back unchanged."""
    assert check_choice("coding", "plain", ("encoder", "plain")) == "plain"
    err = _refusal(check_choice, "coding", "Plain", ("encoder", "plain", "none"))
    assert (err.name, err.value) == ("coding", "Plain")
    assert str(err) == "invalid coding='Plain': expected one of 'encoder', 'plain', 'none'"


def test_check_vector_returns_a_tuple_of_floats_and_takes_a_number_as_one_entry():
    """A list of integers, an array, a single number: a tuple of Python floats."""
    out = check_vector("rho", [1, 2])
    assert out == (1.0, 2.0) and all(type(v) is float for v in out)
    assert check_vector("rho", np.array([0.5, 0.25]), length=2) == (0.5, 0.25)
    assert check_vector("rho", 3) == (3.0,)
    assert check_vector("rho", np.float64(-1.5), length=1) == (-1.5,)


@pytest.mark.parametrize("value, allowed", [
    ("abc", "a sequence of real numbers"),
    ([[1.0, 2.0], [3.0]], "a sequence of real numbers"),
    ([1.0, "x"], "a sequence of real numbers"),
    ([[1.0, 2.0]], "a 1-D sequence of finite real numbers"),
    ([[1.0], [2.0]], "a 1-D sequence of finite real numbers"),
    ([1.0, math.nan], "a 1-D sequence of finite real numbers"),
    ([INF], "a 1-D sequence of finite real numbers"),
    (None, "a 1-D sequence of finite real numbers"),
])
def test_check_vector_refusals_get_their_whole_message(value, allowed):
    """Not numbers at all, not one-dimensional, or not finite: each its own text, naming
    the parameter and the value given."""
    err = _refusal(check_vector, "rho", value)
    assert err.name == "rho" and err.value is value and err.allowed == allowed
    assert str(err) == f"invalid rho={value!r}: expected {allowed}"


def test_check_vector_of_the_wrong_length_says_the_length():
    """A fixed length is checked after the entries."""
    err = _refusal(check_vector, "rho", (1.0, 2.0, 3.0), length=2)
    assert str(err) == "invalid rho=(1.0, 2.0, 3.0): expected a sequence of length 2"


def test_check_memory_names_the_value_it_refuses(monkeypatch):
    """The error carries the parameter's value as given, as every ParameterError does."""
    monkeypatch.setattr(validation, "machine_memory", lambda: 2**30)
    err = _refusal(check_memory, "steps", 10**9, 2**31, "a run", "steps")
    assert (err.name, err.value) == ("steps", 10**9)
    assert str(err).startswith("invalid steps=1000000000: expected a size that fits in memory: a run would take at "
                               "least 2.0 GiB, more than this machine's 1.0 GiB; lower steps")


@pytest.mark.parametrize("nbytes, text", [(5 * 2**20, "5.0 MiB"), (2**20 - 1, "1024.0 KiB"),
                                          (3.25 * 2**40, "3.2 TiB"), (2**50, "1.0 PiB")])
def test_format_bytes_names_each_binary_unit(nbytes, text):
    """Each power of 1024 has its unit, spelled as the IEC prefixes are."""
    assert format_bytes(nbytes) == text


# ------------------------------------------------------------- the errors these checks raise

def test_a_parameter_error_pickles_as_its_three_parts_and_an_unpicklable_value_as_its_repr():
    """What a worker process sends back: the name, the value (or, when the value cannot be
    pickled, a string whose repr is the value's repr) and the allowed range."""
    import pickle

    from toolbox.errors import _Repr

    err = ParameterError("lam", [1.0, 2.0], "> 0")
    assert err.__reduce__() == (ParameterError, ("lam", [1.0, 2.0], "> 0"))
    value = lambda y: y  # noqa: E731 - an unpicklable value
    cls, (name, sent, allowed) = ParameterError("model.f", value, "a registered function").__reduce__()
    assert (cls, name, allowed, type(sent)) == (ParameterError, "model.f", "a registered function", _Repr)
    assert repr(sent) == repr(value) and str(sent) == repr(value)
    back = pickle.loads(pickle.dumps(ParameterError("model.f", value, "a registered function")))
    assert str(back) == f"invalid model.f={value!r}: expected a registered function"


def test_a_contract_error_lists_every_breach_and_pickles_with_them():
    """One line per breach under a count; the list is the error's own copy."""
    import pickle

    from toolbox.errors import ContractError

    breaches = ["step returns shape (2,), expected (3,)", "start ignores ny"]
    err = ContractError("law MyLaw", breaches)
    breaches.append("later")
    assert str(err) == ("law MyLaw breaks the contract in 2 place(s):\n  - step returns shape (2,), expected (3,)\n"
                        "  - start ignores ny")
    assert err.violations == ["step returns shape (2,), expected (3,)", "start ignores ny"] and err.part == "law MyLaw"
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ContractError and (back.part, back.violations, str(back)) == (err.part, err.violations,
                                                                                      str(err))


def _code(filename: str, name: str = "f"):
    namespace: dict = {}
    exec(compile(f"def {name}():\n    pass\n", filename, "exec"), namespace)
    return namespace[name].__code__


def test_the_frames_a_warning_skips_are_the_toolboxs_generated_inits_and_frozen_modules():
    """A warning is attributed past the toolbox's own files (not a folder whose name only
    starts like the package's), the ``__init__`` dataclasses generates, and Python's frozen
    modules; a user's file and another ``<string>`` function are the user's."""
    from toolbox import errors

    package = errors._PACKAGE_DIR
    assert errors._internal(_code(os.path.join(package, "simulate.py")))
    assert errors._internal(_code(os.path.join(package, "plants", "base.py")))
    assert not errors._internal(_code(package + "_extra" + os.sep + "parts.py"))
    assert not errors._internal(_code(os.path.join(os.path.dirname(package), "my_parts.py")))
    assert errors._internal(_code("<string>", "__init__"))
    assert not errors._internal(_code("<string>", "step"))
    assert errors._internal(_code("<frozen runpy>"))
    assert not errors._internal(_code("<stdin>"))


def test_the_source_line_lookup_is_skipped_for_loaders_that_cannot_give_it():
    """``python -c`` (a built-in importer) and ``python -m module`` (the module's loader,
    whose name is not ``__main__``); a loader of the module's own name, or none, is asked."""
    import importlib.machinery

    from toolbox.errors import _source_lookup_fails

    assert _source_lookup_fails({"__loader__": importlib.machinery.BuiltinImporter, "__name__": "__main__"})
    assert _source_lookup_fails({"__loader__": importlib.machinery.FrozenImporter, "__name__": "__main__"})
    named = importlib.machinery.SourceFileLoader("my_parts", "/tmp/my_parts.py")
    assert _source_lookup_fails({"__loader__": named, "__name__": "__main__"})
    assert not _source_lookup_fails({"__loader__": named, "__name__": "my_parts"})
    assert not _source_lookup_fails({"__loader__": object(), "__name__": "__main__"})
    assert not _source_lookup_fails({"__name__": "x"})


def _warned(call) -> warnings.WarningMessage:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        call()
    assert len(caught) == 1
    return caught[0]


def test_a_warning_with_no_frame_outside_the_toolbox_is_placed_at_sys(monkeypatch):
    """With every frame the toolbox's own (as under ``python -m toolbox``), the warning is
    attributed to ``sys``, line 1, as warnings.warn does past the top of the stack; with
    ``once=True`` it is entered in the shared registry."""
    from toolbox import errors

    monkeypatch.setattr(errors, "_internal", lambda code: True)
    monkeypatch.setattr(errors, "_ONCE_REGISTRY", {})
    w = _warned(lambda: errors.warn_caller("no user frame", UserWarning, once=True))
    assert (str(w.message), w.category, w.filename, w.lineno) == ("no user frame", UserWarning, "sys", 1)
    assert ("no user frame", UserWarning, 1) in errors._ONCE_REGISTRY
    w = _warned(lambda: errors.warn_caller("no user frame either", DeprecatedNameWarning))
    assert (w.category, w.filename, w.lineno) == (DeprecatedNameWarning, "sys", 1)
    assert ("no user frame either", DeprecatedNameWarning, 1) not in errors._ONCE_REGISTRY


# The tests below read the frame warn_caller is called from: this file's, through the toolbox's
# own frames, as a user's line would be.

def test_a_warning_is_placed_at_the_line_that_called_into_the_toolbox():
    """Past the toolbox's frames (here BernoulliDoS's check of its old parameter name) to
    this file and line, under this module's name (so that a filter by module matches)."""
    from toolbox.errors import warn_caller
    from toolbox.network import BernoulliDoS

    line = _line() + 1
    w = _warned(lambda: BernoulliDoS(success_prob=0.5))
    assert (w.category, w.filename, w.lineno) == (DeprecatedNameWarning, __file__, line)
    line = _line() + 1
    w = _warned(lambda: warn_caller("direct", UserWarning))
    assert (w.filename, w.lineno) == (__file__, line)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.filterwarnings("error", module=__name__)
        with pytest.raises(UserWarning, match="^by module$"):
            warn_caller("by module", UserWarning)


def test_once_shares_one_registry_and_the_default_uses_the_callers():
    """``once=False`` (the default) enters the warning in the calling module's registry,
    ``once=True`` in the one shared by every caller."""
    from toolbox import errors

    registry = globals().setdefault("__warningregistry__", {})
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("default")
        line = _line() + 1
        errors.warn_caller("per module", UserWarning)
        assert ("per module", UserWarning, line) in registry
        assert ("per module", UserWarning, line) not in errors._ONCE_REGISTRY
        line = _line() + 1
        errors.warn_caller("shared", UserWarning, once=True)
        assert ("shared", UserWarning, line) in errors._ONCE_REGISTRY
        assert ("shared", UserWarning, line) not in registry


def test_a_warning_from_code_whose_loader_has_no_source_is_shown():
    """``python -c`` code (its loader the built-in importer): the warning is shown, under
    the module's name, at the line of the call."""
    import importlib.machinery

    from toolbox.errors import warn_caller

    namespace = {"__name__": "__main__", "__loader__": importlib.machinery.BuiltinImporter, "warn": warn_caller}
    exec(compile("def call():\n    warn('from -c', UserWarning)\n", "<string>", "exec"), namespace)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.filterwarnings("error", module="__main__")
        with pytest.raises(UserWarning, match="^from -c$"):
            namespace["call"]()


def _line() -> int:
    """The caller's line number."""
    import sys

    return sys._getframe(1).f_lineno
