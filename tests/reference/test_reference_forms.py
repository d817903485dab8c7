"""The partial and full forms against the MFAC book's published example code (GNU Octave runs).

The fixtures and their provenance are described in ``tests/fixtures/octave/README.md``;
the helpers (fixture reader, script plants, tolerance) are those of
``test_reference_code.py``. Each preset of ``PFDLMFAC`` / ``FFDLMFAC`` named after an
example holds that example's parameters as its code has them.

* Closed loop, step by step (toolbox ``t = k``, ``first_step = 6``, reference
  ``data[k] = yd(k)``): Hou & Jin Examples 4.4, 4.5, 4.6 (the PFDL run, and the CFDL
  run through ``PFDLMFAC.hou_4_6(L=1)``). Their code resets only the first component,
  to 0.5, when it falls below 1e-5 (``reset="component"``, ``phi_reset=0.5``), and
  starts from ``Phi(1..5) = [1, 0, 0]`` with ``ΔU(5) = 0``, which the toolbox's
  zero histories give. Example 4.5's plant reads the script's ``y(4) = 1`` at k = 6
  (the law never does); the script plant supplies it.
* Closed loop (toolbox ``t = k + 1``, ``first_step = 2``, reference
  ``data[m] = yr(m - 1)``): Pang's chap8_02 (PFDL, L = 3) and chap8_03 (FFDL,
  Ly = Lu = 1), which use the textbook reset of the whole vector (``"vector"``, the
  default) and a ρ vector.
* One step at a time (the law fed the script's histories): Hou & Jin Examples 4.7 and
  4.8 (FFDL, Ly = 1, Lu = 2). Their code starts from ``u(5) = 0.5`` and
  ``ΔH(5) = [-0.8, 0.5, 0]``, which no toolbox run holds before its first step,
  discards its first update (``Phi(6) = Phi(5)``) and reads ``y*(k)`` where the
  textbook law reads ``y*(k + 1)``. The replay starts at k = 7 from ``Phi(6)`` with the
  reference shifted by one step; a closed-loop run in the toolbox's own convention
  is checked for tracking instead.

Measured maxima of |toolbox - script| (closed loop): 5.5e-13 on u for Example 4.4
(|u| reaches 53), <= 2.3e-13 elsewhere; replays <= 1.8e-15. The closed loops' bounds are
derived as for the compact form (``fixtures/octave_tolerances.json``): 100 times the run's
sensitivity to last-bit perturbations, at least 1e-12 of the signal's scale. Examples 4.4
and 4.6 and Pang's chap8_02 and chap8_03 need more than that floor (up to 40 times); the
replays are held to ``1e-13`` of the scale.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_reference_code import (
    ScriptPlant,
    assert_close,
    cos,
    derived_tolerance,
    fixture,
    mround,
    pang_reference,
    pw,
    script_scenario,
    sin,
)

import toolbox
from toolbox.controllers import FFDLMFAC, PFDLMFAC


# The plants in y(t+1) form, as the scripts write them (Hou: t = k; Pang: t = k + 1).
def hou_4_4(k, Y, U):
    if k <= 200:
        s = 0.5 * (Y(k) + Y(k - 1))
        return 2.5 * Y(k) * Y(k - 1) / (1 + pw(Y(k), 2) + pw(Y(k - 1), 2)) + 0.7 * sin(s) * cos(s) + 1.4 * U(k - 1) \
            + 1.2 * U(k)
    return -0.1 * Y(k) - 0.2 * Y(k - 1) - 0.3 * Y(k - 2) + 0.1 * U(k) + 0.02 * U(k - 1) + 0.03 * U(k - 2)


def hou_4_5(k, Y, U):
    a = 0 if k <= 100 else 1 if k <= 300 else 2 if k <= 500 else 3
    return (Y(k) * Y(k - 1) * Y(k - 2) * U(k - 1) * (Y(k) - 1) + (1 + a) * U(k)) \
        / (1 + pw(Y(k), 2) + pw(Y(k - 1), 2) + pw(Y(k - 2), 2))


def hou_4_6(k, Y, U):
    if k <= 400:
        s = 0.5 * (Y(k) + Y(k - 1))
        return (2.5 * Y(k) * Y(k - 1) / (1 + pw(Y(k), 2) + pw(Y(k - 1), 2)) + 0.7 * sin(s) * cos(s)
                + .09 * U(k) * U(k - 1) + 1.2 * U(k) + 1.6 * U(k - 2))
    return 5 * Y(k) * Y(k - 1) / (1 + pw(Y(k), 2) + pw(Y(k - 1), 2) + pw(Y(k - 2), 2)) + U(k) + 1.1 * U(k - 1)


def hou_4_7(k, Y, U):
    b = 4 * mround(k / 100) + sin(k / 100)
    return (-0.9 * Y(k) + (b + 1) * U(k)) / (1 + pw(Y(k), 2))


def hou_4_8(k, Y, U):
    def dead(v):  # the input dead zone of width 0.2
        return v - 0.2 * float(np.sign(v))

    if abs(U(k)) <= 0.2:
        return 1.6 * Y(k) - 0.63 * Y(k - 1)
    return 1.6 * Y(k) - .63 * Y(k - 1) + dead(U(k)) - 0.5 * dead(U(k - 1))


def pang_8_02(t, Y, U):
    if t <= 400:
        s = 0.5 * (Y(t) + Y(t - 1))
        return (2.5 * Y(t) * Y(t - 1) / (1 + pw(Y(t), 2) + pw(Y(t - 1), 2)) + 1.2 * U(t) + 0.09 * U(t) * U(t - 1)
                + 1.6 * U(t - 2) + 0.7 * sin(s) * cos(s))
    return 5 * Y(t) * Y(t - 1) / (1 + pw(Y(t), 2) + pw(Y(t - 1), 2) + pw(Y(t - 2), 2)) + U(t) + 1.1 * U(t - 1)


def pang_8_03(t, Y, U):
    if t <= 400:
        return 0.55 * Y(t) + 0.46 * Y(t - 1) + 0.07 * Y(t - 2) + 0.1 * U(t) + 0.02 * U(t - 1) + 0.03 * U(t - 2)
    return -0.1 * Y(t) - 0.2 * Y(t - 1) - 0.3 * Y(t - 2) + 0.1 * U(t) + 0.02 * U(t - 1) + 0.03 * U(t - 2)


def run(controller, plant, reference, steps, first):
    return toolbox.simulate(script_scenario(plant, reference, steps, first), controller, seeds=[0])


def hou_reference(fx):
    ref = fx["y_star"].copy()
    ref[0] = ref[1]  # never read
    return ref


def components(res, n):
    return [res.phi] if n == 1 else [res.signals[f"phi_{i}"] for i in range(1, n + 1)]


HOU_CASES = [
    ("hou_ex4_4_pfdl_L3", PFDLMFAC.hou_4_4(), hou_4_4, {}),
    ("hou_ex4_5_pfdl_L3", PFDLMFAC.hou_4_5(), hou_4_5, {4: 1.0}),
    ("hou_ex4_6_pfdl_L3", PFDLMFAC.hou_4_6(), hou_4_6, {}),
    ("hou_ex4_6_cfdl", PFDLMFAC.hou_4_6(L=1), hou_4_6, {}),
]


def _hou_case(name, controller, f, initial):
    fx = fixture(name)
    K = len(fx["k"]) - 2  # rows k = 1 .. K + 1
    return script_scenario(ScriptPlant(f, initial), hou_reference(fx), K, 6), controller


@pytest.mark.parametrize("name, controller, f, initial", HOU_CASES, ids=[c[0] for c in HOU_CASES])
def test_hou_pfdl_examples_closed_loop(name, controller, f, initial):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    res = toolbox.simulate(*_hou_case(name, controller, f, initial), seeds=[0])
    k = np.arange(6, K + 1)
    assert_close(res.y[0][k], fx["y"][k], "y", tolerance=derived_tolerance(name, "y"))
    assert_close(res.u[0][k], fx["u"][k], "u", tolerance=derived_tolerance(name, "u"))
    n = controller.law.size
    columns = ["phi"] if n == 1 else [f"phi_{i}" for i in range(1, n + 1)]
    for got, col in zip(components(res, n), columns):
        assert_close(got[0][k], fx[col][k], col, tolerance=derived_tolerance(name, col))
    # Where the script's reset fires, the reset rule is what makes the match: the textbook rule of the
    # whole vector gives another run (Example 4.6's PFDL run never resets, so both rules agree there).
    other = run(controller.replace(reset="vector", phi_reset=None), ScriptPlant(f, initial), hou_reference(fx), K, 6)
    differs = np.nanmax(np.abs(other.u[0][k] - fx["u"][k])) > 1e-3
    assert differs == (name != "hou_ex4_6_pfdl_L3")


PANG_CASES = [
    ("pang_chap8_02_pfdl_L3", PFDLMFAC.pang_8_2(), pang_8_02),
    ("pang_chap8_03_ffdl_Ly1_Lu1", FFDLMFAC.pang_8_3(), pang_8_03),
]


def _pang_case(name, controller, f):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    return script_scenario(ScriptPlant(f), pang_reference(fx), K + 1, 2), controller


@pytest.mark.parametrize("name, controller, f", PANG_CASES, ids=[c[0] for c in PANG_CASES])
def test_pang_forms_closed_loop(name, controller, f):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    res = toolbox.simulate(*_pang_case(name, controller, f), seeds=[0])
    k = np.arange(1, K + 1)
    assert_close(res.y[0][k + 1], fx["y"][k], "y", tolerance=derived_tolerance(name, "y"))
    assert_close(res.u[0][k + 1], fx["u"][k], "u", tolerance=derived_tolerance(name, "u"))
    for i, got in enumerate(components(res, controller.law.size), start=1):
        col = f"phi_{i}"
        assert_close(got[0][k + 1], fx[col][k], col, tolerance=derived_tolerance(name, col))


def closed_loop_cases():
    """This module's closed-loop comparisons: ``{fixture name: (scenario, controller)}``.

    ``golden_sensitivity.octave_sensitivity`` runs them perturbed to derive their
    tolerances (``fixtures/octave_tolerances.json``).
    """
    cases = {name: _hou_case(name, controller, f, initial) for name, controller, f, initial in HOU_CASES}
    return cases | {name: _pang_case(name, controller, f) for name, controller, f in PANG_CASES}


@pytest.mark.parametrize("name, controller", [("hou_ex4_7_ffdl_Ly1_Lu2", FFDLMFAC.hou_4_7()),
                                              ("hou_ex4_8_ffdl_Ly1_Lu2", FFDLMFAC.hou_4_8())])
def test_hou_ffdl_examples_step_by_step(name, controller):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    y_hat = np.zeros((K + 1, 1))
    y_hat[1:, 0] = fx["y"][1 : K + 1]  # the script's y(1 .. K), y(4) = 1 and y(5) = 0.2 included
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.zeros((K + 2, 1))
    u[1:7, 0] = fx["u"][1:7]  # u(5) = 0.5 and the script's u(6)
    reference = np.zeros(K + 3)
    reference[2:] = fx["y_star"][1 : K + 2]  # the law's y*(t + 1) is the script's refs(t)
    run_ = controller.start(1, K)
    got = np.full(K + 1, np.nan)
    for t in range(7, K + 1):
        got[t] = run_.step(t, y_hat, dy_hat, u, reference)[0]
        u[t] = fx["u"][t]  # the law sees the script's inputs, not its own
    k = np.arange(7, K + 1)
    assert_close(got[k], fx["u"][k], "u", atol=1e-13)
    for i in range(3):
        assert_close(run_.phi_log[k, i, 0], fx[f"phi_{i + 1}"][k], f"phi_{i + 1}", atol=1e-13)


# Closed-loop tracking on the book's plants in the toolbox's own convention (zero histories before
# the first step, y*(t + 1) in every law): mean |e| after the first 50 steps, against the published
# code's own run of the same example (measured: equal where the runs coincide; 4.7: 0.049 against the
# code's 0.066, 4.8: 0.107 against 0.175, where the code reads y*(k) and starts from other values).
TRACKING = [
    ("hou_ex4_4_pfdl_L3", PFDLMFAC.hou_4_4(), hou_4_4, 6),
    ("hou_ex4_5_pfdl_L3", PFDLMFAC.hou_4_5(), hou_4_5, 6),
    ("hou_ex4_6_pfdl_L3", PFDLMFAC.hou_4_6(), hou_4_6, 6),
    ("hou_ex4_7_ffdl_Ly1_Lu2", FFDLMFAC.hou_4_7(), hou_4_7, 6),
    ("hou_ex4_8_ffdl_Ly1_Lu2", FFDLMFAC.hou_4_8(), hou_4_8, 6),
    ("pang_chap8_02_pfdl_L3", PFDLMFAC.pang_8_2(), pang_8_02, 2),
    ("pang_chap8_03_ffdl_Ly1_Lu1", FFDLMFAC.pang_8_3(), pang_8_03, 2),
]


@pytest.mark.parametrize("name, controller, f, first", TRACKING, ids=[c[0] for c in TRACKING])
def test_tracking_on_the_books_plants(name, controller, f, first):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    pang = first == 2
    reference = pang_reference(fx) if pang else hou_reference(fx)
    res = run(controller, ScriptPlant(f), reference, K + 1 if pang else K, first)
    assert not res.diverged[0]
    error = np.abs(res.error[0][first + 50:])
    k = np.arange(1 if pang else first, K + 1)
    published = np.abs(fx["y"][k] - fx["y_star"][k])[50:].mean()
    assert error.mean() <= 1.1 * published, (error.mean(), published)
    assert error.mean() < 0.5 * np.abs(fx["y_star"][k]).mean()  # it tracks: far below the reference's size

