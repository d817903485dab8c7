"""The constrained step for a whole batch: one cvxpy problem per step, one block per realization.

:class:`BatchedPredictiveQP` holds the ``B`` realizations' QPs of
:class:`~toolbox.controllers.mfac.qp.PredictiveQP` as independent blocks of one
DPP-compliant ``cvxpy.Problem``, written with vectorized atoms so that its
expression tree, and cvxpy's compile time, do not grow node by node with ``B``:

* variables ``DU`` ``(B, Nu)`` and, with output bounds, the slack ``S`` ``(B, N) >= 0``;
* one Parameter ``theta`` ``(B, N Nu + N + 2)``; row ``b`` is
  ``[G1_b by columns, E_b, u(t-1)_b, y_hat(t)_b]`` (one Parameter: cvxpy validates
  each assignment, and one costs less than four);
* the prediction ``G1_b ΔU_b`` of every block at once,
  ``sum_j multiply(theta[:, jN:(j+1)N], DU[:, j] 1_N^T)`` (parameter times affine: DPP);
* the cost is the sum of the blocks' costs and every constraint is row-wise, so the
  blocks share nothing and the stacked minimiser is the blockwise one.

The solver sees one block-diagonal QP; its stopping test is joint (relative to the
sum of the blocks' objectives), so a block's solution equals the per-realization
one within the solver's tolerance, not bit for bit (the tests check 1e-6 with
Clarabel's 1e-10 tolerances).

:class:`ConstrainedRun` runs it in closed loop. A realization whose data are not
finite, or whose hard bounds cannot be met this step (``u(t-1)`` further than
``du_max`` outside ``[u_min, u_max]``: the QP is infeasible), gets a harmless dummy
block, so that it cannot make the others fail; if the stacked solve fails all the
same, that step is solved realization by realization with
:class:`~toolbox.controllers.mfac.qp.PredictiveQP` (built only then).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ...channels import channel_values
from ..solvers import Fallback, SolverRecords, SolverStatus, clip_to_feasible, feasible_interval, project, solve_problem
from .prediction import prediction_matrix, predictive_increments
from .predictive import PredictiveRun
from .qp_bounds import weighted_squares
from .qp_dense import DenseConstrainedQP

__all__ = ["BatchedPredictiveQP", "ConstrainedRun", "STATUS_OF"]


def _every(x: np.ndarray) -> np.ndarray:
    """Per realization: ``x`` itself (one channel, ``(B,)``) or true on every channel (``(B, n)``)."""
    return x if x.ndim == 1 else x.all(axis=1)


def _any(x: np.ndarray) -> np.ndarray:
    """Per realization: ``x`` itself (``(B,)``) or true on some channel (``(B, n)``)."""
    return x if x.ndim == 1 else x.any(axis=1)

log = logging.getLogger(__name__)

#: cvxpy's status strings as :class:`~toolbox.controllers.solvers.SolverStatus`.
STATUS_OF = {
    "optimal": SolverStatus.OPTIMAL,
    "optimal_inaccurate": SolverStatus.INACCURATE,
    "infeasible": SolverStatus.INFEASIBLE,
    "infeasible_inaccurate": SolverStatus.INFEASIBLE,
    "unbounded": SolverStatus.OTHER,
    "unbounded_inaccurate": SolverStatus.OTHER,
    "user_limit": SolverStatus.ITERATION_LIMIT,
    "solver_error": SolverStatus.NUMERICAL_ERROR,
}


class BatchedPredictiveQP:
    """``B`` constrained steps as the blocks of one DPP-compliant cvxpy problem.

    Parameters
    ----------
    batch : int
        Number of blocks ``B``.
    qp : PredictiveQP
        The per-realization problem whose horizons, weight, bounds, solver and
        solver options every block takes.
    """

    def __init__(self, batch: int, qp):
        import cvxpy as cp

        N, Nu, lam, ny, nu = qp.N, qp.Nu, qp.lam, qp.ny, qp.nu
        R, C = N * ny, Nu * nu  # rows of G1 (step, output), columns (move, input)
        self.B, self.N, self.Nu, self.ny, self.nu, self.solver = batch, N, Nu, ny, nu, qp.solver
        self.u_min, self.u_max = qp.u_min, qp.u_max
        bounds = qp.bounds
        width = R * C + R + nu + ny
        self.theta = cp.Parameter((batch, width), name="theta")
        E = self.theta[:, R * C:R * C + R]
        u_prev = self.theta[:, R * C + R:R * C + R + nu]  # (B, nu)
        y_hat = self.theta[:, R * C + R + nu:R * C + R + nu + ny]  # (B, ny)
        self.du = cp.Variable((batch, C), name="dU")
        ones_r = np.ones((1, R))
        pred = sum(cp.multiply(self.theta[:, j * R:(j + 1) * R], self.du[:, j:j + 1] @ ones_r) for j in range(C))
        cost = cp.sum_squares(E - pred) + weighted_squares(lam, self.du)
        cons = []
        cum = self.du @ np.kron(np.triu(np.ones((Nu, Nu))), np.eye(nu))  # row b: cumsum(ΔU_b), input by input
        repeat_u = np.kron(np.ones((1, Nu)), np.eye(nu))  # u(t-1) @ repeat_u: u(t-1) for every move
        cons += _columns(cum, "<=", bounds.columns(bounds.u_max, Nu), u_prev @ repeat_u)
        cons += _columns(cum, ">=", bounds.columns(bounds.u_min, Nu), u_prev @ repeat_u)
        du_max = bounds.columns(bounds.du_max, Nu)
        cons += _columns(self.du, "<=", du_max) + _columns(self.du, ">=", None if du_max is None else -du_max)
        self.slack = None
        if qp.output_bounds:
            self.slack = cp.Variable((batch, R), nonneg=True, name="s")
            predicted = y_hat @ np.kron(np.ones((1, N)), np.eye(ny)) + pred
            cons += _columns(predicted, "<=", bounds.columns(bounds.y_max, N), slack=self.slack)
            cons += _columns(predicted, ">=", bounds.columns(bounds.y_min, N), slack=self.slack)
            cost = cost + qp.slack_weight * cp.sum(self.slack)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():  # pragma: no cover - guards future edits of the form above
            raise RuntimeError("the batched constrained step is not DPP-compliant")
        self._options = dict(qp.options)  # the per-realization problem's solver settings
        self._theta = np.zeros((batch, width))
        # A dummy block's u(t-1): inside every input's bounds.
        self._dummy_u = np.minimum(np.maximum(0.0, bounds.u_min), bounds.u_max)

    def solve(self, G: np.ndarray, E: np.ndarray, u_prev: np.ndarray, y_hat: np.ndarray,
              use: np.ndarray | None = None
              ) -> tuple[np.ndarray | None, str, float, float, int, np.ndarray | None]:
        """Solve every block.

        Parameters
        ----------
        G : ndarray, shape (B, N ny, Nu nu)
        E : ndarray, shape (B, N ny)
        u_prev : ndarray, shape (B,) or (B, nu)
        y_hat : ndarray, shape (B,) or (B, ny)
        use : ndarray of bool, shape (B,), optional
            Rows with False get a dummy block (``G = 0``, ``E = 0``, ``u(t-1)``
            inside the bounds); their results are meaningless.

        Returns
        -------
        du : ndarray, shape (B, Nu nu), or None
            ``None`` unless the stacked problem was solved.
        status : str
            cvxpy's status of the stack.
        solve_time : float
            Wall seconds of the solve call (the whole stack).
        compile_time : float
            cvxpy's parameter application (``problem.compilation_time``), s.
        iterations : int
            The solver's iterations on the stack (-1 if unknown).
        slack : ndarray, shape (B,), or None
            ``sum(s)`` per block (zeros without output bounds).
        """

        R, C, nu, th = self.N * self.ny, self.Nu * self.nu, self.nu, self._theta
        th[:, :R * C] = G.transpose(0, 2, 1).reshape(self.B, R * C)  # columns j R ... (j + 1) R - 1: G[:, :, j]
        th[:, R * C:R * C + R] = E
        th[:, R * C + R:R * C + R + nu] = u_prev.reshape(self.B, nu)
        th[:, R * C + R + nu:] = y_hat.reshape(self.B, self.ny)
        if use is not None and not use.all():
            th[~use] = 0.0
            th[np.ix_(~use, np.arange(R * C + R, R * C + R + nu))] = self._dummy_u
        self.theta.value = th
        status, _, solve_time, iterations, compile_time = solve_problem(self.problem, self.solver, self._options)
        ok = status in ("optimal", "optimal_inaccurate") and self.du.value is not None
        du = np.array(self.du.value, dtype=float) if ok else None
        slack = None
        if ok:
            slack = self.slack.value.sum(axis=1) if self.slack is not None else np.zeros(self.B)
        return du, status, solve_time, compile_time, iterations, slack


def _columns(expr, sense: str, bound, offset=None, slack=None) -> list:
    """Row-wise ``expr <= bound - offset`` (``>=`` alike), or with a slack ``expr <= bound + slack``
    (``expr >= bound - slack``), on the columns where ``bound`` (one value per column) is finite;
    none if ``bound`` is None. With one value for every column (one channel) the bound is that
    number, as the single-channel problem is written."""
    if bound is None:
        return []
    finite = np.isfinite(bound)
    if not finite.all():
        cols = np.flatnonzero(finite)
        expr, bound = expr[:, cols], bound[cols]
        offset = None if offset is None else offset[:, cols]
        slack = None if slack is None else slack[:, cols]
    value = float(bound[0]) if np.all(bound == bound[0]) else bound[None, :]
    if slack is not None:
        return [expr <= value + slack] if sense == "<=" else [expr >= value - slack]
    rhs = value if offset is None else value - offset
    return [expr <= rhs] if sense == "<=" else [expr >= rhs]


class ConstrainedRun(PredictiveRun):
    """A batched closed-loop run of the constrained step: one stacked QP per step.

    Records (``(steps + 1, B)``, time-major): the shared ``solver_status``,
    ``solver_iterations`` (the stacked solve's), ``solve_time`` (this realization's
    share of the solve's wall time) and ``fallback``
    (:mod:`~toolbox.controllers.solvers`), and ``qp_compile_time`` (share of cvxpy's
    parameter application), ``qp_step_time`` (share of the whole step's wall time:
    estimator, parameters, solve, fallbacks), ``qp_violation`` (by how much the
    applied input breaks a hard bound, 0 if none; with several inputs the largest
    over them), ``qp_slack`` with output bounds.

    With ``ny`` outputs and ``nu`` inputs the histories are the plant's (channel-last),
    the step returns ``(B, nu)``, and a realization's whole move is one block of the
    stacked problem (``Nu nu`` variables); its record is the realization's (a projection
    of any input marks it ``PROJECTED``).
    """

    def __init__(self, config, batch: int, steps: int, ny: int = 1, nu: int = 1):
        super().__init__(config, batch, steps, ny, nu)
        self.records = SolverRecords(batch, steps)
        shape = (steps + 1, batch)
        self.compile_time = np.full(shape, np.nan)
        self.step_time = np.full(shape, np.nan)
        self.violation = np.full(shape, np.nan)
        self.single = (ny, nu) == (1, 1)
        self.batch, self.ny, self.nu = batch, ny, nu
        b = config.channel_bounds(ny, nu)
        lam = channel_values("lam", config.lam, nu, what="input")
        # law (22)'s weight: one number for every input (as the single-channel problem writes it), else per column
        self._law_lam = float(lam[0]) if np.all(lam == lam[0]) else np.tile(lam, config.Nu)
        self.dense = None
        if config.resolved_qp_path == "dense":
            self.slack = None
            self.dense = DenseConstrainedQP(batch, config.N, config.Nu, self._law_lam, b, ny=ny, nu=nu)
        else:
            qp = config.qp(ny, nu)
            self.slack = np.full(shape, np.nan) if qp.output_bounds else None
            self.stacked = BatchedPredictiveQP(batch, qp)
        # The hard bounds as the checks apply them: the fields (numbers) for one channel, else one per input.
        self._bounds = (config.u_min, config.u_max, config.du_max) if self.single else (b.u_min, b.u_max, b.du_max)
        self._singles = None  # per-realization problems, built only if a stacked solve fails

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        cfg, rec, single = self.config, self.records, self.single
        u_min, u_max, du_max = self._bounds
        start = time.perf_counter()
        u_prev = np.asarray(u[t - 1], dtype=float)
        phi = self.estimate(t, dy_hat, u)
        G = prediction_matrix(self.phi_sequence(phi), cfg.N)
        yh = y_hat[t]
        if single:
            E = y_star[t + 1:t + cfg.N + 1][None, :] - yh[:, None]
        else:  # rows by step, then output
            E = (y_star[t + 1:t + cfg.N + 1][None] - yh[:, None, :]).reshape(yh.shape[0], -1)
        valid = (np.isfinite(G).all(axis=(1, 2)) & np.isfinite(E).all(axis=1) & _every(np.isfinite(u_prev))
                 & _every(np.isfinite(yh)))
        low, high = feasible_interval(u_prev, u_min, u_max, du_max)
        infeasible = valid & ~_every(low <= high)  # no ΔU_0 keeps both hard bounds: the QP has no solution
        use = valid & ~infeasible
        out = np.array(u_prev)
        n = max(int(use.sum()), 1)
        if self.dense is not None and use.any():
            self._dense_step(t, G, E, u_prev, out, np.flatnonzero(use))
        elif use.any():
            du, status, solve_time, compile_time, iterations, slack = self.stacked.solve(G, E, u_prev, yh, use)
            if du is not None:
                rows = np.flatnonzero(use)
                first = du[rows, 0] if single else du[rows, : self.nu]
                applied, projected = project(u_prev[rows] + first, u_prev[rows], u_min, u_max, du_max)
                out[rows] = applied
                rec.status[t, rows] = STATUS_OF[status]
                rec.iterations[t, rows] = iterations
                rec.solve_time[t, rows] = solve_time / n
                rec.fallback[t, rows] = np.where(_any(projected), Fallback.PROJECTED, Fallback.NONE)
                self.compile_time[t, rows] = compile_time / n
                if self.slack is not None:
                    self.slack[t, rows] = slack[rows]
            else:
                log.info("t=%d: stacked QP %s; solving realization by realization", t, status)
                for b in np.flatnonzero(use):
                    out[b] = self._solve_alone(t, b, G[b], E[b], u_prev[b], yh[b])
        for b in np.flatnonzero(infeasible):
            rec.status[t, b] = SolverStatus.INFEASIBLE
            out[b] = self._law_step(t, b, G[b], E[b], u_prev[b])
        skipped = ~valid
        if skipped.any():  # non-finite data: hold u(t-1), clipped into the bounds
            rec.status[t, skipped], rec.fallback[t, skipped] = SolverStatus.SKIPPED, Fallback.HOLD
            out[skipped] = clip_to_feasible(u_prev[skipped], u_prev[skipped], u_min, u_max, du_max)
        excess = np.maximum.reduce([np.zeros_like(out), out - u_max, u_min - out, np.abs(out - u_prev) - du_max])
        self.violation[t] = excess if single else excess.max(axis=1)
        self.step_time[t] = (time.perf_counter() - start) / max(out.shape[0], 1)
        return out

    def _dense_step(self, t, G, E, u_prev, out, rows) -> None:
        """The rows ``rows`` by :class:`~toolbox.controllers.mfac.qp_dense.DenseConstrainedQP`; a row DAQP failed
        on gets law (22)'s step clipped."""
        rec, single = self.records, self.single
        u_min, u_max, du_max = self._bounds
        du, status, iterations, times = self.dense.solve(G, E, u_prev, rows)
        ok = status[rows] == SolverStatus.OPTIMAL
        solved = rows[ok] if not ok.all() else rows
        first = du[solved, 0] if single else du[solved, : self.nu]
        applied, projected = project(u_prev[solved] + first, u_prev[solved], u_min, u_max, du_max)
        out[solved] = applied
        rec.status[t, rows], rec.iterations[t, rows] = status[rows], iterations[rows]
        rec.solve_time[t, rows] = times[rows]
        rec.fallback[t, solved] = np.where(_any(projected), Fallback.PROJECTED, Fallback.NONE)
        for b in rows[~ok]:
            log.info("t=%d realization %d: DAQP %s, fell back to law (22) clipped", t, b,
                     SolverStatus(status[b]).name)
            out[b] = self._law_step(t, b, G[b], E[b], u_prev[b])

    def _solve_alone(self, t, b, G, E, u_prev, y_hat):
        """One realization's QP on its own (after a failed stacked solve)."""
        cfg, rec = self.config, self.records
        u_min, u_max, du_max = self._bounds
        if self._singles is None:
            self._singles = [None] * self.batch
        if self._singles[b] is None:
            self._singles[b] = cfg.qp(self.ny, self.nu)
        res = self._singles[b].solve(G, E, u_prev, y_hat)
        rec.status[t, b] = STATUS_OF.get(res.status, SolverStatus.OTHER)
        rec.iterations[t, b], rec.solve_time[t, b] = res.iterations, res.wall_time
        self.compile_time[t, b] = res.compile_time
        if self.slack is not None:
            self.slack[t, b] = res.slack
        if not res.solved:
            log.info("t=%d realization %d: QP %s, fell back to law (22) clipped", t, b, res.status)
            return self._law_step(t, b, G, E, u_prev)
        first = res.du[0] if self.single else res.du[: self.nu]
        applied, projected = project(u_prev + first, u_prev, u_min, u_max, du_max)
        rec.fallback[t, b] = Fallback.PROJECTED if np.any(projected) else Fallback.NONE
        return float(applied) if self.single else applied

    def _law_step(self, t, b, G, E, u_prev):
        """Law (22)'s step clipped into the bounds: the fallback of a failed or infeasible QP."""
        self.records.fallback[t, b] = Fallback.LAW
        law = predictive_increments(G[None], E[None], self._law_lam)[0]
        law = law[0] if self.single else law[: self.nu]
        step = clip_to_feasible(u_prev + law, u_prev, *self._bounds)
        return float(step) if self.single else step

    def signals(self) -> dict[str, np.ndarray]:
        out = {"phi": self.phi_log, **self.records.signals(), "qp_compile_time": self.compile_time,
               "qp_step_time": self.step_time, "qp_violation": self.violation}
        if self.slack is not None:
            out["qp_slack"] = self.slack
        return out
