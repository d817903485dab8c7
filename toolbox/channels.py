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
from .validation import check_real

__all__ = ["channel_values", "channel_matrix", "require_square", "per_channel_field"]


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


def per_channel_field(name: str, value, **bounds) -> float | tuple[float, ...]:
    """Check a parameter given as one number or one per channel, before the channel count
    is known (a law's ``__post_init__``); :func:`channel_values` checks the length at the start.

    Parameters
    ----------
    name : str
        The parameter, for the message.
    value : float or sequence of float
    **bounds
        The range of every entry, as :func:`toolbox.validation.check_real` takes it
        (``low=0.0, low_open=True``, ``allow_inf=True``, ...).

    Returns
    -------
    float or tuple of float
        A number stays a number (a single-channel law's field keeps its type); a
        sequence becomes a tuple (a frozen dataclass's field stays hashable).

    Raises
    ------
    ParameterError
        Not a number nor a flat sequence of numbers, an empty sequence, or an entry out of range.
    """
    if np.ndim(value) == 0:
        return check_real(name, value, **bounds)
    try:
        entries = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number or a flat sequence of them (one per channel)") from None
    if not entries:
        raise ParameterError(name, value, "a real number or a non-empty sequence of them (one per channel)")
    for i, v in enumerate(entries):
        check_real(f"{name}[{i}]", v, **bounds)
    return tuple(entries)
