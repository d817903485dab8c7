"""Orthogonal collocation's pieces (toolbox/controllers/nmpc/collocation.py), checked directly on
numbers: the scheme's fields, limits and messages, the coefficients of degree 1 worked by hand, and
one sample's equations over several elements against their formula, with a plain function as the
ODE (no CasADi graph, no solve).
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.nmpc.collocation import Collocation, coefficients, collocate
from toolbox.errors import ParameterError


def test_the_default_scheme_is_do_mpcs_and_counts_its_lifted_states():
    """Radau of degree 2 on one element (do-mpc's defaults); ``points`` is degree × elements."""
    c = Collocation()
    assert (c.scheme, c.degree, c.elements, c.points) == ("radau", 2, 1, 2)
    assert Collocation("legendre", 3, 4).points == 12


def test_the_limits_are_closed_and_the_fields_stored_as_ints():
    """Degree 1 and 9, 1 and 100 elements are accepted (closed limits); numpy integers are stored as ints."""
    for degree, elements in [(1, 1), (9, 100)]:
        c = Collocation(degree=np.int64(degree), elements=np.int64(elements))
        assert (c.degree, c.elements) == (degree, elements)
        assert type(c.degree) is int and type(c.elements) is int


@pytest.mark.parametrize("kw, message", [
    (dict(scheme="gauss"), "invalid collocation.scheme='gauss': expected one of 'radau', 'legendre'"),
    (dict(degree=0), "invalid collocation.degree=0: expected an integer in [1, 9]"),
    (dict(degree=10), "invalid collocation.degree=10: expected an integer in [1, 9]"),
    (dict(elements=0), "invalid collocation.elements=0: expected an integer in [1, 100]"),
    (dict(elements=101), "invalid collocation.elements=101: expected an integer in [1, 100]"),
])
def test_a_bad_scheme_gets_its_whole_message(kw, message):
    """Each refused field names itself and what is allowed, the limits included."""
    with pytest.raises(ParameterError) as info:
        Collocation(**kw)
    assert str(info.value) == message


@pytest.mark.parametrize("scheme, tau, C, D", [
    # points 0 and 1: L_0 = 1 - τ, L_1 = τ
    ("radau", [0.0, 1.0], [[-1.0, -1.0], [1.0, 1.0]], [0.0, 1.0]),
    # points 0 and 1/2: L_0 = 1 - 2τ, L_1 = 2τ; the end is extrapolated: L_0(1) = -1, L_1(1) = 2
    ("legendre", [0.0, 0.5], [[-2.0, -2.0], [2.0, 2.0]], [-1.0, 2.0]),
])
def test_the_coefficients_of_degree_one_are_the_hand_worked_ones(scheme, tau, C, D):
    """With one point the Lagrange basis is linear, so tau, C and D can be written down; Legendre's end value is
    extrapolated from tau = 1/2."""
    got_tau, got_C, got_D = coefficients(scheme, 1)
    np.testing.assert_allclose(got_tau, tau, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got_C, C, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got_D, D, rtol=0, atol=1e-14)
    assert got_tau[0] == 0.0


def _rhs(x, u):
    """A linear ODE with coupled states (numbers in, numbers out)."""
    return np.array([-0.5 * x[0] + 0.3 * x[1] + u, 0.2 * x[0] - x[1] * x[1]])


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_one_sample_over_three_elements_gives_the_formulas_equations(scheme):
    """For each element e of length h = dt / 3, with xs = (start_e, its two points):
    residual_j = h f(xs_j, u) - sum_r C[r, j] xs_r for j = 1, 2, and start_{e+1} = sum_r D[r] xs_r,
    the last one the sample's end. The points are arbitrary (not a solution), so each term shows."""
    rng = np.random.default_rng(3)
    dt, u = 0.6, 0.7
    scheme = Collocation(scheme, 2, 3)
    x_start = np.array([1.0, -0.5])
    points = [rng.uniform(-1.0, 1.0, 2) for _ in range(scheme.points)]
    _, C, D = coefficients(scheme.scheme, 2)
    end, residuals = collocate(_rhs, scheme, dt, x_start, u, points)
    h, start, want = dt / 3, x_start, []
    for e in range(3):
        xs = [start, points[2 * e], points[2 * e + 1]]
        for j in (1, 2):
            want.append(h * _rhs(xs[j], u) - (C[0, j] * xs[0] + C[1, j] * xs[1] + C[2, j] * xs[2]))
        start = D[0] * xs[0] + D[1] * xs[1] + D[2] * xs[2]
    assert len(residuals) == 6
    np.testing.assert_allclose(np.array(residuals), np.array(want), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(end, start, rtol=1e-14, atol=1e-14)


def test_the_exact_solution_of_a_linear_ode_of_degree_one_has_zero_residuals():
    """dx/dt = u on one Radau element of degree 1 (implicit Euler): the point x_0 + dt u is exact and
    the residual is dt u - (x_1 - x_0) = 0; the end is that point."""
    end, residuals = collocate(lambda x, u: u, Collocation("radau", 1, 1), 0.5, 2.0, 3.0, [3.5])
    assert residuals == [pytest.approx(0.0, abs=1e-15)]
    assert end == pytest.approx(3.5, abs=1e-15)


@pytest.mark.parametrize("count", [3, 5])
def test_another_number_of_points_than_degree_times_elements_is_refused(count):
    """The lifted points must be degree x elements: one fewer or one more is refused with the count expected."""
    with pytest.raises(ParameterError) as info:
        collocate(_rhs, Collocation("radau", 2, 2), 0.1, np.zeros(2), 0.0, [np.zeros(2)] * count)
    assert str(info.value) == f"invalid collocation points={count}: expected 4 (degree × elements)"
