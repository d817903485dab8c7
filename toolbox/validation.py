"""Small checks shared by every configuration dataclass.

Each helper raises :class:`toolbox.errors.ParameterError` naming the parameter.
They return the value converted to the expected Python type so dataclass
``__post_init__`` methods can normalise their fields in one line.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ParameterError

__all__ = ["check_real", "check_int", "check_choice", "check_vector", "set_field"]


def check_real(
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
    nonzero: bool = False,
) -> float:
    """Return ``value`` as a float after checking it lies in the given interval.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : object
        Candidate value; booleans are rejected.
    low, high : float, optional
        Interval ends (``None``: unbounded on that side).
    low_open, high_open : bool
        Whether the corresponding end is excluded.
    allow_inf : bool
        Accept ``+inf``/``-inf`` (e.g. an unbounded quantizer).
    nonzero : bool
        Reject exactly zero.
    """
    allowed = _interval_text(low, high, low_open, high_open, nonzero)
    if allowed == "any real number":  # not "a real number any real number"
        real, finite = "a real number", "a finite real number"
    elif allowed == "a nonzero real number":
        real, finite = allowed, "a finite nonzero real number"
    else:
        real, finite = f"a real number {allowed}", f"a finite real number {allowed}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, real)
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ParameterError(name, value, finite)
    if low is not None and (x < low or (low_open and x == low)):
        raise ParameterError(name, value, allowed)
    if high is not None and (x > high or (high_open and x == high)):
        raise ParameterError(name, value, allowed)
    if nonzero and x == 0.0:
        raise ParameterError(name, value, allowed)
    return x


def check_int(name: str, value: object, *, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an int after checking ``low <= value <= high``."""
    allowed = "an integer" + (f" >= {low}" if low is not None else "") + (
        f" <= {high}" if high is not None else ""
    )
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(name, value, allowed)
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ParameterError(name, value, allowed)
    return v


def check_choice(name: str, value: object, choices) -> str:
    """Return ``value`` if it is one of ``choices`` (strings)."""
    if value not in choices:
        raise ParameterError(name, value, "one of " + ", ".join(repr(c) for c in choices))
    return value


def check_vector(name: str, value: object, *, length: int | None = None) -> tuple[float, ...]:
    """Return ``value`` as a tuple of finite floats, optionally of a fixed length."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a sequence of real numbers") from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "a 1-D sequence of finite real numbers")
    if length is not None and arr.size != length:
        raise ParameterError(name, value, f"a sequence of length {length}")
    return tuple(float(v) for v in arr)


def set_field(obj: object, name: str, value: object) -> None:
    """Assign a normalised value to a field of a frozen dataclass in ``__post_init__``."""
    object.__setattr__(obj, name, value)


def _interval_text(low, high, low_open, high_open, nonzero) -> str:
    if low is None and high is None:
        return "a nonzero real number" if nonzero else "any real number"
    if high is None:
        text = f"{'>' if low_open else '>='} {low:g}"
    elif low is None:
        text = f"{'<' if high_open else '<='} {high:g}"
    else:
        text = f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    return text + (" and nonzero" if nonzero else "")
