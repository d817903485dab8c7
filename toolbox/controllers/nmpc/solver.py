"""NMPC's solvers: SQP, the real-time iteration and IPOPT, for a whole batch per call.

* ``"sqp"``: CasADi's ``sqpmethod`` with the exact Hessian of the Lagrangian
  (regularized where it is not convex) and a dense active-set QP solver
  (``qpsol``, default ``daqp``), warm-started from the shifted plan;
* ``"rti"``: the real-time iteration (as acados' SQP_RTI): one Gauss-Newton QP
  per step at the shifted plan, its multipliers as the warm start;
* ``"ipopt"`` (or any other ``casadi.nlpsol`` plugin): the interior-point solver,
  one call per realization; also the fallback when SQP or RTI fails.

:class:`BatchSolver` solves ``B`` realizations per call. ``batch="map"`` evaluates
one ``Function.map(B)`` of the per-realization solve (``threads > 1``: CasADi's
thread map) through a :class:`casadi.FunctionBuffer` bound to persistent numpy
arrays ``(B, n)`` — C-order ``(B, n)`` is CasADi's column-major ``(n, B)``, so no
conversion happens (converting a ``(26, 100)`` array to a ``DM`` alone costs about
0.2 ms, more than a batch of QPs). A mapped solve is the very same compiled
function on the same inputs, so its results equal solving realization by
realization bit for bit (tested). A mapped ``nlpsol`` reports no statistics per
instance, so success is sqpmethod's own test evaluated in the graph: the largest
bound or constraint violation and the inf-norm of the Lagrangian gradient at the
returned point, both below ``tol``; rows that fail it are solved again on their own
for their exact status. ``batch="loop"`` calls the solver per realization, through
a buffer, and reads its statistics (status and iteration count) every time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..solvers import SolverStatus
from .problem import Problem, allocate_batch

__all__ = ["SOLVER_DEFAULTS", "IPOPT_DEFAULTS", "IPOPT_WARM_START", "SQP_DEFAULTS", "QP_OPTIONS", "status_of",
           "build_nlpsol", "kkt_function", "rti_step", "RTI_STATE_REGULARIZATION", "Solvers", "SingleSolver",
           "BatchSolver"]

#: Options every nlpsol gets (quiet; no outputs the controller does not read).
SOLVER_DEFAULTS: dict[str, Any] = {
    "print_time": False,
    "show_eval_warnings": False,
    "calc_f": False,
    "calc_g": False,
    "calc_lam_p": False,
}
#: Options every IPOPT solver gets in addition (quiet).
IPOPT_DEFAULTS: dict[str, Any] = {"ipopt.print_level": 0, "ipopt.sb": "yes"}
#: Added for IPOPT when warm-starting: start from the given primal and dual point
#: instead of pushing it away from the bounds.
IPOPT_WARM_START: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.mu_init": 1e-4,
}
#: sqpmethod's options (``tol_pr``/``tol_du`` come from ``tol``): quiet, the exact Hessian
#: regularized where indefinite (the paper model's Lagrangian Hessian can be), 50 iterations.
SQP_DEFAULTS: dict[str, Any] = {"print_header": False, "print_iteration": False, "print_status": False,
                                "convexify_strategy": "regularize", "max_iter": 50}
#: Options per QP plugin: quiet, and no exception on a failed QP (the KKT test decides).
QP_OPTIONS: dict[str, dict[str, Any]] = {
    # qrqp reads its initial active set from the signs of the given multipliers; IPOPT leaves
    # tiny nonzero multipliers (~1e-10) on inactive bounds, so after an IPOPT fallback qrqp
    # failed on most instances: min_lam treats |lam| < 1e-6 as inactive.
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False,
             "min_lam": 1e-6},
    "daqp": {"error_on_fail": False},
    "ipqp": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "polish": True, "max_iter": 4000},
             "error_on_fail": False},
    "qpoases": {"printLevel": "none", "error_on_fail": False},
    "piqp": {"error_on_fail": False},
    "highs": {"highs": {"output_flag": False}, "error_on_fail": False},
    "proxqp": {"error_on_fail": False},
}

_RETURN_STATUS = {
    "Solve_Succeeded": SolverStatus.OPTIMAL,
    "Solved_To_Acceptable_Level": SolverStatus.INACCURATE,
    "Maximum_Iterations_Exceeded": SolverStatus.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": SolverStatus.ITERATION_LIMIT,
    "Maximum_WallTime_Exceeded": SolverStatus.ITERATION_LIMIT,
    "Infeasible_Problem_Detected": SolverStatus.INFEASIBLE,
    "Restoration_Failed": SolverStatus.NUMERICAL_ERROR,
    "Error_In_Step_Computation": SolverStatus.NUMERICAL_ERROR,
    "Invalid_Number_Detected": SolverStatus.NUMERICAL_ERROR,
    "Search_Direction_Becomes_Too_Small": SolverStatus.NUMERICAL_ERROR,
    "Diverging_Iterates": SolverStatus.NUMERICAL_ERROR,
    "Non_Regular_Sensitivities": SolverStatus.NUMERICAL_ERROR,
    "NonIpopt_Exception_Thrown": SolverStatus.NUMERICAL_ERROR,
}


def status_of(stats: dict) -> SolverStatus:
    """A solver's statistics as a :class:`~toolbox.controllers.solvers.SolverStatus`."""
    status = _RETURN_STATUS.get(stats.get("return_status"), SolverStatus.OTHER)
    if stats.get("success", False) and not status.solved:
        return SolverStatus.OPTIMAL
    return status


def build_nlpsol(pb: Problem, method: str, *, qpsol: str, tol: float, warm_start: bool, options: dict,
                 name: str = "nmpc") -> Any:
    """The ``casadi.nlpsol`` of ``method`` (``"sqp"`` or an nlpsol plugin such as ``"ipopt"``);
    ``options`` override the defaults."""
    import casadi

    opts = dict(SOLVER_DEFAULTS)
    if method == "sqp":
        opts |= SQP_DEFAULTS | {"qpsol": qpsol, "tol_pr": tol, "tol_du": tol,
                                "qpsol_options": dict(QP_OPTIONS.get(qpsol, {"error_on_fail": False}))}
        plugin = "sqpmethod"
    else:
        plugin = method
        if method == "ipopt":
            opts |= IPOPT_DEFAULTS | (IPOPT_WARM_START if warm_start else {})
    opts |= options
    return casadi.nlpsol(name, plugin, pb.nlp(), opts)


def kkt_function(pb: Problem) -> Any:
    """``(x, p, lam_x, lam_g) -> (pr_inf, du_inf)``: sqpmethod's convergence measures, unscaled.

    ``pr_inf`` = largest bound violation of ``x`` and ``g``; ``du_inf`` = inf-norm of the
    Lagrangian gradient ``grad f + J' lam_g + lam_x``.
    """
    import casadi

    lam_x, lam_g = casadi.SX.sym("lam_x", pb.n_x), casadi.SX.sym("lam_g", pb.n_g)
    z = casadi.vertcat(pb.x, pb.g)
    lbz = casadi.DM(np.concatenate([pb.lbx, pb.lbg]))
    ubz = casadi.DM(np.concatenate([pb.ubx, pb.ubg]))
    viol = casadi.vertcat(casadi.fmax(lbz - z, 0), casadi.fmax(z - ubz, 0), 0)
    grad = casadi.gradient(pb.f, pb.x) + casadi.mtimes(casadi.jacobian(pb.g, pb.x).T, lam_g) + lam_x
    return casadi.Function("kkt", [pb.x, pb.p, lam_x, lam_g], [casadi.mmax(viol), casadi.norm_inf(grad)])


#: Levenberg-Marquardt term added to the real-time iteration's Hessian on the lifted states of
#: a state-space model (multiple shooting). The Gauss-Newton Hessian ``2 J_r' J_r`` weighs the
#: states only through the output, so it is singular along the states the output does not
#: see; CasADi's QP interface needs a positive definite Hessian, and daqp failed every such
#: QP (each step then went to the IPOPT rescue). 1e-8 moves a linear model's step by about 1e-8
#: (measured; 1e-10 and 1e-6 moved it more: 7.5e-7 and 1.6e-7).
RTI_STATE_REGULARIZATION = 1e-8


def rti_step(pb: Problem, qpsol: str) -> Any:
    """One Gauss-Newton SQP step ``(x, p, lam_x, lam_g) -> (x+, lam_x+, lam_g+, qp_res)``.

    The QP in ``dx``: ``min 0.5 dx' H dx + grad f' dx`` with ``H = 2 J_r' J_r`` (plus
    :data:`RTI_STATE_REGULARIZATION` on a state-space model's lifted states), subject to
    the bounds and the linearized constraints, warm-started with the given multipliers
    (they become the QP's, as in sqpmethod). ``qp_res`` is the QP's own KKT residual
    (inf-norm), the success test of a mapped call, where a QP has no status output.
    Non-finite linearization data are replaced by 0 and mark the step failed
    (``qp_res = inf``): CasADi's conic raises on NaN bounds, which would abort a mapped
    call for every realization.
    """
    import casadi

    MX = casadi.MX
    jac = casadi.Function("jac_fg", [pb.x, pb.p],
                          [casadi.gradient(pb.f, pb.x), pb.g, casadi.jacobian(pb.g, pb.x)])
    Jr = casadi.jacobian(pb.r, pb.x)
    H_gn = 2 * casadi.mtimes(Jr.T, Jr)
    if pb.state_space and pb.n_z:
        lifted = np.concatenate([np.zeros(pb.N * pb.n_inputs), np.ones(pb.n_z * pb.N)])
        H_gn = H_gn + RTI_STATE_REGULARIZATION * casadi.diag(casadi.DM(lifted))
    hess = casadi.Function("hess_gn", [pb.x, pb.p], [H_gn])
    x, p = MX.sym("x", pb.n_x), MX.sym("p", pb.n_p)
    lam_x, lam_g = MX.sym("lam_x", pb.n_x), MX.sym("lam_g", pb.n_g)
    gf, g, J = jac(x, p)
    H = hess(x, p)
    finite = MX(1)
    cleaned = []
    for v in (gf, g, J, H):
        if v.numel():
            ok = casadi.logic_and(v > -1e300, v < 1e300)
            finite = casadi.logic_and(finite, casadi.mmin(casadi.vec(ok)))
            v = casadi.if_else(ok, v, 0)
        cleaned.append(v)
    gf, g, J, H = cleaned
    opts = dict(QP_OPTIONS.get(qpsol, {"error_on_fail": False}))
    qp = casadi.conic("rti_qp", qpsol, {"h": hess.sparsity_out(0), "a": jac.sparsity_out(2)}, opts)
    lbx, ubx, lbg, ubg = (casadi.DM(v) for v in (pb.lbx, pb.ubx, pb.lbg, pb.ubg))
    sol = qp(h=H, g=gf, a=J, lbx=lbx - x, ubx=ubx - x, lba=lbg - g, uba=ubg - g,
             x0=MX.zeros(pb.n_x), lam_x0=lam_x, lam_a0=lam_g)
    dx, lx, lg = sol["x"], sol["lam_x"], sol["lam_a"]
    stat = casadi.mtimes(H, dx) + gf + casadi.mtimes(J.T, lg) + lx
    Jdx = casadi.mtimes(J, dx)
    feas = casadi.vertcat(casadi.fmax(lbx - x - dx, 0), casadi.fmax(dx - ubx + x, 0),
                          casadi.fmax(lbg - g - Jdx, 0), casadi.fmax(Jdx - ubg + g, 0), 0)
    res = casadi.if_else(finite, casadi.fmax(casadi.norm_inf(stat), casadi.mmax(feas)), casadi.inf)
    return casadi.Function("rti_step", [x, p, lam_x, lam_g], [x + dx, lx, lg, res])


def _primary(pb: Problem, method: str, nlpsol: Any, *, qpsol: str, tol: float) -> Any:
    """``(x0, p, lam_x0, lam_g0) -> (x, lam_x, lam_g, ok)`` for one realization, as one Function."""
    import casadi

    MX = casadi.MX
    x0, p = MX.sym("x0", pb.n_x), MX.sym("p", pb.n_p)
    lx0, lg0 = MX.sym("lam_x0", pb.n_x), MX.sym("lam_g0", pb.n_g)
    if method == "rti":
        x, lx, lg, res = rti_step(pb, qpsol)(x0, p, lx0, lg0)
        ok = res < tol  # NaN compares false
    else:
        sol = nlpsol(x0=x0, p=p, lam_x0=lx0, lam_g0=lg0, lbx=pb.lbx, ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)
        x, lx, lg = sol["x"], sol["lam_x"], sol["lam_g"]
        pr, du = kkt_function(pb)(x, p, lx, lg)
        ok = casadi.logic_and(pr < tol, du < tol)
    return casadi.Function("primary", [x0, p, lx0, lg0], [x, lx, lg, ok])


class Solvers:
    """The solvers of one NMPC configuration, built once (at the law's construction).

    Attributes
    ----------
    pb : Problem
    method : str
        ``"sqp"``, ``"rti"``, ``"dense"`` or an nlpsol plugin name.
    nlpsol : casadi.Function
        The method's own nlpsol (for ``"rti"``: the sqpmethod that solves the
        realizations without a previous plan to convergence; for ``"dense"``: sqpmethod,
        used only to check the options at construction).
    primary : casadi.Function or None
        The per-realization solve that is mapped over a batch (``"sqp"``, ``"rti"``).
    dense : dict or None
        ``"dense"``: the condensed QP's matrices (:func:`~toolbox.controllers.nmpc.dense.condensed_qp`).
    ipopt : casadi.Function or None
        IPOPT, the fallback of ``"sqp"``, ``"rti"`` and ``"dense"`` (``None``: no fallback).
    """

    def __init__(self, pb: Problem, method: str, *, qpsol: str, tol: float, options: dict, warm_start: bool,
                 ipopt_fallback: bool):
        self.pb, self.method, self.tol = pb, method, tol
        own = "sqp" if method in ("rti", "dense") else method
        self.nlpsol = build_nlpsol(pb, own, qpsol=qpsol, tol=tol, warm_start=warm_start, options=options)
        self.primary = _primary(pb, method, self.nlpsol, qpsol=qpsol, tol=tol) if method in ("sqp", "rti") else None
        from .dense import condensed_qp  # the LTI path: loaded when a law uses it

        self.dense = condensed_qp(pb) if method == "dense" else None
        self.ipopt = None
        if ipopt_fallback and method in ("sqp", "rti", "dense"):
            self.ipopt = build_nlpsol(pb, "ipopt", qpsol=qpsol, tol=tol, warm_start=warm_start, options={},
                                      name="nmpc_fallback")


class SingleSolver:
    """An nlpsol called for one realization at a time through a buffer, with its statistics."""

    def __init__(self, solver: Any, pb: Problem):
        self.buf, self.call = solver.buffer()
        self._bounds = [np.ascontiguousarray(v, dtype=float) for v in (pb.lbx, pb.ubx, pb.lbg, pb.ubg)]
        self.x, self.lam_x, self.lam_g = np.zeros(pb.n_x), np.zeros(pb.n_x), np.zeros(pb.n_g)
        self._in = [np.zeros(pb.n_x), np.zeros(pb.n_p), np.zeros(pb.n_x), np.zeros(pb.n_g)]
        lbx, ubx, lbg, ubg = self._bounds
        x0, p, lx0, lg0 = self._in
        # nlpsol inputs: x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0; outputs: x, f, g, lam_x, lam_g, lam_p
        for i, a in enumerate((x0, p, lbx, ubx, lbg, ubg, lx0, lg0)):
            self.buf.set_arg(i, memoryview(a))
        for i, a in ((0, self.x), (3, self.lam_x), (4, self.lam_g)):
            self.buf.set_res(i, memoryview(a))

    def solve(self, x0: np.ndarray, p: np.ndarray, lam_x0: np.ndarray, lam_g0: np.ndarray) -> tuple[bool, int, int]:
        """Solve one realization from the given start; returns ``(ok, status, iterations)``,
        the solution in :attr:`x`, :attr:`lam_x`, :attr:`lam_g`. Never raises on a failure."""
        for dst, src in zip(self._in, (x0, p, lam_x0, lam_g0)):
            dst[:] = src
        try:
            self.call()
            stats, flag = self.buf.stats(), self.buf.ret()
        except RuntimeError:  # CasADi raises on some evaluation errors
            stats, flag = {"return_status": "NonIpopt_Exception_Thrown"}, 1
        status = status_of(stats) if not flag else SolverStatus.NUMERICAL_ERROR
        # IPOPT leaves iter_count unset when it never started (e.g. an invalid option value).
        iterations = int(stats.get("iter_count", -1)) if stats.get("n_call_nlp_f", 1) > 0 else -1
        ok = bool(stats.get("success", False)) and not flag and bool(np.isfinite(self.x).all())
        if not ok and status.solved:
            status = SolverStatus.NUMERICAL_ERROR  # "succeeded" with a non-finite solution
        return ok, status, iterations


class BatchSolver:
    """The primary solve of ``B`` realizations per call (see the module docs).

    Inputs ``X0``, ``P``, ``LX0``, ``LG0`` and outputs ``X``, ``LX``, ``LG`` are persistent
    ``(B, n)`` arrays (write into them, never rebind them: the buffer holds their memory);
    after :meth:`solve`, ``ok``, ``status`` and ``iterations`` hold each row's outcome.
    """

    def __init__(self, solvers: Solvers, batch: int, *, mode: str = "map", threads: int = 1):
        pb = solvers.pb
        self.pb, self.method, self.B = pb, solvers.method, batch
        self.mapped = solvers.primary is not None and (mode == "map" or solvers.method == "rti")
        allocate_batch(self, pb, batch)
        self.single = SingleSolver(solvers.nlpsol, pb)
        if not self.mapped:
            return
        base = solvers.primary
        fn = base if batch == 1 else base.map(batch, "serial") if threads <= 1 else \
            base.map(batch, "thread", min(threads, batch))
        self._ok = np.zeros(batch)
        self.buf, self.call = fn.buffer()
        for i, a in enumerate((self.X0, self.P, self.LX0, self.LG0)):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self.X, self.LX, self.LG, self._ok)):
            self.buf.set_res(i, memoryview(a))
        self._row = base.buffer()  # for row-by-row evaluation after a failed mapped call
        self._row_ok = np.zeros(1)

    def solve(self, rows: np.ndarray | None = None) -> None:
        """Solve every row (the mapped call), or only ``rows`` one by one with the
        method's nlpsol; fills ``X``, ``LX``, ``LG``, ``ok``, ``status``, ``iterations``."""
        if rows is not None or not self.mapped:
            for b in range(self.B) if rows is None else rows:
                self.solve_single(b)
            return
        try:
            self.call()
            flag = self.buf.ret()
        except RuntimeError:  # a plugin raised instead of flagging
            flag = 1
        if flag:
            # A failed evaluation stops a serial Map at that instance and leaves the later
            # columns holding the *previous call's* outputs, which look valid: every row is
            # evaluated again on its own so that each gets its own result and flag.
            self._rows_alone()
        self.ok[:] = (self._ok > 0.5) & np.isfinite(self.X).all(axis=1)
        if self.method == "rti":
            self.status[:] = np.where(self.ok, SolverStatus.OPTIMAL, SolverStatus.NUMERICAL_ERROR)
            self.iterations[:] = 1
            return
        self.status[:] = SolverStatus.OPTIMAL
        self.iterations[:] = -1  # a mapped nlpsol reports no statistics per instance
        for b in np.flatnonzero(~self.ok):  # rare: solved again on its own, its statistics say why
            self.solve_single(b)

    def solve_single(self, b: int) -> None:
        """Row ``b`` by the method's nlpsol (for ``"rti"``: sqpmethod), with its statistics."""
        s = self.single
        ok, status, iterations = s.solve(self.X0[b], self.P[b], self.LX0[b], self.LG0[b])
        self.X[b], self.LX[b], self.LG[b] = s.x, s.lam_x, s.lam_g
        self.ok[b], self.status[b], self.iterations[b] = ok, status, iterations

    def _rows_alone(self) -> None:
        buf, call = self._row
        for b in range(self.B):
            for i, a in enumerate((self.X0, self.P, self.LX0, self.LG0)):
                buf.set_arg(i, memoryview(a[b]))
            for i, a in enumerate((self.X[b], self.LX[b], self.LG[b], self._row_ok)):
                buf.set_res(i, memoryview(a))
            try:
                call()
                bad = buf.ret() != 0
            except RuntimeError:
                bad = True
            self._ok[b] = 0.0 if bad else self._row_ok[0]
