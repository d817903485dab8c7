"""Per-channel parameters: checking a number or one value per channel, a matrix per plant.

A law or a network part for a plant with ``ny`` outputs and ``nu`` inputs takes many
of its parameters either as one number (the same on every channel) or as one value per
channel; an initial estimate of the pseudo-Jacobian matrix as a number (that number on
the diagonal of a square plant) or an ``ny × nu`` matrix. These functions check both
forms once, at the start of a run, and name the parameter and the expected shape;
:func:`per_channel_field` checks such a parameter when a law is built, before the
channel count is known; :func:`loop_pairs` reads which output each loop of a
decentralized law reads and which input it drives.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .validation import check_real

__all__ = ["channel_values", "channel_matrix", "channel_weight", "require_square", "per_channel_field", "loop_pairs"]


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


def channel_weight(name: str, value, n: int, what: str, *, definite: bool) -> float | tuple:
    """A cost weight as plain data: a number, one per channel (``n``) or an ``n × n`` symmetric matrix.

    ``definite``: a number or each channel's weight > 0 and a matrix positive definite
    (else >= 0 and positive semidefinite).

    Raises
    ------
    ParameterError
        Naming ``name`` and the expected shape.
    """
    low = dict(low=0.0, low_open=definite)
    arr = np.asarray(value, dtype=float) if not isinstance(value, (str, bool)) and np.ndim(value) > 0 else None
    if arr is None:
        return check_real(name, value, **low)
    if arr.ndim == 1:
        return tuple(channel_values(name, tuple(check_real(f"{name}[{i}]", float(v), **low) for i, v in enumerate(arr)),
                                    n, what=what).tolist())
    kind = "positive definite" if definite else "positive semidefinite"
    if arr.shape != (n, n):
        raise ParameterError(name, value, f"a number, {n} weights (one per {what}) or a symmetric {kind} {n} × {n} "
                                          f"matrix; got shape {arr.shape}")
    eig = np.linalg.eigvalsh(arr) if np.all(np.isfinite(arr)) else np.array([-np.inf])
    if not np.array_equal(arr, arr.T) or (eig[0] <= 1e-12 * max(eig[-1], 0.0) if definite else eig[0] < -1e-12):
        raise ParameterError(name, value, f"a symmetric {kind} {n} × {n} matrix")
    return tuple(map(tuple, arr.tolist()))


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
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        return check_real(name, value, **bounds)
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return check_real(name, value.item(), **bounds)
    try:
        entries = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a real number or a flat sequence of them (one per channel)") from None
    if not entries:
        raise ParameterError(name, value, "a real number or a non-empty sequence of them (one per channel)")
    for i, v in enumerate(entries):
        check_real(f"{name}[{i}]", v, **bounds)
    return tuple(entries)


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
