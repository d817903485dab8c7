"""State-space realizations of python-control transfer functions, of one channel or several.

python-control converts a transfer-function matrix to state space only with the
optional Slycot library; :func:`state_space_form` realizes one without it, so that a
plant or a model given as a transfer-function matrix runs as the state-space system
the toolbox simulates and designs on.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import control

__all__ = ["state_space_form"]


def state_space_form(system: control.TransferFunction) -> control.StateSpace:
    """A state-space realization of a transfer function (what the plant simulates).

    A SISO transfer function, or any that python-control can convert, is
    ``control.ss(system)``. A transfer-function matrix that needs the optional Slycot
    library for that is realized here instead, element by element: each nonzero
    element ``G[l][j]`` is realized alone (``control.ss``), its states driven by input
    ``j`` and added into output ``l``, the blocks in row-major order of ``(l, j)``. The
    realization is exact (same transfer matrix) but not minimal: a common denominator
    of several elements appears once per element.
    """
    import control

    try:
        return control.ss(system)
    except control.ControlMIMONotImplemented:
        pass
    ny, nu = system.noutputs, system.ninputs
    blocks = []
    D = np.zeros((ny, nu))
    for out in range(ny):
        for inp in range(nu):
            element = control.ss(control.tf(system.num[out][inp], system.den[out][inp], system.dt))
            D[out, inp] = float(np.asarray(element.D).reshape(-1)[0])
            if element.nstates:
                blocks.append((out, inp, *(np.asarray(m, dtype=float) for m in (element.A, element.B, element.C))))
    n = sum(block[2].shape[0] for block in blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, nu)), np.zeros((ny, n))
    at = 0
    for out, inp, a, b, c in blocks:
        k = a.shape[0]
        A[at : at + k, at : at + k] = a
        B[at : at + k, inp] = b[:, 0]
        C[out, at : at + k] = c[0]
        at += k
    return control.ss(A, B, C, D, system.dt)
