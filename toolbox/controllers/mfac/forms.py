"""Partial- and full-form dynamic linearization MFAC (PFDL-MFAC, FFDL-MFAC).

The compact form (:class:`~toolbox.controllers.mfac.compact.MFACLaw`) linearizes the plant
around its last input change with one number, the pseudo-partial derivative. The
partial form (Hou and Jin, *Model Free Adaptive Control*, CRC 2013, Section 4.3)
uses a vector over the last ``L`` input changes, the full form (Section 4.4) a
vector over the last ``Ly`` output changes and ``Lu`` input changes:

.. math::

    \\Delta y(t+1) = \\Phi(t)^T \\Delta H(t), \\quad
    \\Delta H(t) = [\\Delta y(t), \\dots, \\Delta y(t-L_y+1),
    \\Delta u(t), \\dots, \\Delta u(t-L_u+1)]^T .

PFDL is FFDL with ``Ly = 0`` and ``Lu = L``; CFDL is PFDL with ``L = 1``. Both
share one run (:class:`FormRun`): the pseudo-gradient estimate
(:class:`PseudoGradientEstimator`, the vector form of (16)–(17))

.. math::

    \\hat\\Phi(t) = \\hat\\Phi(t-1) + \\frac{\\eta \\, \\Delta H(t-1)}{\\mu + \\|\\Delta H(t-1)\\|^2}
    \\big(\\Delta \\hat y(t) - \\hat\\Phi(t-1)^T \\Delta H(t-1)\\big),

then the law, with ``k = Ly + 1`` the component that multiplies ``Δu(t)`` and
``a = phi_k / (lam + phi_k^2)``:

.. math::

    u(t) = u(t-1) + a \\Big[\\rho_k (y^*(t+1) - \\hat y(t))
    - \\sum_{i=1}^{L_y} \\rho_i \\phi_i \\Delta \\hat y(t-i+1)
    - \\sum_{i=L_y+2}^{L_y+L_u} \\rho_i \\phi_i \\Delta u(t+L_y-i+1)\\Big].

Like the compact form, the laws read only what the receiver delivers
(``y_hat``, ``dy_hat``) and the inputs applied, and run over a batch of
realizations at once. Histories before time 0 are zero (the plant at rest).
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from ...errors import ParameterError
from ...registry import register
from ...rowwise import ordered_sum
from ...validation import check_choice, check_real, check_vector, check_window, set_field
from ..base import Law, LawRun
from .law import check_estimator_constants

__all__ = ["RESETS", "PseudoGradientEstimator", "FormLaw", "FullFormLaw", "PartialFormLaw", "FormRun"]

#: Reset rules of the pseudo-gradient estimate (see :class:`FormLaw`).
RESETS = ("vector", "component")
#: What a run keeps per component of the pseudo-gradient (the orders are capped for it).
_RECORDS = "the pseudo-gradient estimate it records"


class PseudoGradientEstimator:
    """Batched pseudo-gradient estimate ``Phi_hat(t)``, the vector form of (16)–(17).

    Parameters
    ----------
    batch : int
        Number of realizations.
    eta, mu, eps : float
        Step size, weight and reset threshold.
    phi0 : sequence of float
        ``Phi_hat(1)``, length ``n``.
    key : int
        Index (0-based) of the component whose sign the resets keep (the one that
        multiplies ``Δu(t)``).
    reset : {"vector", "component"}
        ``"vector"``: the whole estimate returns to ``phi0`` where
        ``||Phi|| <= eps``, ``||ΔH(t-1)|| <= eps`` or the key component's sign differs
        from ``phi0``'s (with ``n = 1`` exactly the rule of the compact form).
        ``"component"``: only the key component is set to ``phi_reset`` where it fell
        below ``eps`` in the direction of its initial sign, ``sign(phi0_k) phi_k < eps``
        (the rule of Hou and Jin's published example code); the regressor is not
        tested.
    phi_reset : float
        Value of the ``"component"`` reset.
    """

    def __init__(self, batch: int, *, eta: float, mu: float, eps: float, phi0, key: int, reset: str = "vector",
                 phi_reset: float | None = None):
        self.eta, self.mu, self.eps, self.key, self.rule = eta, mu, eps, key, reset
        self.phi0 = np.asarray(phi0, dtype=float)
        self._sign0 = np.sign(self.phi0[key])
        self.phi_reset = self.phi0[key] if phi_reset is None else phi_reset
        # Component-major memory: the column sums below read contiguous rows.
        self.phi = np.tile(self.phi0[:, None], (1, batch)).T
        self.reset = np.zeros(batch, dtype=bool)  # which rows reset at the last update

    def update(self, dy: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """Advance with ``dy = Δy_hat(t)`` (shape ``(B,)``) and ``dh = ΔH(t-1)`` (``(B, n)``).

        Returns the new estimate, shape ``(B, n)`` (the array the estimator keeps; do
        not modify). Each realization's numbers are its own: the sums over the ``n``
        components are taken in component order, whatever the batch size.
        """
        dh_squared = ordered_sum((dh * dh).T)
        denominator = self.mu + dh_squared
        innovation = dy - ordered_sum((self.phi * dh).T)
        phi = self.phi + self.eta * dh / denominator[:, None] * innovation[:, None]
        if self.rule == "vector":
            small = (np.sqrt(ordered_sum((phi * phi).T)) <= self.eps) | (np.sqrt(dh_squared) <= self.eps)
            self.reset = small | (np.sign(phi[:, self.key]) != self._sign0)
            phi[self.reset] = self.phi0
        else:
            self.reset = self._sign0 * phi[:, self.key] < self.eps
            phi[self.reset, self.key] = self.phi_reset
        self.phi = phi
        return phi


@dataclasses.dataclass(frozen=True, kw_only=True)
class FormLaw(Law):
    """What the partial and full forms share: the estimator, the weights, the resets.

    Parameters
    ----------
    eta : float, default 1.0
        Step size of the pseudo-gradient update, in (0, 1].
    mu : float, default 1.0
        Weight on the estimate's change, > 0.
    lam : float, default 1.0
        Weight on the input change, > 0.
    eps : float, default 1e-5
        Reset threshold, > 0.
    phi0 : float or sequence of float, default 1.0
        Initial estimate ``Phi_hat(1)``: a vector of the form's length, or one number
        for the key component (the one multiplying ``Δu(t)``) with zeros elsewhere.
        The key component must be nonzero; its sign is kept by the resets.
    rho : float or sequence of float, default 1.0
        Step factors ``rho_i`` in (0, 1]: a vector of the form's length, or one number
        for all.
    reset : {"vector", "component"}, default "vector"
        The reset rule (:class:`PseudoGradientEstimator`): ``"vector"`` generalizes the
        compact form's rule (17) and is the textbook one; ``"component"`` is the rule
        of Hou and Jin's example code.
    phi_reset : float, optional
        Value the ``"component"`` rule resets the key component to (default: its
        initial value; Hou and Jin's code: 0.5). Only with ``reset="component"``.
    u_min, u_max : float, default -inf, inf
        Plain saturation of the output.
    """

    eta: float = 1.0
    mu: float = 1.0
    lam: float = 1.0
    eps: float = 1e-5
    phi0: float | tuple[float, ...] = 1.0
    rho: float | tuple[float, ...] = 1.0
    reset: str = "vector"
    phi_reset: float | None = None
    u_min: float = -math.inf
    u_max: float = math.inf

    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_estimator_constants(self)
        key = self.key
        phi0 = self._vector("phi0", self.phi0, scalar_fills="key")
        if phi0[key] == 0.0:
            raise ParameterError("phi0", self.phi0, f"a value whose component {key + 1} (the Δu(t) coefficient) is "
                                                    "nonzero")
        set_field(self, "phi0", _normalized(self.phi0, phi0))
        rho = self._vector("rho", self.rho, scalar_fills="all")
        one = isinstance(self.rho, numbers.Real)
        for i, r in enumerate(rho[:1] if one else rho):
            check_real("rho" if one else f"rho[{i}]", r, low=0.0, high=1.0, low_open=True)
        set_field(self, "rho", _normalized(self.rho, rho))
        set_field(self, "reset", check_choice("reset", self.reset, RESETS))
        if self.phi_reset is not None:
            if self.reset != "component":
                raise ParameterError("phi_reset", self.phi_reset, "None unless reset='component'")
            value = check_real("phi_reset", self.phi_reset, nonzero=True)
            if np.sign(value) != np.sign(phi0[key]):
                raise ParameterError("phi_reset", self.phi_reset, f"a value of the sign of phi0's component {key + 1}")
            set_field(self, "phi_reset", value)
        set_field(self, "u_min", check_real("u_min", self.u_min, allow_inf=True))
        set_field(self, "u_max", check_real("u_max", self.u_max, allow_inf=True))
        if not self.u_min < self.u_max:
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}")

    # -- the form's shape ---------------------------------------------------------------------
    @property
    def orders(self) -> tuple[int, int]:
        """``(Ly, Lu)``: how many output and input changes the linearization holds."""
        raise NotImplementedError

    @property
    def lookback(self) -> int:
        """``max(Lu + 1, Ly)``: the regressor reads ``u(t-1) ... u(t-Lu-1)`` and ``Δy(t) ... Δy(t-Ly)``."""
        ly, lu = self.orders
        return max(lu + 1, ly)

    @property
    def size(self) -> int:
        """Length of the pseudo-gradient, ``Ly + Lu``."""
        return sum(self.orders)

    @property
    def key(self) -> int:
        """0-based index of the component that multiplies ``Δu(t)`` (``Ly``)."""
        return self.orders[0]

    @property
    def initial_estimate(self) -> np.ndarray:
        """``Phi_hat(1)`` as a vector of length :attr:`size`."""
        return np.asarray(self._vector("phi0", self.phi0, scalar_fills="key"))

    @property
    def step_factors(self) -> np.ndarray:
        """``rho_1 ... rho_n`` as a vector."""
        return np.asarray(self._vector("rho", self.rho, scalar_fills="all"))

    @property
    def saturated(self) -> bool:
        """True if the output is clipped into ``[u_min, u_max]``."""
        return not (math.isinf(self.u_min) and math.isinf(self.u_max))

    def _vector(self, name: str, value, *, scalar_fills: str) -> tuple[float, ...]:
        n = self.size
        if isinstance(value, bool):
            raise ParameterError(name, value, f"a real number or a sequence of {n} real numbers")
        if isinstance(value, numbers.Real):
            x = check_real(name, value)
            if scalar_fills == "all":
                return (x,) * n
            out = [0.0] * n
            out[self.key] = x
            return tuple(out)
        return check_vector(name, value, length=n)

    def start(self, batch: int, steps: int) -> FormRun:
        return FormRun(self, batch, steps)


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class FullFormLaw(FormLaw):
    """FFDL-MFAC: the full-form dynamic linearization with pseudo-orders ``Ly``, ``Lu``.

    Parameters
    ----------
    Ly : int, default 1
        Output changes in the linearization, in [0, 1000] (0 gives the partial form).
    Lu : int, default 1
        Input changes in the linearization, in [1, 1000].
    eta, mu, lam, eps, phi0, rho, reset, phi_reset, u_min, u_max
        See :class:`FormLaw`; ``phi0`` and ``rho`` vectors have length ``Ly + Lu``
        and their component ``Ly + 1`` belongs to ``Δu(t)``.
    """

    Ly: int = 1
    Lu: int = 1

    def __post_init__(self) -> None:
        set_field(self, "Ly", check_window("Ly", self.Ly, low=0, per_step=_RECORDS))
        set_field(self, "Lu", check_window("Lu", self.Lu, low=1, per_step=_RECORDS))
        super().__post_init__()

    @property
    def orders(self) -> tuple[int, int]:
        return self.Ly, self.Lu


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class PartialFormLaw(FormLaw):
    """PFDL-MFAC: the partial-form dynamic linearization of length ``L``.

    The full form with ``Ly = 0``, ``Lu = L``; with ``L = 1`` it is the compact
    form (:class:`~toolbox.controllers.mfac.compact.MFACLaw`), bit for bit, under the default
    reset rule.

    Parameters
    ----------
    L : int, default 3
        Input changes in the linearization (control-input linearization length), in [1, 1000].
    eta, mu, lam, eps, phi0, rho, reset, phi_reset, u_min, u_max
        See :class:`FormLaw`; ``phi0`` and ``rho`` vectors have length ``L``.
    """

    L: int = 3

    def __post_init__(self) -> None:
        set_field(self, "L", check_window("L", self.L, low=1, per_step=_RECORDS))
        super().__post_init__()

    @property
    def orders(self) -> tuple[int, int]:
        return 0, self.L


def _normalized(given, vector: tuple[float, ...]) -> float | tuple[float, ...]:
    """One number stays one number (a float); a sequence becomes a tuple of floats."""
    return float(given) if isinstance(given, numbers.Real) else vector


class FormRun(LawRun):
    """A batched run of the partial or full form.

    Records ``phi`` (the key component, the one multiplying ``Δu(t)``: the compact
    form's PPD when ``n = 1``) and, when ``n > 1``, ``phi_1 ... phi_n``, each
    ``(steps + 1, B)``.
    """

    #: The pseudo-gradient estimate (the histories it reads are the loop's).
    carried = ("estimator.phi",)

    def __init__(self, law: FormLaw, batch: int, steps: int):
        self.law = law
        ly, lu = law.orders
        self.ly, self.lu, self.key = ly, lu, law.key
        self.estimator = PseudoGradientEstimator(batch, eta=law.eta, mu=law.mu, eps=law.eps,
                                                 phi0=law.initial_estimate, key=law.key, reset=law.reset,
                                                 phi_reset=law.phi_reset)
        rho = law.step_factors
        self.rho_key = float(rho[law.key])
        self._others = [*range(ly), *range(ly + 1, ly + lu)]  # the components of the history terms, in law order
        self._rho = rho
        self._u_lags = np.arange(1, lu + 2)  # u(t-1) ... u(t-lu-1)
        self._y_lags = np.arange(0, ly + 1)  # dy(t) ... dy(t-ly)
        self.phi_log = np.full((steps + 1, law.size, batch), np.nan)
        self._clip = (law.u_min, law.u_max) if law.saturated else None

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        # Before time 0 every history is 0 (the loop's row 0 is 0): clamp the indices to it.
        u_past = u[np.maximum(t - self._u_lags, 0)]  # (lu + 1, B)
        du = u_past[:-1] - u_past[1:]  # Δu(t-1) ... Δu(t-lu)
        dy = dy_hat[np.maximum(t - self._y_lags, 0)]  # Δy(t) ... Δy(t-ly)
        # Row j + 1 is component j of ΔH(t-1); row j (j != key) is the law's history term of phi_j:
        # Δy(t) ... Δy(t-ly+1) for j < ly, Δu(t-1) ... Δu(t-lu+1) for j > ly.
        changes = np.concatenate([dy, du])  # (n + 1, B)
        phi = self.estimator.update(dy_hat[t], changes[1:].T)
        phi_rows = phi.T  # (n, B)
        self.phi_log[t] = phi_rows
        pk = phi_rows[self.key]
        a = pk / (self.law.lam + pk * pk)
        change = self.rho_key * (a * (y_star[t + 1] - y_hat[t]))
        if self._others:
            # The history terms rho_j phi_j (row j of changes) added up in law order: the same in any batch.
            weighted = phi_rows * self._rho[:, None] * changes[:-1]
            change = change - a * ordered_sum(weighted[self._others])
        u_t = u[t - 1] + change
        if self._clip is not None:
            u_t = np.clip(u_t, *self._clip)
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        out = {"phi": self.phi_log[:, self.key, :]}
        if self.law.size > 1:
            out |= {f"phi_{i + 1}": self.phi_log[:, i, :] for i in range(self.law.size)}
        return out
