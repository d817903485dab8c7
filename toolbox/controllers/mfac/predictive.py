"""Model-free adaptive predictive control: law (22) and the parameters it shares with
the constrained step.

* :class:`PredictionParameters` — horizons ``N``, ``Nu`` and the AR predictor of the
  PPD (18)–(21), shared by law (22) and the constrained QP step;
* :class:`PredictiveLaw` — law (22) with a step factor and output saturation.

MFAPC, QDDMFAPC and IMFAPC are this law with different receivers (see
:mod:`toolbox.controllers.presets`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ParameterError, TheoremConditionWarning, warn_caller
from ...registry import register
from ...validation import check_int, check_real, check_vector, check_window, set_field
from .estimation import ARPredictor
from .law import DataDrivenRun, EstimatorLaw, OutputLimits
from .prediction import prediction_matrix, predictive_increments, predictive_step_nu1
from .stale import StaleDataOptions

__all__ = ["PredictionParameters", "PredictiveLaw", "PredictiveRun"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class PredictionParameters(EstimatorLaw):
    """The estimator, the horizons and the AR predictor of the PPD (18)–(21).

    Parameters
    ----------
    N : int, default 5
        Prediction horizon, in [1, 1000].
    Nu : int, default 1
        Control horizon, 1 <= Nu <= N. With ``Nu = 1`` the AR predictor does not
        enter the law and is not run.
    n_p : int, default 3
        Order of the AR model of the PPD (18)–(21), in [1, 1000].
    delta : float, default 0.5
        Regularisation of the AR update, in (0, 1].
    M : float, default 10.0
        Reset bound on ``||theta||``, > 0.
    theta0 : sequence of float
        Initial AR parameters, length ``n_p`` (default: 1/n_p each).
    eta, mu, lam, eps, phi0 : float
        See :class:`~toolbox.controllers.mfac.law.EstimatorLaw`.

    Warns
    -----
    TheoremConditionWarning
        If ``mu <= eta**2 / 16`` (Theorem 2's sufficient condition fails; the
        paper's own parameters do).
    """

    N: int = 5
    Nu: int = 1
    n_p: int = 3
    delta: float = 0.5
    M: float = 10.0
    theta0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "N", check_window("N", self.N, low=1))
        set_field(self, "Nu", check_int("Nu", self.Nu, low=1, high=self.N))
        set_field(self, "n_p", check_window("n_p", self.n_p, low=1))
        set_field(self, "delta", check_real("delta", self.delta, low=0.0, high=1.0, low_open=True))
        set_field(self, "M", check_real("M", self.M, low=0.0, low_open=True))
        theta0 = (1.0 / self.n_p,) * self.n_p if self.theta0 is None else self.theta0
        theta0 = check_vector("theta0", theta0, length=self.n_p)
        if not np.linalg.norm(theta0) < self.M:
            raise ParameterError("theta0", theta0, f"a vector with norm < M = {self.M:g}")
        set_field(self, "theta0", theta0)
        self._warn_theorem2()

    def _warn_theorem2(self) -> None:
        """Warn when Theorem 2's sufficient condition mu > eta**2 / 16 is broken."""
        if not self.mu > self.eta**2 / 16:
            warn_caller(
                f"{type(self).__name__}: mu={self.mu:g} <= eta^2/16={self.eta**2 / 16:g} breaks Theorem 2's "
                "condition mu > eta^2/16; the paper's boundedness guarantee does not apply (the run proceeds)",
                TheoremConditionWarning,
                once=True,
            )

    @property
    def horizon(self) -> int:
        return self.N


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class PredictiveLaw(StaleDataOptions, OutputLimits, PredictionParameters):
    """Law (22): ``u(t) = u(t-1) + rho * g^T (G1^T G1 + lam I)^-1 G1^T (Y*_N(t+1) - 1_N y_hat(t))``.

    On a plant with several channels the estimate is a pseudo-Jacobian matrix, each of
    its elements predicted by its own AR model (18)–(21), ``G1`` block lower-triangular
    (``N·ny × Nu·nu``) and ``lam`` one weight per input (:mod:`.prediction`); any channel
    counts are taken. ``coupling="diagonal"`` makes a square plant ``ny`` single-channel
    laws (22), one per output-input pair. The theory page's "Several channels" says how
    the law extends the paper's.

    Parameters
    ----------
    N, Nu, n_p, delta, M, theta0
        Horizons and AR predictor: see :class:`PredictionParameters`.
    eta, mu, lam, eps, phi0 : float
        Estimator and weight: see :class:`~toolbox.controllers.mfac.law.EstimatorLaw`.
    coupling, reset, b1, b2, alpha, phi_max
        How channels are grouped and the reset rule (see
        :class:`~toolbox.controllers.mfac.law.EstimatorLaw`).
    rho, u_min, u_max : float
        Step factor and output saturation: see
        :class:`~toolbox.controllers.mfac.law.OutputLimits`.
    du_max : float or None
        Rate bound on the applied input (default None: none); see
        :class:`~toolbox.controllers.mfac.law.OutputLimits`.
    stale : {None, "hold", "predict"}, default None
        The law at a step whose packet did not arrive; ``None`` is (22) as printed.
        See :mod:`toolbox.controllers.mfac.stale`.
    gate_estimator : bool, default False
        Run the estimator and the AR predictor at fresh steps only, on the increment
        over the gap (False: as printed).
    """

    takes_channels = True
    realization_fields = ("eta", "mu", "lam", "rho")  # Law.realization_fields: elementwise in the run

    def start(self, batch, steps, ny: int = 1, nu: int = 1) -> PredictiveRun:
        return PredictiveRun(self, batch, steps, ny, nu)


class PredictiveRun(DataDrivenRun):
    """A batched run of law (22) (MFAPC, QDDMFAPC, IMFAPC; the QP step builds on it).

    What a law built on it (the constrained step) uses, in the plant's shapes:
    :meth:`estimate` (``Φ̂(t)``: ``(B,)`` or ``(B, ny, nu)``), :meth:`phi_sequence`
    (``Φ̂(t) ... Φ̂(t+Nu-1)``: ``(B, Nu)`` or ``(B, Nu, ny, nu)``), and
    :func:`~toolbox.controllers.mfac.prediction.prediction_matrix` on it (``(B, N, Nu)`` or
    ``(B, N·ny, Nu·nu)``, rows by step then output, columns by move then input).
    """

    #: The estimator's state and, with ``Nu > 1``, the AR predictor's.
    carried = (*DataDrivenRun.carried, "predictor.theta", "predictor.history")

    def __init__(self, config: PredictiveLaw, batch: int, steps: int, ny: int = 1, nu: int = 1):
        super().__init__(config, batch, steps, ny, nu)
        self.predictor = None
        if config.Nu > 1:
            self.predictor = ARPredictor(
                batch, n_p=config.n_p, delta=config.delta, M=config.M, theta0=config.theta0,
                phi0=config._initial_state(self.layout), eps=config.eps,
            )
        L = self.layout
        # lam per column of G1 (move c, input j: column c * q + j), per block
        self._lam_columns = (self._lam if L.single else
                             np.broadcast_to(self._lam[:, None, :], (L.K, config.Nu, L.q)).reshape(L.K, -1))
        self._window_sums = None
        self._reference = None

    def take_realization_values(self, values: dict[str, np.ndarray]) -> None:
        """As :meth:`DataDrivenRun.take_realization_values`; with ``Nu > 1`` ``lam`` enters the
        solve of (22) as one weight per realization and move (the same diagonal, a row each)."""
        super().take_realization_values(values)
        if "lam" in values:
            Nu = self.config.Nu
            self._lam_columns = self._lam if Nu == 1 else np.repeat(self._lam[:, None], Nu, axis=1)

    def _sequence(self, state: np.ndarray) -> np.ndarray:
        """``phi(t) ... phi(t+Nu-1)`` in the estimator's shape with a last axis of ``Nu``:
        runs the AR update."""
        if self.predictor is None:
            return state[..., None]
        self.predictor.update(state, where=self.advancing)
        return np.concatenate([state[..., None], self.predictor.predict(self.config.Nu - 1)], axis=-1)

    def phi_sequence(self, phi: np.ndarray) -> np.ndarray:
        """``phi(t), phi(t+1), ..., phi(t+Nu-1)``: runs the AR update (call once per step,
        after :meth:`estimate`, with its result).

        Shape ``(B, Nu)`` for a single channel, else ``(B, Nu, ny, nu)``.
        """
        return self.layout.sequence_matrix(self._sequence(self.layout.state(phi)))

    def increment(self, t, phi, y_hat_t, y_star) -> np.ndarray:
        cfg, L = self.config, self.layout
        if self.predictor is None:
            if self._reference is not y_star:  # Σ_{j=1..N} y*(t+j) for every t, once per run
                c = np.concatenate([np.zeros((1, *y_star.shape[1:])), np.cumsum(y_star, axis=0)])
                self._window_sums = L.reference(c[cfg.N + 1 :] - c[1 : c.shape[0] - cfg.N])
                self._reference = y_star
            return predictive_step_nu1(phi, self._window_sums[t] - cfg.N * y_hat_t, cfg.N, self._lam)
        B, N = phi.shape[0], cfg.N
        sequence = self._sequence(phi)  # (B, Nu) for one channel, else (B, K, p, q, Nu)
        future = y_star[t + 1 : t + N + 1]
        if L.single:
            G, error = prediction_matrix(sequence, N), future[None, :] - y_hat_t[:, None]  # (B, N, Nu), (B, N)
        else:
            G = prediction_matrix(np.moveaxis(sequence, -1, 2), N)  # (B, K, N p, Nu q)
            error = (np.moveaxis(L.reference(future), 0, 1)[None] - y_hat_t[:, :, None, :]).reshape(B, L.K, N * L.p)
        first = predictive_increments(G, error, self._lam_columns)[..., : L.q]  # every input's first move
        return first[..., 0] if L.single else first
