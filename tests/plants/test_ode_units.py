"""Direct unit tests of the ODE plant's helpers: RK4's amplification of a mode, the stability
test and the fewest substeps it needs, and how a wrong result is described."""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.plants.ode import _kind, _namespace_hint, _rk4_factor, _rk4_stable, _substeps_needed


@pytest.mark.parametrize("z", [0.0, -1.0, -2.785, 0.5, -1.0 + 1.0j, 2.0j])
def test_rk4s_factor_is_the_taylor_polynomial_of_the_exponential_to_fourth_order(z):
    """``R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`` (one RK4 step on ``x' = λ x``, ``z = h λ``),
    written in Horner form: equal to the sum of the powers to round-off."""
    expected = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    assert _rk4_factor(np.array(z)) == pytest.approx(expected, rel=1e-15, abs=1e-15)


def test_rk4s_factor_is_one_rk4_step_on_a_linear_ode():
    """The factor is what one classical RK4 step does to ``x' = λ x`` with ``h = 1``."""
    lam = -1.7
    k1 = lam
    k2 = lam * (1 + 0.5 * k1)
    k3 = lam * (1 + 0.5 * k2)
    k4 = lam * (1 + k3)
    assert _rk4_factor(np.array(lam)) == pytest.approx(1 + (k1 + 2 * k2 + 2 * k3 + k4) / 6, rel=1e-15)


@pytest.mark.parametrize("modes, h, stable", [
    ([-27.8], 0.1, True),  # h λ = -2.78 inside [-2.785, 0]
    ([-27.9], 0.1, False),
    ([-1.0, -27.9], 0.1, False),  # one mode outside is enough
    ([-2.785293 / 0.1], 0.1, True),  # the interval's end: |R| = 1 within the margin
    ([], 0.1, True),  # no decaying mode
    ([-1.0 + 30.0j], 0.1, False),  # h λ = -0.1 + 3i: outside the region
])
def test_the_stability_test_reads_every_mode(modes, h, stable):
    """Stable when ``|R(h λ)| <= 1 + 1e-9`` for every mode."""
    assert _rk4_stable(np.array(modes, dtype=complex), h) is stable


@pytest.mark.parametrize("rate, dt, substeps, needed", [(27.9, 1.0, 10, 11), (1e4, 1.0, 10, 3591), (100.0, 1.0, 1, 36),
                                                        (27.9, 1.0, 5, 11), (60.0, 1.0, 10, 22)])
def test_the_fewest_substeps_that_keep_the_modes_stable(rate, dt, substeps, needed):
    """The smallest count above ``substeps`` with which RK4 is stable (``dt |λ| / n <=
    2.785``): stable with it, unstable with one fewer, whatever the start of the search."""
    modes = np.array([-rate], dtype=complex)
    assert _substeps_needed(modes, dt, substeps) == needed
    assert _rk4_stable(modes, dt / needed) and not _rk4_stable(modes, dt / (needed - 1))


def test_the_description_of_a_result_names_its_types():
    """A result's type; for a non-empty list or tuple, its type and its components' types,
    sorted and without repeats; an empty list is just a list."""
    assert _kind(1.5) == "float"
    assert _kind([1.0, np.zeros(2), 2.0]) == "list of float, ndarray"
    assert _kind((np.zeros(1),)) == "tuple of ndarray"
    assert _kind([]) == "list"


def test_only_casadi_objects_get_the_hint_to_the_math_namespace():
    """The hint appears for a CasADi object alone or in a list, not for numpy or Python numbers."""
    import casadi

    hint = " (CasADi objects: write the model with xp's functions; the plant hands xp = numpy)"
    assert _namespace_hint(casadi.DM(1.0)) == hint
    assert _namespace_hint([np.zeros(2), casadi.SX.sym("a")]) == hint
    assert _namespace_hint((1.0, casadi.DM(2.0))) == hint
    assert _namespace_hint([np.zeros(2), 1.0]) == "" and _namespace_hint(np.zeros(3)) == ""
