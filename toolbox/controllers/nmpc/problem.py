"""NMPC's nonlinear program, described once with CasADi symbols.

For a model with input delay ``d`` the decisions are ``U = [u(t), ..., u(t+N-1)]``;
stage ``k = 0 ... N+d-1`` predicts the model one step from time ``t+k`` with the
input ``u(t+k-d)`` (a known past input for ``k < d``, the decision ``U[k-d]``
after). The first ``d`` predictions depend on known data only; the cost weighs the
``N`` after them,

.. math::

    q \\sum_{k=1}^{N} (y^*(t+d+k) - y_{d+k})^2 + w \\sum_{k=0}^{N-1} (U_k - U_{k-1})^2,
    \\qquad U_{-1} = u(t-1),

subject to ``u_min <= U_k <= u_max`` and ``|U_k - U_{k-1}| <= du_max``.

* **Variables** ``x = [U (N); Z; E]``: with multiple shooting ``Z`` holds the ``N``
  predicted outputs (history models) or states (state-space models, component
  by component: ``Z[i N + k]`` = state ``i`` at stage ``d + k + 1``), and the
  model is an equality constraint per stage; single shooting substitutes them. A
  collocation model (:mod:`~toolbox.controllers.nmpc.collocation`) adds to ``Z``, after
  the states, one block per collocation point ``j`` and state ``i`` (block ``nx + j nx +
  i``). ``E`` holds the slacks of the soft state bounds, one block per softened state
  and side (none without soft bounds).
* **Constraints** ``g = [model residuals (as Z); ΔU (if du_max is finite); state bound
  rows (single shooting; multiple shooting bounds Z itself); soft bound rows (as E)]``.
* **Parameters** ``p = [measurement; u(t-1), u(t-2), ...; y*(t+d+1 ... t+d+N);
  stage parameters]``: the measurement is ``y(t), ..., y(t-ny+1)`` (history
  models) or the state estimate ``x_hat(t)`` (state-space models).

Every vector in ``x`` and ``g`` is a sequence of blocks of ``N`` stages, so a plan
moves ``k`` stages ahead by the same index map (:func:`shift_indices`): the warm
start of the next step. The Gauss-Newton residuals ``r`` (``f = r' r``) serve the
real-time iteration's Hessian.

**Channels.** With ``nu`` inputs and ``ny`` outputs every block is one channel's: ``U``
is ``nu`` blocks of ``N`` (``U[c N + k]`` = input ``c`` at stage ``k``), the lifted outputs
of a history model ``ny`` blocks, ``ΔU`` ``nu`` blocks, the reference ``ny`` blocks; the
measurement and past inputs are time-major (``y(t)``'s channels first). The cost is
``sum_k e_k' Q e_k + sum_k Δu_k' R Δu_k`` with ``Q`` (the law's ``q``) and ``R`` (its
``w``) numbers, one weight per channel or matrices; a number is the formula above.

**State terms** (state-space models; docs/continuous_nmpc.md has the whole objective):
state weights on stages ``1 ... N-1`` and a terminal weight on stage ``N`` against a state
reference, the move weight on the scaled inputs ``Δ(u / u_scale)``, hard bounds on the
lifted states, and the soft bounds' L1 penalty ``ρ Σ ε``, which the Gauss-Newton
residuals ``r`` leave out (it is linear: no curvature). With ``u_scale`` or ``x_scale``
the variables are scaled (:attr:`Problem.x_scale`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ...errors import ParameterError
from .collocation import collocate
from .models import HistoryModel, PredictionModel, history_lengths, trace

__all__ = ["Problem", "build_problem", "shift_indices"]


@dataclasses.dataclass
class Problem:
    """The symbolic NLP of one NMPC configuration (see the module docs for the layout).

    Attributes
    ----------
    x, p, f, g, r : casadi.SX
        Variables, parameters, cost, constraints, least-squares residuals (``f = r' r``).
    lbx, ubx, lbg, ubg : ndarray
        Bounds of ``x`` and ``g``.
    N, delay : int
        Horizon and input delay.
    n_meas, nu_past, n_stage : int
        Sizes of the parameter sections: measurement, past input samples (each of
        ``n_inputs`` channels), stage parameters per stage (the reference section has
        ``N n_outputs`` entries).
    n_z : int
        Lifted variables per stage after the inputs (0 for single shooting without soft
        bounds): the stage states or outputs, the collocation points, the slacks.
    cold_blocks : tuple of int
        For each lifted block, the measurement entry a cold start holds over the horizon
        (-1: zero, a slack).
    n_slack : int
        Slack blocks of the soft state bounds (the last ones).
    x_scale : ndarray or None
        The variables' scale (``n_x``): ``x`` holds ``value / x_scale``; ``None``: unscaled.
    state_space : bool
        The measurement section is a state estimate.
    n_outputs, n_inputs : int
        The model's output and input channels.
    """

    x: Any
    p: Any
    f: Any
    g: Any
    r: Any
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    N: int
    delay: int
    n_meas: int
    nu_past: int
    n_stage: int
    n_z: int
    state_space: bool
    n_outputs: int = 1
    n_inputs: int = 1
    cold_blocks: tuple = None
    n_slack: int = 0
    x_scale: np.ndarray | None = None

    def __post_init__(self):
        if self.cold_blocks is None:
            self.cold_blocks = tuple(range(self.n_z))

    @property
    def n_x(self) -> int:
        """Number of variables."""
        return int(self.x.numel())

    @property
    def n_g(self) -> int:
        """Number of constraints."""
        return int(self.g.numel())

    @property
    def n_p(self) -> int:
        """Number of parameters."""
        return int(self.p.numel())

    @property
    def ref_slice(self) -> slice:
        """Where ``y*(t+d+1 ... t+d+N)`` sits in ``p``."""
        start = self.n_meas + self.nu_past * self.n_inputs
        return slice(start, start + self.N * self.n_outputs)

    @property
    def first_inputs(self) -> np.ndarray:
        """Where ``u(t)``'s channels sit in ``x``: the first stage of every input's block."""
        return np.arange(self.n_inputs) * self.N

    def nlp(self) -> dict:
        """The ``{"x", "p", "f", "g"}`` dict of ``casadi.nlpsol``."""
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def cold_start(self, u_start: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Start points of solves without a previous plan, one row per realization: every
        input ``u_start``, every lifted variable its measured value (``y(t)`` or
        ``x_hat(t)``) held over the horizon. ``p``: the rows' parameter vectors."""
        N, nu = self.N, self.n_inputs
        out = np.empty((p.shape[0], self.n_x))
        out[:, :N * nu] = np.repeat(u_start.reshape(p.shape[0], nu), N, axis=1)
        for i, src in enumerate(self.cold_blocks):
            out[:, N * nu + i * N:N * nu + (i + 1) * N] = p[:, src:src + 1] if src >= 0 else 0.0
        if self.x_scale is not None:
            out /= self.x_scale
        return out


def build_problem(model: PredictionModel, *, N: int, q, w, u_min, u_max, du_max, multiple: bool,
                  u_scale=1.0, x_min=-math.inf, x_max=math.inf, x_soft_min=-math.inf, x_soft_max=math.inf,
                  soft_penalty=1.0, q_x=0.0, x_ref=0.0, q_x_terminal=None, x_scale=1.0) -> Problem:
    """The NLP of a model and a tuning (see the module docs).

    ``q`` and ``w`` are numbers, one weight per channel or matrices (checked by the law);
    ``u_min``, ``u_max``, ``du_max`` and ``u_scale`` numbers or one per input; the state
    terms (``x_min`` ... ``q_x_terminal``, a state-space model only) numbers or one per
    state, ``q_x`` and ``q_x_terminal`` also ``nx × nx`` matrices
    (:mod:`~toolbox.controllers.nmpc.states`). Their defaults add nothing: the problem
    is the one without them.

    Scaling: with ``u_scale`` or ``x_scale`` (per state) other than 1 the NLP's variables
    are the scaled inputs ``u / u_scale`` and lifted states ``x / x_scale`` (as do-mpc's
    ``scaling``): the same optimum, better conditioned when the units differ by orders
    of magnitude; :attr:`Problem.x_scale` maps a plan back (the run applies
    ``plan * x_scale``).

    Raises
    ------
    ParameterError
        For a model CasADi cannot trace (see :func:`~toolbox.controllers.nmpc.models.trace`).
    """
    import casadi

    from .statespace import StateSpaceModel, trace_rhs, trace_state_space

    SX = casadi.SX
    d, npar = model.delay, model.n_params
    ny, nu = model.n_outputs, model.n_inputs
    K = N + d  # stages
    scale = _per_input(u_scale, nu)
    scaled = not np.all(scale == 1.0)
    U_var = SX.sym("U", N * nu)
    U = casadi.DM(np.repeat(scale, N)) * U_var if scaled else U_var  # physical inputs
    ref = SX.sym("ref", N * ny)
    stage = SX.sym("stage", K * npar)
    stage_p = [casadi.vertcat(*[stage[k * npar + i] for i in range(npar)]) if npar else SX(0, 1) for k in range(K)]
    scheme, n_c = None, 0
    if isinstance(model, HistoryModel):
        f = trace(model)
        ly, lu = history_lengths(model)
        n_meas, nu_past, n_z = ly * ny, max(d + lu - 1, 1), ny if multiple else 0
    elif isinstance(model, StateSpaceModel):
        f, g_out = trace_state_space(model)
        nx = model.nx
        scheme = model.collocation_scheme
        if scheme is not None:  # the law refuses single shooting and a delay with collocation
            rhs = trace_rhs(model)
            n_c = scheme.points * nx
        n_meas, nu_past, n_z = nx, max(d, 1), nx + n_c if multiple else 0
    else:
        raise ParameterError("model", model, "a HistoryModel or a StateSpaceModel")
    meas = SX.sym("meas", n_meas)
    u_past = SX.sym("u_past", nu_past * nu)
    Z_var = SX.sym("Z", n_z * N)
    z_scale = np.ones(n_z * N)
    if states_scaled := (isinstance(model, StateSpaceModel) and n_z and not np.all(np.asarray(x_scale) == 1.0)):
        xs = _per_state(x_scale, model.nx)
        z_scale = np.concatenate([np.full(N, xs[b if b < model.nx else (b - model.nx) % model.nx])
                                  for b in range(n_z)])
    Z = casadi.DM(z_scale) * Z_var if states_scaled else Z_var  # physical lifted values

    def u_at(j):  # u(t + j): every input's channel, stacked
        if nu == 1:
            return U[j] if j >= 0 else u_past[-j - 1]
        return casadi.vertcat(*[U[c * N + j] for c in range(nu)]) if j >= 0 else u_past[(-j - 1) * nu:-j * nu]

    residuals = [[] for _ in range(n_z)]  # per lifted block: the stage states', then the collocation points'
    outputs = []  # per stage, the ny predicted outputs
    states = []  # per stage, the nx predicted states (state-space models)
    if isinstance(model, HistoryModel):
        y_known = {-i: meas[i * ny:(i + 1) * ny] if ny > 1 else meas[i] for i in range(ly)}  # y(t - i)

        for k in range(K):
            pred = f(casadi.vertcat(*[y_known[k - i] for i in range(ly)]),
                     casadi.vertcat(*[u_at(k - d - i) for i in range(lu)]), stage_p[k])
            if k >= d and multiple:
                lifted = casadi.vertcat(*[Z[c * N + k - d] for c in range(ny)])
                for c in range(ny):
                    residuals[c].append(lifted[c] - pred[c])
                pred = lifted
            y_known[k + 1] = pred
            if k >= d:
                outputs.append(pred)
    else:
        state = meas
        for k in range(K):
            if scheme is None:
                state = f(state, u_at(k - d))
            else:  # the sample's collocation points: lifted blocks nx ... nx + n_c, point by point
                points = [casadi.vertcat(*[Z[(nx + j * nx + i) * N + k] for i in range(nx)])
                          for j in range(scheme.points)]
                state, eqs = collocate(rhs, scheme, model.dt, state, u_at(k), points)
                for j, eq in enumerate(eqs):
                    for i in range(nx):
                        residuals[nx + j * nx + i].append(eq[i])
            if k >= d and multiple:
                lifted = casadi.vertcat(*[Z[i * N + k - d] for i in range(model.nx)])
                for i in range(model.nx):
                    residuals[i].append(lifted[i] - state[i])
                state = lifted
            if k >= d:
                outputs.append(g_out(state))
                states.append(state)
    # channel-major, as the reference: Y[c N + k] = output c at stage k
    Y = casadi.vertcat(*outputs) if ny == 1 else casadi.vertcat(*[outputs[k][c] for c in range(ny) for k in range(N)])
    if nu == 1:  # (N = 1: U is 1 x 1, and CasADi slices a 1 x 1 U[:-1] as 1 x 0, a column of zeros in vertcat)
        dU = U - casadi.vertcat(u_past[0], U[:-1]) if N > 1 else U - u_past[0]
    else:
        dU = casadi.vertcat(*[U[c * N:(c + 1) * N] - casadi.vertcat(u_past[c], U[c * N:(c + 1) * N - 1])
                              for c in range(nu)])
    # the move weight acts on the scaled inputs u / u_scale (as do-mpc's rterm)
    dU_cost = dU if not scaled else casadi.DM(np.repeat(1.0 / scale, N)) * dU
    weighs_outputs = np.ndim(q) > 0 or float(q) != 0.0  # q = 0 only with a state cost (checked by the law)
    cost_y, r_y = _weighted(q, ref - Y, N, ny) if weighs_outputs else (SX(0), SX(0, 1))
    cost_u, r_u = _weighted(w, dU_cost, N, nu)
    cost = cost_y + cost_u
    r = casadi.vertcat(r_y, r_u)
    g = [e for block in residuals for e in block]
    lbg = [0.0] * len(g)
    ubg = [0.0] * len(g)
    du = _per_input(du_max, nu)
    if np.isfinite(du).any():
        g.append(dU)
        lbg += list(np.repeat(-du, N))
        ubg += list(np.repeat(du, N))
    lbz, ubz = np.full(n_z * N, -np.inf), np.full(n_z * N, np.inf)
    n_slack, cold_blocks = 0, list(range(n_z))
    E = SX(0, 1)
    if states:
        nx = model.nx
        cold_blocks = [b if b < nx else (b - nx) % nx for b in range(n_z)]  # a point starts at its state's value
        cost_x, r_x = _state_cost(states, N, nx, q_x, x_ref, q_x_terminal)
        if cost_x is not None:
            cost, r = cost + cost_x, casadi.vertcat(r, r_x)
        lo, hi = _per_state(x_min, nx), _per_state(x_max, nx)
        if multiple:  # hard bounds on the lifted stage states and collocation points
            for b in range(n_z):
                i = cold_blocks[b]
                lbz[b * N:(b + 1) * N], ubz[b * N:(b + 1) * N] = lo[i], hi[i]
        else:  # single shooting: one constraint row per stage and bounded state
            for i in np.flatnonzero(np.isfinite(lo) | np.isfinite(hi)):
                g += [states[k][i] for k in range(N)]
                lbg += [lo[i]] * N
                ubg += [hi[i]] * N
        # soft bounds: x - eps <= x_soft_max, x + eps >= x_soft_min, eps >= 0, cost penalty * sum(eps)
        soft_lo, soft_hi = _per_state(x_soft_min, nx), _per_state(x_soft_max, nx)
        penalty = _per_state(soft_penalty, nx)
        sides = [(i, 1.0) for i in np.flatnonzero(np.isfinite(soft_hi))] + \
                [(i, -1.0) for i in np.flatnonzero(np.isfinite(soft_lo))]
        n_slack = len(sides)
        E = SX.sym("E", n_slack * N)
        for j, (i, sign) in enumerate(sides):
            eps = E[j * N:(j + 1) * N]
            g += [states[k][i] - sign * eps[k] for k in range(N)]
            lbg += [-np.inf if sign > 0 else soft_lo[i]] * N
            ubg += [soft_hi[i] if sign > 0 else np.inf] * N
            cost = cost + float(penalty[i]) * casadi.sum1(eps)
        cold_blocks += [-1] * n_slack
    x = casadi.vertcat(U_var, Z_var, E)
    p = casadi.vertcat(meas, u_past, ref, stage)
    x_scale_all = None
    if scaled or states_scaled:
        x_scale_all = np.concatenate([np.repeat(scale, N), z_scale, np.ones(n_slack * N)])
    lbx = np.concatenate([np.repeat(_per_input(u_min, nu), N), lbz, np.zeros(n_slack * N)])
    ubx = np.concatenate([np.repeat(_per_input(u_max, nu), N), ubz, np.full(n_slack * N, np.inf)])
    if x_scale_all is not None:
        lbx, ubx = lbx / x_scale_all, ubx / x_scale_all
    return Problem(
        x=x, p=p, f=cost, g=casadi.vertcat(*g) if g else SX(0, 1), r=r, lbx=lbx, ubx=ubx,
        lbg=np.array(lbg, dtype=float), ubg=np.array(ubg, dtype=float),
        N=N, delay=d, n_meas=n_meas, nu_past=nu_past, n_stage=npar, n_z=n_z + n_slack,
        state_space=not isinstance(model, HistoryModel), n_outputs=ny, n_inputs=nu,
        cold_blocks=tuple(cold_blocks), n_slack=n_slack, x_scale=x_scale_all,
    )


def _per_state(value, nx: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (nx,))


def _state_cost(states: list, N: int, nx: int, q_x, x_ref, q_x_terminal):
    """``(cost, residual)`` of the state weights, or ``(None, None)`` when both are zero:
    ``q_x`` on the predicted states of stages 1 ... N-1, ``q_x_terminal`` (default ``q_x``)
    on the last, both against ``x_ref``."""
    import casadi

    terminal = q_x if q_x_terminal is None else q_x_terminal
    if not np.any(np.asarray(q_x, dtype=float)) and not np.any(np.asarray(terminal, dtype=float)):
        return None, None
    xr = _per_state(x_ref, nx)
    cost, residual = casadi.SX(0), []
    if N > 1:
        e = casadi.vertcat(*[states[k][i] - xr[i] for i in range(nx) for k in range(N - 1)])
        c, r = _weighted(q_x, e, N - 1, nx)
        cost, residual = cost + c, residual + [r]
    c, r = _weighted(terminal, casadi.vertcat(*[states[N - 1][i] - xr[i] for i in range(nx)]), 1, nx)
    return cost + c, casadi.vertcat(*residual, r)


def _per_input(value, nu: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (nu,))


def _weighted(weight, e, N: int, n: int):
    """``(cost, residual)`` of the channel-major error ``e`` (``n`` blocks of ``N``): ``weight sum e^2``
    and ``sqrt(weight) e`` for a number; per channel ``weight_c``; for a matrix ``W = L L'``,
    ``sum_k e_k' W e_k`` and ``L' e_k`` (``e_k`` the channels at stage ``k``)."""
    import casadi

    W = np.asarray(weight, dtype=float)
    if W.ndim == 0:
        return float(W) * casadi.sumsqr(e), math.sqrt(float(W)) * e
    if W.ndim == 1:
        residual = casadi.DM(np.sqrt(np.repeat(W, N))) * e
        return casadi.sumsqr(residual), residual
    # e_k' W e_k over the stages, through a factor of W (eigenvalues clipped at 0: W is positive semidefinite)
    values, vectors = np.linalg.eigh(0.5 * (W + W.T))
    factor = (vectors * np.sqrt(np.clip(values, 0.0, None))).T  # factor' factor = W
    stages = casadi.reshape(e, N, n).T  # column k: the channels at stage k
    residual = casadi.vec(casadi.mtimes(casadi.DM(factor), stages))
    return casadi.sumsqr(residual), residual


def shift_indices(size: int, N: int) -> list[np.ndarray]:
    """For ``k = 0 ... N``: indices into a vector of ``size / N`` blocks of ``N`` stages
    that start every block ``k`` stages later, the last stage repeated (the warm start
    after ``k`` steps)."""
    steps = np.minimum(np.arange(N)[None, :] + np.arange(N + 1)[:, None], N - 1)  # (N + 1, N)
    return [np.concatenate([lo + steps[k] for lo in range(0, size, N)]).astype(np.intp) if size else
            np.zeros(0, dtype=np.intp) for k in range(N + 1)]


def allocate_batch(solver: Any, pb: Problem, batch: int) -> None:
    """Give a batched solver of ``pb`` its per-realization buffers: the warm start
    (``X0``, ``LX0``, ``LG0``), the parameters ``P``, the solution (``X``, ``LX``, ``LG``)
    and what each solve reported (``ok``, ``status``, ``iterations``)."""
    from ..solvers import SolverStatus

    solver.X0, solver.P = np.zeros((batch, pb.n_x)), np.zeros((batch, pb.n_p))
    solver.LX0, solver.LG0 = np.zeros((batch, pb.n_x)), np.zeros((batch, pb.n_g))
    solver.X, solver.LX, solver.LG = np.zeros((batch, pb.n_x)), np.zeros((batch, pb.n_x)), np.zeros((batch, pb.n_g))
    solver.ok = np.zeros(batch, dtype=bool)
    solver.status = np.full(batch, SolverStatus.NOT_SOLVED, dtype=np.int8)
    solver.iterations = np.full(batch, -1, dtype=np.int32)
