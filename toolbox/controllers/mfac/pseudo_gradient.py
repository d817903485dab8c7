"""The pseudo-gradient estimate of the partial and full forms, for one or several channels.

A plant with ``m`` outputs and ``m`` inputs has a stacked pseudo-gradient
``Phi = [Phi_1 ... Phi_n]``, one ``m × m`` block per lag of the linearization
(``n = Ly + Lu``), and a stacked regressor ``ΔH`` of ``n m`` components, lag by lag,
channel by channel within a lag. The update is the vector form of (16):

.. math::

    \\hat\\Phi(t) = \\hat\\Phi(t-1) + \\frac{\\eta\\,\\big(\\Delta \\hat y(t) - \\hat\\Phi(t-1)\\,\\Delta H(t-1)\\big)
    \\,\\Delta H(t-1)^T}{\\mu + \\|\\Delta H(t-1)\\|^2} .

With one channel every block is a number and this is the single-channel update, with
the same floating-point operations in the same order (a sum over one channel is the
term itself). The arrays are kept batch-last, ``(m, n m, B)``, so each sum over
components adds contiguous rows one at a time (:mod:`toolbox.rowwise`): a
realization's numbers do not depend on its batch.
"""

from __future__ import annotations

import numpy as np

from ...rowwise import ordered_sum

__all__ = ["RESETS", "PseudoGradientEstimator"]

#: Reset rules of the pseudo-gradient estimate (see :class:`PseudoGradientEstimator`).
RESETS = ("vector", "component", "dominance")


class PseudoGradientEstimator:
    """Batched pseudo-gradient estimate ``Phi_hat(t)``, the vector form of (16)–(17).

    Parameters
    ----------
    batch : int
        Number of realizations.
    eta, mu, eps : float
        Step size, weight and reset threshold.
    phi0 : array_like
        ``Phi_hat(1)``: a vector of length ``n`` (one channel), or the stacked matrix
        of shape ``(m, n m)`` (``m`` channels; ``(1, n)`` is one channel too).
    key : int
        Index (0-based) of the block that multiplies ``Δu(t)``: the resets keep the
        signs of its diagonal.
    reset : {"vector", "component"}
        ``"vector"``: the whole estimate returns to ``phi0`` where ``||Phi|| <= eps``
        (Frobenius norm of the stack), ``||ΔH(t-1)|| <= eps`` or an element of the key
        block's diagonal has another sign than in ``phi0`` (with one channel and
        ``n = 1`` exactly the rule of the compact form). ``"component"``: each diagonal
        element ``i`` of the key block alone is set to ``phi_reset[i]`` where it fell
        below ``eps`` in the direction of its initial sign,
        ``sign(phi0_ii) phi_ii < eps`` (the rule of Hou and Jin's published example
        code); the regressor is not tested. ``"dominance"`` (the textbook's
        diagonal-dominance rule for several channels): each element of the key block
        alone returns to its initial value, a diagonal one where ``|phi_ii| < b2``,
        ``|phi_ii| > alpha b2`` or its sign changed, an off-diagonal one where
        ``|phi_ij| > b1`` or its sign changed (no sign test for an element that starts
        at 0); the other blocks are never reset.
    phi_reset : float or sequence of float, optional
        Value of the ``"component"`` reset, one number or one per channel (default:
        the key block's initial diagonal).
    b1, b2, alpha : float, optional
        The bounds of ``"dominance"``.

    Attributes
    ----------
    phi : ndarray
        The estimate: ``(B, n)`` for a vector ``phi0``, ``(B, m, n m)`` for a matrix
        (a view of the batch-last state; assigning it sets the state).
    reset : ndarray of bool, shape (B,), (B, m) or (B, m, m)
        Where the last update reset (per realization for ``"vector"``; per
        realization and channel for ``"component"`` with a matrix ``phi0``; per
        element of the key block for ``"dominance"``).
    """

    def __init__(self, batch: int, *, eta: float, mu: float, eps: float, phi0, key: int, reset: str = "vector",
                 phi_reset=None, b1: float | None = None, b2: float | None = None, alpha: float | None = None):
        self.eta, self.mu, self.eps, self.key, self.rule = eta, mu, eps, key, reset
        self.b1, self.b2, self.alpha = b1, b2, alpha
        phi0 = np.asarray(phi0, dtype=float)
        self._vector = phi0.ndim == 1
        self.phi0 = phi0
        stacked = phi0[None, :] if self._vector else phi0  # (m, n m)
        m = stacked.shape[0]
        self.channels = m
        self._stacked0 = stacked[:, :, None]  # (m, n m, 1): the reset value, batch-last
        self._diagonal = [(i, key * m + i) for i in range(m)]  # the key block's diagonal, as (row, column)
        self._sign0 = np.array([np.sign(stacked[i, c]) for i, c in self._diagonal])
        if phi_reset is None:
            self.phi_reset = np.array([stacked[i, c] for i, c in self._diagonal])
        else:
            self.phi_reset = np.broadcast_to(np.asarray(phi_reset, dtype=float), (m,)).copy()
        # Batch-last memory: the sums over components read contiguous rows.
        self._phi = np.tile(self._stacked0, (1, 1, batch))
        self._keys = slice(key * m, (key + 1) * m)  # the key block's columns
        key0 = stacked[:, self._keys, None]  # (m, m, 1)
        self._key0, self._key_sign0, self._key_signed = key0, np.sign(key0), key0 != 0.0
        self._key_diagonal = np.eye(m, dtype=bool)[:, :, None]
        shape = {"vector": (batch,), "component": (batch,) if self._vector else (m, batch)}.get(reset, (m, m, batch))
        self._reset = np.zeros(shape, dtype=bool)

    @property
    def phi(self) -> np.ndarray:
        return self._phi[0].T if self._vector else np.moveaxis(self._phi, -1, 0)

    @phi.setter
    def phi(self, value) -> None:
        value = np.asarray(value, dtype=float)
        self._phi = np.ascontiguousarray(value.T[None] if self._vector else np.moveaxis(value, 0, -1))

    @property
    def stacked(self) -> np.ndarray:
        """The estimate batch-last, ``(m, n m, B)`` (the array the estimator keeps; do not modify)."""
        return self._phi

    @property
    def reset(self) -> np.ndarray:
        return self._reset if self._reset.ndim == 1 else np.moveaxis(self._reset, -1, 0)

    @reset.setter
    def reset(self, value) -> None:
        value = np.asarray(value, dtype=bool)
        self._reset = value if value.ndim == 1 else np.moveaxis(value, 0, -1)

    def update(self, dy: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """Advance with ``dy = Δy_hat(t)`` and ``dh = ΔH(t-1)``.

        Shapes: ``dy`` ``(B,)`` and ``dh`` ``(B, n)`` for a vector ``phi0``; ``dy``
        ``(B, m)`` and ``dh`` ``(B, n m)`` for a matrix. Returns :attr:`phi`.
        """
        dy = np.asarray(dy)
        self.update_stacked(dy[None] if self._vector else dy.T, np.asarray(dh).T)
        return self.phi

    def update_stacked(self, dy: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """Advance with batch-last ``dy`` ``(m, B)`` and ``dh`` ``(n m, B)``; returns the
        new estimate ``(m, n m, B)`` (the array the estimator keeps; do not modify).

        Each realization's numbers are its own: the sums over the components are taken
        in component order (lag by lag, channel by channel), whatever the batch size.
        """
        dh_squared = ordered_sum(dh * dh)
        denominator = self.mu + dh_squared
        # Φ(t-1) ΔH(t-1), row by row of the stack: a sum over its columns, in order.
        innovation = dy - ordered_sum((self._phi * dh).swapaxes(0, 1))
        phi = self._phi + self.eta * dh / denominator * innovation[:, None, :]
        if self.rule == "vector":
            norm = np.sqrt(ordered_sum((phi * phi).reshape(phi.shape[0] * phi.shape[1], -1)))  # row by row
            small = (norm <= self.eps) | (np.sqrt(dh_squared) <= self.eps)
            flipped = np.sign(phi[0, self._diagonal[0][1]]) != self._sign0[0]
            for (i, c), sign in zip(self._diagonal[1:], self._sign0[1:]):
                flipped = flipped | (np.sign(phi[i, c]) != sign)
            reset = small | flipped
            phi[:, :, reset] = self._stacked0
            self._reset = reset
        elif self.rule == "dominance":
            block = phi[:, self._keys]  # a view: the key block's elements are reset in place
            size = np.abs(block)
            off_diagonal = size > self.b1
            diagonal = (size < self.b2) | (size > self.alpha * self.b2)
            flipped = (np.sign(block) != self._key_sign0) & self._key_signed
            reset = np.where(self._key_diagonal, diagonal, off_diagonal) | flipped
            block[...] = np.where(reset, self._key0, block)
            self._reset = reset
        else:
            reset = np.empty((len(self._diagonal), phi.shape[-1]), dtype=bool)
            for k, ((i, c), sign) in enumerate(zip(self._diagonal, self._sign0)):
                reset[k] = sign * phi[i, c] < self.eps
                phi[i, c, reset[k]] = self.phi_reset[k]
            self._reset = reset[0] if self._vector else reset
        self._phi = phi
        return phi
