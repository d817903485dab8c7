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


def _level(x, p, xp):
    return x[0]


def _lin(x, u, p, xp):
    return [-x[0] + u]


@pytest.mark.parametrize("kw, message", [
    (dict(output=lambda x, p, xp: [x[0], x[0]]),
     "invalid output result='2 outputs': expected 1, as ny = 1 (a plant of several outputs declares ny)"),
    (dict(rhs=lambda x, u, p, xp: [-x[0]], x0=[1.0, 2.0]), "invalid rhs result='1 derivatives': expected 2, one per "
                                                          "state"),
    (dict(rhs=lambda x, u, p, xp: "abc"), "invalid rhs result='str': expected real numbers of shape (1, 1)"),
    (dict(output=lambda x, p, xp: "abc"), "invalid output result='str': expected real numbers of shape (1,)"),
    (dict(output=lambda x, p, xp: np.zeros((2, 2))),
     "invalid output result='ndarray': expected real numbers of shape (1,)"),
    (dict(rhs=lambda x, u, p, xp: [x[0] * np.nan]),
     "invalid rhs='[nan] at x0 = [1.0], u = 0': expected finite values at the initial state"),
    (dict(output=lambda x, p, xp: x[0] * np.inf),
     "invalid output='[inf] at x0 = [1.0], u = 0': expected finite values at the initial state"),
    (dict(rhs=lambda x, u, p, xp: np.zeros((3,))),
     "invalid rhs result shape=(3,): expected (1, 1): 1 derivative per realization"),
    (dict(rhs=lambda x, u, p, xp: [-x[0] + u[0][0]], nu=2),
     "invalid rhs=\"a derivative that depends on another realization's input\": expected one derivative per "
     "realization from its own state and input: each of u's nu entries is an array over the batch"),
    (dict(x0="ab"), "invalid x0='ab': expected a sequence of real numbers (the initial state)"),
    (dict(x0=[]), "invalid x0=[]: expected a non-empty sequence of finite numbers"),
    (dict(x0=[np.nan]), "invalid x0=[nan]: expected a non-empty sequence of finite numbers"),
    (dict(params=[1, 2]), "invalid params=[1, 2]: expected a mapping of parameter names to values"),
    (dict(dt=0.0), "invalid dt=0.0: expected > 0"),
    (dict(substeps=0), "invalid substeps=0: expected an integer >= 1"),
    (dict(ny=0), "invalid ny=0: expected an integer in [1, 1000]"),
    (dict(nu=1001), "invalid nu=1001: expected an integer in [1, 1000]"),
], ids=["outputs-ny1", "derivative-count", "rhs-str", "output-str", "output-matrix", "rhs-nan", "output-inf",
        "rhs-shape", "nu2-cross", "x0-text", "x0-empty", "x0-nan", "params", "dt", "substeps", "ny", "nu"])
def test_the_ode_plants_refusals_in_full(kw, message):
    """Each refusal at set-up, whole: a result of the wrong count, type or shape, non-finite
    values at ``x0``, a derivative that reads another realization's input with several
    inputs, and the plant's own parameters."""
    import re

    from toolbox.errors import ParameterError
    from toolbox.plants import ODEPlant

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        ODEPlant(**(dict(rhs=_lin, output=_level, x0=[1.0], dt=1.0) | kw))


def test_two_outputs_as_a_list_are_one_row_per_realization():
    """``ny = 2``: ``measure`` gives ``(B, 2)``, each output a column, a constant component
    broadcast over the batch."""
    from toolbox.plants import ODEPlant

    plant = ODEPlant(rhs=_lin, output=lambda x, p, xp: [x[0], 2.0], x0=[1.0], dt=1.0, ny=2)
    y = plant.measure(np.array([[1.0, 3.0, 5.0]]))
    np.testing.assert_array_equal(y, [[1.0, 2.0], [3.0, 2.0], [5.0, 2.0]])
