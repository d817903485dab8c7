"""The constrained step for a whole batch, solved exactly realization by realization.

The step's QP (:mod:`toolbox.controllers.mfac.qp`) without output bounds is, per
realization ``b`` and with ``H_b = G1_b^T G1_b + lam`` and ``g_b = G1_b^T E_b``
(half law (22)'s cost, the same minimiser),

.. math::

    \\min_{ΔU} \\; \\tfrac12 ΔU^T H_b ΔU - g_b^T ΔU
    \\quad \\text{s.t.} \\quad
    \\mathrm{low}_b \\le ΔU \\le \\mathrm{high}_b, \\quad
    u_{\\min} - u_b(t-1) \\le ΔU_0 + \\dots + ΔU_j \\le u_{\\max} - u_b(t-1) \\; (1 \\le j < N_u),

where the simple bounds hold ``|ΔU_j| <= du_max`` and, for the first move,
``u_min <= u(t-1) + ΔU_0 <= u_max`` as well (the first cumulative row is the first
move itself: kept as one row, so no two active rows are the same row). ``G1`` changes
every step (the estimate ``phi`` does), so nothing can be factored once as DeePC's
problem can (:mod:`~toolbox.controllers.parametric_qp`); but the problem has ``Nu nu``
variables. :class:`DenseConstrainedQP` therefore:

1. solves law (22)'s system ``H_b ΔU = g_b`` for the whole batch at once (a stack of
   small solves, each realization's its own) — where that minimiser keeps every bound
   it is the QP's solution;
2. with one variable (``Nu = nu = 1``, the paper's horizon) clips it into
   ``[low_b, high_b]``: the exact minimiser of a convex parabola on an interval;
3. solves the others with the dual active-set solver DAQP, one call per realization
   (about 10 µs with three variables), which ends at the exact vertex of its working set.

Every realization is computed on its own (elementwise sums, a stack of ``np.linalg.solve``
calls, its own DAQP call): a realization solved in a batch is bit for bit the realization
solved alone. The solution is the QP's optimum to rounding, where the cvxpy path's
interior-point solver (Clarabel, tolerances 1e-10) stops near it; the two agree within
1e-8 on the tests' cases (tests/controllers/mfac/test_qp_dense.py).
"""

from __future__ import annotations

import time

import numpy as np

from ...rowwise import ordered_sum
from ..parametric_qp import DAQP_DEFAULTS, DAQP_STATUS
from ..solvers import SolverStatus
from .qp_bounds import ChannelBounds

__all__ = ["DenseConstrainedQP"]


class DenseConstrainedQP:
    """``B`` constrained steps without output bounds, each solved exactly (see the module docs).

    Parameters
    ----------
    batch : int
        Number of realizations ``B``.
    N, Nu : int
        Prediction and control horizons.
    lam : float or ndarray, shape (Nu nu,)
        Weight on ``||ΔU||^2``: one number, or one per column of ``G1``.
    bounds : ChannelBounds
        The hard bounds per input (output bounds must be infinite: the cvxpy path takes those).
    ny, nu : int, default 1
        Output and input channels (``ΔU`` move by move, input by input).
    settings : mapping, optional
        Overrides of DAQP's settings (:data:`~toolbox.controllers.parametric_qp.DAQP_DEFAULTS`).
    """

    def __init__(self, batch: int, N: int, Nu: int, lam, bounds: ChannelBounds, *, ny: int = 1, nu: int = 1,
                 settings=None):
        if bounds.output_bounds:
            raise ValueError("DenseConstrainedQP takes no output bounds (the cvxpy path does)")
        import daqp  # here, not at import: the toolbox imports no solver until a law needs one

        self.B, self.N, self.Nu, self.ny, self.nu = batch, N, Nu, ny, nu
        C = Nu * nu
        self.C = C
        self.lam = lam
        self._eye = np.eye(C)
        self.u_min, self.u_max = np.asarray(bounds.u_min, dtype=float), np.asarray(bounds.u_max, dtype=float)
        du_max = np.tile(np.asarray(bounds.du_max, dtype=float), Nu)
        self._du_low, self._du_high = -du_max, du_max
        # The cumulative rows of moves 1 ... Nu-1 (row i: input i % nu, moves 0 ... i // nu), of the inputs
        # bounded on some side; move 0's row is the simple bound on ΔU_0.
        lower = np.kron(np.tril(np.ones((Nu, Nu))), np.eye(nu))[nu:]
        inputs = np.arange(nu, C) % nu
        keep = np.isfinite(self.u_min[inputs]) | np.isfinite(self.u_max[inputs])
        self.A = np.ascontiguousarray(lower[keep])
        self._row_input = inputs[keep]
        self._row_columns = [np.flatnonzero(row) for row in self.A]
        self.settings = dict(DAQP_DEFAULTS) | dict(settings or {})
        self._daqp = daqp.solve

    def solve(self, G: np.ndarray, E: np.ndarray, u_prev: np.ndarray, rows: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve the realizations ``rows`` (their data finite, their first move feasible).

        Parameters
        ----------
        G : ndarray, shape (B, N ny, Nu nu)
        E : ndarray, shape (B, N ny)
        u_prev : ndarray, shape (B,) or (B, nu)
        rows : ndarray of int
            The realizations to solve.

        Returns
        -------
        du : ndarray, shape (B, Nu nu)
            The increments (NaN outside ``rows`` and where DAQP failed).
        status : ndarray of int8
            :class:`~toolbox.controllers.solvers.SolverStatus` per realization (``NOT_SOLVED``
            outside ``rows``).
        iterations : ndarray of int32
            DAQP's iterations; 0 where the unconstrained or clipped minimiser was the
            solution (no DAQP call); -1 outside ``rows``.
        solve_time : ndarray
            Wall seconds per realization: its share of the batch's work plus its own DAQP
            call (NaN outside ``rows``).
        """
        B, C, nu = self.B, self.C, self.nu
        du = np.full((B, C), np.nan)
        status = np.zeros(B, dtype=np.int8)  # SolverStatus.NOT_SOLVED
        iterations = np.full(B, -1, dtype=np.int32)
        times = np.full(B, np.nan)
        if not rows.size:
            return du, status, iterations, times
        start = time.perf_counter()
        Gr, Er = G[rows], E[rows]
        R = Gr.shape[1]
        # law (22)'s normal equations, summed row by row as predictive_increments sums them
        gram = ordered_sum(Gr[:, r, :, None] * Gr[:, r, None, :] for r in range(R))
        H = gram + (np.asarray(self.lam)[:, None] * self._eye if np.ndim(self.lam) else self.lam * self._eye)
        g = ordered_sum(Gr[:, r, :] * Er[:, r, None] for r in range(R))
        z = np.linalg.solve(H, g[..., None])[..., 0]
        up = np.asarray(u_prev, dtype=float)[rows].reshape(rows.size, nu)
        low = np.tile(self._du_low, (rows.size, 1))
        high = np.tile(self._du_high, (rows.size, 1))
        low[:, :nu] = np.maximum(low[:, :nu], self.u_min - up)
        high[:, :nu] = np.minimum(high[:, :nu], self.u_max - up)
        if C == 1:  # one variable: the parabola's minimiser clipped into the interval is the QP's
            du[rows] = np.minimum(np.maximum(z, low), high)
        else:
            row_low = self.u_min[self._row_input] - up[:, self._row_input]
            row_high = self.u_max[self._row_input] - up[:, self._row_input]
            ok = np.all((low <= z) & (z <= high), axis=1)
            if self.A.shape[0]:
                cum = np.stack([ordered_sum(z[:, j] for j in cols) for cols in self._row_columns], axis=1)
                ok &= np.all((row_low <= cum) & (cum <= row_high), axis=1)
            du[rows[ok]] = z[ok]
        status[rows], iterations[rows] = SolverStatus.OPTIMAL, 0
        times[rows] = (time.perf_counter() - start) / rows.size
        if C == 1:
            return du, status, iterations, times
        for i in np.flatnonzero(~ok):
            begin = time.perf_counter()
            b = rows[i]
            x, _, flag, info = self._daqp(H[i], -g[i], self.A, np.concatenate([high[i], row_high[i]]),
                                          np.concatenate([low[i], row_low[i]]), **self.settings)
            if flag > 0:
                du[b] = x
            else:
                status[b] = DAQP_STATUS.get(flag, SolverStatus.OTHER)
            iterations[b] = info["iterations"]
            times[b] += time.perf_counter() - begin
        return du, status, iterations, times
