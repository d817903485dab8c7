"""The batched run of the partial and full forms, for one or several channels.

With ``m`` outputs and ``m`` inputs the law of :mod:`~toolbox.controllers.mfac.forms`
reads the stacked estimate ``[Phi_1 ... Phi_n]`` block by block, ``Phi_k`` (``k = Ly +
1``, the block of ``Δu(t)``) taking the role of the single-channel ``phi_k``:

.. math::

    u(t) = u(t-1) + A \\Big[\\rho_k (y^*(t+1) - \\hat y(t))
    - \\sum_{i \\ne k} \\rho_i \\Phi_i \\, \\Delta h_i(t)\\Big], \\quad
    A = \\frac{\\Phi_k^T}{\\lambda + \\|\\Phi_k\\|^2},

``Δh_i`` the output or input change the block ``i`` multiplies in the law and the norm
Frobenius or spectral (the law's ``norm``). Every
product of a block and a vector is a sum over its channels, taken in channel order
with elementwise operations over the batch (:mod:`toolbox.rowwise`), so a
realization's numbers do not depend on its batch; with one channel each such sum is
its one term and the run performs the single-channel law's operations, in its order.
"""

from __future__ import annotations

import numpy as np

from ...rowwise import ordered_sum
from ..base import LawRun
from .compact import squared_norm
from .law import input_bounds
from .pseudo_gradient import PseudoGradientEstimator

__all__ = ["FormRun"]


def _block_times(block: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``block^T @ vector`` per realization: ``block`` ``(m, m, B)``, ``vector`` ``(m, B)``,
    summed over the first axis in order (one channel: the one product, no sum)."""
    if block.shape[0] == 1:
        return block[0] * vector
    return ordered_sum(block * vector[:, None, :])


class FormRun(LawRun):
    """A batched run of the partial or full form.

    Takes the loop's single-channel histories (``(time, B)``) or channel-last ones
    (``(time, B, m)``) and returns ``(B,)`` or ``(B, m)`` alike. Records ``phi`` (the
    key component, the one multiplying ``Δu(t)``: the compact form's PPD when
    ``n = 1``) and, when ``n > 1``, ``phi_1 ... phi_n``, each ``(steps + 1, B)``; with
    ``m`` channels each is its ``m × m`` block, ``(steps + 1, B, m, m)`` (as the compact
    form records its pseudo-Jacobian matrix).
    """

    #: The pseudo-gradient estimate (the histories it reads are the loop's).
    carried = ("estimator.phi",)

    def __init__(self, law, batch: int, steps: int, channels: int = 1):
        self.law = law
        ly, lu = law.orders
        self.ly, self.lu, self.key, self.m, self.n = ly, lu, law.key, channels, law.size
        stacked = law.stacked_estimate(channels)
        self.estimator = PseudoGradientEstimator(batch, eta=law.eta, mu=law.mu, eps=law.eps,
                                                 phi0=stacked[0] if channels == 1 else stacked, key=law.key,
                                                 reset=law.reset, phi_reset=law.phi_reset, b1=law.b1, b2=law.b2,
                                                 alpha=law.alpha)
        self._spectral = law.norm == "spectral" and channels > 1  # one channel: both norms are phi_k^2
        rho = law.step_factors
        self.rho_key = float(rho[law.key])
        self._others = [*range(ly), *range(ly + 1, ly + lu)]  # the blocks of the history terms, in law order
        self._rho = rho[None, :, None, None]  # per lag, on the (row, lag, column, B) view of the stack
        self._u_lags = np.arange(1, lu + 2)  # u(t-1) ... u(t-lu-1)
        self._y_lags = np.arange(0, ly + 1)  # dy(t) ... dy(t-ly)
        self._log = np.full((steps + 1, channels, law.size * channels, batch), np.nan)
        #: The estimates by step: ``(steps + 1, n, B)`` with one channel, ``(steps + 1, m, n m, B)`` with ``m``.
        self.phi_log = self._log[:, 0] if channels == 1 else self._log
        # one bound per input: floats for one channel, arrays (m,) over the (B, m) output otherwise
        self._clip = input_bounds(law, channels, channels == 1) if law.saturated else None

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        single, m, n = u.ndim == 2, self.m, self.n
        # Before time 0 every history is 0 (the loop's row 0 is 0): clamp the indices to it.
        u_past = u[np.maximum(t - self._u_lags, 0)]  # (lu + 1, B[, m])
        du = u_past[:-1] - u_past[1:]  # Δu(t-1) ... Δu(t-lu)
        dy = dy_hat[np.maximum(t - self._y_lags, 0)]  # Δy(t) ... Δy(t-ly)
        # Row j + 1 is block j of ΔH(t-1); row j (j != key) is the law's history term of block j:
        # Δy(t) ... Δy(t-ly+1) for j < ly, Δu(t-1) ... Δu(t-lu+1) for j > ly.
        changes = np.concatenate([dy, du])  # (n + 1, B[, m])
        changes = changes[:, None, :] if single else changes.swapaxes(1, 2)  # (n + 1, m, B)
        batch = changes.shape[-1]
        dy_t = dy_hat[t][None] if single else dy_hat[t].T  # (m, B)
        phi = self.estimator.update_stacked(dy_t, changes[1:].reshape(n * m, batch))  # (m, n m, B)
        self._log[t] = phi
        block = phi[:, self.key * m:(self.key + 1) * m]  # Phi_k (m, m, B)
        if self._spectral:  # the largest singular value of each realization's block, squared
            norm2 = squared_norm(np.moveaxis(block, -1, 0), "spectral").reshape(batch)
        else:  # the squares added row by row (one channel: the one square)
            squares = block * block
            norm2 = squares[0, 0] if m == 1 else ordered_sum(squares.reshape(m * m, batch))
        a = block / (self.law.lam + norm2)
        error = y_star[t + 1] - y_hat[t]
        change = self.rho_key * _block_times(a, error[None] if single else error.T)  # (m, B)
        if self._others:
            # The history terms rho_j Phi_j Δh_j, added up block by block, channel by channel: the same in any batch.
            weighted = phi.reshape(m, n, m, batch) * self._rho * changes[:-1][None]  # (row, block, column, B)
            history = ordered_sum(weighted[:, j, c] for j in self._others for c in range(m))
            change = change - _block_times(a, history)
        u_t = u[t - 1] + (change[0] if single else change.T)
        if self._clip is not None:
            u_t = np.clip(u_t, *self._clip)
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        m, log = self.m, self._log
        if m == 1:
            out = {"phi": log[:, 0, self.key, :]}
            if self.n > 1:
                out |= {f"phi_{i + 1}": log[:, 0, i, :] for i in range(self.n)}
            return out

        def block(i):  # (steps + 1, B, m, m), as the compact form records its matrix
            return np.moveaxis(log[:, :, i * m:(i + 1) * m, :], 3, 1)

        out = {"phi": block(self.key)}
        if self.n > 1:
            out |= {f"phi_{i + 1}": block(i) for i in range(self.n)}
        return out
