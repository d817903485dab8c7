"""The shared checks of toolbox.validation: ranges that are never printed empty, window
lengths and sizes refused with the memory they would take."""

import pytest

import toolbox.validation as validation
from toolbox.errors import ParameterError
from toolbox.validation import MAX_WINDOW, check_int, check_memory, check_window, format_bytes


@pytest.mark.parametrize("kw, value, allowed", [
    (dict(low=1, high=5), 6, "an integer in [1, 5]"),
    (dict(low=2, high=2), 1, "an integer in [2, 2]"),
    (dict(low=1), 0, "an integer >= 1"),
    (dict(high=3), 4, "an integer <= 3"),
    (dict(), 1.5, "an integer"),
])
def test_check_int_says_the_range(kw, value, allowed):
    with pytest.raises(ParameterError) as err:
        check_int("n", value, **kw)
    assert err.value.name == "n" and err.value.allowed == allowed
    assert str(err.value) == f"invalid n={value!r}: expected {allowed}"


def test_check_int_never_prints_an_empty_range():
    # A bound set by another parameter that is too small is that parameter's error: the caller checks it first.
    with pytest.raises(ValueError, match=r"check_int\('first_step'\): the range \[2, 1\] is empty") as err:
        check_int("first_step", 5, low=2, high=1)
    assert not isinstance(err.value, ParameterError)


def test_a_window_above_the_cap_names_the_cap_and_the_memory():
    assert check_window("L", MAX_WINDOW) == MAX_WINDOW
    with pytest.raises(ParameterError) as err:
        check_window("L", 10**9, per_step="the estimate it records")
    assert err.value.name == "L" and err.value.value == 10**9
    assert str(err.value) == ("invalid L=1000000000: expected an integer in [1, 1000] (the estimate it records has "
                              "this length: at L = 1000000000 that is 7.5 GiB per realization and step)")
    with pytest.raises(ParameterError, match=r"expected an integer >= 1$"):
        check_window("N", 0)
    with pytest.raises(ParameterError, match=r"expected an integer in \[1, 1000\] \(a window length"):
        check_window("N", 1001)


def test_check_memory_gives_both_figures_and_what_to_lower(monkeypatch):
    monkeypatch.setattr(validation, "machine_memory", lambda: 4 * 2**30)
    check_memory("steps", 10, 4 * 2**30, "a run", "steps")  # exactly the memory: accepted
    with pytest.raises(ParameterError) as err:
        check_memory("steps", 10**12, 3 * 2**40, "2 realizations × 10^12 steps", "steps or seeds")
    assert err.value.name == "steps"
    assert err.value.allowed == ("a size that fits in memory: 2 realizations × 10^12 steps would take at least "
                                 "3.0 TiB, more than this machine's 4.0 GiB; lower steps or seeds")
    monkeypatch.setattr(validation, "machine_memory", lambda: None)  # unknown: nothing is refused
    check_memory("steps", 10**12, 3 * 2**40, "a run", "steps")


def test_the_machine_memory_is_known_here_and_positive():
    memory = validation.machine_memory()
    assert memory is None or memory > 2**20


@pytest.mark.parametrize("nbytes, text", [(0, "0 bytes"), (1023, "1023 bytes"), (1024, "1.0 KiB"),
                                          (1.5 * 2**30, "1.5 GiB"), (2**60, "1024.0 PiB")])
def test_format_bytes(nbytes, text):
    assert format_bytes(nbytes) == text


def test_shape_text_writes_a_shape_as_python_writes_a_tuple_of_plain_integers():
    """Error messages name shapes as ``(3,)`` and ``(2, 3)``, also for NumPy integers
    (whose tuple repr is ``(np.int64(3),)`` under NumPy 2)."""
    import numpy as np

    from toolbox.validation import shape_text

    assert shape_text((3,)) == "(3,)"
    assert shape_text((2, 3)) == "(2, 3)"
    assert shape_text((np.int64(4),)) == "(4,)"
    assert shape_text((np.int64(2), np.int64(5))) == "(2, 5)"
