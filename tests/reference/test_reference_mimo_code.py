"""CFDL-MFAC with several channels against the MFAC book's published MISO / MIMO code (GNU Octave runs).

The runs in ``tests/fixtures/octave/`` (provenance in the JSON beside each CSV and in
``tests/fixtures/octave/README.md``; the programs and their departures from the textbook
formulas on the *MIMO example code* page) are simulated in closed loop through the
toolbox: the book's plant (:mod:`toolbox.plants.book`), the preset named after the
program, an ideal network, and the run's reference as data. ``y``, ``u`` and the
estimate are compared step by step over the 300 steps of each run.

Time (each fixture's JSON says it in words): the chapter-5 runs' row ``k`` is the
toolbox's time ``t = k``, first step 2, reference ``data[m] = y_star(m)``; the chap8
run's row ``k`` is the toolbox's ``t = k + 1``, first step 2, every signal 0 before,
reference ``data[m] = y_star(m - 1)``.

Example 5.1 starts from the input ``u(1) = [1, 1]``, which the law's first step reads as
``u(t-1)`` and the estimator's second step as ``u(t-2)``: the plant holds it before the
first step (:attr:`~toolbox.plants.Plant.initial_input`).

Tolerance: ``1e-8`` of each signal's largest magnitude (at least 1). The scripts add in
other orders (``norm(du)^2`` against a sum of squares, LAPACK's SVD for the spectral
norm), so steps may differ in their last bits, and 300 closed-loop steps carry that
forward. Measured: at most 4.3e-16 (Example 5.1), 5.6e-16 (5.2) and 4.1e-16 (chap8_04) of the
scale. A wrong norm or reset rule moves ``u`` by 0.09 to 0.34, a ``lam`` 3 % off by 0.03.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from test_reference_code import fixture

import toolbox
from toolbox.controllers import MFAC
from toolbox.errors import TheoremConditionWarning
from toolbox.network import Network
from toolbox.plants import ArrayReference, BookExample51Plant, BookExample52Plant, ChannelReference

RTOL = 1e-8


@dataclasses.dataclass(frozen=True)
class Example51(BookExample51Plant):
    """Example 5.1's plant holding the script's ``u(1) = [1, 1]`` before the first step."""

    @property
    def initial_input(self):
        return (1.0, 1.0)


def _reference(fx, channels, shift):
    """One :class:`ArrayReference` per output: ``data[m] = y_star(m - shift)`` (``data[0]`` never read)."""
    refs = []
    for c in range(channels):
        column = fx[f"y_star{c + 1}"][1:]  # rows k = 1 ...
        refs.append(ArrayReference(np.concatenate([[column[0]] * (1 + shift), column])))
    return refs[0] if channels == 1 else ChannelReference(tuple(refs))


#: fixture: (plant, controller, channels, toolbox time minus the row's k)
CASES = {
    "hou_ex5_1_cfdl_miso": lambda: (Example51(y0=0.5), MFAC.hou_5_1(), 1, 0),
    "hou_ex5_2_cfdl_mimo": lambda: (BookExample52Plant(x0=(0.5, 0, 0.5, 0)), MFAC.hou_5_2(), 2, 0),
    "pang_chap8_04_cfdl_mimo": lambda: (BookExample52Plant(), MFAC.pang_8_4(), 2, 1),
}


def _run(name):
    plant, controller, ny, shift = CASES[name]()
    fx = fixture(name)
    rows = len(fx["k"]) - 1
    steps = rows + shift - 1  # the last row's u needs the reference of the row after it
    scenario = toolbox.Scenario(plant=plant, reference=_reference(fx, ny, shift), network=Network(), steps=steps,
                                first_step=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        res = toolbox.simulate(scenario, controller, seeds=[0])
    return res, fx, shift


def _close(got, expected, what):
    scale = max(1.0, float(np.abs(expected).max()))
    diff = np.abs(got - expected)
    assert np.all(np.isfinite(got)), what
    assert diff.max() <= RTOL * scale, f"{what}: max |diff| {diff.max():.3g} > {RTOL * scale:.3g} at {diff.argmax()}"
    return diff.max() / scale


@pytest.mark.parametrize("name", sorted(CASES))
def test_cfdl_mfac_with_channels_reproduces_the_published_code(name):
    res, fx, shift = _run(name)
    ny, nu = res.y.shape[-1], res.u.shape[-1]
    k = np.arange(2 if shift == 0 else 1, len(fx["k"]) - 1)  # the rows the law computed (the last: its u)
    t = k + shift
    for i in range(ny):
        _close(res.y[0, t, i], fx[f"y{i + 1}"][k], f"y{i + 1}")
    for j in range(nu):
        _close(res.u[0, t, j], fx[f"u{j + 1}"][k], f"u{j + 1}")
        for i in range(ny):
            _close(res.phi[0, t, i, j], fx[f"phi_{i + 1}{j + 1}"][k], f"phi_{i + 1}{j + 1}")
    # not a trivial run: the inputs and the estimate move
    assert min(np.ptp(res.u[0, t, j]) for j in range(nu)) > 0.1
    assert np.abs(res.phi[0, t] - res.phi[0, t[0]]).max() > 0.05


def test_the_chap8_04_run_fires_the_dominance_resets_the_preset_reproduces():
    # the fixture's own record: the off-diagonal test fires at k = 2 ... 11 (docs); the preset resets there too
    res, fx, shift = _run("pang_chap8_04_cfdl_mimo")
    phi0 = np.asarray(MFAC.pang_8_4().law.phi0)
    resets = [k for k in range(2, 12) if np.any(res.phi[0, k + shift] == phi0)]
    assert resets, "no element back at its initial value in the first steps"
