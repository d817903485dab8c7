"""How a data-driven law groups a plant's channels: one block of every channel, or one per pair.

The laws of the MFAC family compute on *blocks*: a block is a group of ``p`` outputs and
``q`` inputs with its own ``p × q`` pseudo-Jacobian estimate and its own law. A law's
``coupling`` chooses the blocks:

``"full"``
    One block of all ``ny`` outputs and ``nu`` inputs (``K = 1``, ``p = ny``, ``q = nu``):
    the pseudo-Jacobian matrix of the compact form, estimated and used whole.
``"diagonal"``
    A square plant as ``n`` single-input single-output loops (``K = n``, ``p = q = 1``):
    output ``c`` is paired with input ``c``, each pair has its own estimate and its own
    law, and the off-diagonal elements of the pseudo-Jacobian are zero throughout
    (decentralised control).

With one output and one input both are the single-channel law. Signals enter and leave a
run in the plant's shapes (``(B,)`` for a single channel, ``(B, ny)`` / ``(B, nu)``
otherwise) and are reshaped to ``(B, K, p)`` / ``(B, K, q)`` on the way: a reshape, never
arithmetic, so the block form changes no number. A single channel keeps its ``(B,)``
arrays: it has no block axes, so the layout's axis helpers (:meth:`ChannelLayout.column`,
:meth:`ChannelLayout.sum_outputs`) leave its arrays as they are, and the law's
expressions are evaluated on them term for term.
"""

from __future__ import annotations

import numpy as np

__all__ = ["COUPLINGS", "ChannelLayout"]

#: The values of a law's ``coupling``.
COUPLINGS = ("full", "diagonal")


class ChannelLayout:
    """The blocks of a run on a plant of ``ny`` outputs and ``nu`` inputs (see the module docs).

    Parameters
    ----------
    ny, nu : int
        The plant's outputs and inputs.
    coupling : {"full", "diagonal"}
        ``"diagonal"`` needs ``ny == nu`` (the law checks it first).

    Attributes
    ----------
    K, p, q : int
        Number of blocks, outputs and inputs per block.
    single : bool
        One output and one input: the plant's arrays have no channel axis.
    state_shape : tuple of int
        The shape of a realization's estimate as the estimator keeps it: ``()`` for a
        single channel (today's arrays), else ``(K, p, q)``.
    """

    def __init__(self, ny: int = 1, nu: int = 1, coupling: str = "full"):
        self.ny, self.nu, self.coupling = ny, nu, coupling
        self.K, self.p, self.q = (1, ny, nu) if coupling == "full" else (ny, 1, 1)
        self.single = (ny, nu) == (1, 1)
        self.state_shape = () if self.single else (self.K, self.p, self.q)

    # -- signals in, out (a single channel's arrays pass unchanged) ----------------------------
    def outputs(self, y: np.ndarray, *, history: bool = False) -> np.ndarray:
        """``(B, ny)`` as ``(B, K, p)`` (``(T, B, ny)`` as ``(T, B, K, p)`` for a ``history``)."""
        return y if self.single else y.reshape(*y.shape[: 2 if history else 1], self.K, self.p)

    def inputs(self, u: np.ndarray, *, history: bool = False) -> np.ndarray:
        """``(B, nu)`` as ``(B, K, q)`` (``(T, B, nu)`` as ``(T, B, K, q)`` for a ``history``)."""
        return u if self.single else u.reshape(*u.shape[: 2 if history else 1], self.K, self.q)

    def reference(self, rows: np.ndarray) -> np.ndarray:
        """Reference rows ``(N, ny)`` as ``(N, K, p)``."""
        return rows if self.single else rows.reshape(rows.shape[0], self.K, self.p)

    def plant_inputs(self, u: np.ndarray) -> np.ndarray:
        """``(B, K, q)`` back in the plant's shape, ``(B, nu)``."""
        return u if self.single else u.reshape(u.shape[0], self.nu)

    def flags(self, arrived: np.ndarray, *, history: bool = False) -> np.ndarray:
        """Arrival flags per block: ``(B, ny)`` as ``(B, K)`` (``(T, B, K)`` for a ``history``).
        A block's data are fresh when every one of its outputs arrived."""
        if self.single:
            return arrived
        lead = arrived.shape[: 2 if history else 1]
        return arrived.reshape(*lead, self.K, self.p).all(axis=-1)

    # -- block axes ------------------------------------------------------------------------------
    def column(self, x: np.ndarray) -> np.ndarray:
        """Outputs ``(B, K, p)`` as a column ``(B, K, p, 1)`` against blocks ``(B, K, p, q)``."""
        return x if self.single else x[..., None]

    def sum_outputs(self, x: np.ndarray) -> np.ndarray:
        """``Σ_i x[..., i, :]`` of blocks ``(B, K, p, q)``, added in output order: ``(B, K, q)``."""
        if self.single:
            return x
        from .estimation import summed

        return summed(x, axis=-2)[..., 0, :]

    def per_block(self, flags: np.ndarray) -> np.ndarray:
        """Flags per block ``(B, K)`` against the block's outputs or inputs, ``(B, K, 1)``."""
        return flags if self.single else flags[..., None]

    # -- parameters ----------------------------------------------------------------------------
    def per_input(self, values: np.ndarray) -> np.ndarray:
        """One value per input, ``(nu,)``, as ``(K, q)`` (input ``k * q + j`` is block ``k``'s ``j``)."""
        return np.asarray(values, dtype=float).reshape(self.K, self.q)

    def blocks(self, matrix: np.ndarray) -> np.ndarray:
        """An ``ny × nu`` matrix (the initial estimate) as the blocks ``(K, p, q)``."""
        matrix = np.asarray(matrix, dtype=float)
        if self.coupling == "full":
            return matrix.reshape(1, self.ny, self.nu)
        return np.diagonal(matrix).reshape(self.K, 1, 1)

    # -- estimates in the plant's shape --------------------------------------------------------
    def matrix(self, state: np.ndarray) -> np.ndarray:
        """A batch of estimates in the estimator's shape as the plant's: ``(B,)`` for a single
        channel, else ``(B, ny, nu)`` (``"diagonal"``: zeros off the diagonal)."""
        if self.single:
            return state
        if self.coupling == "full":
            return state.reshape(state.shape[0], self.ny, self.nu)
        out = np.zeros((state.shape[0], self.ny, self.nu))
        idx = np.arange(self.ny)
        out[:, idx, idx] = state.reshape(state.shape[0], self.K)
        return out

    def state(self, matrix: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`matrix`: ``(B,)`` / ``(B, ny, nu)`` in the estimator's shape."""
        B = matrix.shape[0]
        if self.single:
            return matrix.reshape(B)
        if self.coupling == "full":
            return matrix.reshape(B, 1, self.ny, self.nu)
        return np.diagonal(matrix, axis1=1, axis2=2).reshape(B, self.K, 1, 1)

    def sequence_matrix(self, sequence: np.ndarray) -> np.ndarray:
        """A sequence of estimates ``(B, *state_shape, n)`` as the plant's: ``(B, n)`` for a single
        channel, else ``(B, n, ny, nu)``."""
        if self.single:
            return sequence
        return np.stack([self.matrix(sequence[..., j]) for j in range(sequence.shape[-1])], axis=1)
