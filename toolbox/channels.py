"""Per-channel parameters: checking a number or one value per channel, a matrix per plant.

A law or a network part for a plant with ``ny`` outputs and ``nu`` inputs takes many
of its parameters either as one number (the same on every channel) or as one value per
channel; an initial estimate of the pseudo-Jacobian matrix as a number (that number on
the diagonal of a square plant) or an ``ny × nu`` matrix. These functions check both
forms once, at the start of a run, and name the parameter and the expected shape;
:func:`channel_field` checks such a parameter when a law is built, before the channel
count is known; :func:`loop_pairs` reads which output each loop of a decentralized law
reads and which input it drives.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import ParameterError

__all__ = ["channel_values", "channel_matrix", "require_square", "channel_field", "loop_pairs"]


def channel_values(name: str, value, count: int, *, what: str = "channel") -> np.ndarray:
    """``value`` as one float per channel, shape ``(count,)``.

    Parameters
    ----------
    name : str
        The parameter, for the message.
    value : float or sequence of float
        One number for every channel, or ``count`` numbers.
    count : int
        The number of channels.
    what : str
        What a channel is, for the message (``"output channel"``, ``"input"``).

    Raises
    ------
    ParameterError
        Not real numbers, or a sequence of another length.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"a real number or one per {what} ({count})") from None
    if arr.ndim == 0:
        return np.full(count, float(arr))
    if arr.shape != (count,):
        raise ParameterError(name, value, f"a real number or a sequence of {count} (one per {what}), "
                                          f"shape ({count},); got shape {arr.shape}")
    return arr.copy()


def channel_matrix(name: str, value, ny: int, nu: int) -> np.ndarray:
    """``value`` as an ``ny × nu`` matrix: a number on the diagonal of a square plant's
    matrix (zeros elsewhere), or the matrix itself.

    Raises
    ------
    ParameterError
        Not real numbers, a number for a non-square plant, or a matrix of another shape.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"a real number or a {ny} × {nu} matrix") from None
    if arr.ndim == 0:
        if ny != nu:
            raise ParameterError(name, value, f"a {ny} × {nu} matrix (a number fills the diagonal of a square "
                                              "plant's matrix only)")
        return float(arr) * np.eye(ny)
    if arr.shape != (ny, nu):
        raise ParameterError(name, value, f"a real number or a {ny} × {nu} matrix (outputs × inputs), shape "
                                          f"({ny}, {nu}); got shape {arr.shape}")
    return arr.copy()


def require_square(law: str, ny: int, nu: int) -> None:
    """Refuse a non-square plant for a law that needs as many inputs as outputs.

    Raises
    ------
    ParameterError
        Naming the plant's channels and the law.
    """
    if ny != nu:
        raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                             f"as many inputs as outputs: {law} needs a square plant")


def channel_field(name: str, value, check: Callable[[str, object], float]) -> float | tuple[float, ...]:
    """A per-channel parameter in its stored form: a float, or a tuple of floats, one per channel.

    Each number goes through ``check(name, number)`` (a :func:`~toolbox.validation.check_real`
    with its bounds); a sequence (a list, a tuple, an array: what a study file or a
    caller gives) becomes a tuple, so that a law built from a file equals the law it
    was written from. How many values there must be is checked against the plant's
    channels later (:func:`channel_values`).

    Raises
    ------
    ParameterError
        A number ``check`` refuses, or an empty sequence.
    """
    try:
        ndim = 0 if isinstance(value, (str, bytes)) else np.ndim(value)
    except ValueError:  # a ragged nesting
        ndim = 2
    if ndim == 0:
        return check(name, value)
    if ndim != 1 or len(value) == 0:
        raise ParameterError(name, value, "a real number or a non-empty sequence of them (one per channel)")
    return tuple(check(name, item) for item in value)


def loop_pairs(pairing) -> tuple[list[tuple[int, int]], tuple] | None:
    """The ``(output, input)`` pairs of a decentralized law's loops, and the pairing's stored form.

    A pairing is one input index per output (``[1, 0]``: output 0 with input 1, output
    1 with input 0) or one ``(output, input)`` pair per loop (``[[0, 1], [1, 0]]``),
    each output and each input in at most one loop. The stored form is the same as
    tuples of ints (what a study file reads back). Whether the indices exist is the
    plant's to say, later.

    Returns
    -------
    tuple or None
        ``(pairs, stored)``; ``None`` for ``pairing = None`` (none given).

    Raises
    ------
    ParameterError
        Naming ``pairing``: not a non-empty sequence of indices >= 0 or of pairs of
        them, or an output or an input in two loops.
    """
    if pairing is None:
        return None
    allowed = ("one input index per output (pairing = [1, 0]) or one (output, input) pair per loop "
               "(pairing = [[0, 1], [1, 0]]), each output and each input in at most one loop")
    items = list(pairing) if isinstance(pairing, (list, tuple, np.ndarray)) else None
    if not items:
        raise ParameterError("pairing", pairing, allowed)

    def index(value: object) -> int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ParameterError("pairing", pairing, allowed)
        return int(value)

    if all(isinstance(item, (list, tuple, np.ndarray)) for item in items):
        if any(len(item) != 2 for item in items):
            raise ParameterError("pairing", pairing, allowed)
        pairs = [(index(o), index(i)) for o, i in items]
        stored: tuple = tuple(pairs)
    else:
        pairs = [(k, index(i)) for k, i in enumerate(items)]
        stored = tuple(i for _, i in pairs)
    for side in (0, 1):
        seen = [p[side] for p in pairs]
        if len(set(seen)) != len(seen):
            raise ParameterError("pairing", pairing, allowed)
    return pairs, stored
