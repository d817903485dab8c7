"""Shared parts of the data-driven laws: the estimator's parameters, the step factor,
output saturation and rate bound, and the per-step skeleton of their runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import ParameterError
from ...validation import check_real, set_field
from ..base import Law, LawRun
from ..solvers import clip_to_feasible
from .estimation import PPDEstimator
from .stale import LastFresh, fresh_data_step

__all__ = ["EstimatorLaw", "OutputLimits", "DataDrivenRun", "PAPER_PARAMETERS", "check_estimator_constants"]

#: Section 4.1 of the paper (see the reproducing page).
PAPER_PARAMETERS = dict(
    eps=1e-3, lam=18.0, mu=1e-4, eta=1.0, delta=0.5, M=10.0, phi0=1.5, theta0=(0.3, 0.3, 0.3), N=5, Nu=1, n_p=3
)


def check_estimator_constants(law: Law) -> None:
    """Check and normalize a law's ``eta`` in (0, 1] and ``mu``, ``lam``, ``eps`` > 0 (every
    estimator of the family: the CFDL laws and :mod:`~toolbox.controllers.mfac.forms`).

    Parameters
    ----------
    law : Law
        A frozen law with those four fields; they are set to their float values.

    Raises
    ------
    ParameterError
        A value outside its range, or not a real number.
    """
    set_field(law, "eta", check_real("eta", law.eta, low=0.0, high=1.0, low_open=True))
    for name in ("mu", "lam", "eps"):
        set_field(law, name, check_real(name, getattr(law, name), low=0.0, low_open=True))


@dataclasses.dataclass(frozen=True, kw_only=True)
class EstimatorLaw(Law):
    """Parameters every law of the MFAC family shares: the PPD estimator (16)–(17) and λ.

    Parameters
    ----------
    eta : float, default 1.0
        Step size of the PPD update (16), in (0, 1].
    mu : float, default 1.0
        Weight on the PPD change in (15), > 0.
    lam : float, default 1.0
        Weight on the input change, > 0.
    eps : float, default 1e-5
        Reset threshold of (17), > 0.
    phi0 : float, default 1.0
        Initial PPD estimate ``phi_hat(1)``, nonzero; its sign is kept by the resets.
    """

    eta: float = 1.0
    mu: float = 1.0
    lam: float = 1.0
    eps: float = 1e-5
    phi0: float = 1.0

    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_estimator_constants(self)
        set_field(self, "phi0", check_real("phi0", self.phi0, nonzero=True))

    @property
    def lookback(self) -> int:
        """2: the estimator reads ``Δu(t-1) = u(t-1) - u(t-2)``."""
        return 2

    def _estimator(self, batch: int) -> PPDEstimator:
        return PPDEstimator(batch, eta=self.eta, mu=self.mu, eps=self.eps, phi0=self.phi0)


@dataclasses.dataclass(frozen=True, kw_only=True)
class OutputLimits:
    """The step factor on the input increment, plain saturation and a rate bound of the output.

    Parameters
    ----------
    rho : float, default 1.0
        Step factor on the input increment, in (0, 1] (1 gives law (22) as printed).
    u_min, u_max : float, default -inf, inf
        Plain saturation of the output (the naive way to respect input bounds);
        default unbounded.
    du_max : float or None, default None
        Rate bound on the applied input, > 0: the law's ``u(t)`` is clipped into
        ``[u(t-1) - du_max, u(t-1) + du_max]`` as well as into ``[u_min, u_max]``
        (the interval of :func:`~toolbox.controllers.solvers.clip_to_feasible`,
        where the absolute bounds win if the two do not meet). Like the
        saturation it acts after the law: the estimator sees the input applied.
        ``None`` (or ``inf``): no rate bound, the law as printed.
    """

    rho: float = 1.0
    u_min: float = -math.inf
    u_max: float = math.inf
    du_max: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "rho", check_real("rho", self.rho, low=0.0, high=1.0, low_open=True))
        set_field(self, "u_min", check_real("u_min", self.u_min, allow_inf=True))
        set_field(self, "u_max", check_real("u_max", self.u_max, allow_inf=True))
        if self.u_min >= self.u_max:
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}")
        if self.du_max is not None:
            set_field(self, "du_max", check_real("du_max", self.du_max, low=0.0, low_open=True, allow_inf=True))

    @property
    def saturated(self) -> bool:
        """True if the output is clipped into ``[u_min, u_max]``."""
        return not (math.isinf(self.u_min) and math.isinf(self.u_max))

    @property
    def rate_bounded(self) -> bool:
        """True if ``|u(t) - u(t-1)|`` is bounded by a finite ``du_max``."""
        return self.du_max is not None and math.isfinite(self.du_max)


class DataDrivenRun(LawRun):
    """Per-step skeleton: estimate the PPD, take the law's increment, scale, saturate
    (and rate-bound), record.

    Subclasses implement :meth:`increment`; the law must combine
    :class:`EstimatorLaw` and :class:`OutputLimits`. A law that also has
    :class:`~toolbox.controllers.mfac.stale.StaleDataOptions` with an option set reads the
    arrival flags (``acts_on_stale_data``) and takes its step from
    :func:`~toolbox.controllers.mfac.stale.fresh_data_step`.

    Attributes
    ----------
    advancing : ndarray of bool or None
        The rows whose estimator state advances at this step (``None``: all); a
        subclass with more estimator state (the AR predictor) gates it with this.
    """

    #: The PPD estimate and, with the stale-data options, the memory of the last fresh step.
    carried = ("estimator.phi", "last_fresh.started", "last_fresh.y", "last_fresh.u_before")

    def __init__(self, law: EstimatorLaw, batch: int, steps: int):
        self.config = law
        self.estimator = law._estimator(batch)
        self.phi_log = np.full((steps + 1, batch), np.nan)
        limits = isinstance(law, OutputLimits)
        self._clip = (law.u_min, law.u_max) if limits and law.saturated else None  # decided once, not per step
        self._rate = (law.u_min, law.u_max, law.du_max) if limits and law.rate_bounded else None
        self.acts_on_stale_data = bool(getattr(law, "acts_on_stale_data", False))
        self.last_fresh = LastFresh(batch) if self.acts_on_stale_data else None
        self.advancing = None

    def increment(self, t: int, phi: np.ndarray, y_hat_t: np.ndarray, y_star: np.ndarray) -> np.ndarray:
        """The input increment ``u(t) - u(t-1)`` before the step factor and saturation."""
        raise NotImplementedError

    def estimate(self, t: int, dy_hat: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Update the PPD estimate with ``Δy_hat(t)`` and ``Δu(t-1)``; record and return it."""
        phi = self.estimator.update(dy_hat[t], u[t - 1] - u[t - 2])
        self.phi_log[t] = phi
        return phi

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        cfg = self.config
        if self.acts_on_stale_data:
            if arrived is None:
                raise ParameterError("arrived", None, "the arrival history: this law's stale-data options read it")
            u_t = fresh_data_step(self, t, y_hat, dy_hat, u, y_star, arrived)
        else:
            phi = self.estimate(t, dy_hat, u)
            u_t = u[t - 1] + cfg.rho * self.increment(t, phi, y_hat[t], y_star)
        if self._rate is not None:
            u_t = clip_to_feasible(u_t, u[t - 1], *self._rate)
        elif self._clip is not None:
            u_t = np.clip(u_t, *self._clip)
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"phi": self.phi_log}
