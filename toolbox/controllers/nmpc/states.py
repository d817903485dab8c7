"""NMPC's terms on the model's state: hard and soft bounds, state weights, input scaling.

Parameters given per state (bounds, penalties, the state reference) are a number (the
same for every state), one number per state, or a mapping ``{state index: number}``
for chosen states (the others keep the default, e.g. no bound); a sequence of another
length than the model's ``nx`` or an index outside ``0 ... nx-1`` is a
:class:`~toolbox.errors.ParameterError`. These helpers check them once the model (and
so ``nx``) is known, in :class:`~toolbox.controllers.nmpc.law.NMPCLaw`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...errors import ParameterError
from ...validation import check_real

__all__ = ["STATE_FIELDS", "state_values", "as_state_array"]

#: The law's fields that act on the state, with their defaults (the default leaves the
#: problem as it is without them).
STATE_FIELDS = {"x_min": -math.inf, "x_max": math.inf, "x_soft_min": -math.inf, "x_soft_max": math.inf,
                "soft_penalty": 1.0, "q_x": 0.0, "x_ref": 0.0, "q_x_terminal": None, "x_scale": 1.0}


def state_values(name: str, value: Any, nx: int, default: float, **limits: Any) -> float | tuple[float, ...]:
    """``value`` checked as a number or one number per state (``limits`` as
    :func:`~toolbox.validation.check_real`'s); a mapping ``{index: number}`` becomes the
    ``nx`` numbers with ``default`` elsewhere.

    Raises
    ------
    ParameterError
        Naming ``name``: a wrong length, an index out of range, a value out of ``limits``.
    """
    if isinstance(value, Mapping):
        out = [default] * nx
        for key, v in value.items():
            if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or not 0 <= key < nx:
                raise ParameterError(f"{name} state index", key, f"an integer in 0 ... {nx - 1} (the model has "
                                                                 f"{nx} state(s))")
            out[int(key)] = check_real(f"{name}[{key}]", v, **limits)
        return tuple(out)
    if isinstance(value, (str, bytes)) or np.ndim(value) == 0:
        return check_real(name, value, **limits)
    if np.ndim(value) != 1:
        raise ParameterError(name, value, f"a number, {nx} numbers (one per state) or a mapping {{state index: "
                                          f"number}}")
    values = list(value)
    if len(values) != nx:
        raise ParameterError(name, value, f"a number, {nx} numbers (one per state of the model, nx = {nx}) or a "
                                          f"mapping {{state index: number}}; got {len(values)}")
    return tuple(check_real(f"{name}[{i}]", v, **limits) for i, v in enumerate(values))


def as_state_array(value: Any, nx: int) -> np.ndarray:
    """A checked per-state value as ``nx`` floats."""
    return np.broadcast_to(np.asarray(value, dtype=float), (nx,)).copy()
