"""DeePC's quadratic program: factored once and solved exactly, or one DPP cvxpy problem for a batch.

:class:`DenseDeePC` (the default path) uses what the problem's structure gives: its
Hessian is the same at every step and for every realization (the data are fixed), and
only the linear term and the bounds' right-hand sides are affine in the step's
``theta``. The equality rows are eliminated and the Hessian inverted once; a
realization whose working set (its active bounds) is the previous step's then costs one
product with its ``theta`` and a check of the KKT conditions, done for the whole batch
at once; the others are solved by the dual active-set solver DAQP, warm-started. Both
end at the vertex, where an interior-point method stops near it.

:class:`BatchedDeePC` holds ``B`` independent copies of the reduced problem
(:func:`~toolbox.controllers.deepc.data.reduce_formulation`) in one cvxpy
``Problem``, built once: the variable ``X`` is ``B × n_x`` and the one packed
``Parameter`` ``theta`` is ``B × n_theta`` (row ``b``: ``[u_ini, y_ini, y*, u(t-1)]``), as
in the constrained QP step (:mod:`toolbox.controllers.mfac.qp`). Every expression is
``X @ constant + theta @ constant``, which is DPP, so a step only assigns ``theta``.
The blocks share no variable: the batch's optimum is every realization's own (up to
the solver's tolerance, which applies to the whole problem).

:class:`DenseQP` is one realization's problem in numpy, for the optional polish: an
interior-point method stops a distance of the order of its tolerance inside the
active bounds; the polish guesses the active set, solves the KKT system of that guess
and keeps the result only if it is feasible with non-negative multipliers (OSQP's
"polishing", applied to Clarabel's point).

Why this way: :mod:`~toolbox.controllers.parametric_qp` (the options measured) and
docs/baselines.md.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from ...errors import SolverError
from ..solvers import SolverStatus, solve_problem
from .data import Reduced

__all__ = ["SOLVERS", "CLARABEL_DEFAULTS", "OSQP_DEFAULTS", "BatchedDeePC", "DenseQP", "BatchSolution", "DenseDeePC",
           "DenseSolution", "dense_form", "dense_hessian", "dense_applies"]


#: Solvers the problem may use (both ship with cvxpy).
SOLVERS = ("CLARABEL", "OSQP")
#: Clarabel unless overridden: tight tolerances (the equivalence with exact-model MPC needs them), presolve off
#: (cvxpy then updates the solver's data in place instead of rebuilding it), equilibration off (as in qp.py).
CLARABEL_DEFAULTS = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12, "presolve_enable": False,
                     "equilibrate_enable": False}
#: OSQP unless overridden: scaling off (cvxpy issue 2235, see qp.py) and polishing asked for explicitly (cvxpy's
#: warm path passes polishing = factorizing, which turns it off once only the vectors change).
OSQP_DEFAULTS = {"scaling": 0, "polishing": True, "eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 20000}


class BatchSolution(NamedTuple):
    """One solve of :class:`BatchedDeePC`; arrays have the realization first.

    Attributes
    ----------
    u, y, sigma : ndarray
        Planned inputs ``(B, N)`` and outputs, the slack ``(B, n_sigma)``; NaN if unsolved
        (increments in the incremental form).
    status : str
        cvxpy's status (``"solver_error"`` if the solver raised).
    iterations : int
        Solver iterations (-1 if unknown).
    wall_time : float
        Wall seconds of the solve (parameters, solver, unpacking, polish).
    polished : ndarray or None
        ``(B,)`` bool: the polish was accepted (``None`` without polish).
    """

    u: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    status: str
    iterations: int
    wall_time: float
    polished: np.ndarray | None

    @property
    def solved(self) -> bool:
        """True for an optimal or optimal_inaccurate status."""
        return self.status in ("optimal", "optimal_inaccurate")


def _difference_maps(red: Reduced) -> tuple[np.ndarray, np.ndarray]:
    """``Δu = U Dx^T + theta Dt^T``: ``Δu_0 = u_0 - u(t-1)``, ``Δu_k = u_k - u_{k-1}`` (per input)."""
    n, nu = red.N * red.nu, red.nu
    Dt = np.zeros((n, red.n_theta))
    first = red.slices()["u_prev"]
    Dt[np.arange(nu), first + np.arange(nu)] = -1.0
    return np.eye(n) - np.eye(n, k=-nu), Dt


def _cumulative(N: int, channels: int) -> np.ndarray:
    """The map from increments to their running sums over the horizon, channel by channel
    (block lower-triangular; ``tril(ones(N, N))`` for one channel)."""
    lower = np.tril(np.ones((N, N)))
    return lower if channels == 1 else np.kron(lower, np.eye(channels))


def stage_values(value, N: int, channels: int) -> np.ndarray:
    """A weight or bound (a number, or one per channel) for every entry of a time-major plan of
    ``N`` stages of ``channels`` values, shape ``(N channels,)``."""
    return np.tile(np.broadcast_to(np.asarray(value, dtype=float), (channels,)), N)


def _any_finite(value) -> bool:
    return bool(np.isfinite(value).any())


def dense_form(red: Reduced, *, q: float, w: float, lambda_g: float, lambda_y: float,
               incremental: bool) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """The reduced problem's cost and input maps as matrices.

    Returns ``(P, C, (U_x, U_theta), (D_x, D_theta))``: the cost is ``x'Px + 2 (C theta)'x``
    (up to a constant in ``theta``), the planned inputs are ``u = U_x x + U_theta theta`` and
    their increments ``Δu = D_x x + D_theta theta`` (``Δu_0 = u_0 - u(t-1)``).
    """
    n, nt, N, nu, ny = red.n_x, red.n_theta, red.N, red.nu, red.ny
    sl = red.slices()
    eye = np.eye(n)
    sel_u, sel_y, sel_s = eye[sl["u"]], eye[sl["y"]], eye[sl["sigma"]]
    sel_ref = np.eye(nt)[sl["ref"]]
    Dx, Dt = _difference_maps(red)
    if incremental:
        Ysel, Dsel, Dth = _cumulative(N, ny) @ sel_y, sel_u, np.zeros((N * nu, nt))
        first = sl["u_prev"]
        Usel, Uth = _cumulative(N, nu) @ sel_u, np.tile(np.eye(nt)[first : first + nu], (N, 1))
    else:
        Ysel, Dsel, Dth = sel_y, Dx @ sel_u, Dt
        Usel, Uth = sel_u, np.zeros((N * nu, nt))
    # per-channel weights scale the columns of Y', D' entry by entry: for a number, q * Y' itself
    qv, wv = stage_values(q, N, ny), stage_values(w, N, nu)
    P = (Ysel.T * qv) @ Ysel + (Dsel.T * wv) @ Dsel
    C = (Ysel.T * -qv) @ sel_ref + (Dsel.T * wv) @ Dth
    if lambda_g > 0 and red.R_x is not None:
        P = P + lambda_g * red.R_x.T @ red.R_x
        C = C + lambda_g * red.R_x.T @ red.R_theta
    if red.n_sigma:
        P = P + lambda_y * sel_s.T @ sel_s
    return P, C, (Usel, Uth), (Dsel, Dth)


class BatchedDeePC:
    """The reduced DeePC problem for ``B`` realizations as one DPP-compliant cvxpy problem.

    Cost per realization: ``q ||y* - y||^2 + w ||Δu||^2 + lambda_g ||R_x x + R_theta theta||^2
    + lambda_y ||sigma||`` (squared 2-norm, or 1-norm with ``slack_norm="l1"``); constraints:
    the kept hard rows, ``u_min <= u <= u_max``, ``|Δu| <= du_max``. With ``incremental``,
    ``x`` holds increments: ``u = u(t-1) + cumsum(Δu)``, ``y = y_hat(t) + cumsum(Δy)`` and the
    reference slot of ``theta`` holds ``y* - y_hat(t)``.

    Parameters
    ----------
    red : Reduced
    batch : int
    q, w, lambda_g, lambda_y : float
    slack_norm : {"l2", "l1"}
    u_min, u_max, du_max : float
    solver : {"CLARABEL", "OSQP"}
    solver_options : mapping, optional
        Overrides of :data:`CLARABEL_DEFAULTS` / :data:`OSQP_DEFAULTS`.
    incremental, polish : bool
    """

    def __init__(self, red: Reduced, batch: int, *, q: float, w: float, lambda_g: float, lambda_y: float,
                 slack_norm: str, u_min: float, u_max: float, du_max: float, solver: str, solver_options=None,
                 incremental: bool = False, polish: bool = False):
        import cvxpy as cp

        if solver not in cp.installed_solvers():
            raise SolverError(f"cvxpy solver {solver} is not installed; installed: {cp.installed_solvers()}")
        self.red, self.batch, self.solver = red, batch, solver
        sl = red.slices()
        self.X = X = cp.Variable((batch, red.n_x), name="x")
        self.theta = th = cp.Parameter((batch, red.n_theta), name="theta")
        N, nu, ny = red.N, red.nu, red.ny
        if incremental:
            dU = X[:, sl["u"]]
            U = dU @ _cumulative(N, nu).T + th[:, sl["u_prev"] : sl["u_prev"] + nu] @ np.tile(np.eye(nu), (1, N))
            error = th[:, sl["ref"]] - X[:, sl["y"]] @ _cumulative(N, ny).T
        else:
            U = X[:, sl["u"]]
            Dx, Dt = _difference_maps(red)
            dU = U @ Dx.T + th @ Dt.T
            error = th[:, sl["ref"]] - X[:, sl["y"]]
        cost = _weighted(q, error, N, ny) + _weighted(w, dU, N, nu)
        if lambda_g > 0 and red.R_x is not None:
            cost = cost + lambda_g * cp.sum_squares(X @ red.R_x.T + th @ red.R_theta.T)
        if red.n_sigma:
            sigma = X[:, sl["sigma"]]
            cost = cost + lambda_y * (cp.sum_squares(sigma) if slack_norm == "l2" else cp.sum(cp.abs(sigma)))
        cons = []
        if red.A_x.shape[0]:
            cons.append(X @ red.A_x.T + th @ red.A_theta.T == 0)
        cons += _bounded(U, u_max, N, nu, upper=True) + _bounded(U, u_min, N, nu, upper=False)
        cons += _bounded(dU, du_max, N, nu, upper=True) + _bounded(dU, -np.asarray(du_max), N, nu, upper=False)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():  # pragma: no cover - guards future edits of the form above
            raise SolverError("the DeePC problem is not DPP-compliant")
        base = CLARABEL_DEFAULTS if solver == "CLARABEL" else OSQP_DEFAULTS
        self.options = dict(base) | dict(solver_options or {})
        self.dense = DenseQP(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, u_min=u_min, u_max=u_max,
                             du_max=du_max, incremental=incremental) if polish else None

    def solve(self, theta: np.ndarray) -> BatchSolution:
        """Solve for ``theta`` (``(B, n_theta)``, finite); never raises on a solver failure."""

        red, sl = self.red, self.red.slices()
        start = time.perf_counter()
        self.theta.value = theta
        status, stats, _, iterations, _ = solve_problem(self.problem, self.solver, self.options)
        ok = status in ("optimal", "optimal_inaccurate") and self.X.value is not None
        X = np.asarray(self.X.value, dtype=float).reshape(self.batch, -1) if ok else np.full((self.batch, red.n_x),
                                                                                           np.nan)
        polished = None
        if ok and self.dense is not None:
            X, polished = self.dense.polish(X, theta)
        return BatchSolution(X[:, sl["u"]], X[:, sl["y"]], X[:, sl["sigma"]], status, iterations,
                             time.perf_counter() - start, polished)


def _weighted(weight, e, N: int, channels: int):
    """``weight ||e||^2`` for a number, ``sum_k weight_c e_kc^2`` for one weight per channel."""
    import cvxpy as cp

    if np.ndim(weight) == 0:
        return weight * cp.sum_squares(e)
    return cp.sum_squares(e @ np.diag(np.sqrt(stage_values(weight, N, channels))))  # a product keeps it DPP


def _bounded(E, bound, N: int, channels: int, *, upper: bool) -> list:
    """``E <= bound`` (``upper``) or ``E >= bound`` for a number or one bound per channel; the
    infinite entries give no row."""
    if np.ndim(bound) == 0:
        if not math.isfinite(bound):
            return []
        return [E <= bound] if upper else [E >= bound]
    values = stage_values(bound, N, channels)
    keep = np.isfinite(values)
    if not keep.any():
        return []
    if not keep.all():  # the rows of the finite entries, picked by a constant product
        E, values = E @ np.eye(values.size)[:, keep], values[keep]
    return [E <= values[None, :]] if upper else [E >= values[None, :]]


class DenseQP:
    """One realization's reduced QP in numpy, for the active-set polish.

    ``min x'Px + 2 (C theta)'x`` s.t. ``A x = Bq theta``, ``G x <= h0 + Ht theta`` (the
    problem :class:`BatchedDeePC` hands cvxpy). ``act_tol``: inequalities with slack
    below it are guessed active; ``check_tol``: feasibility and multiplier tolerance.
    """

    def __init__(self, red: Reduced, *, q, w, lambda_g, lambda_y, u_min, u_max, du_max, incremental,
                 act_tol=1e-7, check_tol=1e-9):
        n, nt, N, nu = red.n_x, red.n_theta, red.N, red.nu
        P, C, (Usel, Uth), (Dsel, Dth) = dense_form(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y,
                                                    incremental=incremental)
        G, h0, Ht = [], [], []
        # one row per stage and input whose bound is finite
        for sign, bound, Gm, Hm in ((1.0, u_max, Usel, Uth), (-1.0, u_min, Usel, Uth), (1.0, du_max, Dsel, Dth),
                                    (-1.0, -np.asarray(du_max), Dsel, Dth)):
            values = stage_values(bound, N, nu)
            keep = np.isfinite(values)
            if keep.any():
                G.append(sign * Gm[keep]), h0.append(sign * values[keep]), Ht.append(-sign * Hm[keep])
        self.P, self.C, self.A, self.Bq = P, C, red.A_x, -red.A_theta
        self.G = np.vstack(G) if G else np.zeros((0, n))
        self.h0 = np.concatenate(h0) if h0 else np.zeros(0)
        self.Ht = np.vstack(Ht) if Ht else np.zeros((0, nt))
        self.act_tol, self.check_tol = act_tol, check_tol

    def polish(self, X: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Polish every row of ``X`` (``B × n_x``); returns the new ``X`` and which rows were accepted."""
        X = np.array(X, dtype=float)
        accepted = np.zeros(X.shape[0], dtype=bool)
        n, me = self.P.shape[0], self.A.shape[0]
        for b in range(X.shape[0]):
            th = theta[b]
            h = self.h0 + self.Ht @ th
            active = self._independent(np.flatnonzero(h - self.G @ X[b] < self.act_tol * np.maximum(1.0, np.abs(h))))
            Ga = self.G[active]
            m = n + me + active.size
            K = np.zeros((m, m))
            K[:n, :n] = 2.0 * self.P
            K[:n, n : n + me], K[n : n + me, :n] = self.A.T, self.A
            K[:n, n + me :], K[n + me :, :n] = Ga.T, Ga
            rhs = np.concatenate([-2.0 * self.C @ th, self.Bq @ th, h[active]])
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                continue  # e.g. more active rows than degrees of freedom: keep the solver's point
            x, mult = sol[:n], sol[n + me :]
            scale = max(1.0, float(np.max(np.abs(h)))) if h.size else 1.0
            # A KKT point of the guessed active set is the QP's optimum if it is feasible, its multipliers are
            # non-negative and the linear solve was accurate (a nearly singular K fails the residual test).
            residual = np.max(np.abs(K @ sol - rhs), initial=0.0)
            if (np.all(np.isfinite(sol)) and residual <= 1e-9 * max(1.0, float(np.max(np.abs(rhs), initial=0.0)))
                    and np.all(self.G @ x <= h + self.check_tol * scale) and np.all(mult >= -self.check_tol * scale)):
                X[b], accepted[b] = x, True
        return X, accepted

    def _independent(self, rows: np.ndarray) -> np.ndarray:
        """The active rows independent of the equality rows and of each other (Gram-Schmidt in order):
        ``u_0 <= u_max`` and ``u_0 - u(t-1) <= du_max`` can be active together with the same
        coefficients; keeping both would make the KKT matrix singular, one gives the same vertex."""
        basis = list(self.A)  # orthonormal rows
        keep = []
        for i in rows:
            g = self.G[i]
            r = g - sum((v @ g) * v for v in basis) if basis else g.copy()
            norm = float(np.linalg.norm(r))
            if norm > 1e-9 * max(float(np.linalg.norm(g)), 1e-300):
                basis.append(r / norm)
                keep.append(i)
        return np.array(keep, dtype=np.intp)


class DenseSolution(NamedTuple):
    """One solve of :class:`DenseDeePC`; every array has the realization first.

    Attributes
    ----------
    u, y, sigma : ndarray
        Planned inputs ``(B, N)`` and outputs, the slack ``(B, n_sigma)``; NaN where not
        solved (increments in the incremental form).
    status : ndarray of int8
        :class:`~toolbox.controllers.solvers.SolverStatus` per realization
        (``NOT_SOLVED`` where nothing was solved).
    iterations : ndarray of int32
        DAQP's iterations; 0 where a working set of the previous step was optimal (no
        DAQP call), -1 where nothing was solved.
    solve_time : ndarray
        Wall seconds of each realization's solve (its products and its DAQP call; NaN where
        nothing was solved).
    """

    u: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    solve_time: np.ndarray

    @property
    def solved(self) -> np.ndarray:
        """``(B,)`` bool: the realization's problem was solved."""
        return (self.status == SolverStatus.OPTIMAL) | (self.status == SolverStatus.INACCURATE)


def dense_hessian(red: Reduced, *, q: float, w: float, lambda_g: float, lambda_y: float,
                  incremental: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(H, Z, X_p)``: the Hessian of the reduced problem on its equality constraints' null space.

    ``x = X_p theta + Z z`` solves the hard rows ``A_x x + A_theta theta = 0`` for every ``z``
    (``A_x`` has orthonormal rows, so ``X_p = -A_x^T A_theta`` and ``Z`` is an orthonormal basis of
    its null space), and the cost in ``z`` is ``z'Hz / 2 + ...`` with ``H = 2 Z'PZ``.
    """
    P = dense_form(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, incremental=incremental)[0]
    k, n = red.A_x.shape
    Z = np.linalg.svd(red.A_x, full_matrices=True)[2][k:].T if k else np.eye(n)
    H = 2.0 * Z.T @ P @ Z
    return 0.5 * (H + H.T), Z, -red.A_x.T @ red.A_theta


def dense_applies(red: Reduced, *, q: float, w: float, lambda_g: float, lambda_y: float, slack_norm: str,
                  incremental: bool, rtol: float = 1e-10) -> str | None:
    """Why :class:`DenseDeePC` cannot solve this problem, or ``None`` if it can.

    It needs a QP (no 1-norm slack) whose Hessian on the equality constraints' null space is
    positive definite with its smallest eigenvalue above ``rtol`` times the largest: ``w > 0``
    makes it positive definite (with ``w = 0`` an input that no planned output depends on is
    free), and ``w`` small beside ``q`` can still leave it too close to singular.
    """
    if slack_norm == "l1" and lambda_y > 0 and red.n_sigma:
        return "a quadratic program (slack_norm='l1' is not one)"
    H = dense_hessian(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, incremental=incremental)[0]
    from ..parametric_qp import positive_definite  # the dense path: loaded when a law asks for it

    if not positive_definite(H, rtol):
        if np.any(np.asarray(w, dtype=float) != 0.0):  # positive definite, but too close to singular
            return (f"a well-conditioned strictly convex problem (its Hessian's smallest eigenvalue is below {rtol:g} "
                    "times its largest here; a larger w relative to q raises it)")
        return "a strictly convex problem (its Hessian is singular here; w > 0 makes it positive definite)"
    return None


class DenseDeePC:
    """The reduced DeePC problem for ``B`` realizations, factored once and solved exactly.

    The equality rows are eliminated once (:func:`dense_hessian`); what is left is a
    strictly convex QP in ``z`` whose Hessian is the same at every step and for every
    realization, with the input bounds as two-sided rows (``u``'s, then ``Δu``'s, one row
    per stage) and only the linear term and the rows' offsets affine in ``theta``. It is
    solved by :class:`~toolbox.controllers.parametric_qp.ParametricQP`: a working set from
    each realization's own history (its previous one, or that set moved one stage on) is
    checked for the whole batch at once, and DAQP solves the others and those where it is
    no longer optimal. The solution is
    the QP's optimum to rounding, and a realization solved in a batch is bit for bit the
    realization solved alone. In closed loop the working set changes at a few steps (a
    reference jump, a bound reached or left), so most steps need no DAQP call.

    Parameters
    ----------
    red : Reduced
        The reduced problem (:func:`~toolbox.controllers.deepc.data.reduce_formulation`).
    batch : int
        Number of realizations ``B``.
    q, w, lambda_g, lambda_y : float
        The weights (as :class:`BatchedDeePC`'s; l2 slack).
    u_min, u_max, du_max : float
        The hard bounds (infinite: none).
    incremental : bool
        Whether ``x`` holds increments (see :class:`BatchedDeePC`).
    settings : mapping, optional
        Overrides of :data:`~toolbox.controllers.parametric_qp.DAQP_DEFAULTS`.
    check_tol : float, default 1e-10
        Tolerance of the working-set check
        (:class:`~toolbox.controllers.parametric_qp.ParametricQP`).

    Raises
    ------
    SolverError
        If the problem is not one this class solves exactly (:func:`dense_applies`).
    """

    def __init__(self, red: Reduced, batch: int, *, q: float, w: float, lambda_g: float, lambda_y: float,
                 u_min: float, u_max: float, du_max: float, incremental: bool, settings=None,
                 check_tol: float = 1e-10):
        why = dense_applies(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, slack_norm="l2",
                            incremental=incremental)
        if why is not None:
            raise SolverError(f"the dense DeePC path needs {why}")
        self.red, self.batch = red, batch
        P, C, (Ux, Ut), (Dx, Dt) = dense_form(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y,
                                              incremental=incremental)
        H, Z, Xp = dense_hessian(red, q=q, w=w, lambda_g=lambda_g, lambda_y=lambda_y, incremental=incremental)
        rows, offsets, low, high = [np.zeros((0, H.shape[0]))], [np.zeros((0, red.n_theta))], [], []
        N, nu = red.N, red.nu
        if _any_finite(u_min) or _any_finite(u_max):  # u_min <= U_x x + U_theta theta <= u_max
            rows.append(Ux @ Z), offsets.append(Ux @ Xp + Ut)
            low.append(stage_values(u_min, N, nu)), high.append(stage_values(u_max, N, nu))
        if _any_finite(du_max):
            rows.append(Dx @ Z), offsets.append(Dx @ Xp + Dt)
            low.append(-stage_values(du_max, N, nu)), high.append(stage_values(du_max, N, nu))
        from ..parametric_qp import ParametricQP  # loaded with the dense path

        # the QP in z: min z'Hz/2 + (F theta)'z  s.t.  low <= A z + O theta <= high, and x = Xp theta + Z z
        self.qp = ParametricQP(H, 2.0 * Z.T @ (P @ Xp + C), np.vstack(rows), np.vstack(offsets),
                               np.concatenate(low + [np.zeros(0)]), np.concatenate(high + [np.zeros(0)]), Xp, Z,
                               batch=batch, stages=red.N, channels=red.nu, settings=settings, check_tol=check_tol)
        self._slices = red.slices()

    def configure(self, **settings) -> None:
        """Change DAQP settings (e.g. ``iter_limit``), for the workspaces set up and those to come."""
        self.qp.configure(**settings)

    def solve(self, theta: np.ndarray, rows=None) -> DenseSolution:
        """Solve for ``theta`` (``(B, n_theta)``) the realizations ``rows`` (default all; their ``theta``
        finite); never raises on a solver failure."""
        X, status, iterations, times = self.qp.solve(theta, rows)
        sl = self._slices
        return DenseSolution(X[:, sl["u"]], X[:, sl["y"]], X[:, sl["sigma"]], status, iterations, times)
