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
share one run (:class:`~toolbox.controllers.mfac.form_run.FormRun`): the
pseudo-gradient estimate
(:class:`~toolbox.controllers.mfac.pseudo_gradient.PseudoGradientEstimator`, the vector
form of (16)–(17))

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

**Channels.** On a square plant of ``m`` outputs and ``m`` inputs each ``phi_i``
becomes an ``m × m`` block ``Phi_i`` of the stacked pseudo-gradient (``m × (Ly +
Lu) m``), each change in ``ΔH`` a vector of ``m``, and the law's ``a`` the matrix
``Phi_k^T / (lam + ||Phi_k||_F^2)`` (:mod:`~toolbox.controllers.mfac.form_run`). With
one channel it is the law above, bit for bit. The step factors are per lag; the
resets keep the signs of the key block's diagonal.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from ...channels import channel_values, require_square
from ...errors import ParameterError
from ...registry import register
from ...validation import check_choice, check_real, check_vector, check_window, set_field
from ..base import Law
from .compact import NORMS
from .estimation import check_dominance_constants
from .form_run import FormRun
from .law import check_estimator_constants, check_input_bounds, saturates
from .pseudo_gradient import RESETS, PseudoGradientEstimator  # noqa: F401 - imported from here too

__all__ = ["FormLaw", "FullFormLaw", "PartialFormLaw"]

#: What a run keeps per component of the pseudo-gradient (the orders are capped for it).
_RECORDS = "the pseudo-gradient estimate it records"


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
    phi0 : float, sequence of float or matrix, default 1.0
        Initial estimate ``Phi_hat(1)``: a vector of the form's length (one value per
        lag), or one number for the key component (the one multiplying ``Δu(t)``)
        with zeros elsewhere. With ``m`` channels each value fills the diagonal of its
        lag's ``m × m`` block, or ``phi0`` is the stacked matrix itself, ``m`` rows of
        ``(Ly + Lu) m`` numbers (block by block: ``[Phi^y_1 ... Phi^u_Lu]``). The key
        component (every diagonal element of the key block) must be nonzero; its sign
        is kept by the resets.
    rho : float or sequence of float, default 1.0
        Step factors ``rho_i`` in (0, 1]: a vector of the form's length (one per lag,
        the same on every channel), or one number for all.
    reset : {"vector", "component"}, default "vector"
        The reset rule
        (:class:`~toolbox.controllers.mfac.pseudo_gradient.PseudoGradientEstimator`):
        ``"vector"`` generalizes the compact form's rule (17) and is the textbook one
        (the whole stack is reset);
        ``"component"`` is the rule of Hou and Jin's example code (each diagonal
        element of the key block on its own).
        ``"dominance"`` is the textbook rule for several channels: each element of the
        key block on its own, with the bounds ``b1``, ``b2``, ``alpha``.
    phi_reset : float or sequence of float, optional
        Value the ``"component"`` rule resets the key component to (default: its
        initial value; Hou and Jin's code: 0.5), one number or one per channel. Only
        with ``reset="component"``.
    b1, b2, alpha : float, optional
        ``reset="dominance"`` only (and then required): an off-diagonal element of the
        key block is reset above ``b1``, a diagonal one below ``b2`` or above
        ``alpha * b2`` (``b1, b2 > 0``, ``alpha >= 1``).
    norm : {"frobenius", "spectral"}, default "frobenius"
        The norm of the key block in the law's ``lam + ||Phi_k||^2``: the sum of the
        squared elements, or the largest singular value squared (the book's MIMO code).
        With one channel both are ``phi_k^2``.
    u_min, u_max : float or sequence of float, default -inf, inf
        Plain saturation of the output: one number for every input or, with several
        channels, one per input.
    """

    eta: float = 1.0
    mu: float = 1.0
    lam: float = 1.0
    eps: float = 1e-5
    phi0: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = 1.0
    rho: float | tuple[float, ...] = 1.0
    reset: str = "vector"
    phi_reset: float | tuple[float, ...] | None = None
    b1: float | None = None
    b2: float | None = None
    alpha: float | None = None
    norm: str = "frobenius"
    u_min: float | tuple[float, ...] = -math.inf
    u_max: float | tuple[float, ...] = math.inf

    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_estimator_constants(self)
        key = self.key
        if _is_matrix(self.phi0):
            matrix = self._matrix_phi0()
            set_field(self, "phi0", tuple(tuple(float(v) for v in row) for row in matrix))
            diagonal = self._key_diagonal(matrix)
        else:
            phi0 = self._vector("phi0", self.phi0, scalar_fills="key")
            if phi0[key] == 0.0:
                raise ParameterError("phi0", self.phi0, f"a value whose component {key + 1} (the Δu(t) coefficient) "
                                                        "is nonzero")
            set_field(self, "phi0", _normalized(self.phi0, phi0))
            diagonal = np.array([phi0[key]])
        rho = self._vector("rho", self.rho, scalar_fills="all")
        one = isinstance(self.rho, numbers.Real)
        for i, r in enumerate(rho[:1] if one else rho):
            check_real("rho" if one else f"rho[{i}]", r, low=0.0, high=1.0, low_open=True)
        set_field(self, "rho", _normalized(self.rho, rho))
        set_field(self, "reset", check_choice("reset", self.reset, RESETS))
        if self.phi_reset is not None:
            if self.reset != "component":
                raise ParameterError("phi_reset", self.phi_reset, "None unless reset='component'")
            if isinstance(self.phi_reset, numbers.Real) and not isinstance(self.phi_reset, bool):
                value = check_real("phi_reset", self.phi_reset, nonzero=True)
                values = np.array([value])
            elif isinstance(self.phi_reset, (list, tuple, np.ndarray)):
                value = check_vector("phi_reset", self.phi_reset)
                values = np.array(value)
            else:
                raise ParameterError("phi_reset", self.phi_reset, "a nonzero real number (or one per channel)")
            if values.size != 1 and values.size != diagonal.size and diagonal.size > 1:  # empty too
                raise ParameterError("phi_reset", self.phi_reset, f"a number or one per channel ({diagonal.size})")
            if np.any(values == 0.0) or np.any(np.sign(values) != np.sign(diagonal)):
                if diagonal.size == 1:  # one channel: the component's sign
                    raise ParameterError("phi_reset", self.phi_reset,
                                         f"a value of the sign of phi0's component {key + 1}")
                raise ParameterError("phi_reset", self.phi_reset, "nonzero values of the signs of phi0's component "
                                                                  f"{key + 1} (the key block's diagonal)")
            set_field(self, "phi_reset", value)
        check_dominance_constants(self)
        set_field(self, "norm", check_choice("norm", self.norm, NORMS))
        check_input_bounds(self)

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
        """``Phi_hat(1)`` as a vector of length :attr:`size` (one channel), or the stacked
        matrix ``phi0`` as given."""
        if _is_matrix(self.phi0):
            return np.array(self.phi0, dtype=float)
        return np.asarray(self._vector("phi0", self.phi0, scalar_fills="key"))

    def stacked_estimate(self, channels: int) -> np.ndarray:
        """``Phi_hat(1)`` for ``channels`` outputs and inputs: the ``(m, size m)`` stacked matrix.

        A number or a vector fills each lag block's diagonal (with one channel, the
        vector itself as one row).

        Raises
        ------
        ParameterError
            A matrix ``phi0`` with another number of rows.
        """
        m, n = channels, self.size
        if _is_matrix(self.phi0):
            matrix = np.array(self.phi0, dtype=float)
            if matrix.shape[0] != m:
                raise ParameterError("phi0", self.phi0, f"a number, {n} numbers (one per lag) or a {m} × {n * m} "
                                                        f"matrix for {m} channel(s), shape ({m}, {n * m}); got shape "
                                                        f"{matrix.shape}")
            return matrix
        vector = self.initial_estimate
        return np.concatenate([v * np.eye(m) for v in vector], axis=1)

    @property
    def step_factors(self) -> np.ndarray:
        """``rho_1 ... rho_n`` as a vector."""
        return np.asarray(self._vector("rho", self.rho, scalar_fills="all"))

    @property
    def saturated(self) -> bool:
        """True if the output is clipped into ``[u_min, u_max]`` (on some input)."""
        return saturates(self)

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

    def _matrix_phi0(self) -> np.ndarray:
        """A matrix ``phi0`` checked: finite, ``m × (size m)``, its key block's diagonal nonzero."""
        n = self.size
        try:
            matrix = np.asarray(self.phi0, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError("phi0", self.phi0, f"a real number, {n} real numbers or a stacked matrix") from None
        m = matrix.shape[0]
        if matrix.ndim != 2 or matrix.shape[1] != n * m or not np.all(np.isfinite(matrix)):
            raise ParameterError("phi0", self.phi0, f"a stacked matrix of finite numbers with {n} blocks of m × m "
                                                    f"(lags {n}, m channels): shape (m, {n} m); got shape "
                                                    f"{matrix.shape}")
        if np.any(self._key_diagonal(matrix) == 0.0):
            raise ParameterError("phi0", self.phi0, f"a matrix whose block {self.key + 1} (the Δu(t) coefficients) "
                                                    "has a nonzero diagonal")
        return matrix

    def _key_diagonal(self, matrix: np.ndarray) -> np.ndarray:
        m = matrix.shape[0]
        return np.array([matrix[i, self.key * m + i] for i in range(m)])

    def check_channels(self, ny: int, nu: int) -> None:
        """Take a square plant whose channel count fits ``phi0`` and ``phi_reset``.

        Raises
        ------
        ParameterError
            A non-square plant (the resets keep the signs of the key block's diagonal,
            and the history terms add output and input changes lag by lag), a matrix
            ``phi0`` or a ``phi_reset`` sequence for another number of channels.
        """
        require_square(type(self).__name__, ny, nu)
        self.stacked_estimate(ny)
        if self.phi_reset is not None:
            channel_values("phi_reset", self.phi_reset, ny, what="channel")

    def start(self, batch: int, steps: int, ny: int = 1, nu: int = 1) -> FormRun:
        self.check_channels(ny, nu)
        return FormRun(self, batch, steps, ny)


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
    eta, mu, lam, eps, phi0, rho, reset, phi_reset, b1, b2, alpha, norm, u_min, u_max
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
    eta, mu, lam, eps, phi0, rho, reset, phi_reset, b1, b2, alpha, norm, u_min, u_max
        See :class:`FormLaw`; ``phi0`` and ``rho`` vectors have length ``L``.
    """

    L: int = 3

    def __post_init__(self) -> None:
        set_field(self, "L", check_window("L", self.L, low=1, per_step=_RECORDS))
        super().__post_init__()

    @property
    def orders(self) -> tuple[int, int]:
        return 0, self.L


def _is_matrix(value) -> bool:
    """True for a nested sequence (a stacked matrix ``phi0``), not for a number or a flat vector."""
    if not isinstance(value, (list, tuple, np.ndarray)):
        return False
    try:
        return np.ndim(value) == 2
    except ValueError:  # ragged rows: a matrix meant, which the matrix check refuses by name
        return True


def _normalized(given, vector: tuple[float, ...]) -> float | tuple[float, ...]:
    """One number stays one number (a float); a sequence becomes a tuple of floats."""
    return float(given) if isinstance(given, numbers.Real) else vector
