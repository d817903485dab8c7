"""The unconstrained predictive step of law (22).

``ΔU = (G1^T G1 + lam I)^-1 G1^T (Y*_N(t+1) - 1_N y_hat(t))`` and
``u(t) = u(t-1) + rho * ΔU_0``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["prediction_matrix", "predictive_increments", "predictive_step_nu1"]


def prediction_matrix(phi: np.ndarray, N: int) -> np.ndarray:
    """The lower-triangular ``G1`` of (8): entry ``(r, c) = phi[..., c]`` for ``r >= c``.

    Parameters
    ----------
    phi : ndarray, shape (B, Nu)
        ``phi(t), phi(t+1), ..., phi(t+Nu-1)`` per realization.
    N : int
        Prediction horizon (rows).

    Returns
    -------
    ndarray, shape (B, N, Nu)
    """
    nu = phi.shape[-1]
    mask = np.tril(np.ones((N, nu), dtype=bool))
    return np.where(mask, phi[..., None, :], 0.0)


def predictive_increments(G: np.ndarray, error: np.ndarray, lam: float) -> np.ndarray:
    """Solve ``(G^T G + lam I) ΔU = G^T error`` for every realization.

    Parameters
    ----------
    G : ndarray, shape (B, N, Nu)
    error : ndarray, shape (B, N)
        ``Y*_N(t+1) - 1_N y_hat(t)``.
    lam : float
        Weight on ``ΔU``.

    Returns
    -------
    ndarray, shape (B, Nu)
        The whole increment sequence; law (22) applies the first entry.
    """
    nu = G.shape[-1]
    gram = np.einsum("bri,brj->bij", G, G) + lam * np.eye(nu)
    rhs = np.einsum("bri,br->bi", G, error)
    return np.linalg.solve(gram, rhs[..., None])[..., 0]


def predictive_step_nu1(phi: np.ndarray, error_sum: np.ndarray, N: int, lam: float) -> np.ndarray:
    """Closed form of the first increment for ``Nu = 1``: ``phi * Σ e_j / (N phi^2 + lam)``.

    ``error_sum`` is ``Σ_{j=1..N} (y*(t+j) - y_hat(t))`` per realization.
    """
    return phi * error_sum / (N * phi * phi + lam)
