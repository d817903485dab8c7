"""State-space prediction models for NMPC, and the extended Kalman filter that estimates their state.

:class:`StateSpaceModel` is ``x(t+1) = f(x(t), u(t-d))``, ``y(t) = g(x(t))`` with an
initial state ``x0``. The controller cannot measure ``x``: :class:`KalmanRun`
estimates it from the outputs the receiver delivers, one extended Kalman filter
per realization, on the Jacobians CasADi derives from ``f`` and ``g``; the B
filters are one mapped CasADi call per step. NMPC then plans from the estimate
``x_hat(t)`` (:mod:`toolbox.controllers.nmpc.problem`).

Timing: ``x0`` is the state at the first computed step ``t0``; at ``t0`` the
filter starts from ``x0`` with covariance ``P0`` and corrects it with the
received ``y_hat(t0)``; from then on every step predicts with the input that
acted, ``u(t-1-d)``, and corrects with ``y_hat(t)``. The received output is
whatever the receiver delivers (a held value after a lost packet is corrected
with as if it were new).

For a model of :meth:`StateSpaceModel.from_ode` the filter is a *continuous-discrete*
EKF: it predicts through the ODE integrated over one sample, ``x(t|t-1) = Φ(x(t-1|t-1),
u)`` with ``Φ`` the plant's RK4 map over ``dt`` (the input held), and propagates the
covariance with the Jacobian of that integrated map, ``P(t|t-1) = F P(t-1|t-1) F' + Q``
with ``F = ∂Φ/∂x`` by automatic differentiation through the RK4 steps (the discrete
transition matrix of the ODE linearized along the step, to RK4's accuracy; not the
continuous Riccati equation); ``Q`` is the process noise covariance per sample, not a
continuous intensity. The measurement update is discrete, ``H = ∂g/∂x`` at the prediction,
in Joseph form. ``tests/controllers/nmpc/test_nmpc_state_feedback.py`` checks ``F``
against central differences of the plant's step. With ``state_feedback`` there is no
filter: the received outputs are the state.

With ``n_inputs`` inputs and ``n_outputs`` outputs the transition takes the list of
the inputs and the output function returns one value per output; the filter's
measurement noise is then a number (times the identity), one variance per output or a
matrix, and its gain solves with the innovation covariance (with one output: divides
by it, the same numbers).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ...channels import channel_weight
from ...errors import ParameterError
from ...registry import declared_fingerprint, register, resolve_function
from ...validation import check_choice, check_int, check_real, set_field
from .collocation import Collocation
from .models import PredictionModel

__all__ = ["StateSpaceModel", "KalmanRun", "trace_state_space", "trace_rhs"]


def _covariance(name: str, value: Any, n: int) -> np.ndarray:
    """A scalar (times the identity) or an n x n symmetric positive semidefinite matrix."""
    if np.ndim(value) == 0:
        v = check_real(name, value, low=0.0)
        return v * np.eye(n)
    try:
        m = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"a number >= 0 or a {n} x {n} matrix") from None
    if m.shape != (n, n) or not np.all(np.isfinite(m)) or not np.allclose(m, m.T) \
            or np.linalg.eigvalsh(m).min() < -1e-12:
        raise ParameterError(name, value, f"a number >= 0 or a symmetric positive semidefinite {n} x {n} matrix")
    return m


@register
@dataclasses.dataclass(frozen=True, eq=False)
class StateSpaceModel(PredictionModel):
    """A discrete state-space model ``x(t+1) = f(x, u)``, ``y = g(x)``, its state estimated by an EKF.

    Parameters
    ----------
    transition : callable or str
        ``f(x, u, xp)`` with ``x = [x_1, ..., x_nx]`` and ``u`` the input that acts,
        ``u(t-d)`` (with ``n_inputs > 1`` the list of its channels); returns the ``nx``
        next states (a list or a CasADi vector); the
        relative degree may exceed one (the input must reach the output within
        ``nx`` steps). Use
        ``xp``'s functions (``xp.sin`` ...; ``xp = casadi`` when traced). A string
        names a function registered with :func:`toolbox.register`.
    output : callable or str
        ``g(x, xp)``: the output, a scalar (with ``n_outputs > 1``, a sequence of them).
    nx : int
        State dimension, >= 1.
    x0 : sequence of float
        The state at the first computed step (the filter's initial estimate);
        default zeros.
    delay : int
        Input delay ``d >= 0``: ``u(t)`` first moves ``x(t+1+d)``; default 0.
    process_noise : float or matrix
        ``Q`` of the filter: a number (times the identity) or ``nx x nx``; >= 0,
        default 1e-4.
    measurement_noise : float, sequence or matrix
        ``R`` of the filter, > 0; default 1e-2. With several outputs a number (times the
        identity), one variance per output or an ``n_outputs x n_outputs`` positive
        definite matrix.
    initial_covariance : float or matrix
        ``P0``, the covariance of ``x0``: a number (times the identity) or
        ``nx x nx``; >= 0, default 1.
    n_inputs, n_outputs : int
        The model's input and output channels (the plant's ``nu`` and ``ny``), >= 1;
        default 1.
    rhs : callable or str, optional
        The continuous-time right-hand side ``rhs(x, u, xp)`` (``dx/dt``, ``nx`` values)
        whose sample of length ``dt`` ``transition`` integrates; needed by
        ``collocation`` (:meth:`from_ode` fills it).
    dt : float, optional
        The sample time of ``rhs`` (> 0), with ``rhs``.
    collocation : {None, "radau", "legendre"}
        ``None`` (default): NMPC predicts with ``transition``. Else it predicts with the
        orthogonal collocation of ``rhs`` over each sample
        (:mod:`~toolbox.controllers.nmpc.collocation`), the collocation points lifted as
        NLP variables (``shooting="multiple"`` and ``delay = 0`` only); the Kalman filter
        still predicts with ``transition``.
    collocation_degree : int
        Collocation points per finite element, in [1, 9] (default 2).
    collocation_elements : int
        Finite elements per sample, in [1, 100] (default 1).
    state_feedback : bool
        ``True``: the plant measures the full state (its outputs are the ``nx`` states,
        ``n_outputs = nx``), and NMPC plans from the received outputs as the state,
        without the Kalman filter; default False (the EKF).

    Notes
    -----
    Functions are not plain data: registered ones are written to files by name.
    """

    transition: Callable[..., Any]
    output: Callable[..., Any]
    nx: int = 1
    x0: Any = None
    delay: int = 0
    process_noise: Any = 1e-4
    measurement_noise: Any = 1e-2
    initial_covariance: Any = 1.0
    n_inputs: int = 1
    n_outputs: int = 1
    rhs: Callable[..., Any] | None = None
    dt: float | None = None
    collocation: str | None = None
    collocation_degree: int = 2
    collocation_elements: int = 1
    state_feedback: bool = False

    def __post_init__(self):
        set_field(self, "transition", resolve_function("model.transition", self.transition))
        set_field(self, "output", resolve_function("model.output", self.output))
        set_field(self, "nx", check_int("model.nx", self.nx, low=1))
        x0 = np.zeros(self.nx) if self.x0 is None else np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.shape != (self.nx,) or not np.all(np.isfinite(x0)):
            raise ParameterError("model.x0", self.x0, f"{self.nx} finite numbers")
        set_field(self, "x0", tuple(float(v) for v in x0))
        set_field(self, "delay", check_int("model.delay", self.delay, low=0))
        for name in ("n_inputs", "n_outputs"):
            set_field(self, name, check_int(f"model.{name}", getattr(self, name), low=1))
        if np.ndim(self.measurement_noise) == 0:
            set_field(self, "measurement_noise",
                      check_real("model.measurement_noise", self.measurement_noise, low=0.0, low_open=True))
        else:

            set_field(self, "measurement_noise", channel_weight("model.measurement_noise", self.measurement_noise,
                                                        self.n_outputs, "output channel", definite=True))
        for name in ("process_noise", "initial_covariance"):
            value = getattr(self, name)
            m = _covariance(f"model.{name}", value, self.nx)
            set_field(self, name, float(value) if np.ndim(value) == 0 else tuple(map(tuple, m.tolist())))
        if self.rhs is not None:
            set_field(self, "rhs", resolve_function("model.rhs", self.rhs))
        if self.dt is not None:
            set_field(self, "dt", check_real("model.dt", self.dt, low=0.0, low_open=True))
        if self.collocation is not None:
            if self.rhs is None or self.dt is None:
                raise ParameterError("model.collocation", self.collocation, "None for a model without rhs and dt "
                                     "(collocation discretizes the continuous-time rhs; see from_ode)")
            if self.delay:
                raise ParameterError("model.collocation", self.collocation, "None for a model with an input delay "
                                     f"(delay = {self.delay}); collocation takes delay = 0")
        # validates the scheme's fields (also when unused, so that a bad value is named at once)
        Collocation("radau" if self.collocation is None else self.collocation, self.collocation_degree,
                    self.collocation_elements)
        if not isinstance(self.state_feedback, bool):
            raise ParameterError("model.state_feedback", self.state_feedback, "True or False")
        if self.state_feedback and self.n_outputs != self.nx:
            raise ParameterError("model.state_feedback", True, f"False, or n_outputs = nx = {self.nx} (the plant "
                                 f"measures the full state); the model has n_outputs = {self.n_outputs}")

    @property
    def collocation_scheme(self) -> Collocation | None:
        """The collocation scheme NMPC predicts with (``None``: ``transition``)."""
        if self.collocation is None:
            return None
        return Collocation(self.collocation, self.collocation_degree, self.collocation_elements)

    @classmethod
    def from_ode(cls, plant: Any, *, discretization: str = "rk4", degree: int = 2, elements: int = 1,
                 state_feedback: bool = False, **options: Any) -> StateSpaceModel:
        """The prediction model of a continuous-time plant: its ODE, discretized as the plant is.

        ``x(t+1)`` (``transition``) is the same classical Runge-Kutta integration of
        ``plant.rhs`` over one sample ``dt`` with the input held (``plant.substeps``
        steps), traced by CasADi; ``y = plant.output(x)``. So with the default
        ``discretization="rk4"`` NMPC predicts with exactly the plant's discrete-time
        map (the exact model); a mismatched model is an :class:`~toolbox.plants.ODEPlant`
        with other parameters. The model's channels are the plant's.

        Parameters
        ----------
        plant : toolbox.plants.ODEPlant
            The continuous-time plant (its ``rhs``, ``output``, ``params``, ``dt``,
            ``substeps``, ``x0``, ``nu`` and ``ny``).
        discretization : {"rk4", "radau", "legendre"}
            How NMPC's problem discretizes the ODE: ``"rk4"`` (default) the plant's RK4
            map, multiple shooting; ``"radau"`` or ``"legendre"`` orthogonal collocation
            (:mod:`~toolbox.controllers.nmpc.collocation`) with ``degree`` points on
            each of ``elements`` finite elements per sample — do-mpc's
            ``collocation_type``, ``collocation_deg`` and ``collocation_ni``. The Kalman
            filter predicts with the RK4 map in every case.
        degree, elements : int
            The collocation's degree (in [1, 9], default 2) and finite elements per
            sample (in [1, 100], default 1); unused with ``"rk4"``.
        state_feedback : bool
            ``True``: the plant's outputs must be its state (``plant.ny = nx`` and
            ``plant.output(x) = x``, checked at ``x0`` and a point beside it); the model's
            output is then the state and NMPC plans from the received outputs without
            a filter (see :class:`StateSpaceModel`).
        **options
            Other fields of the model (``delay``, ``process_noise``,
            ``initial_covariance``, ``x0`` to start the filter elsewhere).

        Raises
        ------
        ParameterError
            ``plant`` not an ODEPlant; ``discretization`` unknown; ``state_feedback``
            with a plant whose outputs are not its state.

        Notes
        -----
        The two functions carry a fingerprint made of the plant's functions' declared
        fingerprints and its numbers, so the results store tells two such models apart;
        a plant whose functions declare none gives a model the store refuses, as it
        refuses those functions.
        """
        from ...plants.ode import ODEPlant, rk4_step

        if not isinstance(plant, ODEPlant):
            raise ParameterError("plant", type(plant).__name__, "a toolbox.plants.ODEPlant")
        check_choice("discretization", discretization, ("rk4", "radau", "legendre"))
        if not isinstance(state_feedback, bool):
            raise ParameterError("state_feedback", state_feedback, "True or False")
        rhs, out, params, n = plant.rhs, plant.output, dict(plant.params), plant.substeps
        h = plant.dt / n
        if state_feedback:
            _check_full_state(plant)

        def transition(x, u, xp):
            # The plant's own RK4 (rk4_step) on one CasADi vector: the same operations as the plant's.
            def f(_, state):
                return xp.vertcat(*rhs([state[i] for i in range(len(x))], u, params, xp))

            nxt = rk4_step(f, xp.vertcat(*x), h, n)
            return [nxt[i] for i in range(len(x))]

        def output(x, xp):
            return out(x, params, xp)

        def state(x, xp):  # the full state, as the plant measures it with state feedback
            return list(x) if len(x) > 1 else x[0]

        def derivative(x, u, xp):
            return rhs(x, u, params, xp)

        prints = (declared_fingerprint(rhs), declared_fingerprint(out))
        if all(prints):
            tag = f"rk4({prints[0]}, {prints[1]}, params={sorted(params.items())}, dt={plant.dt!r}, substeps={n})"
            transition.__fingerprint__ = output.__fingerprint__ = tag
            derivative.__fingerprint__ = f"ode({prints[0]}, params={sorted(params.items())})"
            state.__fingerprint__ = "full-state"
        options.setdefault("n_inputs", plant.nu)
        options.setdefault("n_outputs", plant.nx if state_feedback else plant.ny)
        if discretization != "rk4":
            options.update(rhs=derivative, dt=plant.dt, collocation=discretization, collocation_degree=degree,
                           collocation_elements=elements)
        return cls(transition=transition, output=state if state_feedback else output, nx=plant.nx,
                   x0=options.pop("x0", plant.x0), state_feedback=state_feedback, **options)

    @classmethod
    def from_lti(cls, system: Any, **options: Any) -> StateSpaceModel:
        """The exact linear model of a discrete python-control LTI system, any number of channels.

        Under :class:`~toolbox.plants.ControlSystemPlant`'s timing (``x(t+1) = A x(t) + B u(t)``,
        ``y(t+1) = C x(t+1) + D u(t)``) the output depends on the state and, through ``D``, on
        the input before it; with ``D != 0`` the model's state is ``[x; u(t-1)]`` (the
        filter then knows the last input exactly), else ``x``. The model is linear, so
        ``solver="dense"`` applies.

        Parameters
        ----------
        system : control.StateSpace, control.TransferFunction, StateSpace or TransferFunction
            A discrete-time system with at least one state.
        **options
            Other fields of the model (``x0`` of the plant's state, ``process_noise``,
            ``measurement_noise``, ``initial_covariance``, ``delay``).

        Raises
        ------
        ParameterError
            ``model.system``: not a discrete-time LTI system with states.
        """
        import control

        from ...plants.control_system import SystemData

        sys = system.build() if isinstance(system, SystemData) else system
        if isinstance(sys, control.TransferFunction):
            sys = control.ss(sys)
        if not isinstance(sys, control.StateSpace) or not sys.isdtime(strict=True) or sys.nstates < 1:
            raise ParameterError("model.system", type(sys).__name__, "a discrete-time python-control LTI system with "
                                                                    "at least one state")
        A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
        n, nu, ny = A.shape[0], B.shape[1], C.shape[0]
        feed = bool(np.any(D != 0.0))

        def transition(x, u, xp):
            us = [u] if nu == 1 else list(u)
            nxt = [sum(A[i, j] * x[j] for j in range(n)) + sum(B[i, c] * us[c] for c in range(nu)) for i in range(n)]
            return nxt + us if feed else nxt

        def output(x, xp):
            ys = [sum(C[r, j] * x[j] for j in range(n)) + (sum(D[r, c] * x[n + c] for c in range(nu)) if feed else 0.0)
                  for r in range(ny)]
            return ys[0] if ny == 1 else ys

        tag = f"lti(A={A.tolist()}, B={B.tolist()}, C={C.tolist()}, D={D.tolist()})"
        transition.__fingerprint__ = output.__fingerprint__ = tag
        x0 = options.pop("x0", None)
        if x0 is not None and feed:
            x0 = list(np.asarray(x0, dtype=float).reshape(-1)) + [0.0] * nu
        return cls(transition=transition, output=output, nx=n + (nu if feed else 0), x0=x0, n_inputs=nu,
                   n_outputs=ny, **options)

    def matrix(self, name: str) -> np.ndarray:
        """``Q`` (``"process_noise"``) or ``P0`` (``"initial_covariance"``) as an ``nx x nx`` array,
        ``R`` (``"measurement_noise"``) as an ``n_outputs x n_outputs`` one."""
        if name == "measurement_noise":
            R = np.asarray(self.measurement_noise, dtype=float)
            return R * np.eye(self.n_outputs) if R.ndim == 0 else np.diag(R) if R.ndim == 1 else R
        return _covariance(name, getattr(self, name), self.nx)


def _check_full_state(plant: Any) -> None:
    """Refuse a plant whose outputs are not its state (checked at ``x0`` and a point beside it)."""
    x0 = np.asarray(plant.x0, dtype=float)
    points = np.stack([x0, x0 + 0.1 * (1.0 + np.abs(x0)) * np.linspace(1.0, 2.0, x0.size)], axis=1)  # (nx, 2)
    measured = plant.measure(points)
    measured = measured.reshape(1, -1) if plant.ny == 1 else measured.T  # (ny, 2)
    if plant.ny != plant.nx or not np.array_equal(measured, points):
        raise ParameterError("state_feedback", True, f"False, or a plant whose outputs are its {plant.nx} states "
                             f"(ny = {plant.ny}; output(x) = x); e.g. the same ODEPlant with an output function "
                             f"returning the state")


def trace_rhs(model: StateSpaceModel) -> Any:
    """``model.rhs`` traced: the CasADi Function ``(x, u) -> dx/dt``.

    Raises
    ------
    ParameterError
        ``model.rhs``: CasADi cannot trace it, or it does not return ``nx`` values.
    """
    import casadi

    x, u = casadi.SX.sym("x", model.nx), casadi.SX.sym("u", model.n_inputs)
    try:
        dx = model.rhs([x[i] for i in range(model.nx)], u if model.n_inputs == 1 else
                       [u[i] for i in range(model.n_inputs)], casadi)
        dx = casadi.vertcat(*dx) if isinstance(dx, (list, tuple)) else casadi.SX(dx)
    except Exception as exc:  # any failure to build the expressions is a bad model
        raise ParameterError("model.rhs", model.rhs, f"a function CasADi can trace (tracing failed: {exc})") from None
    if dx.shape != (model.nx, 1):
        raise ParameterError("model.rhs", model.rhs, f"a function returning {model.nx} derivatives (got shape "
                                                     f"{dx.shape})")
    return casadi.Function("rhs", [x, u], [dx])


def trace_state_space(model: StateSpaceModel) -> tuple[Any, Any]:
    """Trace ``model``: CasADi Functions ``f(x, u) -> x+`` and ``g(x) -> y``.

    Raises
    ------
    ParameterError
        ``model``: CasADi cannot trace it, ``f`` does not return ``nx`` values, ``g``
        no scalar, or no output of the next ``nx`` steps depends on the input (the
        input never reaches the output).
    """
    import casadi

    x = casadi.SX.sym("x", model.nx)
    nu, ny = model.n_inputs, model.n_outputs
    u = casadi.SX.sym("u", nu)
    xs = [x[i] for i in range(model.nx)]
    try:
        nxt = model.transition(xs, u if nu == 1 else [u[i] for i in range(nu)], casadi)
        nxt = casadi.vertcat(*nxt) if isinstance(nxt, (list, tuple)) else casadi.SX(nxt)
        out = model.output(xs, casadi)
        out = casadi.vertcat(*out) if ny > 1 and isinstance(out, (list, tuple)) else casadi.SX(out)
    except Exception as exc:  # any failure to build the expressions is a bad model
        raise ParameterError("model", model, f"a model CasADi can trace (tracing failed: {exc})") from None
    if nxt.shape != (model.nx, 1):
        raise ParameterError("model.transition", model.transition, f"a function returning {model.nx} values "
                                                                    f"(got shape {nxt.shape})")
    if out.shape != (ny, 1):
        what = "a scalar expression" if ny == 1 else f"{ny} values, one per output (n_outputs)"
        raise ParameterError("model.output", model.output, f"{what} (got shape {out.shape})")
    f = casadi.Function("f", [x, u], [nxt])
    g = casadi.Function("g", [x], [out])
    state, reaches = f(x, u), False
    for k in range(model.nx):  # the relative degree may exceed one: look nx steps ahead
        reaches = reaches or casadi.depends_on(g(state), u)
        state = f(state, casadi.SX.sym(f"v{k}"))
    if not reaches:
        raise ParameterError("model", model, f"a model whose input reaches its output within nx = {model.nx} steps")
    return f, g


class KalmanRun:
    """B extended Kalman filters of one :class:`StateSpaceModel`, one mapped call per step.

    Attributes
    ----------
    x : ndarray, shape (B, nx)
        The estimates ``x_hat(t|t)`` after :meth:`correct`.
    innovation : ndarray, shape (B,) or (B, n_outputs)
        ``y_hat(t) - g(x_hat(t|t-1))`` of the last step (with a channel axis for several outputs).
    """

    def __init__(self, model: StateSpaceModel, f: Any, g: Any, batch: int):
        import casadi

        n, nu, ny = model.nx, model.n_inputs, model.n_outputs
        SX = casadi.SX
        x, u, y = SX.sym("x", n), SX.sym("u", nu), SX.sym("y", ny)
        P = SX.sym("P", n, n)
        Q = casadi.DM(model.matrix("process_noise"))
        R = float(model.measurement_noise) if ny == 1 else casadi.DM(model.matrix("measurement_noise"))

        H_of = casadi.Function("H", [x], [casadi.jacobian(g(x), x)])

        def correct(xp, Pp):
            H = H_of(xp)
            S = casadi.mtimes([H, Pp, H.T]) + R
            innov = y - g(xp)
            if ny == 1:  # one output: the gain divides by the innovation variance
                K = casadi.mtimes(Pp, H.T) / S
                A = SX.eye(n) - casadi.mtimes(K, H)
                P_new = casadi.mtimes([A, Pp, A.T]) + R * casadi.mtimes(K, K.T)  # Joseph form: stays symmetric PSD
                return xp + K * innov, 0.5 * (P_new + P_new.T), innov
            K = casadi.solve(S, casadi.mtimes(H, Pp)).T  # P H' S^-1, S and P symmetric
            A = SX.eye(n) - casadi.mtimes(K, H)
            P_new = casadi.mtimes([A, Pp, A.T]) + casadi.mtimes([K, R, K.T])
            return xp + casadi.mtimes(K, innov), 0.5 * (P_new + P_new.T), innov

        x_pred = f(x, u)
        F = casadi.jacobian(x_pred, x)
        P_pred = casadi.mtimes([F, P, F.T]) + Q
        xs, Ps, innov = correct(x_pred, P_pred)
        step = casadi.Function("ekf_step", [x, casadi.vec(P), u, y], [xs, casadi.vec(Ps), innov])
        x0, P0 = SX.sym("x0", n), SX.sym("P0", n, n)
        xs0, Ps0, innov0 = correct(x0, P0)  # the first step: correct the prior only
        first = casadi.Function("ekf_first", [x0, casadi.vec(P0), u, y], [xs0, casadi.vec(Ps0), innov0])
        self.B, self.n = batch, n
        self.x = np.tile(np.asarray(model.x0, dtype=float), (batch, 1))
        self.P = np.tile(model.matrix("initial_covariance").reshape(-1, order="F"), (batch, 1))
        # (B,) with one channel, as the single-channel histories; (B, n) with several (C order: CasADi's columns)
        self.u = np.zeros(batch if nu == 1 else (batch, nu))
        self.y = np.zeros(batch if ny == 1 else (batch, ny))
        self.innovation = np.zeros(batch if ny == 1 else (batch, ny))
        self._out_x, self._out_P = np.zeros_like(self.x), np.zeros_like(self.P)
        self._calls = []
        for fn in (first, step):
            mapped = fn.map(batch, "serial") if batch > 1 else fn
            buf, call = mapped.buffer()
            for i, a in enumerate((self.x, self.P, self.u, self.y)):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate((self._out_x, self._out_P, self.innovation)):
                buf.set_res(i, memoryview(a))
            self._calls.append((buf, call))
        self.started = False

    def correct(self, u_acted: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
        """One filter step for every realization: predict with ``u_acted`` (not on the first
        call), correct with ``y_hat``; rows with non-finite data keep their estimate.
        Returns :attr:`x`."""
        self.u[:] = np.reshape(u_acted, self.u.shape)
        self.y[:] = np.reshape(y_hat, self.y.shape)
        ok = _finite_rows(self.u) & _finite_rows(self.y)
        self.u[~ok], self.y[~ok] = 0.0, 0.0
        buf, call = self._calls[1 if self.started else 0]
        call()
        self.started = True
        if buf.ret() == 0:
            good = ok & np.isfinite(self._out_x).all(axis=1) & np.isfinite(self._out_P).all(axis=1)
        else:  # an evaluation error: trust no row of this call
            good = np.zeros(self.B, dtype=bool)
        self.x[good], self.P[good] = self._out_x[good], self._out_P[good]
        self.innovation[~good] = np.nan
        return self.x


def _finite_rows(a: np.ndarray) -> np.ndarray:
    """Per realization: every channel finite."""
    return np.isfinite(a) if a.ndim == 1 else np.isfinite(a).all(axis=1)
