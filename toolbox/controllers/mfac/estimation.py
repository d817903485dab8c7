"""The pseudo-partial-derivative (PPD) estimator (16)–(17) and its AR predictor (18)–(21).

Both are shared by the whole MFAC family and run over a batch of realizations.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PPDEstimator", "ARPredictor"]


class PPDEstimator:
    """Batched PPD estimate ``phi_hat(t)``, eqs. (16)–(17).

    ``phi = phi + eta * du / (mu + du^2) * (dy - phi * du)``, then reset to
    ``phi0`` where ``|phi| <= eps``, ``|du| <= eps`` or ``sign(phi) != sign(phi0)``.

    Parameters
    ----------
    batch : int
        Number of realizations.
    eta, mu, eps, phi0 : float
        Step size, weight, reset threshold and initial estimate ``phi_hat(1)``.
    """

    def __init__(self, batch: int, *, eta: float, mu: float, eps: float, phi0: float):
        self.eta, self.mu, self.eps, self.phi0 = eta, mu, eps, phi0
        self._sign0 = np.sign(phi0)
        self.phi = np.full(batch, phi0)
        self.reset = np.zeros(batch, dtype=bool)  # which rows reset at the last update

    def update(self, dy: np.ndarray, du: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
        """Advance with the received increment ``dy = Δy_hat(t)`` and ``du = Δu(t-1)``.

        ``where`` (bool, shape ``(B,)``), if given, selects the rows that advance; the
        others keep their estimate (no update, no reset). ``None`` advances every row.

        Returns the new estimate (the array the estimator keeps; do not modify).
        """
        phi = self.phi + self.eta * du / (self.mu + du * du) * (dy - self.phi * du)
        reset = (np.abs(phi) <= self.eps) | (np.abs(du) <= self.eps) | (np.sign(phi) != self._sign0)
        phi = np.where(reset, self.phi0, phi)
        if where is not None:
            phi = np.where(where, phi, self.phi)
            reset &= where
        self.reset, self.phi = reset, phi
        return self.phi


class ARPredictor:
    """Batched AR model of the PPD and its look-ahead, eqs. (18)–(21).

    Keeps ``Phi(t-1) = [phi(t-1), ..., phi(t-n_p)]`` and ``theta(t)``.

    Parameters
    ----------
    batch : int
        Number of realizations.
    n_p : int
        AR order.
    delta : float
        Regularisation of the ``theta`` update, in (0, 1].
    M : float
        ``theta`` is reset to ``theta0`` where ``||theta|| >= M``.
    theta0 : sequence of float
        Initial ``theta(1)``, length ``n_p``.
    phi0, eps : float
        Initial PPD (fills the history) and the reset threshold of (21).
    """

    def __init__(self, batch: int, *, n_p: int, delta: float, M: float, theta0, phi0: float, eps: float):
        self.delta, self.M, self.phi0, self.eps = delta, M, phi0, eps
        self._sign0 = np.sign(phi0)
        self.theta0 = np.asarray(theta0, dtype=float)
        self.theta = np.tile(self.theta0, (batch, 1))
        self.history = np.full((batch, n_p), phi0)
        self.reset = np.zeros(batch, dtype=bool)

    def update(self, phi: np.ndarray, where: np.ndarray | None = None) -> None:
        """Eqs. (18)–(19) with the new ``phi(t)``, then shift it into the history.

        ``where`` (bool, shape ``(B,)``), if given, selects the rows that advance; the
        others keep ``theta`` and the history unchanged. ``None`` advances every row.
        """
        hist = self.history
        gain = hist / (self.delta + np.einsum("bi,bi->b", hist, hist))[:, None]
        innovation = phi - np.einsum("bi,bi->b", hist, self.theta)
        theta = self.theta + gain * innovation[:, None]
        reset = np.linalg.norm(theta, axis=1) >= self.M
        theta[reset] = self.theta0
        history = np.concatenate([phi[:, None], hist[:, :-1]], axis=1)
        if where is not None:
            theta = np.where(where[:, None], theta, self.theta)
            history = np.where(where[:, None], history, hist)
            reset &= where
        self.reset, self.theta, self.history = reset, theta, history

    def predict(self, count: int) -> np.ndarray:
        """Eqs. (20)–(21): ``phi(t+1) ... phi(t+count)`` from ``theta(t)`` and the history
        (call after :meth:`update`); predictions feed the later ones. Shape ``(B, count)``."""
        window = self.history.copy()
        out = np.empty((window.shape[0], count))
        for j in range(count):
            p = np.einsum("bi,bi->b", self.theta, window)
            bad = (np.abs(p) <= self.eps) | (np.sign(p) != self._sign0)
            p = np.where(bad, self.phi0, p)
            out[:, j] = p
            window = np.concatenate([p[:, None], window[:, :-1]], axis=1)
        return out
