"""NMPC with a linear model as a parametric QP, factored once (``solver="dense"``).

With a linear model (:class:`~toolbox.controllers.nmpc.models.LTIModel`, or a linear
:class:`~toolbox.controllers.nmpc.statespace.StateSpaceModel` and its Kalman estimate)
the single-shooting problem of :mod:`~toolbox.controllers.nmpc.problem` is a QP in the
inputs whose Hessian does not depend on the step or the realization; its linear term
and the ``Δu`` rows' offsets are linear in the parameter vector ``p`` (measurements,
past inputs, reference). :func:`condensed_qp` reads the matrices off the CasADi problem
once (exact derivatives of a quadratic, checked to be constant), and
:class:`DenseBatchSolver` solves every realization with
:class:`~toolbox.controllers.parametric_qp.ParametricQP`: the previous working set
checked for the batch at once, DAQP where it is no longer optimal. Exact at the vertex,
and a realization in a batch is bit for bit the realization alone.
"""

from __future__ import annotations

import numpy as np

from ...errors import ParameterError
from ..parametric_qp import ParametricQP, positive_definite
from ..solvers import SolverStatus
from .problem import Problem, allocate_batch

__all__ = ["condensed_qp", "DenseBatchSolver"]


def condensed_qp(pb: Problem) -> dict:
    """The matrices of :class:`~toolbox.controllers.parametric_qp.ParametricQP` for a single-shooting
    problem whose model is linear.

    Raises
    ------
    ParameterError
        (``solver``) if the problem is not a QP with a constant, positive definite Hessian and
        constraints linear in the inputs and the parameters (a nonlinear or affine model).
    """
    import casadi

    if pb.n_z:
        raise ParameterError("shooting", "multiple", "'single' for solver='dense' (a condensed QP)")
    x, p, both = pb.x, pb.p, casadi.vertcat(pb.x, pb.p)
    grad = casadi.gradient(pb.f, x)
    parts = [casadi.hessian(pb.f, x)[0], casadi.jacobian(grad, p), casadi.jacobian(pb.g, x), casadi.jacobian(pb.g, p)]
    linear = "a model linear in its inputs and measurements (LTIModel, a linear StateSpaceModel)"
    if any(casadi.depends_on(part, both) for part in parts if part.numel()):
        raise ParameterError("solver", "dense", f"{linear}: this model makes the problem nonlinear")
    values = casadi.Function("condensed", [x, p], [*parts, grad, pb.g])(np.zeros(pb.n_x), np.zeros(pb.n_p))
    H, F, Gx, Gp, grad0, g0 = (np.array(casadi.DM(v), dtype=float) for v in values)
    if np.any(grad0 != 0.0) or np.any(g0 != 0.0):
        raise ParameterError("solver", "dense", f"{linear}: this one has a constant term")
    H = 0.5 * (H + H.T)
    if not positive_definite(H):
        raise ParameterError("solver", "dense", "a strictly convex problem (w > 0, or every input reaching a "
                                                "weighted output)")
    rows, offsets, low, high = [np.zeros((0, pb.n_x))], [np.zeros((0, pb.n_p))], [], []
    if np.isfinite(pb.lbx).any() or np.isfinite(pb.ubx).any():  # the input bounds, one row per stage
        rows.append(np.eye(pb.n_x)), offsets.append(np.zeros((pb.n_x, pb.n_p)))
        low.append(pb.lbx), high.append(pb.ubx)
    if pb.n_g:  # the Δu rows
        rows.append(Gx), offsets.append(Gp), low.append(pb.lbg), high.append(pb.ubg)
    return dict(H=H, F=F, A=np.vstack(rows), offset=np.vstack(offsets), low=np.concatenate(low + [np.zeros(0)]),
                high=np.concatenate(high + [np.zeros(0)]), Xp=np.zeros((pb.n_x, pb.n_p)), Z=np.eye(pb.n_x))


class DenseBatchSolver:
    """NMPC's batch solved as a parametric QP, with :class:`~toolbox.controllers.nmpc.solver.BatchSolver`'s
    interface.

    Inputs ``X0``, ``P``, ``LX0``, ``LG0`` and outputs ``X``, ``LX``, ``LG`` are ``(B, n)``
    arrays; after :meth:`solve`, ``ok``, ``status`` and ``iterations`` hold each row's
    outcome (``iterations``: DAQP's, 0 where the previous working set was confirmed). The
    start point is not used (the working set is the warm start) and the multipliers are
    left at zero: an IPOPT fallback starts from the shifted plan with zero multipliers.

    Parameters
    ----------
    qp : dict
        :func:`condensed_qp`'s matrices.
    pb : Problem
        The single-shooting problem they were read from.
    batch : int
        Number of realizations ``B``.
    """

    def __init__(self, qp: dict, pb: Problem, batch: int):
        self.pb, self.method, self.B = pb, "dense", batch
        allocate_batch(self, pb, batch)
        self.qp = ParametricQP(**qp, batch=batch, stages=pb.N)

    def solve(self, rows: np.ndarray | None = None) -> None:
        """Solve every row, or only ``rows``; fills ``X``, ``ok``, ``status``, ``iterations``."""
        rows = np.arange(self.B) if rows is None else np.asarray(rows, dtype=np.intp)
        X, status, iterations, _ = self.qp.solve(self.P, rows)
        self.X[rows], self.status[rows], self.iterations[rows] = X[rows], status[rows], iterations[rows]
        self.ok[rows] = (status[rows] == SolverStatus.OPTIMAL) & np.isfinite(X[rows]).all(axis=1)

    def solve_single(self, b: int) -> None:
        """Row ``b`` alone."""
        self.solve(np.array([b]))
