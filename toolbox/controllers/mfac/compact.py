"""Compact-form model-free adaptive control (Hou & Jin): the MFAC law, with one channel or several."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...registry import register
from ...validation import check_choice
from .estimation import summed
from .law import DataDrivenRun, EstimatorLaw, OutputLimits
from .stale import StaleDataOptions

__all__ = ["MFACLaw", "NORMS"]

#: The values of :class:`MFACLaw`'s ``norm``.
NORMS = ("frobenius", "spectral")


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class MFACLaw(StaleDataOptions, OutputLimits, EstimatorLaw):
    """``u(t) = u(t-1) + rho * phi / (lam + phi^2) * (y*(t+1) - y_hat(t))``.

    Uses the shared PPD estimator (16)–(17). On a plant with several channels ``phi`` is
    the pseudo-Jacobian matrix ``Φ`` (``ny × nu``) and the law
    ``u(t) = u(t-1) + rho * Φ^T (y*(t+1) - y_hat(t)) / (lam + ||Φ||^2)``, with ``rho`` and
    ``lam`` per input if given so (input ``j`` divides by ``lam_j + ||Φ||^2``). Any channel
    counts are taken (one output and several inputs too); ``coupling="diagonal"`` makes a
    square plant ``ny`` single-channel MFAC loops.

    Parameters
    ----------
    eta, mu, lam, eps, phi0 : float
        The estimator's parameters and the weight on the input change (see
        :class:`~toolbox.controllers.mfac.law.EstimatorLaw`).
    coupling, reset, b1, b2, alpha, phi_max
        How channels are grouped and the reset rule (see
        :class:`~toolbox.controllers.mfac.law.EstimatorLaw`).
    norm : {"frobenius", "spectral"}, default "frobenius"
        The matrix norm in ``lam + ||Φ||^2`` (the same number with one channel):
        Frobenius (the sum of the squared elements) or spectral (the largest singular
        value, as the MFAC book's MIMO example code has it).
    rho, u_min, u_max : float
        Step factor and output saturation (see
        :class:`~toolbox.controllers.mfac.law.OutputLimits`).
    du_max : float or None
        Rate bound on the applied input (default None: none); see
        :class:`~toolbox.controllers.mfac.law.OutputLimits`.
    stale, gate_estimator
        What the law does when a packet is lost (default: nothing special, as
        printed); see :mod:`toolbox.controllers.mfac.stale`.
    """

    norm: str = "frobenius"

    takes_channels = True
    realization_fields = ("eta", "mu", "lam", "rho")  # Law.realization_fields: elementwise in the run

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("norm", self.norm, NORMS)

    def start(self, batch, steps, ny: int = 1, nu: int = 1) -> _MFACRun:
        return _MFACRun(self, batch, steps, ny, nu)


def squared_norm(phi: np.ndarray, norm: str = "frobenius", *, blocks: bool = True) -> np.ndarray:
    """``||Φ||^2`` of every block ``(..., p, q)``: shape ``(..., 1, 1)`` (``blocks=False``: of
    every number, ``phi * phi``).

    Frobenius: the squared elements added in row-major order (one element:
    ``phi * phi``); spectral: the largest singular value squared (one element: the same
    ``phi * phi``).
    """
    if not blocks:
        return phi * phi
    p, q = phi.shape[-2:]
    if norm == "spectral" and (p, q) != (1, 1):
        s = np.linalg.norm(phi, ord=2, axis=(-2, -1))[..., None, None]
        return s * s
    squares = phi * phi
    return summed(squares.reshape(*squares.shape[:-2], 1, p * q))


class _MFACRun(DataDrivenRun):
    def increment(self, t, phi, y_hat_t, y_star):
        L = self.layout
        if self._reference is not y_star:  # the reference as blocks (K, p) per step, once per run
            self._reference_blocks = L.reference(y_star)
            self._reference = y_star
        error = self._reference_blocks[t + 1] - y_hat_t  # (B, K, p)
        if L.single:  # phi / (lam + phi^2) * e: the same terms, without the helpers' pass-through calls
            return phi / (self._lam_blocks + phi * phi) * error
        weight = self._lam_blocks + squared_norm(phi, self.config.norm, blocks=True)  # (B, K, 1, q)
        # Φ^T e / weight, the outputs added in order (one output: the term itself)
        return L.sum_outputs(phi / weight * L.column(error))
