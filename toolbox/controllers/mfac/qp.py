"""The constrained predictive step as a quadratic program in cvxpy (see the constraints page).

Law (22) is the minimiser of ``||E - G1 ΔU||^2 + lam ||ΔU||^2`` with
``E = Y*_N(t+1) - 1_N y_hat(t)``; the constrained step minimises the same cost
subject to

* ``u_min <= u(t-1) + ΔU_0 + ... + ΔU_j <= u_max`` for ``j < Nu`` (hard),
* ``|ΔU_j| <= du_max`` (hard),
* ``y_min - s <= 1_N y_hat(t) + G1 ΔU <= y_max + s``, ``s >= 0``, with the
  exact (L1) penalty ``slack_weight * sum(s)`` added to the cost (soft),

and applies ``u(t) = u(t-1) + ΔU_0``. With ``ny`` outputs and ``nu`` inputs ``ΔU`` holds
the ``Nu`` moves of every input (move by move), ``E`` the ``N`` future errors of every
output (step by step), and the bounds are per input and per output
(:mod:`~toolbox.controllers.mfac.qp_bounds`).

:class:`PredictiveQP` is that problem for one realization, built once as a
DPP-compliant cvxpy ``Problem`` whose :class:`cvxpy.Parameter` (``G1``, ``E``,
``u(t-1)`` and ``y_hat(t)``, packed in one vector) is the only thing that changes
per step. :class:`ConstrainedPredictiveLaw` runs the step in closed loop with law
(22)'s estimator and AR predictor (the ``ConstrainedIMFAPC`` preset adds IMFAPC's
receiver); its run solves the whole batch as one stacked problem per step
(:mod:`toolbox.controllers.mfac.qp_batch`). Status, fallback and the clip into the
bounds are the shared ones of :mod:`toolbox.controllers.solvers`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, NamedTuple

import numpy as np

from ...channels import channel_values, per_channel_field
from ...errors import ParameterError, SolverError
from ...registry import register
from ...validation import check_choice, check_int, check_real, set_field
from ..base import LawRun
from ..solvers import BOUND_TOLERANCE, solve_problem
from .predictive import PredictionParameters
from .qp_batch import ConstrainedRun
from .qp_bounds import ChannelBounds, channel_bounds, check_bounds, weighted_squares

__all__ = [
    "BOUND_TOLERANCE",
    "QP_PATHS",
    "SOLVERS",
    "ConstrainedPredictiveLaw",
    "PredictiveQP",
    "QPResult",
    "solver_options",
]


#: Solvers the step may use (both ship with cvxpy's default install).
SOLVERS = ("CLARABEL", "OSQP")
#: How the batch's QPs are solved (:attr:`ConstrainedPredictiveLaw.qp_path`).
QP_PATHS = ("auto", "dense", "cvxpy")


class QPResult(NamedTuple):
    """One solve of :class:`PredictiveQP`.

    Attributes
    ----------
    du : ndarray, shape (Nu,)
        The increments ``ΔU`` (NaN unless ``status`` is optimal or optimal_inaccurate).
    status : str
        cvxpy's status string (``"solver_error"`` if the solver raised).
    solve_time : float
        The solver's own time as cvxpy reports it (``solver_stats.solve_time``), s.
    compile_time : float
        cvxpy's time to apply the parameters (``problem.compilation_time``), s.
    iterations : int
        Solver iterations (-1 if unknown).
    slack : float
        ``sum(s)`` of the output slack (0 without output bounds; NaN if unsolved).
    wall_time : float
        Wall seconds of the ``Problem.solve`` call, s.
    """

    du: np.ndarray
    status: str
    solve_time: float
    compile_time: float
    iterations: int
    slack: float
    wall_time: float = math.nan

    @property
    def solved(self) -> bool:
        """True if the status is optimal or optimal_inaccurate and ``du`` is finite."""
        return self.status in ("optimal", "optimal_inaccurate") and bool(np.all(np.isfinite(self.du)))


class PredictiveQP:
    """The constrained predictive step, built once as a DPP-compliant cvxpy problem.

    Parameters
    ----------
    N, Nu : int
        Prediction and control horizons (``1 <= Nu <= N``).
    lam : float or sequence of float
        Weight on ``||ΔU||^2``, > 0: one number, or one per input (input ``j``'s moves
        weighted by ``lam[j]``).
    u_min, u_max : float or sequence of float
        Hard bounds on ``u(t-1) + cumsum(ΔU)`` (infinite: that side is left out), one
        number for every input or one per input.
    du_max : float or sequence of float
        Hard bound on ``|ΔU_j|``, > 0 (infinite: left out), one number or one per input.
    y_min, y_max : float or sequence of float
        Soft bounds on the predicted outputs ``1_N y_hat + G1 ΔU`` (infinite: left out),
        one number or one per output.
    slack_weight : float
        Weight of the L1 slack penalty, > 0.
    solver : {"CLARABEL", "OSQP"}
        The cvxpy solver. Clarabel (interior point) is the default, with
        tolerances 1e-10, equilibration off and presolve off (so that cvxpy
        updates the solver's data in place instead of rebuilding it every
        step). OSQP (ADMM, cvxpy's eps 1e-5, solution polishing, scaling off)
        warm-starts from the previous solution.
    max_iter : int, optional
        Solver iteration limit (default: the solver's own, 200 for Clarabel and
        cvxpy's 10000 for OSQP). Hitting it gives status ``user_limit``.
    ny, nu : int, default 1
        Output and input channels. ``G1`` is then ``N ny × Nu nu``, its rows by step
        then output, its columns by move then input (the layout of
        :func:`~toolbox.controllers.mfac.prediction.prediction_matrix`), and ``ΔU``
        holds ``Nu`` moves of ``nu`` inputs, move by move.

    Notes
    -----
    The problem is checked with ``enforce_dpp=True`` on every solve, so a
    reformulation that breaks DPP fails loudly instead of silently recompiling.
    Clarabel 0.11's reported ``solve_time`` grows with every in-place data
    update (from 0.09 ms to 1.4 ms over 3000 updates while one solve took about
    0.035 ms; Clarabel.rs issue 233), so for Clarabel the solver-reported time
    is an upper bound, not the cost of one solve. A bound infinite on some
    inputs only leaves out those inputs' rows.
    """

    def __init__(
        self,
        N: int,
        Nu: int,
        lam: float,
        *,
        u_min=-math.inf,
        u_max=math.inf,
        du_max=math.inf,
        y_min=-math.inf,
        y_max=math.inf,
        slack_weight: float = 1e4,
        solver: str = "CLARABEL",
        max_iter: int | None = None,
        ny: int = 1,
        nu: int = 1,
    ):
        import cvxpy as cp

        N = check_int("N", N, low=1)
        Nu = check_int("Nu", Nu, low=1, high=N)
        ny, nu = check_int("ny", ny, low=1), check_int("nu", nu, low=1)
        lam_values = channel_values("lam", per_channel_field("lam", lam, low=0.0, low_open=True), nu, what="input")
        # One weight for every input: lam ||ΔU||^2 as the single-channel problem writes it.
        lam = float(lam_values[0]) if np.all(lam_values == lam_values[0]) else np.tile(lam_values, Nu)
        bounds = channel_bounds(u_min, u_max, du_max, y_min, y_max, ny, nu)
        check_real("slack_weight", slack_weight, low=0.0, low_open=True)
        check_choice("solver", solver, SOLVERS)
        if max_iter is not None:
            check_int("max_iter", max_iter, low=1)
        self.N, self.Nu, self.lam, self.ny, self.nu = N, Nu, lam, ny, nu
        self.bounds = bounds
        self.u_min, self.u_max, self.du_max = (_given(v) for v in (u_min, u_max, du_max))
        self.y_min, self.y_max, self.slack_weight = _given(y_min), _given(y_max), float(slack_weight)
        self.solver = solver
        self.output_bounds = bounds.output_bounds
        R, C = N * ny, Nu * nu  # rows of G1 (step, output), columns (move, input)
        # One Parameter holds every per-step value, [vec(G1) (row-major), E, u(t-1), y_hat(t)]:
        # cvxpy validates each Parameter assignment, and one assignment costs a third of four.
        self.theta = cp.Parameter(R * C + R + nu + ny, name="theta")
        G = cp.reshape(self.theta[: R * C], (R, C), order="C")
        E = self.theta[R * C : R * C + R]
        self.du = cp.Variable(C, name="dU")
        cost = cp.sum_squares(E - G @ self.du) + weighted_squares(lam, self.du)
        cons = []
        if nu == 1:  # one input: u(t-1) a scalar, as the single-channel problem is written
            u_prev = self.theta[R * C + R]
        else:  # u(t-1) repeated for every move, (Nu nu,)
            u_prev = np.kron(np.ones((Nu, 1)), np.eye(nu)) @ self.theta[R * C + R : R * C + R + nu]
        lower = np.kron(np.tril(np.ones((Nu, Nu))), np.eye(nu))  # lower @ ΔU = cumsum(ΔU), input by input
        cons += _rows(lower @ self.du, "<=", bounds.columns(bounds.u_max, Nu), u_prev)
        cons += _rows(lower @ self.du, ">=", bounds.columns(bounds.u_min, Nu), u_prev)
        du_max = bounds.columns(bounds.du_max, Nu)
        cons += _rows(self.du, "<=", du_max) + _rows(self.du, ">=", None if du_max is None else -du_max)
        self.slack = None
        if self.output_bounds:
            self.slack = cp.Variable(R, nonneg=True, name="s")
            if ny == 1:
                y_hat = self.theta[R * C + R + nu]
            else:
                y_hat = np.kron(np.ones((N, 1)), np.eye(ny)) @ self.theta[R * C + R + nu :]
            predicted = y_hat + G @ self.du
            cons += _rows(predicted, "<=", bounds.columns(bounds.y_max, N), slack=self.slack)
            cons += _rows(predicted, ">=", bounds.columns(bounds.y_min, N), slack=self.slack)
            cost = cost + slack_weight * cp.sum(self.slack)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():  # pragma: no cover - guards future edits of the form above
            raise SolverError("the constrained step is not DPP-compliant")
        self.options = solver_options(solver, max_iter)
        self._nan = np.full(C, np.nan)

    def solve(self, G1: np.ndarray, error: np.ndarray, u_prev, y_hat=0.0) -> QPResult:
        """Solve the step for one realization.

        Parameters
        ----------
        G1 : ndarray, shape (N ny, Nu nu)
        error : ndarray, shape (N ny,)
            ``Y*_N(t+1) - 1_N y_hat(t)``, step by step, output by output.
        u_prev : float or ndarray, shape (nu,)
            ``u(t-1)``.
        y_hat : float or ndarray, shape (ny,)
            ``y_hat(t)`` (used by the output bounds only).

        Returns
        -------
        QPResult
            Never raises on a solver failure: the status says what happened.
        """
        y_hat = np.broadcast_to(np.asarray(y_hat, dtype=float), (self.ny,))
        self.theta.value = np.concatenate([np.ravel(G1), error, np.ravel(u_prev), y_hat])
        status, stats, wall_time, iterations, compile_time = solve_problem(self.problem, self.solver, self.options)
        solve_time = stats.solve_time if stats is not None and stats.solve_time is not None else math.nan
        ok = status in ("optimal", "optimal_inaccurate") and self.du.value is not None
        du = np.array(self.du.value, dtype=float) if ok else self._nan
        slack = (float(np.sum(self.slack.value)) if self.slack is not None else 0.0) if ok else math.nan
        return QPResult(du, status, float(solve_time), compile_time, iterations, slack, wall_time)


def solver_options(solver: str, max_iter: int | None = None) -> dict:
    """The solver settings of the constrained step's problems (per realization and stacked)."""
    options = {"max_iter": max_iter} if max_iter is not None else {}
    if solver == "CLARABEL":
        # Presolve forbids in-place data updates: cvxpy would rebuild the solver every step.
        options["presolve_enable"] = False
        # Clarabel 0.11's equilibration stalled at the iteration limit on instances with a wide
        # soft output bound (a slack row 0 <= 1e3 + s); without it those solve in < 10 iterations.
        options["equilibrate_enable"] = False
        # Tolerances 1e-10 (default 1e-8) cost about one more iteration and keep the step within
        # 1e-6 of law (22) when no bound is active, also for small lam (1e-8 missed it by 1e-6).
        options.update(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    else:
        # With OSQP's default scaling, cvxpy's warm path may pass a new upper bound without the
        # lower one; OSQP then compares it with the *scaled* stored bound, rejects the update
        # ("osqp_update_data_vec: Problem data validation") and silently solves the previous
        # bounds (cvxpy issue 2235). Without scaling the stored bounds are the user's.
        options["scaling"] = 0
    return options


def _given(value):
    """A bound as the user gave it: a float, or a tuple of floats (one per channel)."""
    return float(value) if np.ndim(value) == 0 else tuple(float(v) for v in value)


def _rows(expr, sense: str, bound, offset=None, slack=None) -> list:
    """``expr <= bound - offset`` (``>=`` alike), or with a slack ``expr <= bound + slack``
    (``expr >= bound - slack``), on the rows where ``bound`` is finite; none if ``bound`` is
    None (infinite everywhere). With every row finite the vectors are whole, as the
    single-channel problem is written."""
    if bound is None:
        return []
    finite = np.isfinite(bound)
    if not finite.all():
        rows = np.flatnonzero(finite)
        expr, bound = expr[rows], bound[rows]
        offset = None if offset is None or np.ndim(offset) == 0 else offset[rows]
        slack = None if slack is None else slack[rows]
    bound = float(bound[0]) if np.all(bound == bound[0]) else bound
    if slack is not None:
        return [expr <= bound + slack] if sense == "<=" else [expr >= bound - slack]
    rhs = bound if offset is None else bound - offset
    return [expr <= rhs] if sense == "<=" else [expr >= rhs]


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstrainedPredictiveLaw(PredictionParameters):
    """Law (22)'s estimator and predictor with the constrained step in place of (22).

    The estimator (16)–(17), the AR predictor (18)–(21) and ``G1`` are law (22)'s;
    the increment is the QP's (see :mod:`toolbox.controllers.mfac.qp`) and the input is
    **not** clipped afterwards: the run applies the raw QP move and records any
    bound it breaks. There is no step factor: the QP's move is applied as it is.

    On a plant with several inputs and outputs the QP is over the ``Nu`` moves of every
    input (``Nu nu`` variables) with law (22)'s block ``G1``; each bound is one number for
    every input (output) or one per input (output), and an infinite entry leaves that
    input's (output's) rows out.

    Parameters
    ----------
    u_min, u_max : float or sequence of float
        Hard bounds on the input over the control horizon (``u_min < u_max``), one
        number or one per input; default unbounded.
    du_max : float or sequence of float
        Hard bound on every increment ``|ΔU_j|``, > 0, one number or one per input;
        default unbounded.
    y_min, y_max : float or sequence of float
        Soft bounds on the ``N`` predicted outputs (``y_min < y_max``), one number or
        one per output; default none.
    slack_weight : float
        Weight of the L1 penalty on the output slack, > 0.
    qp_path : {"auto", "dense", "cvxpy"}
        How the batch's QPs are solved. ``"dense"``: each realization exactly, law (22)'s
        minimiser where it keeps the bounds, else clipped (one variable) or DAQP
        (:class:`~toolbox.controllers.mfac.qp_dense.DenseConstrainedQP`; no output bounds).
        ``"cvxpy"``: one stacked cvxpy problem per step
        (:class:`~toolbox.controllers.mfac.qp_batch.BatchedPredictiveQP`; ``solver`` and
        ``max_iter`` apply to it alone). ``"auto"`` (default): ``"dense"`` without output
        bounds, else ``"cvxpy"`` (:attr:`resolved_qp_path` tells which).
    solver : {"CLARABEL", "OSQP"}
        See :class:`PredictiveQP` (Clarabel is the default: accurate to 1e-10
        at the same per-step cost through cvxpy; see ``docs/constraints.md``).
    max_iter : int, optional
        Solver iteration limit (default: the solver's).
    N, Nu, n_p, delta, M, theta0, eta, mu, lam, eps, phi0
        Horizons, AR predictor and estimator: see
        :class:`~toolbox.controllers.mfac.predictive.PredictionParameters`.

    Notes
    -----
    Per-step records (``Results.signals``, realization first): the shared
    ``solver_status``, ``solver_iterations``, ``solve_time`` and ``fallback`` of
    :mod:`~toolbox.controllers.solvers` (fallbacks: ``PROJECTED``, ``LAW`` for a
    failed or infeasible QP, ``HOLD`` for non-finite data), and ``qp_compile_time``,
    ``qp_step_time``, ``qp_violation`` and, with output bounds, ``qp_slack``
    (:class:`~toolbox.controllers.mfac.qp_batch.ConstrainedRun`). On the cvxpy path the
    batch is solved as one stacked problem per step; on the dense path realization by
    realization (a realization in a batch is then bit for bit the realization alone), and
    ``qp_compile_time`` is NaN (there is no cvxpy problem).
    """

    #: The constrained run takes the plant's channels (one block of ``Nu nu`` moves per realization).
    takes_channels: ClassVar[bool] = True

    u_min: float | tuple[float, ...] = -math.inf
    u_max: float | tuple[float, ...] = math.inf
    du_max: float | tuple[float, ...] = math.inf
    y_min: float | tuple[float, ...] = -math.inf
    y_max: float | tuple[float, ...] = math.inf

    batch_independent = False  # one stacked QP per step (Law.batch_independent)
    slack_weight: float = 1e4
    qp_path: str = "auto"
    solver: str = "CLARABEL"
    max_iter: int | None = None

    def __post_init__(self):
        super().__post_init__()
        for name in ("u_min", "u_max", "du_max", "y_min", "y_max"):
            set_field(self, name, per_channel_field(name, getattr(self, name), allow_inf=True))
        set_field(self, "slack_weight", check_real("slack_weight", self.slack_weight, low=0.0, low_open=True))
        check_bounds(self.u_min, self.u_max, self.du_max, self.y_min, self.y_max, self.slack_weight)
        set_field(self, "solver", check_choice("solver", self.solver, SOLVERS))
        if self.max_iter is not None:
            set_field(self, "max_iter", check_int("max_iter", self.max_iter, low=1))
        set_field(self, "qp_path", check_choice("qp_path", self.qp_path, QP_PATHS))
        if self.qp_path == "dense" and self._output_bounds:
            raise ParameterError("qp_path", self.qp_path, "'auto' or 'cvxpy' with output bounds (y_min, y_max): "
                                                          "the dense path takes input bounds only")

    @property
    def _output_bounds(self) -> bool:
        return bool(np.isfinite(self.y_min).any() or np.isfinite(self.y_max).any())

    @property
    def resolved_qp_path(self) -> str:
        """``"dense"`` or ``"cvxpy"``: the path :attr:`qp_path` chose for this law."""
        if self.qp_path != "auto":
            return self.qp_path
        return "cvxpy" if self._output_bounds else "dense"

    def qp(self, ny: int = 1, nu: int = 1) -> PredictiveQP:
        """A fresh :class:`PredictiveQP` with this controller's horizons, weight and bounds
        (for ``ny`` outputs and ``nu`` inputs)."""
        return PredictiveQP(
            self.N, self.Nu, self.lam, u_min=self.u_min, u_max=self.u_max, du_max=self.du_max,
            y_min=self.y_min, y_max=self.y_max, slack_weight=self.slack_weight, solver=self.solver,
            max_iter=self.max_iter, ny=ny, nu=nu,
        )

    @property
    def solver_options(self) -> dict:
        """The options every QP of this law passes its solver (:func:`solver_options`)."""
        return solver_options(self.solver, self.max_iter)

    def channel_bounds(self, ny: int = 1, nu: int = 1) -> ChannelBounds:
        """The bounds as arrays, one entry per input (``u_min``, ``u_max``, ``du_max``) or output
        (``y_min``, ``y_max``); a ParameterError names a sequence of another length."""
        return channel_bounds(self.u_min, self.u_max, self.du_max, self.y_min, self.y_max, ny, nu)

    def check_channels(self, ny: int, nu: int) -> None:
        """Take a plant of ``ny`` outputs and ``nu`` inputs: the estimator's and predictor's
        parameters as law (22) takes them, and every bound one number or one per input
        (``u_min``, ``u_max``, ``du_max``) or output (``y_min``, ``y_max``).

        Raises
        ------
        ParameterError
            Naming the parameter and the expected shape.
        """
        super().check_channels(ny, nu)
        self.channel_bounds(ny, nu)

    def start(self, batch, steps, ny: int = 1, nu: int = 1) -> LawRun:
        if self.resolved_qp_path == "dense":
            self.check_channels(ny, nu)
            return ConstrainedRun(self, batch, steps, ny, nu)
        import cvxpy as cp

        if self.solver not in cp.installed_solvers():
            raise SolverError(f"cvxpy solver {self.solver} is not installed; installed: {cp.installed_solvers()}")
        self.check_channels(ny, nu)
        return ConstrainedRun(self, batch, steps, ny, nu)
