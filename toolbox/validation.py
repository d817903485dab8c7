"""Small checks shared by every configuration dataclass.

Each helper raises :class:`toolbox.errors.ParameterError` naming the parameter.
They return the value converted to the expected Python type so dataclass
``__post_init__`` methods can normalise their fields in one line.
"""

from __future__ import annotations

import functools
import math
import numbers
import os

import numpy as np

from .errors import ParameterError

__all__ = ["check_real", "check_int", "check_choice", "check_vector", "set_field", "check_window", "MAX_WINDOW",
           "machine_memory", "check_memory", "format_bytes", "shape_text"]

#: The largest window length a law accepts (a linearization length, a prediction
#: horizon, an AR order): a law keeps vectors of it per realization, and records or
#: matrices of it per step, so a mistyped exponent (``L = 10**9``) would exhaust the
#: memory before the first step instead of failing here.
MAX_WINDOW = 1000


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
    """Return ``value`` as an int after checking ``low <= value <= high``.

    Raises
    ------
    ParameterError
        ``value`` is not an integer in the range (the message gives the range).
    ValueError
        ``low > high``: no value could pass, and the message could only print an empty
        range; a caller whose bound comes from another parameter checks that one first.
    """
    if low is not None and high is not None and low > high:
        raise ValueError(f"check_int({name!r}): the range [{low}, {high}] is empty; check the parameter that "
                         "sets the bound first")
    if low is not None and high is not None:
        allowed = f"an integer in [{low}, {high}]"
    else:
        allowed = "an integer" + (f" >= {low}" if low is not None else "") + (f" <= {high}" if high is not None else "")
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


def check_window(name: str, value: object, *, low: int = 1, per_step: str | None = None) -> int:
    """Return ``value`` as an int after checking ``low <= value <= MAX_WINDOW``.

    ``per_step`` names what the law keeps of this length for every realization and
    step (``"the pseudo-gradient estimate it records"``); the message of a value above
    :data:`MAX_WINDOW` then gives the memory that takes.
    """
    v = check_int(name, value, low=low)
    if v > MAX_WINDOW:
        why = (f"{per_step} has this length: at {name} = {v} that is {format_bytes(8 * v)} per realization and step"
               if per_step else "a window length; a longer one would exhaust the memory")
        raise ParameterError(name, value, f"an integer in [{low}, {MAX_WINDOW}] ({why})")
    return v


@functools.cache
def machine_memory() -> int | None:
    """The memory this process may use, in bytes: the physical memory, or a smaller
    control-group limit (a container); ``None`` where neither can be read."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):  # not a POSIX system
        total = None
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as f:
                limit = int(f.read().strip())
        except (OSError, ValueError):  # absent, or "max"
            continue
        total = limit if total is None else min(total, limit)
    return total if total and total > 0 else None


def check_memory(name: str, value: object, nbytes: float, what: str, change: str) -> None:
    """Refuse a size whose arrays would not fit in :func:`machine_memory`.

    Parameters
    ----------
    name, value : str, object
        The parameter to blame and its value.
    nbytes : float
        The bytes the run would allocate (a lower bound).
    what : str
        What needs them (``"2 realizations × 1000001 steps"``).
    change : str
        What to lower (``"steps or the number of seeds"``).

    Raises
    ------
    ParameterError
        ``nbytes`` exceeds the machine's memory; the message gives both figures.
    """
    limit = machine_memory()
    if limit is not None and nbytes > limit:
        raise ParameterError(name, value, f"a size that fits in memory: {what} would take at least "
                                          f"{format_bytes(nbytes)}, more than this machine's {format_bytes(limit)}; "
                                          f"lower {change}")


def format_bytes(nbytes: float) -> str:
    """``nbytes`` in binary units (``"7.3 TiB"``)."""
    units = ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB")
    i = 0
    while nbytes >= 1024 and i < len(units) - 1:
        nbytes /= 1024
        i += 1
    return f"{nbytes:.0f} bytes" if i == 0 else f"{nbytes:.1f} {units[i]}"


def shape_text(shape: tuple[int, ...]) -> str:
    """An array shape as Python writes a tuple, ``(3,)`` or ``(2, 3)``, whatever the integer
    type of its entries (NumPy 2 writes ``np.int64(3)`` in a tuple's repr)."""
    return f"({int(shape[0])},)" if len(shape) == 1 else str(tuple(int(n) for n in shape))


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
