"""Adapter for python-control systems, and their plain-data form for study files.

:class:`ControlSystemPlant` runs a discrete-time python-control system as a plant.
In a study file the system is a table, ``{ kind = "TransferFunction", num = [...],
den = [...], dt = 1 }`` or ``{ kind = "StateSpace", A = [[...]], B = ..., C = ...,
D = ..., dt = 1 }``; results and stores record it the same way, by its matrices.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import ParameterError
from ..registry import register
from ..rowwise import ordered_sum
from ..validation import check_int, check_real, set_field
from .base import Plant, PlantRun
from .ode import rk4_step

if TYPE_CHECKING:
    import control

__all__ = ["ControlSystemPlant", "StateSpace", "TransferFunction", "system_to_data"]


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ControlSystemPlant(Plant):
    """Adapter for a discrete-time python-control system.

    Accepts an LTI system (``control.ss`` / ``control.tf`` with a timebase
    ``dt``) or a ``control.NonlinearIOSystem`` with one input and one output.
    The state moves as ``x(t+1) = F(t, x(t), u(t))``; the output handed to the
    controller is ``y(t+1) = G(t+1, x(t+1), u(t))``: a direct feed-through term
    sees ``u(t)``, the latest input known at that time. ``x0`` is the state at
    the scenario's first step, and until then the output is ``G(x0, u = 0)``
    (:meth:`initial_output`). A time-varying system is called with the time
    ``t * dt`` (``dt`` its sample time; ``dt = True`` counts as 1), and results
    measure time in the same unit (:attr:`sample_time`). LTI systems run
    vectorized over the batch, each realization's products summed state by
    state in a fixed order (its numbers do not depend on the batch); nonlinear
    ones call the system's update function once per realization.

    A continuous-time system (``dt = 0``) needs a sample time ``dt``: an LTI system
    is sampled with a zero-order hold (:func:`control.sample_system`, exact for an
    input held over each sample); a nonlinear one is integrated over each sample with
    the input held (fourth-order Runge-Kutta on ``substeps`` sub-intervals, as
    :class:`~toolbox.plants.ode.ODEPlant`).

    Parameters
    ----------
    system : control.InputOutputSystem, StateSpace or TransferFunction
        SISO system, discrete-time (``dt`` True or a positive number) or
        continuous-time (``dt = 0``, with ``dt=`` given here); the data forms
        :class:`StateSpace` and :class:`TransferFunction` (what study files hold) are
        built into python-control systems.
    x0 : array_like, optional
        Initial state (default zeros).
    dt : float, optional
        The sample time of a continuous-time system, > 0 (required for one; for a
        discrete-time system it may be given and must equal the system's).
    substeps : int
        Runge-Kutta steps per sample of a continuous-time nonlinear system, >= 1
        (default 10; unused otherwise).
    """

    system: Any
    x0: Any = None
    dt: float | None = None
    substeps: int = 10

    #: The ``system`` field holds a python-control system (its data form in files).
    config_slots: ClassVar[dict[str, str]] = {"system": "system"}

    def __post_init__(self):
        import control

        sys = self.system.build() if isinstance(self.system, SystemData) else self.system
        if isinstance(sys, control.TransferFunction):
            sys = control.ss(sys)
        if not isinstance(sys, control.InputOutputSystem):
            raise ParameterError("system", type(sys).__name__, "a python-control system")
        set_field(self, "substeps", check_int("substeps", self.substeps, low=1))
        if self.dt is not None:
            set_field(self, "dt", check_real("dt", self.dt, low=0.0, low_open=True))
        if sys.isctime(strict=True):
            if self.dt is None:
                raise ParameterError("dt", None, "the sample time of this continuous-time system, > 0 (an LTI "
                                     "system is sampled with a zero-order hold, a nonlinear one integrated over dt)")
            if isinstance(sys, control.StateSpace):
                sys = control.sample_system(sys, self.dt, method="zoh")
        elif not sys.isdtime(strict=True):
            raise ParameterError("system.dt", sys.dt, "a discrete-time system (dt True or > 0), or a "
                                 "continuous-time one (dt = 0) with the plant's dt=")
        elif self.dt is not None and self.dt != (1.0 if sys.dt is True else float(sys.dt)):
            raise ParameterError("dt", self.dt, f"the discrete-time system's own sample time {sys.dt} (or None)")
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise ParameterError("system", f"{sys.ninputs} inputs, {sys.noutputs} outputs", "a SISO system")
        x0 = np.zeros(sys.nstates) if self.x0 is None else np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.shape != (sys.nstates,):
            raise ParameterError("x0", x0.shape, f"a vector of length {sys.nstates}")
        set_field(self, "system", sys)
        set_field(self, "x0", x0)

    @property
    def continuous(self) -> bool:
        """True for a continuous-time nonlinear system, integrated over each sample."""
        return bool(self.system.isctime(strict=True))

    @property
    def sample_time(self) -> float:
        """The sample time: ``dt`` of a continuous-time system, else the system's own (1 for ``dt = True``)."""
        if self.continuous:
            return float(self.dt)
        return 1.0 if self.system.dt is True else float(self.system.dt)

    def start(self, batch) -> _SystemRun:
        """A run from ``x0`` for every realization (LTI systems step as products over the states)."""
        import control

        x = np.tile(self.x0, (batch, 1))
        if self.continuous:
            return _IntegratedRun(self, x)
        if isinstance(self.system, control.StateSpace):
            sys = self.system
            mats = tuple(np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
            return _SystemRun(self, x, *mats)
        return _SystemRun(self, x, None, None, None, None)


@dataclasses.dataclass
class _SystemRun(PlantRun):
    """A :class:`ControlSystemPlant` over one batch: the states (matrices set for LTI systems only).

    An LTI run adds up its products over the states one state at a time, in a fixed
    order (``x(t+1) = sum_i A[:, i] x_i(t) + B u(t)``, ``y = sum_i C_i x_i + D u``):
    a realization's numbers do not depend on how many others share its batch, as
    they would with a BLAS product, whose summation order may change with the batch
    size. Its states are kept component-major (``x[:, i]`` contiguous) for those sums.
    """

    plant: ControlSystemPlant
    x: np.ndarray
    a: np.ndarray | None
    b: np.ndarray | None
    c: np.ndarray | None
    d: np.ndarray | None

    def __post_init__(self) -> None:
        if self.a is not None:
            self.x = np.ascontiguousarray(self.x.T).T
            # Every product A[k, i] x_i of a step in one operation (the fewest calls for a small batch); the
            # sums over i then run in order.
            self._a = self.a[:, :, None]  # (n, n, 1)
            self._c, self._d = self.c[0][:, None], float(self.d[0, 0])  # (n, 1), D

    def initial_output(self, t) -> np.ndarray:
        """``y = G(t dt, x0, u = 0)`` for every realization, shape ``(B,)``."""
        if self.a is not None:
            return ordered_sum([*(self._c * self.x.T), np.zeros(self.x.shape[0])])
        dt, zero, sys = self.plant.sample_time, np.zeros(1), self.plant.system
        return np.array([np.asarray(sys.output(t * dt, x, zero), dtype=float).reshape(-1)[0] for x in self.x])

    def step(self, t, y, u) -> np.ndarray:
        u_t = u[t]
        if self.a is not None:
            products = self._a * self.x.T  # products[k, i] = A[k, i] x_i(t), shape (n, n, B)
            x_next = ordered_sum([*products.transpose(1, 0, 2), self.b * u_t])  # (n, B)
            self.x = x_next.T
            return ordered_sum([*(self._c * x_next), self._d * u_t])
        sys, dt = self.plant.system, self.plant.sample_time
        y_next = np.empty(u_t.shape)
        for b, ub in enumerate(u_t):
            ub = np.array([ub])
            self.x[b] = np.asarray(sys.dynamics(t * dt, self.x[b], ub), dtype=float).reshape(-1)
            y_next[b] = np.asarray(sys.output((t + 1) * dt, self.x[b], ub), dtype=float).reshape(-1)[0]
        return y_next


class _IntegratedRun(PlantRun):
    """A continuous-time nonlinear :class:`ControlSystemPlant` over one batch, integrated
    per realization (python-control's update function takes one state vector)."""

    def __init__(self, plant: ControlSystemPlant, x: np.ndarray):
        self.plant, self.x = plant, x
        self._h = plant.sample_time / plant.substeps

    def initial_output(self, t) -> np.ndarray:
        zero, sys, dt = np.zeros(1), self.plant.system, self.plant.sample_time
        return np.array([np.asarray(sys.output(t * dt, x, zero), dtype=float).reshape(-1)[0] for x in self.x])

    def step(self, t, y, u) -> np.ndarray:
        sys, dt, n = self.plant.system, self.plant.sample_time, self.plant.substeps
        y_next = np.empty(u[t].shape)
        for b, ub in enumerate(u[t]):
            ub = np.array([ub])

            def rhs(time, x, ub=ub):
                return np.asarray(sys.dynamics(time, x, ub), dtype=float).reshape(-1)

            self.x[b] = rk4_step(rhs, self.x[b], self._h, n, t0=t * dt)
            y_next[b] = np.asarray(sys.output((t + 1) * dt, self.x[b], ub), dtype=float).reshape(-1)[0]
        return y_next


class SystemData:
    """Base of the plain-data forms of python-control systems (the ``system`` slot)."""

    registry_slot: ClassVar[str] = "system"

    def build(self) -> Any:
        """The python-control system."""
        raise NotImplementedError


def _matrix(name: str, value: Any) -> np.ndarray:
    try:
        arr = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a matrix of real numbers") from None
    if arr.ndim != 2 or not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "a 2-D matrix of finite real numbers")
    arr.setflags(write=False)
    return arr


def _timebase(dt: Any) -> Any:
    if dt is True:
        return True
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
        raise ParameterError("dt", dt, "True (unspecified sample time) or a sample time > 0")
    return float(dt)


@register
@dataclasses.dataclass(frozen=True, eq=False)
class StateSpace(SystemData):
    """A discrete-time state-space system as data: ``x(t+1) = A x + B u``, ``y = C x + D u``.

    Parameters
    ----------
    A, B, C, D : array_like
        The matrices (``B`` one column, ``C`` one row, ``D`` 1×1 for a SISO plant).
    dt : float or True
        Sample time (``True``: discrete time, sample time unspecified).
    """

    A: Any
    B: Any
    C: Any
    D: Any = 0.0
    dt: Any = True

    def __post_init__(self):
        for name in ("A", "B", "C", "D"):
            set_field(self, name, _matrix(name, getattr(self, name)))
        set_field(self, "dt", _timebase(self.dt))

    def build(self) -> control.StateSpace:
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt)

    def __eq__(self, other):
        return isinstance(other, StateSpace) and self.dt == other.dt and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in "ABCD")

    __hash__ = None


@register
@dataclasses.dataclass(frozen=True)  # compared by value: its fields are tuples of floats and dt
class TransferFunction(SystemData):
    """A discrete-time SISO transfer function as data (coefficients in descending powers of z).

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator coefficients.
    dt : float or True
        Sample time (``True``: discrete time, sample time unspecified).
    """

    num: Any
    den: Any
    dt: Any = True

    def __post_init__(self):
        for name in ("num", "den"):
            set_field(self, name, tuple(float(v) for v in _matrix(name, getattr(self, name)).reshape(-1)))
        set_field(self, "dt", _timebase(self.dt))

    def build(self) -> control.TransferFunction:
        import control

        return control.tf(list(self.num), list(self.den), self.dt)


def system_to_data(system: Any, function_data: Callable[[Any, str], Any] | None = None) -> dict[str, Any] | None:
    """The plain-data form of a python-control system, or ``None`` for systems it does not know.

    A state-space system is recorded by its matrices and ``dt``; a transfer function
    is recorded as the state-space realization python-control gives it (what the
    plant simulates). A ``NonlinearIOSystem`` is recorded by its update and output
    functions, its parameter values, ``dt`` and its dimensions; ``function_data(value,
    name)`` turns the functions and parameters into data (default: their names).
    """
    import control

    if isinstance(system, control.TransferFunction):
        system = control.ss(system)
    if isinstance(system, control.StateSpace):
        mats = {k: np.asarray(getattr(system, k), dtype=float).tolist() for k in "ABCD"}
        return {"kind": "StateSpace", **mats, "dt": _dt_data(system.dt)}
    if type(system) is control.NonlinearIOSystem:
        convert = function_data or (lambda value, name: repr(value))
        return {"kind": "NonlinearIOSystem", "updfcn": convert(system.updfcn, "updfcn"),
                "outfcn": convert(system.outfcn, "outfcn"), "params": convert(dict(system.params), "params"),
                "dt": _dt_data(system.dt), "nstates": system.nstates, "ninputs": system.ninputs,
                "noutputs": system.noutputs}
    return None


def _dt_data(dt: Any) -> Any:
    return dt if dt is True or dt is None else float(dt)
