"""A batch of parametric QPs with one fixed Hessian, factored once and solved exactly.

DeePC's reduced problem and linear-model MPC have the same shape: per realization ``b``
and step,

.. math::

    \\min_z \\; \\tfrac12 z^T H z + (F \\theta_b)^T z
    \\quad \\text{s.t.} \\quad \\mathrm{low} \\le A z + O \\theta_b \\le \\mathrm{high},
    \\qquad x_b = X_p \\theta_b + Z z,

where only ``theta_b`` changes (past inputs and outputs, the reference). :class:`ParametricQP`
inverts ``H`` once. For a given working set (which rows are active, at which side) the
solution and its multipliers are an affine map of ``theta``, computed once per working
set and kept. Each step a realization tries a working set drawn from its own history:
its previous one if that held at the step before (a steady stretch), else that set
moved one stage on (the plan one step later: a transient) if such a move predicted its
last change. The realizations that try the same working set cost one product with their
``theta``, and a check of the KKT conditions for all of them at once. The others, and
those whose check fails, are solved by the dual active-set solver DAQP (one
``daqp.Model`` per realization, set up, and so factored, at its first call,
warm-started from its own last working set), and DAQP's working set is the one kept.
So a realization whose working set changes in no pattern goes to DAQP directly (its
call, 10 to 20 µs, costs what a check of a working set of its own would).

Both ways end at the exact vertex of a working set: the solution is the QP's optimum to
rounding, where an interior-point method stops near it. Every realization is computed
on its own (its product is a separate one, ``np.matmul`` over a stack, not one matrix
product for the batch, whose rows BLAS may round differently with the batch's size; its
DAQP workspace is its own): a realization solved in a batch is bit for bit the
realization solved alone.

Why this way. The options were measured on the same recorded QPs (every realization's
``theta`` over a closed-loop run of ``DeePC.paper()`` on the paper scenario, B = 100;
``comparisons/benchmarks/bench_deepc.py --part options``; CPU ms per realization-step):
the working-set check with DAQP for the rest 0.0032, DAQP alone per realization
(factored once, warm-started) 0.029, an OSQP-style ADMM vectorized over the batch in
numpy 0.019, ProxQP's and PIQP's dense solvers per realization 0.033 and 0.059, the
cvxpy problem for the batch 0.69. DAQP and the check end at the vertex; the others stop
near it (up to 1e-7 on these QPs, 3e-6 on a bounded LTI case). docs/baselines.md has the
tables.
"""

from __future__ import annotations

import time

import numpy as np

from .solvers import SolverStatus

__all__ = ["DAQP_DEFAULTS", "DAQP_STATUS", "ParametricQP", "positive_definite"]

#: DAQP's settings unless overridden: feasibility and multiplier tolerances far below the 1e-8 to which
#: solutions must match the cvxpy path (DAQP's defaults, 1e-6, would accept a point that breaks an inactive
#: bound by up to 1e-6), no proximal regularization (the Hessian is positive definite, checked at set-up; the
#: proximal iterations would only approximate the vertex), and an iteration limit far above the number of
#: constraints (a warm-started solve takes one or two iterations, a cold one about one per active bound).
DAQP_DEFAULTS = {"primal_tol": 1e-12, "dual_tol": 1e-12, "eps_prox": 0.0, "iter_limit": 1000}

#: DAQP's failure flags (``exitflag <= 0``) as :class:`~toolbox.controllers.solvers.SolverStatus`.
DAQP_STATUS = {-1: SolverStatus.INFEASIBLE, -2: SolverStatus.NUMERICAL_ERROR, -3: SolverStatus.OTHER,
               -4: SolverStatus.ITERATION_LIMIT, -5: SolverStatus.NUMERICAL_ERROR,
               -6: SolverStatus.NUMERICAL_ERROR, -7: SolverStatus.ITERATION_LIMIT}


def positive_definite(H: np.ndarray, rtol: float = 1e-10) -> bool:
    """Whether the symmetric ``H`` is positive definite: its smallest eigenvalue above ``rtol`` times
    its largest (an empty ``H`` is)."""
    if not H.size:
        return True
    ev = np.linalg.eigvalsh(H)
    return bool(ev[0] > rtol * ev[-1])


class ParametricQP:
    """``B`` realizations of one parametric QP (see the module docs), factored once.

    Parameters
    ----------
    H : ndarray, shape (n_z, n_z)
        The Hessian, symmetric positive definite.
    F : ndarray, shape (n_z, n_theta)
        The linear term's map: ``f = F theta``.
    A : ndarray, shape (m, n_z)
        The constraint rows, in blocks of ``stages`` rows (one per stage of the plan).
    offset : ndarray, shape (m, n_theta)
        The rows' offsets ``O``: ``low <= A z + O theta <= high``.
    low, high : ndarray, shape (m,)
        The rows' bounds (infinite: none on that side).
    Xp, Z : ndarray, shapes (n_x, n_theta) and (n_x, n_z)
        The solution asked for: ``x = Xp theta + Z z``.
    batch : int
        Number of realizations ``B``.
    stages : int
        Stages of the plan: a block of ``A`` holds ``stages * channels`` rows, one per stage
        and channel, time-major; row ``i`` of a block moved one stage on is row
        ``i + channels`` (the same channel at the next stage), the last stage keeps its own.
    channels : int, default 1
        Rows per stage in a block (a plan of several inputs).
    settings : mapping, optional
        Overrides of :data:`DAQP_DEFAULTS`.
    check_tol : float, default 1e-10
        Tolerance of the working-set check: a bound may be broken by ``check_tol (1 + |bound|)``
        and a multiplier have the wrong sign by ``check_tol (1 + max |multiplier|)``.
    cache_size : int, default 256
        Working sets whose solution map is kept (the oldest is dropped first).
    """

    def __init__(self, H, F, A, offset, low, high, Xp, Z, *, batch: int, stages: int, channels: int = 1,
                 settings=None, check_tol: float = 1e-10, cache_size: int = 256):
        import daqp  # here, not at import: the toolbox imports no solver until a law needs one

        self.H, self.F, self.A, self.O = (np.ascontiguousarray(v, dtype=float) for v in (H, F, A, offset))
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.Xp, self.Z = np.asarray(Xp, dtype=float), np.asarray(Z, dtype=float)
        self.batch, self.n_x, self.n_z, self.m = batch, self.Z.shape[0], self.H.shape[0], self.A.shape[0]
        self.Hinv = np.linalg.inv(self.H)
        self.Hinv = 0.5 * (self.Hinv + self.Hinv.T)
        self.settings = dict(DAQP_DEFAULTS) | dict(settings or {})
        self.check_tol, self.cache_size = float(check_tol), int(cache_size)
        # an infinite bound stays infinite (scaled as 0: no 0 * inf = NaN when check_tol is 0)
        self._high_tol = self.high + self.check_tol * (1.0 + np.abs(np.where(np.isfinite(self.high), self.high, 0.0)))
        self._low_tol = self.low - self.check_tol * (1.0 + np.abs(np.where(np.isfinite(self.low), self.low, 0.0)))
        rows = stages * channels
        within = np.arange(rows)
        stage = np.minimum(within + channels, (stages - 1) * channels + within % channels)
        self._shift = np.concatenate([stage + j * rows for j in range(self.m // rows)] + [np.zeros(0, np.intp)])
        self._model = daqp.Model
        self.models: list = [None] * batch
        self.active = np.zeros((batch, self.m), dtype=np.int8)  # +1 / -1: at the upper / lower bound
        # per realization: its working set was the same at its last two steps (without rows there is only one);
        # its last change was its previous set moved one stage on
        self.held = np.full(batch, self.m == 0)
        self.moves = np.zeros(batch, dtype=bool)
        self.laws: dict[bytes, tuple | None] = {}

    def configure(self, **settings) -> None:
        """Change DAQP settings (e.g. ``iter_limit``), for the workspaces set up and those to come."""
        self.settings.update(settings)
        for model in self.models:
            if model is not None:
                model.settings = settings

    def law(self, signs: np.ndarray) -> tuple | None:
        """The solution map of the working set ``signs`` (``(m,)``: +1 upper, -1 lower, 0 inactive).

        Returns ``(L^T, c, side)`` with ``L theta + c = [x; multipliers; A z + O theta]`` (the
        multipliers of the active rows in order, ``side`` their signs), or ``None`` if the
        active rows are (nearly) dependent: such a working set is left to DAQP.
        """
        key = signs.tobytes()
        if key not in self.laws:
            if len(self.laws) >= self.cache_size:
                self.laws.pop(next(iter(self.laws)))
            self.laws[key] = self._solution_map(signs)
        return self.laws[key]

    def _solution_map(self, signs: np.ndarray) -> tuple | None:
        idx = np.flatnonzero(signs)
        Aw, HF = self.A[idx], self.Hinv @ self.F
        U = self.Hinv @ Aw.T
        S = Aw @ U
        if idx.size:
            d = np.sqrt(np.diag(S))
            if np.linalg.cond(S / np.outer(d, d)) > 1e10:  # DAQP keeps independent rows; a guard all the same
                return None
        # H z + F theta + A_w' mu = 0 and A_w z + O_w theta = bound give mu = M theta + mu0, z = Zt theta + z0
        bound = np.where(signs[idx] > 0, self.high[idx], self.low[idx])
        M = np.linalg.solve(S, self.O[idx] - Aw @ HF) if idx.size else np.zeros((0, self.F.shape[1]))
        mu0 = -np.linalg.solve(S, bound) if idx.size else np.zeros(0)
        Zt, z0 = -HF - U @ M, -U @ mu0
        L = np.vstack([self.Xp + self.Z @ Zt, M, self.A @ Zt + self.O])
        c = np.concatenate([self.Z @ z0, mu0, self.A @ z0])
        return np.ascontiguousarray(L.T), c, signs[idx].astype(float)

    def solve(self, theta: np.ndarray, rows=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve for ``theta`` (``(B, n_theta)``) the realizations ``rows`` (default all; their ``theta``
        finite); never raises on a solver failure.

        Returns
        -------
        X : ndarray, shape (B, n_x)
            The solutions (NaN where not solved).
        status : ndarray of int8
            :class:`~toolbox.controllers.solvers.SolverStatus` per realization (``NOT_SOLVED``
            outside ``rows``).
        iterations : ndarray of int32
            DAQP's iterations; 0 where the previous step's working set was optimal (no DAQP
            call), -1 outside ``rows``.
        solve_time : ndarray
            Wall seconds of each realization's solve: its share of the check for the batch,
            plus its own DAQP call (NaN outside ``rows``).
        """
        B = self.batch
        rows = np.arange(B) if rows is None else np.asarray(rows, dtype=np.intp)
        X = np.full((B, self.n_x), np.nan)
        status = np.zeros(B, dtype=np.int8)  # SolverStatus.NOT_SOLVED
        iterations = np.full(B, -1, dtype=np.int32)
        times = np.full(B, np.nan)
        start = time.perf_counter()
        held, moves = self.held[rows], self.moves[rows] & ~self.held[rows]
        trial, moved = rows[held], rows[moves]
        signs = self.active[moved][:, self._shift]
        missed = self._check(theta, moved, signs, X)
        kept = np.setdiff1d(np.arange(moved.size), missed)
        self.active[moved[kept]] = signs[kept]
        failed = np.concatenate([trial[self._check(theta, trial, self.active[trial], X)], moved[missed]])
        self.held[failed], self.moves[failed] = False, False
        todo = np.union1d(rows[~(held | moves)], failed)
        status[rows], iterations[rows] = SolverStatus.OPTIMAL, 0
        times[rows] = (time.perf_counter() - start) / max(rows.size, 1)
        for b in todo:
            begin = time.perf_counter()
            X[b], status[b], iterations[b] = self._daqp(b, theta[b])
            times[b] += time.perf_counter() - begin
        return X, status, iterations, times

    def _check(self, theta: np.ndarray, rows: np.ndarray, signs: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Try working set ``signs[i]`` for realization ``rows[i]``; fill ``X`` where it is optimal and return
        the positions ``i`` where it is not."""
        n, failed = self.n_x, []
        left = np.arange(rows.size)
        while left.size:  # one group per working set (in closed loop, a few)
            pattern = signs[left[0]]
            same = np.all(signs[left] == pattern, axis=1)
            members, left = left[same], left[~same]
            law = self.law(pattern)
            if law is None:
                failed.append(members)
                continue
            LT, c, side = law
            # a stack of one-row products: each realization's rounding is its own, whatever the batch
            out = np.matmul(theta[rows[members], None, :], LT)[:, 0] + c
            k = side.size
            x, mu, values = out[:, :n], out[:, n : n + k], out[:, n + k :]
            ok = np.all((values <= self._high_tol) & (values >= self._low_tol), axis=1)
            if k:
                scale = 1.0 + np.max(np.abs(mu), axis=1, keepdims=True)
                ok &= np.all(side * mu >= -self.check_tol * scale, axis=1)
            X[rows[members[ok]]] = x[ok]
            failed.append(members[~ok])
        return np.sort(np.concatenate(failed)) if failed else np.zeros(0, dtype=np.intp)

    def _daqp(self, b: int, theta: np.ndarray) -> tuple[np.ndarray, int, int]:
        """Realization ``b``'s QP by DAQP: ``(x, status, iterations)``; keeps its working set for the next step."""
        f, offset = self.F @ theta, self.O @ theta
        model = self.models[b]
        if model is None:  # the first call factors H; later ones reuse it and the working set
            model = self.models[b] = self._model()
            model.setup(self.H, f, self.A, self.high - offset, self.low - offset)
            model.settings = self.settings
        else:
            model.update(f=f, bupper=self.high - offset, blower=self.low - offset)
        z, _, flag, info = model.solve()
        if flag <= 0:
            self.held[b] = False
            return np.nan, DAQP_STATUS.get(flag, SolverStatus.OTHER), info["iterations"]
        signs = np.sign(info["lam"]).astype(np.int8)
        self.held[b] = np.array_equal(signs, self.active[b])
        self.moves[b] = np.array_equal(signs, self.active[b, self._shift])
        self.active[b] = signs
        return self.Xp @ theta + self.Z @ z, SolverStatus.OPTIMAL, info["iterations"]
