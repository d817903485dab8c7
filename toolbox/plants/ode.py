"""Continuous-time plants: ``dx/dt = f(x, u, p)``, ``y = g(x, p)``, sampled every ``dt``.

:class:`ODEPlant` integrates the ODE over each sample time for the whole batch at
once, with the classical fourth-order Runge-Kutta method on ``substeps`` equal
sub-intervals, the input held over the sample (zero-order hold, as a DAC holds it):
``u(t)`` acts on ``[t dt, (t + 1) dt)`` and ``y(t + 1) = g(x((t + 1) dt))``. The
right-hand side is evaluated on arrays whose components are the batch's rows, one
elementwise operation at a time, so each realization's trajectory is the same bits
whatever else is in its batch.

The functions are written once with a math namespace argument ``xp`` (``numpy`` for
the plant; ``casadi`` where a model traces them), as the toolbox's other model
functions are, so that the same ODE can serve as a prediction model:

    def tank(x, u, p, xp):              # x = [level]; u the pump's input
        return [(p["k"] * u - p["a"] * xp.sqrt(xp.fmax(x[0], 0.0))) / p["A"]]

    def level(x, p, xp):
        return x[0]

    plant = ODEPlant(rhs=tank, output=level, x0=[1.0], dt=1.0, params={"k": 3.3, "a": 0.07, "A": 28.0})

Accuracy: RK4's global error falls as ``h**4``, ``h = dt / substeps`` (halving ``h``
divides it by about 16), so a run with ``2 substeps`` estimates the error of one with
``substeps``: ``(16 / 15) |y_n - y_2n|``. Against :func:`scipy.integrate.solve_ivp` at
``rtol = 1e-13`` (``tests/plants/test_ode_accuracy.py``), relative to each state's
largest magnitude, at the default substeps:

=================================  ===========  ====================================
plant                              one sample   a scenario preset's run
=================================  ===========  ====================================
quadruple tank (4 substeps, 1 s)   1.1e-12      2.6e-11 (600 samples)
CSTR (10 substeps, 0.005 h)        4.1e-9       4.8e-9 (100 samples)
=================================  ===========  ====================================

Stability: RK4 damps a decaying mode ``exp(λ t)`` only while ``h λ`` lies in its
stability region (on the negative real axis ``h |λ| <= 2.785``); a stiff ODE needs
``substeps >= dt |λ_max| / 2.785``. The plant checks this at ``x0`` and refuses fewer
substeps, naming how many it needs; a plant that turns stiff later in a run overflows
there, and the loop flags the realization as diverged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..registry import register, resolve_function
from ..validation import check_int, check_real, set_field
from .base import Plant, PlantRun

__all__ = ["ODEPlant", "rk4_step"]


def rk4_step(rhs: Callable[[float, np.ndarray], np.ndarray], x: np.ndarray, h: float, n: int,
             t0: float = 0.0) -> np.ndarray:
    """``n`` classical Runge-Kutta steps of length ``h`` of ``dx/dt = rhs(t, x)`` from ``x`` at ``t0``.

    ``rhs`` maps a time and an array of states (any shape) to their derivatives; the
    update is elementwise, so nothing here mixes the entries of different realizations.
    """
    for k in range(n):
        t = t0 + k * h
        k1 = rhs(t, x)
        k2 = rhs(t + 0.5 * h, x + (0.5 * h) * k1)
        k3 = rhs(t + 0.5 * h, x + (0.5 * h) * k2)
        k4 = rhs(t + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def _kind(value: Any) -> str:
    """A result's type, and its components' for a list (``'list of DM'``)."""
    if isinstance(value, (list, tuple)) and value:
        return f"{type(value).__name__} of {', '.join(sorted({type(c).__name__ for c in value}))}"
    return type(value).__name__


def _namespace_hint(value: Any) -> str:
    """A pointer to ``xp`` when a result holds CasADi objects (the plant hands ``xp = numpy``)."""
    parts = value if isinstance(value, (list, tuple)) else [value]
    if any(type(c).__module__.split(".")[0] == "casadi" for c in parts):
        return " (CasADi objects: write the model with xp's functions; the plant hands xp = numpy)"
    return ""


def _rk4_factor(z: np.ndarray) -> np.ndarray:
    """What one RK4 step multiplies a mode ``exp(λ t)`` by, ``z = h λ``."""
    return 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))


def _rk4_stable(modes: np.ndarray, h: float) -> bool:
    """No decaying mode grows under RK4 steps of ``h`` (a margin of 1e-9 for round-off)."""
    return bool(np.all(np.abs(_rk4_factor(modes * h)) <= 1.0 + 1e-9))


def _substeps_needed(modes: np.ndarray, dt: float, substeps: int) -> int:
    """The fewest substeps, more than ``substeps``, with which RK4 keeps ``modes`` stable."""
    low, high = substeps, 2 * substeps
    while not _rk4_stable(modes, dt / high):
        low, high = high, 2 * high
    while high - low > 1:  # bisection: along a ray from 0, RK4 is stable on one interval of h
        mid = (low + high) // 2
        low, high = (low, mid) if _rk4_stable(modes, dt / mid) else (mid, high)
    return high


@register
@dataclasses.dataclass(frozen=True, eq=False)
class ODEPlant(Plant):
    """A continuous-time plant ``dx/dt = rhs(x, u, p)``, ``y = output(x, p)``, sampled every ``dt``.

    Parameters
    ----------
    rhs : callable or str
        ``rhs(x, u, p, xp)`` with ``x = [x_1, ..., x_nx]`` (each component an array
        over the batch, or a CasADi symbol when traced), ``u`` the held input, ``p``
        the ``params`` mapping and ``xp`` the math namespace (``numpy`` here):
        returns the ``nx`` derivatives (a list, or an array of ``nx`` rows). Use
        ``xp``'s functions and no Python branching on ``x``. A string names a
        function registered with :func:`toolbox.register`.
    output : callable or str
        ``output(x, p, xp)``: the measured output, a scalar per realization, or a list
        of one (a list of ``ny`` with several outputs).
    x0 : sequence of float
        The state at the scenario's first step; until then the output is
        ``output(x0)``.
    dt : float
        Sample time, > 0, in the plant's time unit (results report time as ``k dt``);
        required (a continuous-time plant has no natural sample time).
    params : mapping, optional
        Parameters handed to ``rhs`` and ``output`` as ``p`` (numbers, by name).
    substeps : int
        RK4 steps per sample, >= 1 (default 10).
    ny, nu : int
        Outputs and inputs (default 1 and 1). With ``nu > 1`` the ``u`` handed to ``rhs``
        is a list of ``nu`` inputs, each an array over the batch like the states; with
        ``ny > 1`` ``output`` returns a list of ``ny``.

    Raises
    ------
    ParameterError
        A function that is not callable; ``rhs`` or ``output`` failing (the exception
        is chained), or returning the wrong shape, complex, CasADi or non-finite
        values at ``x0`` with ``u = 0``; a derivative of one realization that depends
        on another's input (``u[0]`` with one input); ``substeps`` too few for a
        decaying mode at ``x0`` (a stiff plant); a missing or bad ``dt``, a bad
        ``substeps`` or ``x0``. A state that turns non-finite during a run is not an
        error: that realization's outputs become NaN and the loop flags it as diverged
        at that step (:attr:`toolbox.Results.diverged_at`; its time is
        ``Results.t[diverged_at]``).
    """

    rhs: Callable[..., Any]
    output: Callable[..., Any]
    x0: Any
    dt: float | None = None
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    substeps: int = 10
    ny: int = 1
    nu: int = 1

    def __post_init__(self):
        set_field(self, "ny", check_int("ny", self.ny, low=1, high=1000))
        set_field(self, "nu", check_int("nu", self.nu, low=1, high=1000))
        set_field(self, "rhs", resolve_function("rhs", self.rhs))
        set_field(self, "output", resolve_function("output", self.output))
        if self.dt is None:
            raise ParameterError("dt", None, "the sample time of this continuous-time plant, > 0, in its time unit "
                                 "(the ODE is integrated over each sample with the input held)")
        set_field(self, "dt", check_real("dt", self.dt, low=0.0, low_open=True))
        set_field(self, "substeps", check_int("substeps", self.substeps, low=1))
        try:
            x0 = np.asarray(self.x0, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ParameterError("x0", self.x0, "a sequence of real numbers (the initial state)") from None
        if x0.size == 0 or not np.all(np.isfinite(x0)):
            raise ParameterError("x0", self.x0, "a non-empty sequence of finite numbers")
        set_field(self, "x0", tuple(float(v) for v in x0))
        if not isinstance(self.params, Mapping):
            raise ParameterError("params", self.params, "a mapping of parameter names to values")
        set_field(self, "params", dict(self.params))
        self._check_at_x0()

    def _check_at_x0(self) -> None:
        """Evaluate the model where it starts, so that a mistake in it is named now rather
        than met as a silent wrong trajectory: a function that fails or returns the wrong
        shape, complex or non-finite numbers at ``x0`` with ``u = 0``; a result that is not
        one per realization (a batch of two, the second's input 1: a CasADi matrix built
        of the batch, a derivative that reads another realization's input as ``u[0]``
        does with one input, also where one of the two is NaN); and a decaying mode of the
        ODE linearized at ``x0`` that RK4 on ``dt / substeps`` amplifies instead (a stiff
        plant, :meth:`_check_stability`)."""
        x = np.asarray(self.x0).reshape(-1, 1)
        u0 = np.zeros(1) if self.nu == 1 else np.zeros((1, self.nu))
        for name, value in (("rhs", self._evaluated("rhs", x, u0)), ("output", self._evaluated("output", x))):
            if not np.all(np.isfinite(value)):
                raise ParameterError(name, f"{value.ravel().tolist()} at x0 = {list(self.x0)}, u = 0",
                                     "finite values at the initial state")
        x2 = np.tile(x, (1, 2))
        u1 = np.ones_like(u0)
        both = np.concatenate([u0, u1])
        self._evaluated("output", x2)
        pair = self._evaluated("rhs", x2, both, "u = 0 and 1 (two realizations)")
        alone = self._evaluated("rhs", x, u1, "u = 1")
        # NaN in both is a model undefined at u = 1; NaN in one of them depends on the batch
        if not np.allclose(pair[:, 1], alone[:, 0], rtol=1e-12, atol=0.0, equal_nan=True):
            what = ("u is the array of every realization's input (u[0] is the first realization's; index u "
                    "only with nu > 1)" if self.nu == 1 else "each of u's nu entries is an array over the batch")
            raise ParameterError("rhs", "a derivative that depends on another realization's input",
                                 f"one derivative per realization from its own state and input: {what}")
        self._check_stability()

    def _evaluated(self, name: str, x: np.ndarray, u: np.ndarray | None = None, at: str = "u = 0") -> np.ndarray:
        """``derivative(x, u)`` or ``measure(x)`` at set-up (``at`` says where: ``x0`` and the
        input): an exception raised by the user's function, or a complex result, as a
        :class:`ParameterError` naming the function."""
        import warnings

        at = f"x0 = {list(self.x0)}, {at}"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", np.exceptions.ComplexWarning)
                return self.derivative(x, u) if name == "rhs" else self.measure(x)
        except ParameterError:
            raise
        except np.exceptions.ComplexWarning:
            raise ParameterError(f"{name} result", f"complex numbers at {at}", "real numbers") from None
        except Exception as exc:  # the user's function failed: say where and what it is handed
            inputs = "u the array of every realization's input" if self.nu == 1 else f"u a list of {self.nu} inputs"
            states = f"x a list of {self.nx} state{'s' * (self.nx != 1)}"
            args = f"{states}, {inputs}, p the params" if name == "rhs" else f"{states}, p the params"
            raise ParameterError(name, f"{type(exc).__name__}: {exc} at {at}",
                                 f"a function that evaluates at the initial state ({args}, xp numpy)") from exc

    def _check_stability(self) -> None:
        """Refuse ``substeps`` with which RK4 would amplify a decaying mode of the ODE near ``x0``.

        One RK4 step of length ``h`` multiplies a mode ``exp(λ t)`` of the linearized ODE
        by ``R(h λ) = 1 + z + z²/2 + z³/6 + z⁴/24`` (``z = h λ``); a decaying mode (``Re λ
        <= 0``) with ``|R| > 1`` grows instead, from any round-off, so the trajectory is
        wrong from the first sample on (on the negative real axis RK4 is stable for ``h |λ|
        <= 2.785``). The Jacobian is taken by forward differences at ``x0`` and the
        plant's :attr:`initial_input`; a plant of more than 100 states, or one whose
        Jacobian cannot be estimated there (not finite, or the model fails next to
        ``x0``), is not checked, and a plant that turns stiff
        later in a run is met by the loop (the realization is flagged as diverged).
        """
        nx = self.nx
        if nx > 100:
            return
        x0 = np.asarray(self.x0)
        try:
            u = np.broadcast_to(np.asarray(self.initial_input, dtype=float), (self.nu,))
        except (TypeError, ValueError):  # not one per input: the loop names it when it holds it
            return
        step = 1e-6 * np.maximum(np.abs(x0), 1.0)
        x = np.tile(x0[:, None], (1, nx + 1))
        x[np.arange(nx), np.arange(1, nx + 1)] += step
        inputs = np.full(nx + 1, u[0]) if self.nu == 1 else np.tile(u, (nx + 1, 1))
        try:
            d = self.derivative(x, inputs)
        except Exception:  # noqa: BLE001 - the model works at x0 (checked above); no estimate, no check
            return
        jacobian = (d[:, 1:] - d[:, :1]) / step
        if not np.all(np.isfinite(jacobian)):
            return
        modes = np.linalg.eigvals(jacobian)
        modes = modes[modes.real <= 0.0]
        if _rk4_stable(modes, self.dt / self.substeps):
            return
        needed = _substeps_needed(modes, self.dt, self.substeps)
        fastest = modes[np.argmax(np.abs(_rk4_factor(modes * self.dt / self.substeps)))]
        raise ParameterError("substeps", self.substeps,
                             f">= {needed} at dt = {self.dt:g}: the ODE linearized at x0 has a decaying mode "
                             f"λ = {fastest:.4g} that RK4 on h = dt / substeps amplifies (stable for h |λ| up to "
                             "about 2.78; a stiff plant needs many substeps)")

    @property
    def nx(self) -> int:
        """The state dimension."""
        return len(self.x0)

    @property
    def sample_time(self) -> float:
        """The sample time ``dt``."""
        return self.dt

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``rhs`` on the states ``x`` (shape ``(nx, B)``) and inputs ``u`` (``(B,)``, or
        ``(B, nu)`` with several), shape ``(nx, B)``."""
        with np.errstate(all="ignore"):
            out = self.rhs(list(x), u if self.nu == 1 else list(u.T), self.params, np)
        return self._checked("rhs", out, (self.nx, x.shape[1]))

    def measure(self, x: np.ndarray) -> np.ndarray:
        """``output`` on the states ``x`` (shape ``(nx, B)``), shape ``(B,)`` (``(B, ny)``
        with several outputs)."""
        with np.errstate(all="ignore"):
            out = self.output(list(x), self.params, np)
        if self.ny == 1:
            return self._checked("output", out, (x.shape[1],))
        return self._checked("output", out, (self.ny, x.shape[1])).T

    def _checked(self, name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
        """``value`` as a float array of ``shape`` (scalar components broadcast over the batch;
        a single output may come as a list of one)."""
        hint = _namespace_hint(value)
        if hint:  # a CasADi symbol or matrix converts to NaN or to a matrix of the wrong shape
            raise ParameterError(f"{name} result", _kind(value), f"real numbers of shape {shape}{hint}")
        try:
            if isinstance(value, (list, tuple)) and len(shape) == 1:
                if len(value) != 1:
                    raise ParameterError("output result", f"{len(value)} outputs",
                                         "1, as ny = 1 (a plant of several outputs declares ny)")
                value = value[0]
            if len(shape) == 2 and isinstance(value, (list, tuple)):
                if len(value) != shape[0]:
                    what = "derivatives" if name == "rhs" else "outputs"
                    raise ParameterError(f"{name} result", f"{len(value)} {what}",
                                         f"{shape[0]}, one per {'state' if name == 'rhs' else 'output'}")
                value = [np.broadcast_to(np.asarray(c, dtype=float), shape[1:]) for c in value]
            arr = np.asarray(value, dtype=float)
            if name == "output" and len(shape) == 1:
                arr = np.broadcast_to(arr, shape)
        except ParameterError:  # the counts above: a ValueError, but their own message
            raise
        except (TypeError, ValueError):
            raise ParameterError(f"{name} result", _kind(value), f"real numbers of shape {shape}") from None
        if arr.shape != shape:
            n = shape[0]
            what = (f"{n} derivative{'s' * (n != 1)}" if name == "rhs" else
                    "one output" if len(shape) == 1 else f"{n} outputs")
            raise ParameterError(f"{name} result shape", arr.shape, f"{shape}: {what} per realization")
        return arr

    def start(self, batch: int) -> ODERun:
        """A run from ``x0`` for every realization."""
        return ODERun(self, np.tile(np.asarray(self.x0).reshape(-1, 1), (1, batch)))


class ODERun(PlantRun):
    """An :class:`ODEPlant` over one batch: the states, shape ``(nx, B)``.

    A step calls ``rhs`` ``4 substeps`` times, so what surrounds each call is kept to
    what the numbers need: the functions, parameters and shapes are bound once, the
    step's input components are made once per sample, and a derivative that already is
    an ``(nx, B)`` float array after :func:`numpy.asarray` is taken as it is (the checks of
    :meth:`ODEPlant.derivative` run only for a result of another form, which they
    broadcast or refuse as they do at set-up). The arithmetic is :func:`rk4_step`'s, so
    the trajectory is the same bits as through :meth:`ODEPlant.derivative`.
    """

    def __init__(self, plant: ODEPlant, x: np.ndarray):
        self.plant, self.x = plant, x
        self._h = plant.dt / plant.substeps
        self._shape = (plant.nx, x.shape[1])

    def initial_output(self, t: int) -> np.ndarray:
        return self.plant.measure(self.x)

    def step(self, t: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        plant, shape = self.plant, self._shape
        rhs, params, checked = plant.rhs, plant.params, plant._checked
        u_t = u[t] if plant.nu == 1 else list(u[t].T)  # the views derivative() makes, once a sample

        def derivative(_, x):
            value = rhs(list(x), u_t, params, np)
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):  # a ragged list (a constant component) or no numbers
                return checked("rhs", value, shape)
            return arr if arr.shape == shape else checked("rhs", value, shape)

        with np.errstate(all="ignore"):  # a diverging realization is flagged by the loop
            x = self.x = rk4_step(derivative, self.x, self._h, plant.substeps)
            y = plant.measure(x)
        if not np.isfinite(x).all():
            # A state the integration lost (NaN, or an overflow) makes the realization's
            # outputs NaN even where the output does not read that state: the loop flags
            # it as diverged instead of going on with a state that means nothing.
            y = np.array(y)
            y[~np.isfinite(x).all(axis=0)] = np.nan
        return y
