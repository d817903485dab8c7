"""Shared parts of the data-driven laws: the estimator's parameters, the step factor,
output saturation and rate bound, and the per-step skeleton of their runs.

Every law here takes one output and one input, or several: see :meth:`EstimatorLaw.check_channels`
for what a plant with channels needs, and :mod:`.coupling` for how a run groups them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from ...channels import channel_matrix, channel_values, per_channel_field, require_square
from ...errors import ParameterError
from ...validation import check_choice, check_real, set_field
from ..base import Law, LawRun
from ..solvers import clip_to_feasible
from .coupling import COUPLINGS, ChannelLayout
from .estimation import RESETS, PPDEstimator, check_dominance_constants
from .stale import LastFresh, fresh_data_step

__all__ = ["EstimatorLaw", "OutputLimits", "DataDrivenRun", "PAPER_PARAMETERS", "check_estimator_constants"]

#: Section 4.1 of the paper (see the reproducing page).
PAPER_PARAMETERS = dict(
    eps=1e-3, lam=18.0, mu=1e-4, eta=1.0, delta=0.5, M=10.0, phi0=1.5, theta0=(0.3, 0.3, 0.3), N=5, Nu=1, n_p=3
)


def check_estimator_constants(law: Law, *, lam_per_input: bool = False) -> None:
    """Check and normalize a law's ``eta`` in (0, 1] and ``mu``, ``lam``, ``eps`` > 0 (every
    estimator of the family: the CFDL laws and :mod:`~toolbox.controllers.mfac.forms`).

    Parameters
    ----------
    law : Law
        A frozen law with those four fields; they are set to their float values.
    lam_per_input : bool, default False
        Accept ``lam`` as one value per input too (a tuple, each > 0).

    Raises
    ------
    ParameterError
        A value outside its range, or not a real number.
    """
    set_field(law, "eta", check_real("eta", law.eta, low=0.0, high=1.0, low_open=True))
    for name in ("mu", "eps"):
        set_field(law, name, check_real(name, getattr(law, name), low=0.0, low_open=True))
    set_field(law, "lam", per_channel_field("lam", law.lam, low=0.0, low_open=True) if lam_per_input
              else check_real("lam", law.lam, low=0.0, low_open=True))


def _check_phi0(value) -> float | tuple[tuple[float, ...], ...]:
    """A nonzero number, or a matrix (outputs × inputs) of finite numbers, not all zero."""
    try:
        scalar = np.ndim(value) == 0
    except ValueError:  # ragged rows: no array, so the matrix message below
        scalar = False
    if scalar:
        return check_real("phi0", value, nonzero=True)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ParameterError("phi0", value, "a nonzero real number or a matrix of finite real numbers "
                                            "(one row per output, one column per input)")
    if not np.any(arr):
        raise ParameterError("phi0", value, "a matrix with a nonzero element")
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclasses.dataclass(frozen=True, kw_only=True)
class EstimatorLaw(Law):
    """Parameters every law of the MFAC family shares: the PPD estimator (16)–(17) and λ.

    Parameters
    ----------
    eta : float, default 1.0
        Step size of the PPD update (16), in (0, 1].
    mu : float, default 1.0
        Weight on the PPD change in (15), > 0.
    lam : float or sequence of float, default 1.0
        Weight on the input change, > 0; on a plant with several inputs one number for
        all or one per input.
    eps : float, default 1e-5
        Reset threshold of (17), > 0.
    phi0 : float or matrix, default 1.0
        Initial PPD estimate ``phi_hat(1)``, nonzero; its sign is kept by the resets. On
        a plant with several channels a number fills the diagonal of a square plant's
        pseudo-Jacobian (zeros elsewhere), or give the ``ny × nu`` matrix.
    coupling : {"full", "diagonal"}, default "full"
        ``"full"``: one pseudo-Jacobian matrix of every channel; ``"diagonal"``: a square
        plant as ``ny`` single-channel loops, output ``c`` with input ``c``, each with its
        own estimate and law (``phi0`` must then be diagonal). See :mod:`.coupling`.
    reset : {"sign", "dominance", "bounds"}, default "sign"
        The estimator's reset rule: ``"sign"`` is (17), element by element;
        ``"dominance"`` the textbook's diagonal-dominance rule for square plants, with
        ``b1``, ``b2`` and ``alpha``; ``"bounds"`` the MFAC book's example code (the
        diagonal elements kept within ``[eps, phi_max]`` in size, with no sign test). See
        :class:`~toolbox.controllers.mfac.estimation.PPDEstimator`.
    b1, b2 : float, optional
        ``"dominance"`` only: an off-diagonal element is reset above ``b1``, a diagonal one
        below ``b2`` (both > 0).
    alpha : float, optional
        ``"dominance"`` only: a diagonal element is reset above ``alpha * b2`` (``alpha >= 1``).
    phi_max : float, optional
        ``"bounds"`` only: a diagonal element is reset above it (> 0).
    """

    eta: float = 1.0
    mu: float = 1.0
    lam: float | tuple[float, ...] = 1.0
    eps: float = 1e-5
    phi0: float | tuple[tuple[float, ...], ...] = 1.0
    coupling: str = "full"
    reset: str = "sign"
    b1: float | None = None
    b2: float | None = None
    alpha: float | None = None
    phi_max: float | None = None

    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_estimator_constants(self, lam_per_input=True)
        set_field(self, "phi0", _check_phi0(self.phi0))
        check_choice("coupling", self.coupling, COUPLINGS)
        check_choice("reset", self.reset, RESETS)
        if self.reset == "bounds":
            if self.phi_max is None:
                raise ParameterError("phi_max", None, 'a real number > 0 (reset="bounds" needs it)')
            set_field(self, "phi_max", check_real("phi_max", self.phi_max, low=0.0, low_open=True))
        check_dominance_constants(self)
        if self.reset != "bounds" and self.phi_max is not None:
            raise ParameterError("phi_max", self.phi_max, 'None: only reset="bounds" reads it')

    @property
    def lookback(self) -> int:
        """2: the estimator reads ``Δu(t-1) = u(t-1) - u(t-2)``."""
        return 2

    #: True for a law whose run takes several channels (``start(batch, steps, ny=, nu=)``);
    #: a law of the family that does not is refused on such a plant as the base refuses it.
    takes_channels: ClassVar[bool] = False

    def check_channels(self, ny: int, nu: int) -> None:
        """Take a plant of ``ny`` outputs and ``nu`` inputs, or raise before the first step.

        A law that :attr:`takes_channels` takes any channel counts; ``coupling="diagonal"``
        and ``reset="dominance"`` need a square plant. ``phi0`` must be a number (square plants) or an ``ny × nu``
        matrix (diagonal with ``coupling="diagonal"``); every per-input parameter one
        number or ``nu`` of them.

        Raises
        ------
        ParameterError
            Naming the parameter and the expected shape.
        """
        if not self.takes_channels:
            super().check_channels(ny, nu)
        if self.coupling == "diagonal":
            require_square(f'{type(self).__name__} with coupling="diagonal"', ny, nu)
        if self.reset == "dominance":
            require_square(f'{type(self).__name__} with reset="dominance"', ny, nu)
        phi0 = channel_matrix("phi0", self.phi0, ny, nu)
        if self.coupling == "diagonal" and np.any(phi0[~np.eye(ny, nu, dtype=bool)]):
            raise ParameterError("phi0", self.phi0, f'a diagonal {ny} × {nu} matrix: coupling="diagonal" estimates '
                                                    "the diagonal only")
        if self.coupling == "diagonal" and not np.all(np.diagonal(phi0)):
            raise ParameterError("phi0", self.phi0, "a matrix with a nonzero diagonal: each loop of "
                                                    'coupling="diagonal" needs a nonzero initial estimate')
        limits = OutputLimits._limits_per_input if isinstance(self, OutputLimits) else ()
        for name in ("lam", *limits):
            if getattr(self, name) is not None:
                channel_values(name, getattr(self, name), nu, what="input")

    def _layout(self, ny: int, nu: int) -> ChannelLayout:
        return ChannelLayout(ny, nu, self.coupling)

    def _initial_state(self, layout: ChannelLayout) -> float | np.ndarray:
        """``phi0`` in the estimator's shape: the number itself for a single channel (today's
        arrays), else the initial blocks ``(K, p, q)``."""
        phi0 = channel_matrix("phi0", self.phi0, layout.ny, layout.nu)
        return float(phi0[0, 0]) if layout.single else layout.blocks(phi0)

    def _per_input_values(self, name: str, layout: ChannelLayout):
        """A per-input field as the run uses it: the number for a single channel, else ``(K, q)``."""
        values = channel_values(name, getattr(self, name), layout.nu, what="input")
        return float(values[0]) if layout.single else layout.per_input(values)

    def _estimator(self, batch: int, layout: ChannelLayout | None = None) -> PPDEstimator:
        layout = layout or ChannelLayout()
        return PPDEstimator(batch, eta=self.eta, mu=self.mu, eps=self.eps, phi0=self._initial_state(layout),
                            reset=self.reset, b1=self.b1, b2=self.b2, alpha=self.alpha, phi_max=self.phi_max)


def _limit_field(law, name: str, **bounds) -> None:
    set_field(law, name, per_channel_field(name, getattr(law, name), **bounds))


@dataclasses.dataclass(frozen=True, kw_only=True)
class OutputLimits:
    """The step factor on the input increment, plain saturation and a rate bound of the output.

    On a plant with several inputs each of these takes one number for every input or
    one per input.

    Parameters
    ----------
    rho : float or sequence of float, default 1.0
        Step factor on the input increment, in (0, 1] (1 gives law (22) as printed).
    u_min, u_max : float or sequence of float, default -inf, inf
        Plain saturation of the output (the naive way to respect input bounds);
        default unbounded.
    du_max : float, sequence of float or None, default None
        Rate bound on the applied input, > 0: the law's ``u(t)`` is clipped into
        ``[u(t-1) - du_max, u(t-1) + du_max]`` as well as into ``[u_min, u_max]``
        (the interval of :func:`~toolbox.controllers.solvers.clip_to_feasible`,
        where the absolute bounds win if the two do not meet). Like the
        saturation it acts after the law: the estimator sees the input applied.
        ``None`` (or ``inf``): no rate bound, the law as printed.
    """

    rho: float | tuple[float, ...] = 1.0
    u_min: float | tuple[float, ...] = -math.inf
    u_max: float | tuple[float, ...] = math.inf
    du_max: float | tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _limit_field(self, "rho", low=0.0, high=1.0, low_open=True)
        check_input_bounds(self)
        if self.du_max is not None:
            _limit_field(self, "du_max", low=0.0, low_open=True, allow_inf=True)

    #: The fields that take one value per input.
    _limits_per_input = ("rho", "u_min", "u_max", "du_max")

    @property
    def saturated(self) -> bool:
        """True if the output is clipped into ``[u_min, u_max]`` (on some input)."""
        return saturates(self)

    @property
    def rate_bounded(self) -> bool:
        """True if ``|u(t) - u(t-1)|`` is bounded by a finite ``du_max`` (on some input)."""
        return self.du_max is not None and bool(np.any(np.isfinite(self.du_max)))


def check_input_bounds(law) -> None:
    """Check and normalize a frozen law's ``u_min`` and ``u_max``: each a number or one per
    input (infinite allowed), ``u_min < u_max`` wherever the two can be compared before the
    plant is known (both numbers, one a number, or sequences of one length).

    Raises
    ------
    ParameterError
        Not real numbers, or ``u_min >= u_max``.
    """
    _limit_field(law, "u_min", allow_inf=True)
    _limit_field(law, "u_max", allow_inf=True)
    low, high = np.asarray(law.u_min, dtype=float), np.asarray(law.u_max, dtype=float)
    if low.shape == high.shape or low.ndim == 0 or high.ndim == 0:
        if not np.all(low < high):
            raise ParameterError("u_min", law.u_min, f"< u_max = {law.u_max}")


def saturates(law) -> bool:
    """True if a law's ``u_min`` or ``u_max`` is finite on some input (its output is clipped)."""
    return not (np.all(np.isinf(law.u_min)) and np.all(np.isinf(law.u_max)))


def _per_input(law, name: str, nu: int, single: bool):
    """A law's number or per-input value as the run applies it: a float for a single channel,
    else one value per input ``(nu,)`` (``None``: inf)."""
    value = getattr(law, name)
    value = channel_values(name, math.inf if value is None else value, nu, what="input")
    return float(value[0]) if single else value


def input_bounds(law, nu: int, single: bool):
    """``(u_min, u_max)`` as a run on ``nu`` inputs clips with them: floats for a single
    channel, else arrays ``(nu,)``. ``u_min < u_max`` holds on every input here:
    :func:`check_input_bounds` compared them on construction wherever both fit ``nu``
    inputs (a number, or sequences of one length).

    Raises
    ------
    ParameterError
        A per-input bound of another length than the plant's inputs.
    """
    return _per_input(law, "u_min", nu, single), _per_input(law, "u_max", nu, single)


def _plant_limits(law, layout: ChannelLayout):
    """``(rho, u_min, u_max, du_max)`` as the run applies them: numbers for a single channel,
    else one value per input ``(nu,)`` (``du_max`` inf where unbounded)."""
    nu, single = layout.nu, layout.single
    rho = _per_input(law, "rho", nu, single)
    u_min, u_max = input_bounds(law, nu, single)
    return rho, u_min, u_max, _per_input(law, "du_max", nu, single)


class DataDrivenRun(LawRun):
    """Per-step skeleton: estimate the PPD, take the law's increment, scale, saturate
    (and rate-bound), record.

    Subclasses implement :meth:`increment`; the law must combine
    :class:`EstimatorLaw` and :class:`OutputLimits`. A law that also has
    :class:`~toolbox.controllers.mfac.stale.StaleDataOptions` with an option set reads the
    arrival flags (``acts_on_stale_data``) and takes its step from
    :func:`~toolbox.controllers.mfac.stale.fresh_data_step`.

    The run takes the histories in the plant's shapes (``(steps + 1, B)`` for a single
    channel, ``(steps + 1, B, ny)`` and ``(steps + 2, B, nu)`` otherwise) and computes on
    the blocks of its :attr:`layout`.

    Attributes
    ----------
    layout : ChannelLayout
        The blocks the run computes on.
    estimator : PPDEstimator
        The estimate; ``estimator.phi`` is ``(B,)`` for a single channel, else the blocks.
    phi_log : ndarray
        The estimate per step in the plant's shape: ``(steps + 1, B)`` or
        ``(steps + 1, B, ny, nu)``; the ``phi`` signal of the results.
    advancing : ndarray of bool or None
        The rows (blocks) whose estimator state advances at this step (``None``: all); a
        subclass with more estimator state (the AR predictor) gates it with this.
    """

    #: The PPD estimate and, with the stale-data options, the memory of the last fresh step.
    carried = ("estimator.phi", "last_fresh.started", "last_fresh.y", "last_fresh.u_before")

    def __init__(self, law: EstimatorLaw, batch: int, steps: int, ny: int = 1, nu: int = 1):
        law.check_channels(ny, nu)  # also a single channel's: a per-input parameter of length 2 is refused
        self.config = law
        self.layout = layout = law._layout(ny, nu)
        self.estimator = law._estimator(batch, layout)
        self.phi_log = np.full((steps + 1, batch, *(() if layout.single else (ny, nu))), np.nan)
        self._lam = law._per_input_values("lam", layout)
        self._lam_blocks = self._lam if layout.single else self._lam.reshape(layout.K, 1, layout.q)
        self._reference = None  # the reference array a run has prepared for (its identity)
        limits = isinstance(law, OutputLimits)
        # A law without OutputLimits (the constrained step) applies its move as it is: rho = 1 on every input.
        no_limits = (1.0 if layout.single else np.ones(nu), None, None, None)
        self._rho, u_min, u_max, du_max = _plant_limits(law, layout) if limits else no_limits
        self._rho_blocks = self._rho if layout.single else layout.per_input(self._rho)
        self._clip = (u_min, u_max) if limits and law.saturated else None  # decided once, not per step
        self._rate = (u_min, u_max, du_max) if limits and law.rate_bounded else None
        self.acts_on_stale_data = bool(getattr(law, "acts_on_stale_data", False))
        self.last_fresh = LastFresh(batch, layout) if self.acts_on_stale_data else None
        self.advancing = None

    def take_realization_values(self, values: dict[str, np.ndarray]) -> None:
        """One value per realization of ``eta``, ``mu``, ``lam`` or ``rho`` (arrays ``(B,)``)
        in place of the law's numbers, for a single-channel run.

        Each of them enters the run's expressions elementwise over the batch (the
        estimator's gain ``eta Δu / (mu + Δu²)``, the law's ``lam``, the step ``rho Δu``),
        so realization ``b`` computes what a run of the law at ``values[name][b]``
        computes, bit for bit.

        Raises
        ------
        ParameterError
            A run with several channels, a name outside the law's
            :attr:`~toolbox.controllers.Law.realization_fields`, or an array of another
            shape than ``(B,)``.
        """
        allowed = type(self.config).realization_fields
        if values and not self.layout.single:
            raise ParameterError("realization values", sorted(values), "none on a plant with several channels")
        batch = self.estimator.phi.shape[0]
        for name, value in values.items():
            if name not in allowed:
                raise ParameterError("realization values", name, f"one of {', '.join(allowed)}")
            arr = np.asarray(value, dtype=float)
            if arr.shape != (batch,):
                raise ParameterError(f"realization values[{name!r}] shape", arr.shape,
                                     f"({batch},): one per realization")
            if name in ("eta", "mu"):
                setattr(self.estimator, name, arr)
            elif name == "lam":
                self._lam = self._lam_blocks = arr
            else:
                self._rho = self._rho_blocks = arr

    def increment(self, t: int, phi: np.ndarray, y_hat_t: np.ndarray, y_star: np.ndarray) -> np.ndarray:
        """The input increment ``u(t) - u(t-1)`` before the step factor and saturation.

        ``phi`` is the estimate as blocks ``(B, K, p, q)``, ``y_hat_t`` the output used,
        ``(B, K, p)``, and ``y_star`` the reference as the loop has it; returns ``(B, K, q)``
        (for a single channel all three are ``(B,)``: see :mod:`.coupling`).
        """
        raise NotImplementedError

    def estimate(self, t: int, dy_hat: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Update the PPD estimate with ``Δy_hat(t)`` and ``Δu(t-1)``; record it and return it
        in the plant's shape (``(B,)`` or ``(B, ny, nu)``)."""
        L = self.layout
        if L.single:  # the layout's helpers hand a single channel's arrays back: skip the calls
            self.estimator.update(dy_hat[t], u[t - 1] - u[t - 2])
            self.phi_log[t] = phi = self.estimator.phi
            return phi
        self.estimator.update(L.outputs(dy_hat[t]), L.inputs(u[t - 1] - u[t - 2]))
        self.phi_log[t] = phi = L.matrix(self.estimator.phi)
        return phi

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        L = self.layout
        if self.acts_on_stale_data:
            if arrived is None:
                raise ParameterError("arrived", None, "the arrival history: this law's stale-data options read it")
            u_t = fresh_data_step(self, t, y_hat, dy_hat, u, y_star, arrived)
        else:
            self.estimate(t, dy_hat, u)
            if L.single:  # as below, without the helpers' calls that hand a single channel's arrays back
                du = self.increment(t, self.estimator.phi, y_hat[t], y_star)
            else:
                du = L.plant_inputs(self.increment(t, self.estimator.phi, L.outputs(y_hat[t]), y_star))
            u_t = u[t - 1] + self._rho * du
        if self._rate is not None:
            u_t = clip_to_feasible(u_t, u[t - 1], *self._rate)
        elif self._clip is not None:
            u_t = np.clip(u_t, *self._clip)
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"phi": self.phi_log}
