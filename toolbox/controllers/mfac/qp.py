"""The constrained predictive step as a quadratic program in cvxpy (see the constraints page).

Law (22) is the minimiser of ``||E - G1 ΔU||^2 + lam ||ΔU||^2`` with
``E = Y*_N(t+1) - 1_N y_hat(t)``; the constrained step minimises the same cost
subject to

* ``u_min <= u(t-1) + ΔU_0 + ... + ΔU_j <= u_max`` for ``j < Nu`` (hard),
* ``|ΔU_j| <= du_max`` (hard),
* ``y_min - s <= 1_N y_hat(t) + G1 ΔU <= y_max + s``, ``s >= 0``, with the
  exact (L1) penalty ``slack_weight * sum(s)`` added to the cost (soft),

and applies ``u(t) = u(t-1) + ΔU_0``.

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
from typing import NamedTuple

import numpy as np

from ...errors import ParameterError, SolverError
from ...registry import register
from ...validation import check_choice, check_int, check_real, set_field
from ..base import LawRun
from ..solvers import BOUND_TOLERANCE, solve_problem
from .predictive import PredictionParameters
from .qp_batch import ConstrainedRun

__all__ = [
    "BOUND_TOLERANCE",
    "SOLVERS",
    "ConstrainedPredictiveLaw",
    "PredictiveQP",
    "QPResult",
]


#: Solvers the step may use (both ship with cvxpy's default install).
SOLVERS = ("CLARABEL", "OSQP")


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
    lam : float
        Weight on ``||ΔU||^2``, > 0.
    u_min, u_max : float
        Hard bounds on ``u(t-1) + cumsum(ΔU)`` (infinite: that side is left out).
    du_max : float
        Hard bound on ``|ΔU_j|``, > 0 (infinite: left out).
    y_min, y_max : float
        Soft bounds on the predicted outputs ``1_N y_hat + G1 ΔU`` (infinite: left out).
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

    Notes
    -----
    The problem is checked with ``enforce_dpp=True`` on every solve, so a
    reformulation that breaks DPP fails loudly instead of silently recompiling.
    Clarabel 0.11's reported ``solve_time`` grows with every in-place data
    update (from 0.09 ms to 1.4 ms over 3000 updates while one solve took about
    0.035 ms; Clarabel.rs issue 233), so for Clarabel the solver-reported time
    is an upper bound, not the cost of one solve.
    """

    def __init__(
        self,
        N: int,
        Nu: int,
        lam: float,
        *,
        u_min: float = -math.inf,
        u_max: float = math.inf,
        du_max: float = math.inf,
        y_min: float = -math.inf,
        y_max: float = math.inf,
        slack_weight: float = 1e4,
        solver: str = "CLARABEL",
        max_iter: int | None = None,
    ):
        import cvxpy as cp

        N = check_int("N", N, low=1)
        Nu = check_int("Nu", Nu, low=1, high=N)
        lam = check_real("lam", lam, low=0.0, low_open=True)
        _check_bounds(u_min, u_max, du_max, y_min, y_max, slack_weight)
        check_choice("solver", solver, SOLVERS)
        if max_iter is not None:
            check_int("max_iter", max_iter, low=1)
        self.N, self.Nu, self.lam = N, Nu, lam
        self.u_min, self.u_max, self.du_max = float(u_min), float(u_max), float(du_max)
        self.y_min, self.y_max, self.slack_weight = float(y_min), float(y_max), float(slack_weight)
        self.solver = solver
        self.output_bounds = not (math.isinf(y_min) and math.isinf(y_max))
        # One Parameter holds every per-step value, [vec(G1) (row-major), E, u(t-1), y_hat(t)]:
        # cvxpy validates each Parameter assignment, and one assignment costs a third of four.
        self.theta = cp.Parameter(N * Nu + N + 2, name="theta")
        G = cp.reshape(self.theta[: N * Nu], (N, Nu), order="C")
        E = self.theta[N * Nu : N * Nu + N]
        u_prev = self.theta[N * Nu + N]
        y_hat = self.theta[N * Nu + N + 1]
        self.du = cp.Variable(Nu, name="dU")
        cost = cp.sum_squares(E - G @ self.du) + lam * cp.sum_squares(self.du)
        cons = []
        lower = np.tril(np.ones((Nu, Nu)))  # lower @ ΔU = cumsum(ΔU)
        if math.isfinite(u_max):
            cons.append(lower @ self.du <= u_max - u_prev)
        if math.isfinite(u_min):
            cons.append(lower @ self.du >= u_min - u_prev)
        if math.isfinite(du_max):
            cons += [self.du <= du_max, self.du >= -du_max]
        self.slack = None
        if self.output_bounds:
            self.slack = cp.Variable(N, nonneg=True, name="s")
            predicted = y_hat + G @ self.du
            if math.isfinite(y_max):
                cons.append(predicted <= y_max + self.slack)
            if math.isfinite(y_min):
                cons.append(predicted >= y_min - self.slack)
            cost = cost + slack_weight * cp.sum(self.slack)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():  # pragma: no cover - guards future edits of the form above
            raise SolverError("the constrained step is not DPP-compliant")
        self.options = {"max_iter": max_iter} if max_iter is not None else {}
        if solver == "CLARABEL":
            # Presolve forbids in-place data updates: cvxpy would rebuild the solver every step.
            self.options["presolve_enable"] = False
            # Clarabel 0.11's equilibration stalled at the iteration limit on instances with a wide
            # soft output bound (a slack row 0 <= 1e3 + s); without it those solve in < 10 iterations.
            self.options["equilibrate_enable"] = False
            # Tolerances 1e-10 (default 1e-8) cost about one more iteration and keep the step within
            # 1e-6 of law (22) when no bound is active, also for small lam (1e-8 missed it by 1e-6).
            self.options.update(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
        else:
            # With OSQP's default scaling, cvxpy's warm path may pass a new upper bound without the
            # lower one; OSQP then compares it with the *scaled* stored bound, rejects the update
            # ("osqp_update_data_vec: Problem data validation") and silently solves the previous
            # bounds (cvxpy issue 2235). Without scaling the stored bounds are the user's.
            self.options["scaling"] = 0
        self._nan = np.full(Nu, np.nan)

    def solve(self, G1: np.ndarray, error: np.ndarray, u_prev: float, y_hat: float = 0.0) -> QPResult:
        """Solve the step for one realization.

        Parameters
        ----------
        G1 : ndarray, shape (N, Nu)
        error : ndarray, shape (N,)
            ``Y*_N(t+1) - 1_N y_hat(t)``.
        u_prev : float
            ``u(t-1)``.
        y_hat : float
            ``y_hat(t)`` (used by the output bounds only).

        Returns
        -------
        QPResult
            Never raises on a solver failure: the status says what happened.
        """
        self.theta.value = np.concatenate([np.ravel(G1), error, (u_prev, y_hat)])
        status, stats, wall_time, iterations, compile_time = solve_problem(self.problem, self.solver, self.options)
        solve_time = stats.solve_time if stats is not None and stats.solve_time is not None else math.nan
        ok = status in ("optimal", "optimal_inaccurate") and self.du.value is not None
        du = np.array(self.du.value, dtype=float) if ok else self._nan
        slack = (float(np.sum(self.slack.value)) if self.slack is not None else 0.0) if ok else math.nan
        return QPResult(du, status, float(solve_time), compile_time, iterations, slack, wall_time)


def _check_bounds(u_min, u_max, du_max, y_min, y_max, slack_weight) -> None:
    """Raise ParameterError for contradictory or invalid bounds."""
    u_min = check_real("u_min", u_min, allow_inf=True)
    u_max = check_real("u_max", u_max, allow_inf=True)
    if not u_min < u_max or u_min == math.inf or u_max == -math.inf:
        raise ParameterError("u_min", u_min, f"< u_max = {u_max}")
    check_real("du_max", du_max, low=0.0, low_open=True, allow_inf=True)
    y_min = check_real("y_min", y_min, allow_inf=True)
    y_max = check_real("y_max", y_max, allow_inf=True)
    if not y_min < y_max or y_min == math.inf or y_max == -math.inf:
        raise ParameterError("y_min", y_min, f"< y_max = {y_max}")
    check_real("slack_weight", slack_weight, low=0.0, low_open=True)


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstrainedPredictiveLaw(PredictionParameters):
    """Law (22)'s estimator and predictor with the constrained step in place of (22).

    The estimator (16)–(17), the AR predictor (18)–(21) and ``G1`` are law (22)'s;
    the increment is the QP's (see :mod:`toolbox.controllers.mfac.qp`) and the input is
    **not** clipped afterwards: the run applies the raw QP move and records any
    bound it breaks. There is no step factor: the QP's move is applied as it is.

    Parameters
    ----------
    u_min, u_max : float
        Hard bounds on the input over the control horizon (``u_min < u_max``);
        default unbounded.
    du_max : float
        Hard bound on every increment ``|ΔU_j|``, > 0; default unbounded.
    y_min, y_max : float
        Soft bounds on the ``N`` predicted outputs (``y_min < y_max``); default none.
    slack_weight : float
        Weight of the L1 penalty on the output slack, > 0.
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
    (:class:`~toolbox.controllers.mfac.qp_batch.ConstrainedRun`). The batch is solved as
    one stacked problem per step.
    """

    u_min: float = -math.inf
    u_max: float = math.inf
    du_max: float = math.inf

    batch_independent = False  # one stacked QP per step (Law.batch_independent)
    y_min: float = -math.inf
    y_max: float = math.inf
    slack_weight: float = 1e4
    solver: str = "CLARABEL"
    max_iter: int | None = None

    def __post_init__(self):
        super().__post_init__()
        for name in ("u_min", "u_max", "du_max", "y_min", "y_max"):
            set_field(self, name, check_real(name, getattr(self, name), allow_inf=True))
        set_field(self, "slack_weight", check_real("slack_weight", self.slack_weight, low=0.0, low_open=True))
        _check_bounds(self.u_min, self.u_max, self.du_max, self.y_min, self.y_max, self.slack_weight)
        set_field(self, "solver", check_choice("solver", self.solver, SOLVERS))
        if self.max_iter is not None:
            set_field(self, "max_iter", check_int("max_iter", self.max_iter, low=1))

    def qp(self) -> PredictiveQP:
        """A fresh :class:`PredictiveQP` with this controller's horizons, weight and bounds."""
        return PredictiveQP(
            self.N, self.Nu, self.lam, u_min=self.u_min, u_max=self.u_max, du_max=self.du_max,
            y_min=self.y_min, y_max=self.y_max, slack_weight=self.slack_weight, solver=self.solver,
            max_iter=self.max_iter,
        )

    def start(self, batch, steps) -> LawRun:
        import cvxpy as cp

        if self.solver not in cp.installed_solvers():
            raise SolverError(f"cvxpy solver {self.solver} is not installed; installed: {cp.installed_solvers()}")
        return ConstrainedRun(self, batch, steps)

