"""Adapter for python-control systems, and their plain-data form for study files.

:class:`ControlSystemPlant` runs a python-control system, of one or several inputs and
outputs, as a plant.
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
from .realization import state_space_form

if TYPE_CHECKING:
    import control

__all__ = ["ControlSystemPlant", "StateSpace", "TransferFunction", "state_space_form", "system_to_data"]


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ControlSystemPlant(Plant):
    """Adapter for a discrete-time python-control system.

    Accepts an LTI system (``control.ss`` / ``control.tf`` with a timebase
    ``dt``) or a ``control.NonlinearIOSystem``, with one or several inputs and
    outputs: the plant's :attr:`ny` and :attr:`nu` are the system's. A plant with
    several channels takes ``u(t)`` as a vector of ``nu`` inputs and returns ``ny``
    outputs (the channel-last histories of :mod:`toolbox.plants.base`); one input
    and one output keep the single-channel shapes. A transfer-function matrix is
    realized as a state-space system (:func:`state_space_form`). The state
    moves as ``x(t+1) = F(t, x(t), u(t))``; the output handed to the controller
    is ``y(t+1) = G(t+1, x(t+1), u(t))``: a direct feed-through term sees
    ``u(t)``, the latest input known at that time. ``x0`` is the state at
    the scenario's first step, and until then the output is ``G(x0, u = 0)``
    (:meth:`initial_output`). A time-varying system is called with the time
    ``t * dt`` (``dt`` its sample time; ``dt = True`` counts as 1), and results
    measure time in the same unit (:attr:`sample_time`). LTI systems run
    vectorized over the batch, each realization's products summed state by
    state, then input by input, in a fixed order (its numbers do not depend on the
    batch); nonlinear
    ones call the system's update function once per realization.

    A continuous-time system (``dt = 0``) needs a sample time ``dt``: an LTI system
    is sampled with a zero-order hold (:func:`control.sample_system`, exact for an
    input held over each sample); a nonlinear one is integrated over each sample with
    the input held (fourth-order Runge-Kutta on ``substeps`` sub-intervals, as
    :class:`~toolbox.plants.ode.ODEPlant`).

    Parameters
    ----------
    system : control.InputOutputSystem, StateSpace or TransferFunction
        A system of at least one input and one output, discrete-time (``dt`` True or a positive number) or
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
            sys = state_space_form(sys)
        if not isinstance(sys, control.InputOutputSystem):
            raise ParameterError("system", type(sys).__name__, "a python-control system")
        set_field(self, "substeps", check_int("substeps", self.substeps, low=1))
        if self.dt is not None:
            set_field(self, "dt", check_real("dt", self.dt, low=0.0, low_open=True))
        if sys.isctime(strict=True):
            if self.dt is None and not isinstance(sys, control.StateSpace):
                raise ParameterError("dt", None, "the sample time of this continuous-time nonlinear system, > 0: "
                                     "ControlSystemPlant(system, dt=...) integrates it over each sample with the "
                                     "input held (RK4, substeps=), one realization at a time; the same ODE as a "
                                     "toolbox.plants.ODEPlant(rhs, output, x0, dt) integrates the whole batch at once")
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
        if sys.ninputs < 1 or sys.noutputs < 1:
            raise ParameterError("system", f"{sys.ninputs} inputs, {sys.noutputs} outputs",
                                 "a system with at least one input and one output")
        x0 = np.zeros(sys.nstates) if self.x0 is None else np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.shape != (sys.nstates,):
            raise ParameterError("x0", x0.shape, f"a vector of length {sys.nstates}")
        set_field(self, "system", sys)
        set_field(self, "x0", x0)

    @property
    def ny(self) -> int:
        """The number of outputs: the system's."""
        return int(self.system.noutputs)

    @property
    def nu(self) -> int:
        """The number of inputs: the system's."""
        return int(self.system.ninputs)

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

    An LTI run adds up its products one state at a time, then one input at a time, in
    a fixed order (``x(t+1) = sum_i A[:, i] x_i(t) + sum_j B[:, j] u_j(t)``, ``y =
    sum_i C[:, i] x_i + sum_j D[:, j] u_j``): a realization's numbers do not depend on
    how many others share its batch, as they would with a BLAS product, whose
    summation order may change with the batch size. With one input and one output
    these are the single-channel sums term for term. It keeps ``[x(t); u(t)]``
    component-major in one buffer (row ``i`` contiguous), so that each step is two
    products, ``[A B]`` and ``[C D]`` by that buffer, and their ordered sums;
    :attr:`x` is a view of its state rows.

    A single-channel plant sees and returns the single-channel shapes (``u[t]`` of
    shape ``(B,)``, ``y(t+1)`` of shape ``(B,)``); with several channels ``u[t]`` is
    ``(B, nu)`` and ``y(t+1)`` ``(B, ny)``.
    """

    plant: ControlSystemPlant
    x: np.ndarray
    a: np.ndarray | None
    b: np.ndarray | None
    c: np.ndarray | None
    d: np.ndarray | None

    def __post_init__(self) -> None:
        self._ny, self._nu = self.plant.ny, self.plant.nu
        self._single = (self._ny, self._nu) == (1, 1)
        if self.a is not None:
            n = self.a.shape[0]
            self._n = n
            self._xu = np.zeros((n + self._nu, self.x.shape[0]))  # [x; u], one row per state and input
            self._xu[:n] = self.x.T
            self.x = self._xu[:n].T  # (B, n), a view: the state the run moves
            # Term i of each sum is column i of [A B] (or [C D]) times row i of the buffer.
            self._ab = np.hstack([self.a, self.b]).T[:, :, None]  # (n + nu, n, 1)
            self._cd = np.hstack([self.c, self.d]).T[:, :, None]  # (n + nu, ny, 1)
            self._c = self.c.T[:, :, None]  # (n, ny, 1), for the initial output
            self._terms = self._xu[:, None, :]  # (n + nu, 1, B): the buffer's rows against each column
            self._u_in = self._xu[n] if self._single else self._xu[n:].T  # where u(t) goes, in u[t]'s shape

    def _outputs(self, y: np.ndarray) -> np.ndarray:
        """``(B,)`` for a single-channel plant, ``(B, ny)`` otherwise, from ``(ny, B)`` rows."""
        return y[0] if self._single else y.T

    def initial_output(self, t) -> np.ndarray:
        """``y = G(t dt, x0, u = 0)`` for every realization, shape ``(B,)`` (``(B, ny)`` with channels)."""
        batch = self.x.shape[0]
        if self.a is not None:
            return self._outputs(ordered_sum([*(self._c * self._xu[: self._n, None, :]), np.zeros((self._ny, batch))]))
        dt, zero, sys = self.plant.sample_time, np.zeros(self._nu), self.plant.system
        y0 = np.array([_vector(sys.output(t * dt, x, zero)) for x in self.x])  # (B, ny)
        return y0[:, 0] if self._single else y0

    def step(self, t, y, u) -> np.ndarray:
        u_t = u[t]
        if self.a is not None:
            self._u_in[...] = u_t
            self._xu[: self._n] = ordered_sum(self._ab * self._terms)  # x(t+1) = sum_i [A B][:, i] [x; u]_i
            y_next = ordered_sum(self._cd * self._terms)  # C x(t+1) + D u(t), the same way
            return y_next[0] if self._single else y_next.T
        sys, dt = self.plant.system, self.plant.sample_time
        u_b = u_t.reshape(-1, self._nu)
        y_next = np.empty((u_b.shape[0], self._ny))
        for b, ub in enumerate(np.array(u_b)):  # a copy: the system's functions may keep what they get
            self.x[b] = _vector(sys.dynamics(t * dt, self.x[b], ub))
            y_next[b] = _vector(sys.output((t + 1) * dt, self.x[b], ub))
        return y_next[:, 0] if self._single else y_next


class _IntegratedRun(PlantRun):
    """A continuous-time nonlinear :class:`ControlSystemPlant` over one batch, integrated
    per realization (python-control's update function takes one state vector)."""

    def __init__(self, plant: ControlSystemPlant, x: np.ndarray):
        self.plant, self.x = plant, x
        self._h = plant.sample_time / plant.substeps
        self._single = (plant.ny, plant.nu) == (1, 1)

    def initial_output(self, t) -> np.ndarray:
        zero, sys, dt = np.zeros(self.plant.nu), self.plant.system, self.plant.sample_time
        y0 = np.array([_vector(sys.output(t * dt, x, zero)) for x in self.x])
        return y0[:, 0] if self._single else y0

    def step(self, t, y, u) -> np.ndarray:
        sys, dt, n = self.plant.system, self.plant.sample_time, self.plant.substeps
        u_b = u[t].reshape(-1, self.plant.nu)
        y_next = np.empty((u_b.shape[0], self.plant.ny))
        for b, ub in enumerate(np.array(u_b)):

            def rhs(time, x, ub=ub):
                return _vector(sys.dynamics(time, x, ub))

            self.x[b] = rk4_step(rhs, self.x[b], self._h, n, t0=t * dt)
            y_next[b] = _vector(sys.output((t + 1) * dt, self.x[b], ub))
        return y_next[:, 0] if self._single else y_next


def _vector(value: Any) -> np.ndarray:
    """A python-control function's result as a flat float vector."""
    return np.asarray(value, dtype=float).reshape(-1)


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
        The matrices: ``A`` ``n × n``, ``B`` ``n × nu``, ``C`` ``ny × n`` and ``D``
        ``ny × nu`` (``B`` one column, ``C`` one row, ``D`` 1×1 for a SISO plant);
        ``D = 0`` (the default) is the zero matrix of any shape.
    dt : float or True
        Sample time (``True``: discrete time, sample time unspecified).
    """

    A: Any
    B: Any
    C: Any
    D: Any = 0.0
    dt: Any = True

    def __post_init__(self):
        scalar_d = np.ndim(self.D) == 0
        for name in ("A", "B", "C", "D"):
            set_field(self, name, _matrix(name, getattr(self, name)))
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ParameterError("A", self.A.shape, "a square matrix, n × n")
        nu, ny = self.B.shape[1], self.C.shape[0]
        if self.B.shape[0] != n:
            raise ParameterError("B", self.B.shape, f"one row per state: shape ({n}, nu)")
        if self.C.shape[1] != n:
            raise ParameterError("C", self.C.shape, f"one column per state: shape (ny, {n})")
        if scalar_d and self.D[0, 0] == 0.0 and (ny, nu) != (1, 1):  # D = 0: no feed-through, as python-control
            set_field(self, "D", _matrix("D", np.zeros((ny, nu))))
        if self.D.shape != (ny, nu):
            raise ParameterError("D", self.D.tolist(), f"outputs × inputs, shape ({ny}, {nu}), or 0 (no feed-through)")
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
        system = state_space_form(system)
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
