"""The unconstrained predictive step of law (22), for one channel or a block of channels.

``ΔU = (G1^T G1 + lam I)^-1 G1^T (Y*_N(t+1) - 1_N y_hat(t))`` and
``u(t) = u(t-1) + rho * ΔU_0``.

With several channels ``phi(t+c)`` is a ``p × q`` matrix: ``G1`` is block lower-triangular,
``N·p × Nu·q``, with the block ``(r, c) = phi(t+c)`` for ``r >= c``; the rows of ``G1`` and
of the error are ordered by step, then output (row ``r·p + i``: output ``i`` at
``t + r + 1``), its columns by move, then input (column ``c·q + j``: input ``j``'s
``c``-th move), and ``lam`` is one weight per column (the input's). The sums over the
rows of ``G1`` are added in row order (:mod:`toolbox.rowwise`), so a realization's
numbers do not depend on its batch; with one channel they are today's, bit for bit.
"""

from __future__ import annotations

import numpy as np

from ...rowwise import ordered_sum
from .estimation import summed

__all__ = ["prediction_matrix", "predictive_increments", "predictive_step_nu1"]


def prediction_matrix(phi: np.ndarray, N: int) -> np.ndarray:
    """The block lower-triangular ``G1`` of (8): block ``(r, c) = phi(t+c)`` for ``r >= c``.

    Parameters
    ----------
    phi : ndarray, shape (B, Nu) or (..., Nu, p, q)
        ``phi(t), phi(t+1), ..., phi(t+Nu-1)`` per realization: numbers (one channel) or
        ``p × q`` matrices.
    N : int
        Prediction horizon (block rows).

    Returns
    -------
    ndarray, shape (B, N, Nu) or (..., N·p, Nu·q)
    """
    if phi.ndim == 2:  # one channel: (B, Nu) -> (B, N, Nu)
        mask = np.tril(np.ones((N, phi.shape[-1]), dtype=bool))
        return np.where(mask, phi[..., None, :], 0.0)
    *lead, Nu, p, q = phi.shape
    mask = np.tril(np.ones((N, Nu), dtype=bool))[:, None, :, None]  # (N, 1, Nu, 1)
    blocks = np.moveaxis(phi, -3, -2)[..., None, :, :, :]  # (..., 1, p, Nu, q)
    return np.where(mask, blocks, 0.0).reshape(*lead, N * p, Nu * q)


def predictive_increments(G: np.ndarray, error: np.ndarray, lam) -> np.ndarray:
    """Solve ``(G^T G + lam I) ΔU = G^T error`` for every realization (and block).

    Parameters
    ----------
    G : ndarray, shape (..., R, C)
    error : ndarray, shape (..., R)
        ``Y*_N(t+1) - 1_N y_hat(t)``.
    lam : float or ndarray of shape (..., C)
        Weight on ``ΔU``: one number, or one per column.

    Returns
    -------
    ndarray, shape (..., C)
        The whole increment sequence; law (22) applies the first move.
    """
    C = G.shape[-1]
    gram = ordered_sum(G[..., r, :, None] * G[..., r, None, :] for r in range(G.shape[-2]))
    gram = gram + np.asarray(lam)[..., :, None] * np.eye(C) if np.ndim(lam) else gram + lam * np.eye(C)
    rhs = ordered_sum(G[..., r, :] * error[..., r, None] for r in range(G.shape[-2]))
    return np.linalg.solve(gram, rhs[..., None])[..., 0]


def predictive_step_nu1(phi: np.ndarray, error_sum: np.ndarray, N: int, lam) -> np.ndarray:
    """Closed form of the first increment for ``Nu = 1``: ``phi * Σ e_j / (N phi^2 + lam)``.

    With ``Nu = 1`` every block row of ``G1`` is ``Φ``, so (22) is
    ``(N Φ^T Φ + lam I) Δu = Φ^T Σ_j e_j``: a division for one input, a ``q × q`` solve
    for several.

    Parameters
    ----------
    phi : ndarray, shape (B,) or (..., p, q)
    error_sum : ndarray, shape (B,) or (..., p)
        ``Σ_{j=1..N} (y*(t+j) - y_hat(t))`` per realization (and output).
    N : int
    lam : float or ndarray of shape (..., q)

    Returns
    -------
    ndarray, shape (B,) or (..., q)
    """
    blocks = phi.ndim > 1  # (B,): one channel, no block axes to sum over
    if blocks:
        p, q = phi.shape[-2:]
        lam = np.broadcast_to(lam, (*phi.shape[:-2], q))[..., None, :] if np.ndim(lam) else lam  # (..., 1, q)
        error_sum = error_sum[..., :, None]
    scaled = N * phi
    rhs = summed(phi * error_sum, axis=-2) if blocks else phi * error_sum  # Φ^T Σe, (..., 1, q)
    if not blocks or q == 1:  # one input: the scalar system, divided as the single-channel formula
        step = rhs / ((summed(scaled * phi, axis=-2) if blocks else scaled * phi) + lam)
        return step[..., 0, :] if blocks else step
    gram = ordered_sum(scaled[..., i, :, None] * phi[..., i, None, :] for i in range(p))
    gram = gram + (lam[..., 0, :, None] if np.ndim(lam) else lam) * np.eye(q)
    return np.linalg.solve(gram, rhs[..., 0, :, None])[..., 0]
