"""The pseudo-partial-derivative (PPD) estimator (16)–(17) and its AR predictor (18)–(21).

Both are shared by the whole MFAC family and run over a batch of realizations. With one
output and one input the estimate is a number per realization; with several channels it
is a pseudo-Jacobian matrix per block of channels (:mod:`.coupling`), shape ``(B, K, p,
q)``, updated by the matrix form of (16)

``Φ(t) = Φ(t-1) + η (Δy(t) - Φ(t-1) Δu(t-1)) Δu(t-1)^T / (μ + ||Δu(t-1)||^2)``.

One implementation serves both: the arrays are reshaped to blocks, the sums over an
input axis are added in a fixed order (:mod:`toolbox.rowwise`), and a sum over one
input is that input's term itself, so a single channel performs exactly the operations
of the scalar formula ``phi + eta * du / (mu + du^2) * (dy - phi * du)``.
"""

from __future__ import annotations

import numpy as np

from ...errors import ParameterError
from ...rowwise import ordered_sum
from ...validation import check_real, set_field

__all__ = ["RESETS", "PPDEstimator", "ARPredictor", "summed", "check_dominance_constants"]

#: The reset rules of the estimator (see :class:`PPDEstimator`).
RESETS = ("sign", "dominance", "bounds")


def check_dominance_constants(law) -> None:
    """Check and normalize the ``"dominance"`` reset's ``b1``, ``b2`` (> 0) and ``alpha`` (>= 1)
    of a frozen law with a ``reset`` field: required with that rule, ``None`` with any other.

    Raises
    ------
    ParameterError
        A constant missing or out of range, or given to another rule.
    """
    if law.reset == "dominance":
        for name in ("b1", "b2"):
            if getattr(law, name) is None:
                raise ParameterError(name, None, 'a real number > 0 (reset="dominance" needs b1, b2 and alpha)')
            set_field(law, name, check_real(name, getattr(law, name), low=0.0, low_open=True))
        if law.alpha is None:
            raise ParameterError("alpha", None, 'a real number >= 1 (reset="dominance" needs b1, b2 and alpha)')
        set_field(law, "alpha", check_real("alpha", law.alpha, low=1.0))
        return
    for name in ("b1", "b2", "alpha"):
        if getattr(law, name) is not None:
            raise ParameterError(name, getattr(law, name), 'None: only reset="dominance" reads it')


def _same(terms: np.ndarray) -> np.ndarray:
    return terms


def summed(terms: np.ndarray, axis: int = -1) -> np.ndarray:
    """``terms.sum(axis, keepdims=True)`` over a short axis, added in index order; one term is
    returned as it is (no arithmetic, no copy)."""
    n = terms.shape[axis]
    if n == 1:
        return terms
    take = [slice(None)] * terms.ndim
    parts = []
    for j in range(n):
        take[axis] = slice(j, j + 1)
        parts.append(terms[tuple(take)])
    return ordered_sum(parts)


class PPDEstimator:
    """Batched PPD estimate, eqs. (16)–(17), for one channel or a pseudo-Jacobian matrix.

    Reset rules (``reset``), applied element by element after each update (an element
    reset takes its initial value):

    ``"sign"`` (the default; with one channel exactly (17))
        Where ``|phi_ij| <= eps`` or ``sign(phi_ij) != sign(phi0_ij)``, and every element
        where ``||Δu(t-1)|| <= eps``. An element whose initial value is 0 (an off-diagonal
        element started at zero) has no sign to keep: it may take either sign and is
        reset to 0 only by the two thresholds.
    ``"dominance"`` (square blocks: the textbook's diagonal-dominance rule)
        A diagonal element where ``|phi_ii| < b2``, ``|phi_ii| > alpha * b2`` or its sign
        changed; an off-diagonal one where ``|phi_ij| > b1`` or its sign changed (no sign
        test for an element started at 0, as above). ``eps`` and ``||Δu||`` do not enter.
    ``"bounds"`` (the MFAC book's MISO and MIMO example code)
        A diagonal element (``i == j``) where ``|phi_ii| < eps`` or ``|phi_ii| > phi_max``;
        no sign test, no ``||Δu||`` test, and the off-diagonal elements are never reset.

    Parameters
    ----------
    batch : int
        Number of realizations.
    eta, mu, eps : float
        Step size, weight and reset threshold.
    phi0 : float or ndarray of shape (K, p, q)
        Initial estimate ``phi_hat(1)``: a number (one channel; the estimate then has
        shape ``(B,)``) or the initial blocks (shape ``(B, K, p, q)``).
    reset : {"sign", "dominance"}
    b1, b2, alpha : float, optional
        The bounds of ``"dominance"``.
    phi_max : float, optional
        The upper bound of ``"bounds"``.
    """

    def __init__(self, batch: int, *, eta: float, mu: float, eps: float, phi0, reset: str = "sign",
                 b1: float | None = None, b2: float | None = None, alpha: float | None = None,
                 phi_max: float | None = None):
        self.eta, self.mu, self.eps, self.reset_rule = eta, mu, eps, reset
        self.b1, self.b2, self.alpha, self.phi_max = b1, b2, alpha, phi_max
        phi0 = np.asarray(phi0, dtype=float)
        self.state_shape = phi0.shape
        self.K, self.p, self.q = phi0.shape if phi0.ndim == 3 else (1, 1, 1)
        self.phi0 = phi0.reshape(1, self.K, self.p, self.q)
        self._sign0 = np.sign(self.phi0)
        self._signed = self.phi0 != 0  # elements with a sign to keep
        self._all_signed = bool(self._signed.all())
        self._diagonal = np.eye(self.p, self.q, dtype=bool)
        self.phi = np.array(np.broadcast_to(phi0, (batch, *phi0.shape)))
        self.reset = np.zeros((batch, *phi0.shape), dtype=bool)  # which elements reset at the last update
        # The shapes the update computes on: a single channel's (B,) as it is, blocks otherwise.
        blocks = phi0.ndim == 3
        K, p, q = self.K, self.p, self.q
        self._du_shape = (batch, K, 1, q) if blocks else (batch,)
        self._dy_shape = (batch, K, p, 1) if blocks else (batch,)
        self._where_shape = (batch, K, 1, 1) if blocks else (batch,)
        self._sum_inputs = summed if q > 1 else _same
        if not blocks:
            self.phi0 = self.phi0.reshape(())
            self._sign0, self._signed = self._sign0.reshape(()), self._signed.reshape(())
            self._diagonal = True

    def blocks(self) -> np.ndarray:
        """The estimate: ``(B,)`` for one channel, else the blocks ``(B, K, p, q)``."""
        return self.phi

    def update(self, dy: np.ndarray, du: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
        """Advance with the received increment ``dy = Δy_hat(t)`` and ``du = Δu(t-1)``.

        ``dy`` and ``du`` are ``(B,)`` for one channel, else ``(B, K, p)`` and ``(B, K, q)``
        (or any shape that reshapes to those). ``where`` (bool, ``(B,)`` or ``(B, K)``), if
        given, selects the rows (blocks) that advance; the others keep their estimate (no
        update, no reset). ``None`` advances every row.

        Returns the new estimate (the array the estimator keeps; do not modify).
        """
        old, add = self.phi, self._sum_inputs
        du4 = du.reshape(self._du_shape)
        norm2 = add(du4 * du4)  # ||Δu||^2 per block, (B, K, 1, 1)
        gain = self.eta * du4 / (self.mu + norm2)
        innovation = dy.reshape(self._dy_shape) - add(old * du4)
        phi = old + gain * innovation
        reset = self._reset(phi, du4, norm2)
        phi = np.where(reset, self.phi0, phi)
        if where is not None:
            w = where.reshape(self._where_shape)
            phi = np.where(w, phi, old)
            reset &= w
        self.reset, self.phi = reset, phi
        return self.phi

    def _reset(self, phi: np.ndarray, du4: np.ndarray, norm2: np.ndarray) -> np.ndarray:
        size = np.abs(phi)
        if self.reset_rule == "bounds":
            return ((size < self.eps) | (size > self.phi_max)) & self._diagonal
        flipped = np.sign(phi) != self._sign0
        if not self._all_signed:
            flipped &= self._signed
        if self.reset_rule == "dominance":
            off_diagonal = size > self.b1
            diagonal = (size < self.b2) | (size > self.alpha * self.b2)
            return np.where(self._diagonal, diagonal, off_diagonal) | flipped
        # |Δu| of a single input is its absolute value (as (17) reads it); the norm otherwise
        du_size = np.abs(du4) if self.q == 1 else np.sqrt(norm2)
        return (size <= self.eps) | (du_size <= self.eps) | flipped


class ARPredictor:
    """Batched AR model of the PPD and its look-ahead, eqs. (18)–(21), element by element.

    Keeps ``Phi(t-1) = [phi(t-1), ..., phi(t-n_p)]`` and ``theta(t)`` for every element of
    the estimate (one number per realization, or every element of its blocks): the
    history and ``theta`` have the estimate's shape with a last axis of ``n_p``.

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
        Initial ``theta(1)``, length ``n_p`` (the same for every element).
    phi0 : float or ndarray
        Initial PPD (fills the history): a number, or the initial blocks ``(K, p, q)``.
    eps : float
        The reset threshold of (21). A prediction is replaced by the element's initial
        value where ``|phi| <= eps`` or its sign differs from it (no sign test for an
        element started at 0).
    """

    def __init__(self, batch: int, *, n_p: int, delta: float, M: float, theta0, phi0, eps: float):
        self.delta, self.M, self.eps = delta, M, eps
        self.phi0 = np.asarray(phi0, dtype=float)
        self._sign0 = np.sign(self.phi0)
        self._signed = self.phi0 != 0
        self.theta0 = np.asarray(theta0, dtype=float)
        shape = (batch, *self.phi0.shape, n_p)
        self.theta = np.array(np.broadcast_to(self.theta0, shape))
        self.history = np.array(np.broadcast_to(self.phi0[..., None], shape))
        self.reset = np.zeros(shape[:-1], dtype=bool)

    def update(self, phi: np.ndarray, where: np.ndarray | None = None) -> None:
        """Eqs. (18)–(19) with the new ``phi(t)``, then shift it into the history.

        ``where`` (bool, ``(B,)`` or ``(B, K)``), if given, selects the rows (blocks) that
        advance; the others keep ``theta`` and the history unchanged. ``None`` advances
        every row.
        """
        hist = self.history
        # einsum over the last (contiguous) axis adds each element's n_p terms in one fixed
        # order whatever the batch: a realization's numbers do not depend on its batch.
        gain = hist / (self.delta + np.einsum("...i,...i->...", hist, hist))[..., None]
        innovation = phi - np.einsum("...i,...i->...", hist, self.theta)
        theta = self.theta + gain * innovation[..., None]
        reset = np.linalg.norm(theta, axis=-1) >= self.M
        theta = np.where(reset[..., None], self.theta0, theta)
        history = np.concatenate([phi[..., None], hist[..., :-1]], axis=-1)
        if where is not None:
            w = where.reshape(where.shape + (1,) * (phi.ndim - where.ndim))
            theta = np.where(w[..., None], theta, self.theta)
            history = np.where(w[..., None], history, hist)
            reset &= w
        self.reset, self.theta, self.history = reset, theta, history

    def predict(self, count: int) -> np.ndarray:
        """Eqs. (20)–(21): ``phi(t+1) ... phi(t+count)`` from ``theta(t)`` and the history
        (call after :meth:`update`); predictions feed the later ones. Shape: the
        estimate's with a last axis of ``count``."""
        window = self.history.copy()
        out = np.empty((*window.shape[:-1], count))
        for j in range(count):
            p = np.einsum("...i,...i->...", self.theta, window)
            bad = (np.abs(p) <= self.eps) | ((np.sign(p) != self._sign0) & self._signed)
            p = np.where(bad, self.phi0, p)
            out[..., j] = p
            window = np.concatenate([p[..., None], window[..., :-1]], axis=-1)
        return out
