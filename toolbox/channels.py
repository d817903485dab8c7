"""Per-channel parameters: checking a number or one value per channel, a matrix per plant.

A law or a network part for a plant with ``ny`` outputs and ``nu`` inputs takes many
of its parameters either as one number (the same on every channel) or as one value per
channel; an initial estimate of the pseudo-Jacobian matrix as a number (that number on
the diagonal of a square plant) or an ``ny × nu`` matrix. These functions check both
forms once, at the start of a run, and name the parameter and the expected shape.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError

__all__ = ["channel_values", "channel_matrix", "require_square", "channel_parameter"]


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


def channel_parameter(name: str, value, **limits) -> float | tuple[float, ...]:
    """A parameter given as a number or one number per channel, each checked against ``limits``
    (the keywords of :func:`toolbox.validation.check_real`), before the channel count is known.

    Returns the float, or a tuple of floats (plain data, hashable) whose length
    :func:`channel_values` checks once the plant's channels are known.

    Raises
    ------
    ParameterError
        Not a number or a flat sequence of numbers, or a value outside ``limits``.
    """
    from .validation import check_real

    if np.ndim(value) == 0:
        return check_real(name, value, **limits)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number or a sequence of them, one per channel") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ParameterError(name, value, f"a real number or a flat sequence of them, one per channel; got shape "
                                          f"{arr.shape}")
    return tuple(check_real(f"{name}[{i}]", float(v), **limits) for i, v in enumerate(arr))
