"""Prediction models for :class:`~toolbox.controllers.NMPC`.

A model is written once and evaluated symbolically by CasADi when the NLP is
built. Two forms:

* a :class:`HistoryModel` predicts ``y(t+1)`` from the last ``output_lags`` outputs
  ``y(t), ..., y(t-output_lags+1)`` and ``input_lags`` inputs ``u(t-d), ...,
  u(t-d-input_lags+1)``, where ``d`` is its input :attr:`~PredictionModel.delay` (0:
  ``u(t)`` reaches ``y(t+1)``);
* a :class:`~toolbox.controllers.nmpc.statespace.StateSpaceModel` moves a state,
  ``x(t+1) = f(x(t), u(t-d))``, ``y(t) = g(x(t))``; the controller estimates the
  state from the received outputs (an extended Kalman filter).

Time-varying models declare ``n_params`` numbers per prediction stage that the
controller fills from :meth:`PredictionModel.stage_parameters` each step (so the
NLP is built once even when the model switches in time).

**Channels.** A model declares its output and input channels, :attr:`PredictionModel.n_outputs`
and :attr:`PredictionModel.n_inputs` (1 and 1 by default); the controller refuses a plant
with other channels. With several channels each ``y(t-i)`` and ``u(t-d-i)`` a history
model reads is a list of its channels, and it returns one value per output.

Models of this module:

* :class:`PaperModel` — the paper's plant (see the theory page), first regime only
  (``switching=False``, the *nominal* model) or the true switching model
  (``switching=True``, the *oracle*);
* :class:`FunctionModel` — any Python function of the history that CasADi can
  trace (use ``xp.sin`` etc. from the namespace argument);
* :class:`LTIModel` — a discrete python-control LTI system, turned exactly into its
  difference equation (:func:`difference_equation`), delay included.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError, warn_caller
from ...plants.benchmark import PaperPlant
from ...registry import lookup, register
from ...validation import check_int, set_field

__all__ = ["PredictionModel", "HistoryModel", "PaperModel", "FunctionModel", "LTIModel", "difference_equation",
           "trace", "history_lengths"]


class PredictionModel(abc.ABC):  # noqa: B024 - a common base; its two kinds declare the abstract methods
    """Base of NMPC's prediction models (the ``model`` slot of the registry)."""

    registry_slot: ClassVar[str] = "model"

    @property
    def delay(self) -> int:
        """Input delay ``d >= 0``: ``u(t)`` first reaches ``y(t+1+d)``."""
        return 0

    @property
    def n_params(self) -> int:
        """Number of per-stage parameters (0 for a time-invariant model)."""
        return 0

    @property
    def n_outputs(self) -> int:
        """The model's output channels (the plant's ``ny``); default 1."""
        return 1

    @property
    def n_inputs(self) -> int:
        """The model's input channels (the plant's ``nu``); default 1."""
        return 1

    def stage_parameters(self, times: np.ndarray) -> np.ndarray:
        """Per-stage parameters for the predictions made *from* the given times,
        shape ``(len(times), n_params)``."""
        return np.zeros((np.asarray(times).size, self.n_params))


class HistoryModel(PredictionModel):
    """A one-step-ahead model of a plant from its output/input history.

    A subclass declares :attr:`output_lags` and :attr:`input_lags` (how many past samples
    it reads). ``ny`` and ``nu`` are their former names: reading them warns; a subclass
    that still declares them instead is read through them, with a warning
    (:func:`history_lengths`).
    """

    #: Number of past outputs read: ``y(t) ... y(t-output_lags+1)``.
    output_lags: int
    #: Number of past inputs read: ``u(t-d) ... u(t-d-input_lags+1)``.
    input_lags: int

    @property
    def ny(self) -> int:
        """Deprecated name of :attr:`output_lags` (``ny`` reads as an output count)."""
        warn_caller(f"{type(self).__name__}.ny is deprecated: it is the number of past outputs the model reads, "
                    "now output_lags (the output channels are n_outputs)", DeprecationWarning)
        return self.output_lags

    @property
    def nu(self) -> int:
        """Deprecated name of :attr:`input_lags` (``nu`` reads as an input count)."""
        warn_caller(f"{type(self).__name__}.nu is deprecated: it is the number of past inputs the model reads, "
                    "now input_lags (the input channels are n_inputs)", DeprecationWarning)
        return self.input_lags

    @abc.abstractmethod
    def equation(self, y, u, p, xp) -> Any:
        """``y(t+1)`` from ``y = [y(t), y(t-1), ...]``, ``u = [u(t-d), u(t-d-1), ...]``
        and the stage parameters ``p`` (a sequence of length :attr:`n_params`);
        ``xp`` is the math namespace (``casadi`` when the NLP is built). With several
        channels each ``y(t-i)`` and ``u(t-d-i)`` is a list of its channels and the
        result a sequence of :attr:`n_outputs` values."""


def history_lengths(model: HistoryModel) -> tuple[int, int]:
    """``(output_lags, input_lags)`` of a history model; a subclass written with the former
    names ``ny`` and ``nu`` (and no ``output_lags``) is read through them, with a warning."""
    cls = type(model)
    if not hasattr(cls, "output_lags") and "output_lags" not in getattr(model, "__dict__", {}):
        own = next((c for c in cls.__mro__ if "ny" in c.__dict__), None)
        if own is not None and own is not HistoryModel:
            warn_caller(f"{cls.__name__} declares ny and nu: name them output_lags and input_lags (ny and nu are "
                        "deprecated there: they read as channel counts)", DeprecationWarning, once=True)
            return int(model.ny), int(model.nu)
    return int(model.output_lags), int(model.input_lags)


@register
@dataclasses.dataclass(frozen=True)
class PaperModel(HistoryModel):
    """The paper's switching plant as a prediction model.

    Parameters
    ----------
    switching : bool
        ``False``: the first regime's equation only (what a modeller who
        identified the plant before ``t = 500`` knows). ``True``: the true model,
        first regime for predictions made from ``t <= switch_time``, second regime
        after it.
    switch_time : int
        The last time of the first regime (the plant's is 500).
    """

    switching: bool = False
    switch_time: int = 500

    def __post_init__(self):
        if not isinstance(self.switching, bool):
            raise ParameterError("model.switching", self.switching, "True or False")
        set_field(self, "switch_time", check_int("model.switch_time", self.switch_time, low=0))

    @property
    def output_lags(self) -> int:
        return 4 if self.switching else 2

    @property
    def input_lags(self) -> int:
        return 3 if self.switching else 2

    @property
    def n_params(self) -> int:
        return 1 if self.switching else 0

    def equation(self, y, u, p, xp) -> Any:
        first = PaperPlant.regime_one(y[0], y[1], u[0], u[1], xp=xp)
        if not self.switching:
            return first
        second = PaperPlant.regime_two(y[0], y[1], y[3], u[0], u[1], u[2])
        # A convex blend with a 0/1 stage parameter keeps one NLP for both regimes.
        return (1.0 - p[0]) * first + p[0] * second

    def stage_parameters(self, times) -> np.ndarray:
        times = np.asarray(times)
        if not self.switching:
            return np.zeros((times.size, 0))
        return (times > self.switch_time).astype(float).reshape(-1, 1)


@register
@dataclasses.dataclass(frozen=True, eq=False)
class FunctionModel(HistoryModel):
    """A model given as a Python function ``function(y, u, xp) -> y(t+1)``.

    Parameters
    ----------
    function : callable or str
        Called with ``y = [y(t), ..., y(t-output_lags+1)]`` and ``u = [u(t-d), ...,
        u(t-d-input_lags+1)]`` (CasADi symbols when the NLP is built) and ``xp = casadi``;
        it must use ``xp``'s functions (``xp.sin``, ``xp.exp``, ``xp.fmax`` ...) and
        no Python branching on the symbols. With several channels each ``y[i]`` and
        ``u[i]`` is a list of the channels at that time and it returns ``n_outputs``
        values. A string names a function registered with :func:`toolbox.register`
        (what a study file holds).
    output_lags, input_lags : int
        How many past outputs and inputs it reads (>= 1 each), default 1.
    delay : int
        Input delay ``d >= 0``: the first input it reads is ``u(t-d)``; default 0.
    n_outputs, n_inputs : int
        The model's output and input channels (>= 1 each), default 1: a 2 × 2 model has
        ``n_outputs=2, n_inputs=2``.
    ny, nu : int, optional
        Deprecated names of ``output_lags`` and ``input_lags`` (a DeprecationWarning).

    Notes
    -----
    A Python function is not plain data: a registered one is written to files by
    its registered name; an unregistered one can be simulated and analysed but
    not named in a study file.
    """

    function: Callable[..., Any]
    output_lags: int = 1
    input_lags: int = 1
    delay: int = 0
    n_outputs: int = 1
    n_inputs: int = 1
    ny: dataclasses.InitVar[int | None] = None
    nu: dataclasses.InitVar[int | None] = None

    #: The former keys a study file may still hold (they warn).
    renamed: ClassVar[dict[str, str]] = {"ny": "output_lags", "nu": "input_lags"}

    def __post_init__(self, ny, nu):
        if isinstance(self.function, str):
            set_field(self, "function", lookup("function", self.function, "model.function"))
        if not callable(self.function):
            raise ParameterError("model.function", self.function, "a callable f(y, u, xp)")
        for old, new, value in (("ny", "output_lags", ny), ("nu", "input_lags", nu)):
            if value is not None:  # the former names: history lengths, not channel counts
                warn_caller(f"FunctionModel({old}=...) is deprecated: it is the number of past "
                            f"{'outputs' if old == 'ny' else 'inputs'} the model reads, now {new}= (the channels are "
                            f"n_outputs= and n_inputs=)", DeprecationWarning)
                set_field(self, new, check_int(f"model.{old}", value, low=1))
        for name in ("output_lags", "input_lags", "n_outputs", "n_inputs"):
            set_field(self, name, check_int(f"model.{name}", getattr(self, name), low=1))
        set_field(self, "delay", check_int("model.delay", self.delay, low=0))

    def equation(self, y, u, p, xp) -> Any:
        return self.function(y, u, xp)


# The InitVars' defaults would stand as class attributes and hide HistoryModel's ny and nu (the deprecated
# reads of the lags); the generated __init__ keeps its own defaults.
del FunctionModel.ny, FunctionModel.nu


def difference_equation(system: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """The exact difference equation of a discrete SISO LTI system.

    Under :class:`~toolbox.plants.ControlSystemPlant`'s timing (``x(t+1) = A x(t) +
    B u(t)``, ``y(t+1) = C x(t+1) + D u(t)``) the output obeys, for every
    ``t >= n`` and any initial state,

    ``y(t+1) = -a_1 y(t) - ... - a_n y(t-n+1) + b_d u(t-d) + ... + b_n u(t-n)``

    with ``det(zI - A) = z^n + a_1 z^(n-1) + ... + a_n`` and ``b_0 z^n + ... + b_n =
    z C adj(zI - A) B + D det(zI - A)``. ``C adj(zI - A) B`` is computed as
    ``det(zI - A + B C) - det(zI - A)`` (the matrix determinant lemma), from the
    state-space matrices: no transfer-function round trip, no cancellation.

    Returns
    -------
    a : ndarray, shape (n,)
        ``a_1 ... a_n``.
    b : ndarray
        ``b_d ... b_m``: the input coefficients from the first nonzero one to the
        last nonzero one.
    delay : int
        ``d``, the number of leading zero coefficients (``b_0 = C B + D``): a
        coefficient counts as zero when below ``1e-12`` times the largest.

    Raises
    ------
    ParameterError
        ``system``: not a discrete SISO LTI system, or its input never reaches the
        output.
    """
    import control

    from ...plants.control_system import SystemData

    sys = system.build() if isinstance(system, SystemData) else system
    if isinstance(sys, control.TransferFunction):
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace) or not sys.isdtime(strict=True) or sys.ninputs != 1 \
            or sys.noutputs != 1:
        raise ParameterError("model.system", type(sys).__name__, "a discrete-time SISO python-control LTI system")
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
    den = np.poly(A) if A.size else np.ones(1)      # det(zI - A) = [1, a_1, ..., a_n]
    cab = (np.poly(A - B @ C) - den) if A.size else np.zeros(1)  # C adj(zI - A) B, leading coefficient 0
    num = np.concatenate([cab[1:], [0.0]]) + D[0, 0] * den       # z C adj(zI - A) B + D det(zI - A)
    scale = np.abs(num).max()
    nonzero = np.flatnonzero(np.abs(num) > 1e-12 * scale) if scale > 0 else np.zeros(0, dtype=int)
    if nonzero.size == 0:
        raise ParameterError("model.system", "no path from u to y", "a system whose input reaches its output")
    return den[1:].copy(), num[nonzero[0]:nonzero[-1] + 1].copy(), int(nonzero[0])


@register
@dataclasses.dataclass(frozen=True, eq=False)
class LTIModel(HistoryModel):
    """A discrete python-control LTI system as NMPC's model: its exact difference equation.

    Parameters
    ----------
    system : control.StateSpace, control.TransferFunction, StateSpace or TransferFunction
        Discrete-time SISO system; in a study file a table ``{ kind = "StateSpace",
        A = ..., B = ..., C = ..., D = ..., dt = 1 }`` or ``{ kind =
        "TransferFunction", num = ..., den = ..., dt = 1 }``. The difference equation
        (:func:`difference_equation`) holds under the timing of
        :class:`~toolbox.plants.ControlSystemPlant`; a relative degree above one
        becomes the model's input :attr:`delay`.
    """

    system: Any

    #: The ``system`` field holds a python-control system (its data form in files).
    config_slots: ClassVar[dict[str, str]] = {"system": "system"}

    def __post_init__(self):
        from ...plants.control_system import SystemData

        built = self.system.build() if isinstance(self.system, SystemData) else self.system
        a, b, delay = difference_equation(built)
        set_field(self, "system", built)
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_b", b)
        object.__setattr__(self, "_delay", delay)

    @property
    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)`` of :func:`difference_equation`."""
        return self._a.copy(), self._b.copy()

    @property
    def delay(self) -> int:
        return self._delay

    @property
    def output_lags(self) -> int:
        return max(self._a.size, 1)

    @property
    def input_lags(self) -> int:
        return self._b.size

    def equation(self, y, u, p, xp) -> Any:
        out = 0.0
        for i, ai in enumerate(self._a):
            out = out - float(ai) * y[i]
        for j, bj in enumerate(self._b):
            out = out + float(bj) * u[j]
        return out

    def __eq__(self, other):
        if not isinstance(other, LTIModel):
            return NotImplemented
        return self._delay == other._delay and np.array_equal(self._a, other._a) and np.array_equal(self._b, other._b)

    __hash__ = None  # type: ignore[assignment]


def trace(model: HistoryModel) -> Any:
    """Trace a history ``model`` with CasADi symbols; return ``f(y, u, p) -> y(t+1)``.

    ``y`` holds ``y(t), y(t-1), ...`` and ``u`` holds ``u(t-d), u(t-d-1), ...``, each sample's
    channels consecutive; the result has :attr:`~PredictionModel.n_outputs` rows.

    Raises
    ------
    ParameterError
        ``model``: not a :class:`HistoryModel`, CasADi cannot trace it, it does not
        return one value per output, or ``y(t+1)`` does not depend on the first input it
        reads (``u(t-d)``; a model with a longer delay must declare it).
    """
    import casadi

    if not isinstance(model, HistoryModel):
        raise ParameterError("model", model, "a toolbox.controllers.nmpc.models.HistoryModel")
    ly, lu = history_lengths(model)
    ny, nu = model.n_outputs, model.n_inputs
    y = casadi.SX.sym("y", ly * ny)
    u = casadi.SX.sym("u", lu * nu)
    p = casadi.SX.sym("p", model.n_params)

    def samples(v, n, count):  # one symbol per sample with one channel, else a list of the sample's channels
        return [v[i] if n == 1 else [v[i * n + c] for c in range(n)] for i in range(count)]

    try:
        out = model.equation(samples(y, ny, ly), samples(u, nu, lu), [p[i] for i in range(model.n_params)], xp=casadi)
        out = casadi.vertcat(*out) if isinstance(out, (list, tuple)) else casadi.SX(out)
    except Exception as exc:  # any failure to build the expression is a bad model
        raise ParameterError("model", model, f"a model CasADi can trace (tracing failed: {exc})") from None
    if out.shape != (ny, 1):
        what = "a scalar expression" if ny == 1 else f"{ny} values, one per output (n_outputs)"
        raise ParameterError("model", model, f"{what} (got shape {out.shape})")
    if not casadi.depends_on(out, u[:nu]):
        first = "u(t)" if model.delay == 0 else f"u(t-{model.delay})"
        raise ParameterError("model", model, f"a model whose y(t+1) depends on {first} (declare a longer input "
                                             f"delay if the input acts later)")
    return casadi.Function("model", [y, u, p], [out])
