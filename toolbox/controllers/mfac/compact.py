"""Compact-form model-free adaptive control (Hou & Jin): the MFAC law."""

from __future__ import annotations

import dataclasses

from ...registry import register
from .law import DataDrivenRun, EstimatorLaw, OutputLimits
from .stale import StaleDataOptions

__all__ = ["MFACLaw"]


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class MFACLaw(StaleDataOptions, OutputLimits, EstimatorLaw):
    """``u(t) = u(t-1) + rho * phi / (lam + phi^2) * (y*(t+1) - y_hat(t))``.

    Uses the shared PPD estimator (16)–(17).

    Parameters
    ----------
    eta, mu, lam, eps, phi0 : float
        The estimator's parameters and the weight on the input change (see
        :class:`~toolbox.controllers.mfac.law.EstimatorLaw`).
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

    def start(self, batch, steps) -> _MFACRun:
        return _MFACRun(self, batch, steps)


class _MFACRun(DataDrivenRun):
    def increment(self, t, phi, y_hat_t, y_star):
        return phi / (self.config.lam + phi * phi) * (y_star[t + 1] - y_hat_t)
