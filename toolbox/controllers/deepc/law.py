"""DeePC, data-enabled predictive control (Coulson, Lygeros and Dörfler, ECC 2019).

Each step the law plans ``u(t) ... u(t+N-1)`` with the NMPC's cost and bounds,

.. math::

    \\min_{g, u, y, \\sigma} \\; q \\sum_{k=1}^{N} (y^*(t+k) - y_k)^2 + w \\sum_{k=0}^{N-1} (u_k - u_{k-1})^2
    + \\lambda_g r(g) + \\lambda_y \\|\\sigma\\|^2
    \\quad \\text{s.t.} \\quad H g = [u_{ini}; y_{ini} + \\sigma; u; y],

``u_min <= u_k <= u_max``, ``|u_k - u_{k-1}| <= du_max`` (``u_{-1} = u(t-1)``), where ``H`` is
the block-Hankel matrix of an offline experiment and ``(u_ini, y_ini)`` the last ``T_ini``
applied inputs and received outputs; it applies ``u_0``. ``lambda_g = 0`` means *no*
regularizer (the behaviour constraint is hard) and ``lambda_y = 0`` *no* slack
(``y_ini`` is matched exactly); neither means a free variable.

The problem is solved in its reduced form (:mod:`~toolbox.controllers.deepc.data`: ``g``
and the redundant rows eliminated exactly). Its Hessian is the same at every step and for
every realization (the data are fixed); only the linear term and the bounds' right-hand
sides depend on the step's ``theta``. By default (``qp="auto"``) it is factored once
(:class:`~toolbox.controllers.deepc.qp.DenseDeePC`): a working set from each
realization's own history is checked for the whole batch at once, and the dual
active-set solver DAQP solves the others. The solution is exact at the
vertex; on the paper scenario a step costs 0.0035 ms per realization at B = 100 and
0.29 ms at B = 1, where the cvxpy problem takes 0.70 and 2.8 ms
(``comparisons/benchmarks/bench_deepc.py``, docs/baselines.md). ``qp="cvxpy"`` solves the
batch as one cvxpy problem (:class:`~toolbox.controllers.deepc.qp.BatchedDeePC`, Clarabel
or OSQP): the reference, and the path for what the dense one does not cover (a 1-norm
slack, a Hessian that is only semidefinite, e.g. ``w = 0`` with nothing else weighing
``u``), which ``"auto"`` then takes. On noise-free data of an LTI plant with
persistently exciting input and ``lambda_g = lambda_y = 0`` this is the exact-model
MPC; the tests check the applied inputs against it.

The data are part of the configuration (``data``): an :class:`~toolbox.controllers.deepc.data.Experiment`
(plant, input, length, seed: plain data, recorded and fingerprinted like any
parameter; :meth:`~toolbox.controllers.deepc.data.Experiment.from_scenario` builds one on
a scenario's plant) or :class:`~toolbox.controllers.deepc.data.RecordedData`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...channels import channel_values, per_channel_field
from ...errors import ParameterError, warn_caller
from ...registry import register
from ...rowwise import rows_times
from ...validation import check_choice, check_int, check_memory, check_real, check_window, set_field
from ..base import Law, LawRun
from ..solvers import Fallback, SolverRecords, SolverStatus, check_solver_options, clip_to_feasible, project
from .data import HankelData, OfflineData, Reduced, persistency_of_excitation, reduce_formulation
from .qp import CLARABEL_DEFAULTS, OSQP_DEFAULTS, SOLVERS, BatchedDeePC, DenseDeePC, dense_applies

__all__ = ["DeePCLaw", "DeePCRun"]

_STATUS = {"optimal": SolverStatus.OPTIMAL, "optimal_inaccurate": SolverStatus.INACCURATE,
           "infeasible": SolverStatus.INFEASIBLE, "infeasible_inaccurate": SolverStatus.INFEASIBLE,
           "unbounded": SolverStatus.OTHER, "unbounded_inaccurate": SolverStatus.OTHER,
           "user_limit": SolverStatus.ITERATION_LIMIT, "solver_error": SolverStatus.NUMERICAL_ERROR}


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class DeePCLaw(Law):
    """DeePC in closed loop (see the module docs).

    Parameters
    ----------
    data : Experiment or RecordedData
        The offline data (run once, when the law is made).
    T_ini : int, default 4
        Samples of the past that fix the initial condition, in [1, 1000] (at least the plant's lag).
    N : int, default 10
        Prediction horizon, in [1, 1000].
    q : float or sequence of float, default 1.0
        Weight on the squared tracking error, > 0: a number, or one per output channel.
    w : float or sequence of float, default 0.1
        Weight on the squared input change, >= 0: a number, or one per input.
    lambda_g : float, default 0.0
        Weight of the regularizer on ``g``, >= 0 (0: none).
    regularizer : {"norm", "projection"}, default "norm"
        ``||g||^2`` or ``||(I - Pi) g||^2`` (zero on exact LTI data; see
        :func:`~toolbox.controllers.deepc.data.reduce_formulation`).
    lambda_y : float, default 0.0
        Weight of the slack on ``y_ini``, >= 0 (0: no slack).
    slack_norm : {"l2", "l1"}, default "l2"
        Squared 2-norm or 1-norm of the slack.
    rank : int, optional
        Truncate the data matrix to this rank (a low-rank approximation), >= 1 and at
        most its numerical rank; default its numerical rank.
    rank_tol, row_tol : float, default 1e-10
        Thresholds of the numerical rank and of the dropped rows.
    order : int, optional
        An upper bound on the plant's order ``n``: checks that the data's input is
        persistently exciting of order ``T_ini + N + n`` and warns if not.
    u_min, u_max : float or sequence of float, default -inf, inf
        Hard input bounds: a number, or one per input.
    du_max : float or sequence of float, default inf
        Hard bound on ``|Δu|``, > 0: a number, or one per input.
    incremental : bool, default False
        Use the differenced data ``(Δu(k), Δy(k+1))`` and plan increments: offset-free on
        piecewise-constant references even when the data's static gain is wrong.
    qp : {"auto", "dense", "cvxpy"}, default "auto"
        How the QP is solved. ``"dense"``: factored once, a working set from each
        realization's history checked for the batch at once, DAQP for the others
        (:class:`~toolbox.controllers.deepc.qp.DenseDeePC`; needs an l2 or no slack and a
        positive definite reduced Hessian, which ``w > 0`` ensures). ``"cvxpy"``: one cvxpy
        problem (:class:`~toolbox.controllers.deepc.qp.BatchedDeePC`; ``polish``,
        ``batched``, ``solver`` and ``solver_options`` apply to it alone). ``"auto"``:
        ``"dense"`` where it applies, else ``"cvxpy"`` (:attr:`qp_path` tells which).
    polish : bool, default False
        An active-set polish of each realization's solution (the exact vertex at active
        bounds; :class:`~toolbox.controllers.deepc.qp.DenseQP`). l2 slack only; cvxpy path
        (the dense path's solution is a vertex already).
    batched : bool, default True
        One cvxpy problem for the whole batch (``False``: one per realization); cvxpy path.
    solver : {"CLARABEL", "OSQP"}, default "CLARABEL"
        The cvxpy solver.
    solver_options : mapping
        Overrides of :data:`~toolbox.controllers.deepc.qp.CLARABEL_DEFAULTS` /
        :data:`~toolbox.controllers.deepc.qp.OSQP_DEFAULTS`, checked by one trial solve
        when the law is made (:func:`~toolbox.controllers.solvers.check_solver_options`).

    Notes
    -----
    **Channels.** The data fix the law's channels: inputs ``u`` of shape ``(T, nu)`` and
    outputs ``y`` of shape ``(T, ny)`` (1-D for one channel) give block-Hankel matrices
    whose block rows hold the channels of one sample, the plan is ``N`` stages of ``nu``
    inputs and ``ny`` outputs, and the cost sums every output's weighted squared error and
    every input's weighted squared change. The plant must have the data's channels
    (:meth:`check_channels`). With one input and one output this is the single-channel
    problem itself, the same numbers.

    Raises
    ------
    ParameterError
        A parameter outside its range, a per-channel parameter of another length than the
        data's channels, or options the solver refuses.
    """

    data: OfflineData | None = None
    T_ini: int = 4
    N: int = 10
    q: float = 1.0
    w: float = 0.1
    lambda_g: float = 0.0
    regularizer: str = "norm"
    lambda_y: float = 0.0
    slack_norm: str = "l2"
    rank: int | None = None
    rank_tol: float = 1e-10
    row_tol: float = 1e-10
    order: int | None = None
    u_min: float = -math.inf
    u_max: float = math.inf
    du_max: float = math.inf
    incremental: bool = False
    qp: str = "auto"
    polish: bool = False
    batched: bool = True
    solver: str = "CLARABEL"
    solver_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.data, OfflineData):
            raise ParameterError("data", self.data, "an Experiment or RecordedData (Experiment.from_scenario builds an "
                                                    "experiment on a scenario's plant)")
        set_field(self, "T_ini", check_window("T_ini", self.T_ini, low=1))
        set_field(self, "N", check_window("N", self.N, low=1))
        set_field(self, "q", per_channel_field("q", self.q, low=0.0, low_open=True))
        set_field(self, "w", per_channel_field("w", self.w, low=0.0))
        for name in ("lambda_g", "lambda_y"):
            set_field(self, name, check_real(name, getattr(self, name), low=0.0))
        set_field(self, "regularizer", check_choice("regularizer", self.regularizer, ("norm", "projection")))
        set_field(self, "slack_norm", check_choice("slack_norm", self.slack_norm, ("l2", "l1")))
        if self.rank is not None:
            set_field(self, "rank", check_int("rank", self.rank, low=1))
        for name in ("rank_tol", "row_tol"):
            set_field(self, name, check_real(name, getattr(self, name), low=0.0, low_open=True))
        for name in ("u_min", "u_max"):
            set_field(self, name, per_channel_field(name, getattr(self, name), allow_inf=True))
        if np.ndim(self.u_min) == 0 and np.ndim(self.u_max) == 0 and not self.u_min < self.u_max:
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max:g}")
        set_field(self, "du_max", per_channel_field("du_max", self.du_max, low=0.0, low_open=True, allow_inf=True))
        for name in ("incremental", "polish", "batched"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "True or False")
        if self.polish and self.slack_norm == "l1" and self.lambda_y > 0:
            raise ParameterError("polish", self.polish, "False with slack_norm='l1' (the polish needs a QP)")
        set_field(self, "qp", check_choice("qp", self.qp, ("auto", "dense", "cvxpy")))
        set_field(self, "solver", check_choice("solver", self.solver, SOLVERS))
        if not isinstance(self.solver_options, Mapping) or not all(isinstance(k, str) for k in self.solver_options):
            raise ParameterError("solver_options", self.solver_options, "a mapping from option names to values")
        set_field(self, "solver_options", dict(self.solver_options))
        # A name or value the solver refuses would otherwise raise from inside it at the first step.
        check_solver_options(self.solver, self.solver_options,
                             CLARABEL_DEFAULTS if self.solver == "CLARABEL" else OSQP_DEFAULTS)
        if self.order is not None:
            set_field(self, "order", check_int("order", self.order, low=1))
        self._prepare()

    def _prepare(self) -> None:
        """The offline work, once: run the experiment, build H, reduce (as NMPC builds its NLP)."""
        u_d, y_d = self.data.samples()
        if self.incremental:  # (Δu(k), Δy(k+1)) keeps the pairing of (u(k), y(k+1))
            u_d, y_d = np.diff(u_d, axis=0), np.diff(y_d, axis=0)
        ny, nu = (1 if np.ndim(y_d) < 2 else y_d.shape[1]), (1 if np.ndim(u_d) < 2 else u_d.shape[1])
        object.__setattr__(self, "_channels", (ny, nu))
        object.__setattr__(self, "_tuning", self._channel_tuning(ny, nu))
        hankel = HankelData.from_data(u_d, y_d, self.T_ini, self.N)
        # The reduction's SVD of the data matrix forms a square factor of its column count.
        cols = hankel.H.shape[1]
        check_memory("data", f"{u_d.size} samples", 8.0 * cols * (cols + 3 * hankel.H.shape[0]),
                     f"the reduction of a data matrix with {cols} columns (its SVD)", "the data's length")
        pe = None
        if self.order is not None:
            pe = persistency_of_excitation(u_d, self.T_ini + self.N + self.order)
            if not pe[1]:
                order = self.T_ini + self.N + self.order
                warn_caller(f"DeePCLaw: the data's input is not persistently exciting of order {order} (rank {pe[0]} "
                            f"of {order * nu}); the data may not describe every trajectory of the plant", UserWarning)
        reduced = reduce_formulation(hankel, regularizer=self.regularizer, slack=self.lambda_y > 0, rank=self.rank,
                                     rank_tol=self.rank_tol, row_tol=self.row_tol)
        path = self.qp
        tuning = self._tuning
        if path != "cvxpy":
            why = dense_applies(reduced, q=tuning["q"], w=tuning["w"], lambda_g=self.lambda_g, lambda_y=self.lambda_y,
                                slack_norm=self.slack_norm, incremental=self.incremental)
            if why is not None and path == "dense":
                raise ParameterError("qp", path, f"'auto' or 'cvxpy' for this problem (the dense path needs {why})")
            path = "dense" if why is None else "cvxpy"
        object.__setattr__(self, "_path", path)
        object.__setattr__(self, "_hankel", hankel)
        object.__setattr__(self, "_reduced", reduced)
        object.__setattr__(self, "_pe", pe)

    def _channel_tuning(self, ny: int, nu: int) -> dict[str, Any]:
        """The weights and bounds for ``ny`` outputs and ``nu`` inputs: a number stays a number,
        one value per channel becomes an array after its length is checked."""
        counts = {"q": (ny, "output channel"), "w": (nu, "input"), "u_min": (nu, "input"), "u_max": (nu, "input"),
                  "du_max": (nu, "input")}
        out = {}
        for name, (count, what) in counts.items():
            value = getattr(self, name)
            out[name] = value if np.ndim(value) == 0 else channel_values(name, value, count, what=what)
        if not np.all(np.asarray(out["u_min"]) < np.asarray(out["u_max"])):
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max} on every input")
        return out

    def check_channels(self, ny: int, nu: int) -> None:
        """Refuse a plant whose channels are not the data's.

        Raises
        ------
        ParameterError
            Naming the plant's channels and the data's.
        """
        if (ny, nu) != self._channels:
            dy, du = self._channels
            raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                                 f"the data's channels, {dy} output(s) and {du} input(s) (y of shape (T, {dy}), u of "
                                 f"shape (T, {du}))")

    @property
    def channels(self) -> tuple[int, int]:
        """``(ny, nu)``: the output and input channels of the data (and so of the plant)."""
        return self._channels

    @property
    def horizon(self) -> int:
        return self.N

    @property
    def qp_path(self) -> str:
        """``"dense"`` or ``"cvxpy"``: the path ``qp`` chose for this problem."""
        return self._path

    @property
    def hankel(self) -> HankelData:
        """The data's block-Hankel matrix."""
        return self._hankel

    @property
    def reduced(self) -> Reduced:
        """The reduced problem (``g`` and the redundant rows eliminated)."""
        return self._reduced

    @property
    def excitation(self) -> tuple[int, bool] | None:
        """``(rank, ok)`` of the persistency-of-excitation check (``None`` without ``order``)."""
        return self._pe

    def problem(self, batch: int) -> DenseDeePC | BatchedDeePC:
        """A fresh problem for ``batch`` realizations, on the path of :attr:`qp_path`."""
        tuning = self._tuning
        if self._path == "dense":
            return DenseDeePC(self._reduced, batch, lambda_g=self.lambda_g, lambda_y=self.lambda_y,
                              incremental=self.incremental, **tuning)
        return BatchedDeePC(self._reduced, batch, lambda_g=self.lambda_g, lambda_y=self.lambda_y,
                            slack_norm=self.slack_norm, solver=self.solver, solver_options=self.solver_options,
                            incremental=self.incremental, polish=self.polish, **tuning)

    @property
    def lookback(self) -> int:
        """``T_ini + 1``: the initial window and, in incremental form, one sample before it."""
        return self.T_ini + 1

    def start(self, batch: int, steps: int, ny: int = 1, nu: int = 1) -> DeePCRun:
        self.check_channels(ny, nu)
        return DeePCRun(self, batch, steps)

    def __getstate__(self):  # the offline work is not plain data: redone on unpickling
        return {k: v for k, v in self.__dict__.items()
                if k not in ("_hankel", "_reduced", "_pe", "_path", "_channels", "_tuning")}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._prepare()


class DeePCRun(LawRun):
    """A batched closed-loop run: one solve per step for the batch (or per realization).

    Records the optimizer signals (:mod:`~toolbox.controllers.solvers`; ``solve_time`` is
    the realization's own solve on the dense path, its share of the batch's wall time on the
    cvxpy path) and ``deepc_slack`` (``||sigma||``), ``deepc_consistency`` (largest dropped
    row of ``(u_ini, y_ini)``: 0 for data that are a trajectory of the data's system),
    ``deepc_polished`` (1: the polish was accepted; always 0 on the dense path).
    When a solve fails the run applies the next input of the last successful plan while it
    lasts (``Fallback.PLAN``), else holds ``u(t-1)`` (``HOLD``), clipped into the bounds.
    With several channels the histories have a last channel axis and ``step`` returns
    ``(B, nu)``; single-channel histories are read through views with a channel axis of one
    and ``step`` returns ``(B,)``: one computation, the same numbers. ``plan`` holds each
    realization's plan time-major, ``(B, N nu)``.
    """

    #: The last successful plan and its age (the fallback's memory; ``theta`` is refilled every step).
    carried = ("plan", "age")

    def __init__(self, law: DeePCLaw, batch: int, steps: int):
        self.law, self.batch = law, batch
        self.red = red = law.reduced
        self.sl = red.slices()
        self.dense = law.qp_path == "dense"
        one = law.batched or self.dense  # the dense problem solves each realization on its own anyway
        self.problems = [law.problem(batch)] if one else [law.problem(1) for _ in range(batch)]
        self.records = SolverRecords(batch, steps)
        shape = (steps + 1, batch)
        self.slack = np.full(shape, np.nan)
        self.consistency = np.full(shape, np.nan)
        self.polished = np.zeros(shape, dtype=np.int8)
        self.theta = np.zeros((batch, red.n_theta))
        self.plan = np.full((batch, red.N * red.nu), np.nan)  # the last successful plan of u(t) ... u(t+N-1)
        self.age = np.full(batch, -1, dtype=np.int64)  # steps since it was made; -1: none
        tuning = law._tuning
        self.bounds = tuple(np.asarray(tuning[k], dtype=float) for k in ("u_min", "u_max", "du_max"))
        T = red.T_ini
        self._ku, self._ky = np.arange(-T, 0), np.arange(-T + 1, 1)
        first = self.sl["u_prev"]
        self._u_prev = slice(first, first + red.nu)

    @staticmethod
    def _window(arr: np.ndarray) -> np.ndarray:
        """A window ``(T, B, n)`` of a history as rows ``(B, T n)``, time-major."""
        return arr.transpose(1, 0, 2).reshape(arr.shape[1], -1)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        single = np.ndim(u) == 2  # (time, B): a single-channel loop; read with a channel axis of one
        if single:
            y_hat, u, y_star = y_hat[..., None], u[..., None], np.asarray(y_star)[:, None]
        out = self._step(t, y_hat, u, y_star)
        return out[:, 0] if single else out

    def _step(self, t, y_hat, u, y_star) -> np.ndarray:
        law, red, sl, th, win = self.law, self.red, self.sl, self.theta, self._window
        B, N, nu = self.batch, red.N, red.nu
        u_prev = np.array(u[t - 1], dtype=float)  # (B, nu)
        ku, ky = np.maximum(t + self._ku, 0), np.maximum(t + self._ky, 0)  # before time 0 the histories are 0
        ref = y_star[t + 1 : t + N + 1].reshape(1, -1)  # (N, ny), time-major
        if law.incremental:
            th[:, sl["u_ini"]] = win(u[ku] - u[np.maximum(ku - 1, 0)])
            th[:, sl["y_ini"]] = win(y_hat[ky] - y_hat[np.maximum(ky - 1, 0)])
            th[:, sl["ref"]] = (y_star[t + 1 : t + N + 1][None] - y_hat[t][:, None]).reshape(B, -1)
        else:
            th[:, sl["u_ini"]] = win(u[ku])
            th[:, sl["y_ini"]] = win(y_hat[ky])
            th[:, sl["ref"]] = ref
        th[:, self._u_prev] = u_prev
        finite = np.all(np.isfinite(th), axis=1)
        theta = np.where(finite[:, None], th, 0.0)  # a diverged realization must not poison the batch
        self.consistency[t] = np.max(np.abs(rows_times(theta, red.consistency.T)), axis=1, initial=0.0)
        plans = np.full((B, N * nu), np.nan)
        solved = np.zeros(B, dtype=bool)
        rec = self.records
        if self.dense:
            sol = self.problems[0].solve(theta, np.flatnonzero(finite))
            rec.status[t], rec.iterations[t], rec.solve_time[t] = sol.status, sol.iterations, sol.solve_time
            self.slack[t] = np.linalg.norm(sol.sigma, axis=1) if sol.sigma.shape[1] else 0.0
            plans, solved = sol.u, sol.solved
            groups = []
        elif law.batched:
            groups = [(slice(None), self.problems[0], theta)]
        else:
            groups = [(slice(b, b + 1), p, theta[b : b + 1]) for b, p in enumerate(self.problems) if finite[b]]
        for rows, problem, values in groups:
            sol = problem.solve(values)
            rec.status[t, rows] = _STATUS.get(sol.status, SolverStatus.OTHER)
            rec.iterations[t, rows] = sol.iterations
            rec.solve_time[t, rows] = sol.wall_time / (self.batch if law.batched else 1)
            self.slack[t, rows] = np.linalg.norm(sol.sigma, axis=1) if sol.sigma.shape[1] else 0.0
            if sol.polished is not None:
                self.polished[t, rows] = sol.polished
            if sol.solved:
                plans[rows] = sol.u
                solved[rows] = True
        plans = plans.reshape(B, N, nu)
        if law.incremental:
            plans = u_prev[:, None, :] + np.cumsum(plans, axis=1)
        solved &= finite & np.all(np.isfinite(plans), axis=(1, 2))
        return self._apply(t, plans, solved, finite, u_prev)

    def _apply(self, t, plans, solved, finite, u_prev):
        rec, N, bounds = self.records, self.red.N, self.bounds
        plan = self.plan.reshape(self.batch, N, -1)  # a view: stage k of every plan
        plan[solved] = plans[solved]
        self.age[solved] = 0
        self.age[~solved & (self.age >= 0)] += 1
        use_plan = ~solved & (self.age >= 1) & (self.age < N)
        wanted = np.where(solved[:, None], plans[:, 0], u_prev)
        rows = np.flatnonzero(use_plan)
        wanted[rows] = plan[rows, self.age[rows]]
        # a solution that breaks a hard bound by more than the optimizer base's tolerance is projected; a plan or
        # the held input is always clipped into the bounds
        applied, projected = project(wanted, u_prev, *bounds)
        out = np.where(solved[:, None], applied, clip_to_feasible(wanted, u_prev, *bounds))
        rec.fallback[t] = np.where(solved, np.where(projected.any(axis=1), Fallback.PROJECTED, Fallback.NONE),
                                   np.where(use_plan, Fallback.PLAN, Fallback.HOLD))
        rec.status[t, ~finite] = SolverStatus.SKIPPED
        self.age[~solved & (self.age >= N)] = -1
        return out

    def signals(self) -> dict[str, np.ndarray]:
        return self.records.signals() | {"deepc_slack": self.slack, "deepc_consistency": self.consistency,
                                         "deepc_polished": self.polished}
