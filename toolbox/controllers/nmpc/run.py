"""One batched NMPC run: the warm start, one solver call for the batch, the fallbacks, the records.

Per step :class:`NMPCRun` fills the parameter matrix of the whole batch (one row
per realization), moves every realization's last plan one stage ahead as its
start point (:func:`~toolbox.controllers.nmpc.problem.shift_indices`), solves all
rows in one call (:class:`~toolbox.controllers.nmpc.solver.BatchSolver`) and then,
row by row and only where needed:

* ``solver="rti"``, a realization without a previous plan (the first step, after a
  hold): solved to convergence by sqpmethod instead (as acados starts its RTI);
* a failed solve: IPOPT from the same start (``ipopt_fallback``);
* still failed: the next input of the last successful plan while the plan lasts
  (:attr:`~toolbox.controllers.solvers.Fallback.PLAN`), else ``u(t-1)``
  (:attr:`~toolbox.controllers.solvers.Fallback.HOLD`), and a cold start next time.

A state-space model's measurement is the Kalman filter's estimate, or, with
``state_feedback``, the received outputs themselves (the plant measures its state).
A scaled problem's plans hold ``u / u_scale``; the run applies ``plan * u_scale``.

Every applied input is clipped into the feasible interval
(:func:`~toolbox.controllers.solvers.project`): a solution that broke a bound by
more than the tolerance is recorded as ``PROJECTED`` (on any input).

With several channels the histories have a last channel axis and ``step`` returns
``(B, nu)``; single-channel histories are read through views with a channel axis of one
and ``step`` returns ``(B,)``: one computation, the same numbers.
"""

from __future__ import annotations

import enum
import time

import numpy as np

from ..base import LawRun
from ..solvers import Fallback, SolverRecords, SolverStatus, clip_to_feasible, project
from .problem import shift_indices
from .solver import BatchSolver, SingleSolver, Solvers

__all__ = ["NMPCRun", "SolvedBy"]


class SolvedBy(enum.IntEnum):
    """Which solver produced the applied plan (recorded as ``solver_method``)."""

    NONE = -1
    """No plan was solved at this step (before the first input, plan or hold fallback)."""
    PRIMARY = 0
    """The configured solver (``solver``)."""
    IPOPT = 1
    """IPOPT, after the primary solve failed."""
    START = 2
    """sqpmethod to convergence: ``"rti"``'s start without a previous plan."""


class NMPCRun(LawRun):
    """One batched NMPC run (see the module docs).

    Records (time-major ``(steps + 1, B)``): the shared ``solver_status``,
    ``solver_iterations`` (-1 for a mapped sqp solve: not reported), ``solve_time``
    (this realization's share of the batched call plus its own fallback solves) and
    ``fallback`` (:mod:`~toolbox.controllers.solvers`), and ``solver_method``
    (:class:`SolvedBy`).

    Attributes
    ----------
    plans : ndarray, shape (B, n_x)
        Each realization's last successful solution (inputs first).
    start_point : ndarray, shape (B, n_x)
        The start point of the last solve (the shifted plan, or the cold start).
    """

    def __init__(self, config, solvers: Solvers, batch: int, steps: int):
        self.config, self.solvers = config, solvers
        pb = self.pb = solvers.pb
        N, K = pb.N, pb.N + pb.delay
        from .dense import DenseBatchSolver  # the LTI path's batch QP: loaded when a law uses it

        self.sv = DenseBatchSolver(solvers.dense, pb, batch) if solvers.method == "dense" else \
            BatchSolver(solvers, batch, mode=config.batch, threads=config.threads)
        self.rescue = SingleSolver(solvers.ipopt, pb) if solvers.ipopt is not None else None
        self.records = SolverRecords(batch, steps)
        self.method = np.full((steps + 1, batch), SolvedBy.NONE, dtype=np.int8)
        self.plans = np.zeros((batch, pb.n_x))
        self.lam_x = np.zeros((batch, pb.n_x))
        self.lam_g = np.zeros((batch, pb.n_g))
        self.age = np.full(batch, -1, dtype=np.int64)  # steps since the last good plan; -1 = none
        self.start_point = self.sv.X0
        times = np.arange(steps + K + 1)
        self.stage = config.model.stage_parameters(times).reshape(times.size, pb.n_stage)
        self.shift_x, self.shift_g = shift_indices(pb.n_x, N), shift_indices(pb.n_g, N)
        self.kalman = None
        self.state_feedback = pb.state_space and config.model.state_feedback
        if pb.state_space and not self.state_feedback:
            from .statespace import KalmanRun, trace_state_space

            self.kalman = KalmanRun(config.model, *trace_state_space(config.model), batch)
            ny = pb.n_outputs
            self.innovation = np.full((steps + 1, batch) if ny == 1 else (steps + 1, batch, ny), np.nan)
        self._bounds = tuple(np.asarray(v, dtype=float) for v in (config.u_min, config.u_max, config.du_max))
        self._first = pb.first_inputs  # u(t)'s channels in a plan
        # a scaled problem's plans hold u / u_scale: the inputs' scale, to apply them
        self._u_scale = None if pb.x_scale is None else pb.x_scale[:pb.N * pb.n_inputs:pb.N].copy()

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        single = np.ndim(u) == 2  # (time, B): a single-channel loop; read with a channel axis of one
        if single:
            y_hat, u, y_star = y_hat[..., None], u[..., None], np.asarray(y_star)[:, None]
        out = self._step(t, y_hat, u, y_star)
        return out[:, 0] if single else out

    def _step(self, t, y_hat, u, y_star) -> np.ndarray:
        pb, sv, rec = self.pb, self.sv, self.records
        N, d, ny, nu = pb.N, pb.delay, pb.n_outputs, pb.n_inputs
        P = sv.P
        m, k = pb.n_meas, pb.n_meas + pb.nu_past * nu
        if self.kalman is not None:  # x_hat(t): predicted with the input that acted, corrected with y_hat(t)
            P[:, :m] = self.kalman.correct(u[max(t - 1 - d, 0)], y_hat[t])
            self.innovation[t] = self.kalman.innovation
        elif self.state_feedback:  # the plant's outputs are its state: x_hat(t) = y_hat(t), no filter
            P[:, :m] = y_hat[t]
        else:
            for i in range(m // ny):  # y_hat(t), y_hat(t-1), ... (rows before 0 read 0), each sample's channels
                P[:, i * ny:(i + 1) * ny] = y_hat[max(t - i, 0)]
        for i in range(pb.nu_past):  # u(t-1), u(t-2), ...
            P[:, m + i * nu:m + (i + 1) * nu] = u[max(t - 1 - i, 0)]
        P[:, pb.ref_slice] = y_star[t + d + 1:t + d + N + 1].T.reshape(-1)  # channel-major
        if pb.n_stage:
            P[:, pb.ref_slice.stop:] = self.stage[t:t + N + d].reshape(-1)
        u_prev = np.array(u[t - 1], dtype=float)  # (B, nu)
        alive = np.isfinite(P[:, :k]).all(axis=1)
        if not alive.all():
            P[~alive, :k] = 0.0  # a diverged realization: solved on dummy data, its result ignored
        cold = self._start_points(u_prev, P)
        start = time.perf_counter()
        sv.solve()
        share = (time.perf_counter() - start) / max(int(alive.sum()), 1)
        rec.solve_time[t] = share
        rec.status[t], rec.iterations[t] = sv.status, sv.iterations
        by = np.full(sv.B, SolvedBy.PRIMARY, dtype=np.int8)
        if self.solvers.method == "rti":
            for b in np.flatnonzero(cold & alive):  # a start without a plan: solved to convergence
                rec.solve_time[t, b] += self._timed(sv.solve_single, b)
                rec.status[t, b], rec.iterations[t, b] = sv.status[b], sv.iterations[b]
                by[b] = SolvedBy.START
        ok = sv.ok & alive
        X, LX, LG = sv.X, sv.LX, sv.LG
        if self.rescue is not None:
            for b in np.flatnonzero(~ok & alive):
                res = self.rescue
                start = time.perf_counter()
                good, status, iterations = res.solve(sv.X0[b], P[b], sv.LX0[b], sv.LG0[b])
                rec.solve_time[t, b] += time.perf_counter() - start
                rec.status[t, b], rec.iterations[t, b] = status, iterations
                if good:
                    X[b], LX[b], LG[b] = res.x, res.lam_x, res.lam_g
                    ok[b], by[b] = True, SolvedBy.IPOPT
        # Solved rows: keep the plan, apply its first input (clipped).
        self.plans[ok], self.lam_x[ok], self.lam_g[ok] = X[ok], LX[ok], LG[ok]
        self.age[ok] = 0
        out = u_prev.copy()
        first = X[ok][:, self._first] if self._u_scale is None else X[ok][:, self._first] * self._u_scale
        applied, projected = project(first, u_prev[ok], *self._bounds, clip_always=True)
        out[ok] = applied
        rec.fallback[t, ok] = np.where(projected.any(axis=1), Fallback.PROJECTED, Fallback.NONE)
        self.method[t] = np.where(ok, by, SolvedBy.NONE)
        failed = ~ok & alive
        if failed.any():
            out[failed] = self._fall_back(t, np.flatnonzero(failed), u_prev)
        if not alive.all():
            rec.status[t, ~alive], rec.fallback[t, ~alive] = SolverStatus.SKIPPED, Fallback.HOLD
            rec.solve_time[t, ~alive], rec.iterations[t, ~alive] = np.nan, -1
        return out

    def _start_points(self, u_prev: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Fill the solver's start point: the last plan moved ``age + 1`` stages ahead, or a
        cold start (inputs ``u(t-1)`` clipped, lifted variables the measurement held) where
        there is none. Returns the rows that started cold."""
        sv, N = self.sv, self.pb.N
        warm = (self.age >= 0) if self.config.warm_start else np.zeros(self.age.size, dtype=bool)
        k = np.minimum(self.age + 1, N)
        if warm.all() and (k == k[0]).all():  # the common case: one shift for the whole batch
            kk = int(k[0])
            np.take(self.plans, self.shift_x[kk], axis=1, out=sv.X0)
            np.take(self.lam_x, self.shift_x[kk], axis=1, out=sv.LX0)
            np.take(self.lam_g, self.shift_g[kk], axis=1, out=sv.LG0)
            return ~warm
        for kk in np.unique(k[warm]):
            rows = np.flatnonzero(warm & (k == kk))
            sv.X0[rows] = self.plans[rows][:, self.shift_x[kk]]
            sv.LX0[rows] = self.lam_x[rows][:, self.shift_x[kk]]
            sv.LG0[rows] = self.lam_g[rows][:, self.shift_g[kk]]
        cold = np.flatnonzero(~warm)
        if cold.size:
            start = clip_to_feasible(u_prev[cold], u_prev[cold], *self._bounds)
            sv.X0[cold] = self.pb.cold_start(start, P[cold])
            sv.LX0[cold] = 0.0
            sv.LG0[cold] = 0.0
        return ~warm

    def _fall_back(self, t: int, rows: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """The plan's next input while it lasts, else hold ``u(t-1)``; both clipped."""
        N, rec = self.pb.N, self.records
        has_plan = self.age[rows] >= 0
        self.age[rows[has_plan]] += 1
        age = self.age[rows]
        use_plan = (age >= 0) & (age < N)
        planned = self.plans[rows[:, None], self._first + np.clip(age, 0, N - 1)[:, None]]  # (rows, nu)
        if self._u_scale is not None:
            planned = planned * self._u_scale
        u_t = np.where(use_plan[:, None], planned, u_prev[rows])
        rec.fallback[t, rows] = np.where(use_plan, Fallback.PLAN, Fallback.HOLD)
        self.age[rows[~use_plan]] = -1  # the plan is used up: hold, and cold-start next time
        return clip_to_feasible(u_t, u_prev[rows], *self._bounds)

    @staticmethod
    def _timed(fn, *args) -> float:
        start = time.perf_counter()
        fn(*args)
        return time.perf_counter() - start

    def signals(self) -> dict[str, np.ndarray]:
        out = {**self.records.signals(), "solver_method": self.method}
        if self.kalman is not None:
            out["ekf_innovation"] = self.innovation
        return out
