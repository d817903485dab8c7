"""Orthogonal collocation of a continuous-time model over one sample, as NLP constraints.

Over a sample of length ``dt`` with the input held, the state is approximated on each
of ``elements`` equal finite elements of length ``h = dt / elements`` by the polynomial
of degree ``degree`` through the element's start state ``x_0`` (at ``τ_0 = 0``) and its
``degree`` collocation points ``x_1 ... x_d`` at the roots ``τ_1 ... τ_d`` of the scheme
(``"radau"``: Gauss-Radau, ``τ_d = 1``; ``"legendre"``: Gauss-Legendre, all inside
``(0, 1)``; :func:`casadi.collocation_points`). With the Lagrange basis ``L_r`` of the
points ``τ_0 ... τ_d``, the polynomial's derivative must equal the ODE at every
collocation point,

.. math::

    h \\, f(x_j, u) - \\sum_{r=0}^{d} C_{rj} \\, x_r = 0, \\qquad C_{rj} = L_r'(τ_j),
    \\quad j = 1 \\dots d,

and the element ends at ``x_end = sum_r D_r x_r`` with ``D_r = L_r(1)`` (the next
element's start; for Radau ``D`` picks ``x_d``). This is the scheme of do-mpc's
``state_discretization="collocation"`` (``collocation_type``, ``collocation_deg``,
``collocation_ni``), with the points inside an element lifted as NLP variables and the
equations above as equality constraints (the simultaneous approach); where do-mpc also
lifts the start of every element after the first, here it is the expression
``x_end`` of the element before (the same equations, fewer variables).

Accuracy: at the sample's end the collocated state's error is ``O(h^{2d-1})`` for
Radau and ``O(h^{2d})`` for Legendre (their superconvergence at the element's end;
Hairer and Wanner, *Solving ODEs II*, IV.5), tested against a tight adaptive
integration on the CSTR (``tests/controllers/nmpc/test_nmpc_collocation.py``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...errors import ParameterError
from ...validation import check_choice, check_int, set_field

__all__ = ["Collocation", "SCHEMES", "coefficients", "collocate"]

#: The collocation schemes by name (:func:`casadi.collocation_points`' names).
SCHEMES = ("radau", "legendre")


@dataclasses.dataclass(frozen=True)
class Collocation:
    """An orthogonal collocation scheme (see the module docs).

    Parameters
    ----------
    scheme : {"radau", "legendre"}
        Gauss-Radau (``τ_d = 1``, stiffly accurate; do-mpc's default) or Gauss-Legendre points.
    degree : int
        Collocation points per element ``d``, in [1, 9] (default 2, as do-mpc's).
    elements : int
        Finite elements per sample, in [1, 100] (default 1).
    """

    scheme: str = "radau"
    degree: int = 2
    elements: int = 1

    def __post_init__(self):
        check_choice("collocation.scheme", self.scheme, SCHEMES)
        set_field(self, "degree", check_int("collocation.degree", self.degree, low=1, high=9))
        set_field(self, "elements", check_int("collocation.elements", self.elements, low=1, high=100))

    @property
    def points(self) -> int:
        """Lifted states per sample: ``degree * elements``."""
        return self.degree * self.elements


def coefficients(scheme: str, degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tau, C, D)``: the points ``[0, τ_1 ... τ_d]``, ``C[r, j] = L_r'(τ_j)`` and ``D[r] = L_r(1)``."""
    import casadi

    tau = np.array([0.0, *casadi.collocation_points(degree, scheme)])
    C = np.zeros((degree + 1, degree + 1))
    D = np.zeros(degree + 1)
    for r in range(degree + 1):
        others = np.delete(tau, r)
        basis = np.poly1d(others, r=True) / np.prod(tau[r] - others)  # L_r: 1 at τ_r, 0 at the others
        D[r] = basis(1.0)
        C[r] = np.polyder(basis)(tau)
    return tau, C, D


def collocate(rhs: Any, scheme: Collocation, dt: float, x_start: Any, u: Any, points: list) -> tuple[Any, list]:
    """The collocation of one sample: ``(x_end, residuals)``.

    Parameters
    ----------
    rhs : casadi.Function
        ``(x, u) -> dx/dt``.
    scheme : Collocation
    dt : float
        The sample time.
    x_start : casadi.SX
        The state at the sample's start (``nx`` entries).
    u : casadi.SX
        The held input.
    points : list of casadi.SX
        The ``degree * elements`` lifted collocation states (element by element), ``nx`` each.

    Returns
    -------
    x_end : casadi.SX
        The polynomial's state at the end of the sample.
    residuals : list of casadi.SX
        One ``nx`` vector per collocation point, ``h f(x_j, u) - sum_r C_rj x_r`` (zero at a solution).
    """
    d, h = scheme.degree, dt / scheme.elements
    if len(points) != scheme.points:
        raise ParameterError("collocation points", len(points), f"{scheme.points} (degree × elements)")
    _, C, D = coefficients(scheme.scheme, d)
    start, residuals = x_start, []
    for e in range(scheme.elements):
        xs = [start, *points[e * d:(e + 1) * d]]
        for j in range(1, d + 1):
            slope = sum(C[r, j] * xs[r] for r in range(d + 1))
            residuals.append(h * rhs(xs[j], u) - slope)
        start = sum(D[r] * xs[r] for r in range(d + 1))  # as do-mpc: for Radau D is (0, ..., 0, 1) to rounding
    return start, residuals
