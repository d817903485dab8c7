"""Compact-form model-free adaptive control (Hou & Jin), SPEC §4."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from ..receivers import Receiver
from .datadriven import PAPER_PARAMETERS, DataDrivenController, DataDrivenRun

__all__ = ["MFAC"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class MFAC(DataDrivenController):
    """``u(t) = u(t-1) + rho * phi / (lam + phi^2) * (y*(t+1) - y_hat(t))``.

    Uses the shared PPD estimator (16)–(17); see :class:`DataDrivenController`
    for the parameters. Default receiver: the naive one (zero on loss, plain
    quantizer).
    """

    receiver: Receiver = dataclasses.field(default_factory=Receiver.naive)
    label: ClassVar[str] = "MFAC"
    presets: ClassVar[tuple[str, ...]] = ("paper",)

    @classmethod
    def paper(cls, **overrides) -> "MFAC":
        """The estimator and weight of the paper's Section 4.1 (eps, lam, mu, eta, phi0)."""
        keys = ("eps", "lam", "mu", "eta", "phi0")
        return cls(**({k: PAPER_PARAMETERS[k] for k in keys} | overrides))

    def start(self, batch, steps):
        return _MFACRun(self, batch, steps)


class _MFACRun(DataDrivenRun):
    def increment(self, t, phi, y_hat_t, y_star):
        return phi / (self.config.lam + phi * phi) * (y_star[t + 1] - y_hat_t)
