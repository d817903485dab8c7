"""Independent references: published MFAC / MFAPC example code, run under GNU Octave.

The trajectories in ``tests/fixtures/octave/`` were produced by running the published
MATLAB example code unmodified under GNU Octave 7.3.0 (provenance, the repository,
file, commit and sha256 of each script, and what the headless wrapper changed: see
``tests/fixtures/octave/README.md`` and the JSON beside each CSV). Here the same
examples are simulated through the toolbox, with the book's plants written as user
plants, and ``y``, ``u`` and ``phi`` are compared step by step.

Index mapping (derived from each script's loop; see the README):

* Pang chap8 scripts (all signals 0 before k = 1): toolbox ``t = k + 1``,
  ``first_step = 2``, reference ``data[m] = yr(m - 1)``; then ``y_tb(k + 1) = y(k)``,
  ``u_tb(k + 1) = u(k)``, ``phi_tb(k + 1) = phi(k)``.
* Hou & Jin Example 4.1 (nonzero y(1..3), loop from k = 3): toolbox ``t = k``. The
  toolbox holds no nonzero output before its first step, so it starts at ``t = 2``
  with ``y*(3) = 0`` (so that ``u(2) = 0``, as in the script) and the plant hands back
  the script's ``y(3) = 0.5`` and reads the script's ``y(1) = -1``, ``y(2) = 1``.
  The script resets phi to 0.5 at k = 3 (Δu(2) = 0), which is the toolbox's reset to
  ``phi0 = 0.5``; from then on both reset rules coincide.

Tolerance: the scripts evaluate the same equations in another order (e.g.
``((eta (dy - phi du)) du) / (mu + du^2)`` against the toolbox's
``eta du / (mu + du^2) (dy - phi du)``, ``fai^2`` by ``pow``, MFAPC's ``inv(A'A + lam I)``
against ``numpy.linalg.solve``), so each step may differ in the last bits and the
closed loop carries that forward. Measured maxima over these runs: 9e-16 (CFDL, |u| <= 1.7)
and 7.5e-14 (MFAPC, on u, where |u| reaches 53). A closed loop's bound is derived per
fixture and signal (``fixtures/octave_tolerances.json``, written by ``python
tests/make_golden.py --tolerances-only``, see ``golden_sensitivity.py``): 100 times the
largest deviation of the toolbox's own run under relative 1e-15 perturbations of its inputs
and of every step, and at least ``ATOL = 1e-12`` times the signal's largest magnitude (at
least 1). Without a quantizer a plant's rounding reaches the law unchanged, and the PFDL
and FFDL runs of ``test_reference_forms.py`` carry it far enough to need more than the
1e-12 floor (up to 40 times more); the runs here stay on the floor. Every wrong equation
we tried moves these runs by far more (> 1e-3). The open-loop replay of single steps, which
carries nothing forward, is held to 1e-13 on the same scale.
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import paths
import pytest

import toolbox
from toolbox.controllers import MFAC, MFAPC
from toolbox.controllers.mfac.estimation import ARPredictor
from toolbox.plants import ArrayReference, HistoryPlant

FIXTURES = paths.FIXTURES / "octave"
ATOL = 1e-12
TOLERANCES_FILE = FIXTURES.parent / "octave_tolerances.json"


def fixture(name):
    """The fixture's columns, each indexed by the script's k (index 0 is NaN)."""
    path = FIXTURES / f"{name}.csv"
    header = path.read_text().splitlines()[0].split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    assert np.array_equal(data[:, 0], np.arange(1, data.shape[0] + 1))
    return {c: np.concatenate([[np.nan], data[:, i]]) for i, c in enumerate(header)}


def mround(x):
    """MATLAB's round: half away from zero."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


pw, sin, cos = math.pow, math.sin, math.cos  # the C library's, as Octave's


class ScriptPlant(HistoryPlant):
    """A batch-1 plant ``y(t+1) = f(t, Y, U)`` with ``Y(i)``, ``U(i)`` the histories at time i.

    ``initial`` maps times to the script's initial outputs, which the toolbox cannot
    hold before its first step: they are returned when due and read where the
    equation reads them.
    """

    def __init__(self, f, initial=None):
        self.f, self.initial = f, dict(initial or {})

    def step(self, t, y, u):
        if t + 1 in self.initial:
            return np.array([self.initial[t + 1]])

        def Y(i):
            return self.initial[i] if i in self.initial else float(y[i, 0]) if i >= 0 else 0.0

        def U(i):
            return float(u[i, 0]) if i >= 0 else 0.0

        return np.array([self.f(t, Y, U)])


# The plants, in y(t+1) form, as the scripts write them (Hou: t = k; Pang: t = k + 1, so that
# the script's "k <= 500" for y(k) becomes "t <= 500" for y_tb(t+1) = y(t)).
def hou_4_1(k, Y, U):
    if k <= 500:
        return Y(k) / (1 + pw(Y(k), 2)) + pw(U(k), 3)
    a = 1 + mround(k / 500)
    return (Y(k) * Y(k - 1) * Y(k - 2) * U(k - 1) * (Y(k - 2) - 1) + a * U(k)) / (1 + pw(Y(k - 1), 2) + pw(Y(k - 2), 2))


def pang_8_01(t, Y, U):
    if t <= 500:
        return Y(t) / (1 + pw(Y(t), 2)) + pw(U(t), 3)
    return (Y(t) * Y(t - 1) * Y(t - 2) * U(t - 1) * (Y(t - 2) - 1) + U(t)) / (1 + pw(Y(t - 1), 2) + pw(Y(t - 2), 2))


def pang_8_07(t, Y, U):
    if t <= 500:
        s = 0.5 * (Y(t) + Y(t - 1))
        return 2.5 * Y(t) * Y(t - 1) / (1 + pw(Y(t), 2) + pw(Y(t - 1), 2)) + 1.2 * U(t) + 1.4 * U(t - 1) \
            + 0.7 * sin(s) * cos(s)
    return -0.1 * Y(t) - 0.2 * Y(t - 1) - 0.3 * Y(t - 3) + 0.1 * U(t) + 0.02 * U(t - 1) + 0.03 * U(t - 2)


def script_scenario(plant, reference, steps, first_step=2):
    """The script's run as a toolbox scenario: ideal network, the reference as data."""
    return toolbox.Scenario(plant=plant, reference=ArrayReference(reference), network=toolbox.network.Network(),
                            steps=steps, first_step=first_step)


def simulate(name):
    """``y, u, phi`` (realization 0) of the closed-loop case ``name`` of :func:`closed_loop_cases`."""
    scenario, controller = CLOSED_LOOP[name]()
    res = toolbox.simulate(scenario, controller, seeds=[0])
    return res.y[0], res.u[0], res.phi[0]


def pang_reference(fx):
    """``data[m] = yr(m - 1)`` for m >= 2 (data[0], data[1] are never read)."""
    yr = fx["y_star"][1:]
    return np.concatenate([[yr[0], yr[0]], yr])


def assert_close(got, expected, what, atol=ATOL, tolerance=None):
    """``|got - expected| <= atol * max(1, max |expected|)`` at every step, or ``<= tolerance``
    if one is given (a closed loop's derived tolerance, :func:`derived_tolerance`)."""
    diff = np.abs(got - expected)
    assert np.all(np.isfinite(got)), what
    bound = atol * max(1.0, float(np.abs(expected).max())) if tolerance is None else tolerance
    assert diff.max() <= bound, f"{what}: max |diff| {diff.max():.3g} > {bound:.3g} at index {int(diff.argmax())}"


@functools.cache
def _tolerances():
    # Read when first needed: the script that writes the file imports this module.
    return json.loads(TOLERANCES_FILE.read_text())


def derived_tolerance(name, signal):
    """The tolerance of a closed-loop comparison, from ``fixtures/octave_tolerances.json``."""
    return _tolerances()["cases"][name][signal]["tolerance"]


# --------------------------------------------------------------------------- Pang chap8_01 (CFDL-MFAC)
PANG_01 = dict(eta=1.0, mu=1.0, rho=0.6, lam=1.0, eps=1e-5, phi0=0.5)


def _pang_chap8_01():
    fx = fixture("pang_chap8_01_cfdl")
    K = len(fx["k"]) - 2  # rows k = 1 .. K + 1 (yr(K + 1) is read at k = K)
    return script_scenario(ScriptPlant(pang_8_01), pang_reference(fx), K + 1), MFAC(**PANG_01)


def test_pang_chap8_01_cfdl_mfac_closed_loop():
    name = "pang_chap8_01_cfdl"
    fx = fixture(name)
    K = len(fx["k"]) - 2
    y, u, phi = simulate(name)
    k = np.arange(1, K + 1)
    assert_close(y[k + 1], fx["y"][k], "y", tolerance=derived_tolerance(name, "y"))
    assert_close(u[k + 1], fx["u"][k], "u", tolerance=derived_tolerance(name, "u"))
    assert_close(phi[k + 1], fx["phi"][k], "phi", tolerance=derived_tolerance(name, "phi"))
    assert np.ptp(u[k + 1]) > 0.5 and np.any(k[fx["phi"][k] != PANG_01["phi0"]])  # not a trivial run


# --------------------------------------------------------------------------- Pang chap8_07 (CFDL-MFAPC)
PANG_07 = dict(N=5, Nu=2, n_p=3, eta=1.0, mu=2.0, rho=0.3, lam=0.01, delta=1.0, eps=1e-5, M=10.0, phi0=2.0,
               theta0=(1.0, 1.0, 1.0))


def _pang_chap8_07():
    fx = fixture("pang_chap8_07_cfdl_mfapc")
    K = len(fx["k"]) - 6  # rows k = 1 .. K + 5 (yr(K + 1 .. K + 5) are read at k = K)
    return script_scenario(ScriptPlant(pang_8_07), pang_reference(fx), K + 1), MFAPC(**PANG_07)


def test_pang_chap8_07_cfdl_mfapc_closed_loop():
    name = "pang_chap8_07_cfdl_mfapc"
    fx = fixture(name)
    K = len(fx["k"]) - 6
    y, u, phi = simulate(name)
    k = np.arange(1, K + 1)
    assert_close(y[k + 1], fx["y"][k], "y", tolerance=derived_tolerance(name, "y"))
    assert_close(u[k + 1], fx["u"][k], "u", tolerance=derived_tolerance(name, "u"))
    assert_close(phi[k + 1], fx["phi"][k], "phi", tolerance=derived_tolerance(name, "phi"))


def test_pang_chap8_07_theta_recursion_from_the_scripts_phi():
    # (18)-(19) fed the script's phi(1), phi(2), ...: theta(k) equals the script's, column by column
    fx = fixture("pang_chap8_07_cfdl_mfapc")
    ar = ARPredictor(1, n_p=3, delta=1.0, M=10.0, theta0=(1.0, 1.0, 1.0), phi0=2.0, eps=1e-5)
    K = len(fx["k"]) - 1
    theta = np.empty((K, 3))
    for k in range(1, K + 1):
        ar.update(np.array([fx["phi"][k]]))
        theta[k - 1] = ar.theta[0]
    expected = np.stack([fx[f"theta_{i}"][1:] for i in (1, 2, 3)], axis=1)
    assert_close(theta, expected, "theta")
    assert np.ptp(expected[:, 0]) > 0.1


# --------------------------------------------------------------------------- Hou & Jin Example 4.1 (CFDL-MFAC)
def _hou_example_4_1(name, lam):
    fx = fixture(name)
    K = len(fx["k"]) - 2  # rows k = 1 .. K + 1 (yd(K + 1) is read at k = K)
    reference = fx["y_star"].copy()
    reference[0] = reference[1]
    reference[3] = 0.0  # = y_tb(2), so that u(2) = 0 as in the script (see the module docs)
    plant = ScriptPlant(hou_4_1, initial={1: -1.0, 2: 1.0, 3: 0.5})
    return script_scenario(plant, reference, K), MFAC(eta=1.0, mu=1.0, rho=0.6, lam=lam, eps=1e-5, phi0=0.5)


@pytest.mark.parametrize("name", ["hou_ex4_1_cfdl_lambda0.1", "hou_ex4_1_cfdl_lambda2"])
def test_hou_example_4_1_cfdl_mfac_closed_loop(name):
    fx = fixture(name)
    K = len(fx["k"]) - 2
    y, u, phi = simulate(name)
    k = np.arange(3, K + 1)
    assert_close(y[k], fx["y"][k], "y", tolerance=derived_tolerance(name, "y"))
    assert_close(u[k], fx["u"][k], "u", tolerance=derived_tolerance(name, "u"))
    assert_close(phi[k], fx["phi"][k], "phi", tolerance=derived_tolerance(name, "phi"))
    assert K > 550  # covers the reference change at 300 and the plant's at 500


def closed_loop_cases():
    """This module's closed-loop comparisons: ``{fixture name: (scenario, controller)}``.

    ``golden_sensitivity.octave_sensitivity`` runs them perturbed to derive their
    tolerances (``fixtures/octave_tolerances.json``).
    """
    return {name: build() for name, build in CLOSED_LOOP.items()}


CLOSED_LOOP = {
    "pang_chap8_01_cfdl": _pang_chap8_01,
    "pang_chap8_07_cfdl_mfapc": _pang_chap8_07,
    "hou_ex4_1_cfdl_lambda0.1": lambda: _hou_example_4_1("hou_ex4_1_cfdl_lambda0.1", 0.1),
    "hou_ex4_1_cfdl_lambda2": lambda: _hou_example_4_1("hou_ex4_1_cfdl_lambda2", 2.0),
}


# --------------------------------------------------------------------------- one step at a time
@pytest.mark.parametrize("name, controller", [
    ("pang_chap8_01_cfdl", MFAC(**PANG_01)),
    ("pang_chap8_07_cfdl_mfapc", MFAPC(**PANG_07)),
])
def test_the_law_replays_the_scripts_steps(name, controller):
    # Open loop: the toolbox law is handed the script's own y and u histories, step by
    # step, so each u(k) and phi(k) is compared without closed-loop amplification.
    fx = fixture(name)
    K = len(fx["k"]) - 1 - controller.horizon
    steps = K + 1
    y_hat = np.zeros((steps + 1, 1))
    y_hat[2:, 0] = fx["y"][1 : K + 1]  # y_tb(k + 1) = y(k)
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.zeros((steps + 2, 1))
    reference = pang_reference(fx)
    run = controller.start(1, steps)
    got = np.full(steps + 1, np.nan)
    for t in range(2, steps + 1):
        got[t] = run.step(t, y_hat, dy_hat, u, reference)[0]
        u[t] = fx["u"][t - 1]  # the law sees the script's input, not its own
    k = np.arange(1, K + 1)
    assert_close(got[k + 1], fx["u"][k], "u", atol=1e-13)
    assert_close(run.phi_log[k + 1, 0], fx["phi"][k], "phi", atol=1e-13)
