"""The partial and full forms with two inputs and two outputs against the MFAC book's
published MIMO code (GNU Octave runs).

The fixtures and their provenance are described in ``tests/fixtures/octave/README.md``
and each program, with its departures from the textbook formulas, in
docs/mimo_reference.md; the plants are those of :mod:`toolbox.plants.book`. Each preset
named after a program holds that program's parameters as its code has them: the
textbook's diagonal-dominance reset of the key block (``reset="dominance"``) and the
spectral norm of that block in the law (``norm="spectral"``).

* Pang's chap8_05 (PFDL, ``L = 2``) and chap8_06 (FFDL, ``Ly = Lu = 1``): toolbox time
  ``t = k + 1``, first step 2, every signal 0 before, reference ``data[m] = yr(m - 1)``.
* Hou and Jin's Example 5.4 (PFDL, ``L = 3``): toolbox time ``t = k``, first step 3, the
  plant's outputs before it ``y(1) = 0``, ``y(2) = [1, 1]`` (``BookExample54Plant``'s
  ``y_before``); the inputs start at rest, so the first update (``ΔU(2) = 0``) leaves
  the estimate as it is in the script and in the toolbox alike.

Closed loop over the fixtures' 300 steps, every output, input and element of the
estimate within 1e-8 of the signal's scale (at least 1). Measured: at most 1e-15
relative on ``y`` and ``u`` for chap8_05 and chap8_06, 6e-15 for Example 5.4; the
estimates within 3.1e-14. The reset fires in these runs (chap8_05: the diagonal test
once, the off-diagonal one 4 times; Example 5.4: 35 times): the rule is what
makes the match, as the test of the Frobenius norm and of the single-channel rule shows.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_reference_code import assert_close, fixture, pang_reference

import toolbox
from toolbox.controllers import FFDLMFAC, PFDLMFAC
from toolbox.plants import ArrayReference, BookExample54Plant, ChannelReference, Chap8MIMOPlant

#: Closed loops within 1e-8 of each signal's scale (at least 1).
RELATIVE = 1e-8

#: fixture: (controller, plant, chap8 time convention, first step)
CASES = {
    "pang_chap8_05_pfdl_mimo_L2": (PFDLMFAC.pang_8_5(), Chap8MIMOPlant(), True, 2),
    "pang_chap8_06_ffdl_mimo_Ly1_Lu1": (FFDLMFAC.pang_8_6(), Chap8MIMOPlant(), True, 2),
    "hou_ex5_4_pfdl_mimo_L3": (PFDLMFAC.hou_5_4(), BookExample54Plant(y0=0, y_before=((0, 0), (1, 1))), False, 3),
}


def _reference(fx, pang):
    """One reference per output from the fixture's ``y_star`` columns, in the toolbox's time."""
    columns = []
    for c in ("y_star1", "y_star2"):
        if pang:
            data = pang_reference({"y_star": fx[c]})
        else:  # row k is y*(k); row 0 is never read, and the law reads one step past the last row
            data = fx[c].copy()
            data[0] = data[1]
            data = np.concatenate([data, data[-1:]])
        columns.append(ArrayReference(data))
    return ChannelReference(tuple(columns))


def _run(name, controller=None):
    law, plant, pang, first = CASES[name]
    fx = fixture(name)
    K = len(fx["k"]) - 2
    scenario = toolbox.Scenario(plant=plant, reference=_reference(fx, pang), network=toolbox.network.Network(),
                                steps=K + 1 if pang else K, first_step=first)
    res = toolbox.simulate(scenario, controller or law, seeds=[0])
    k = np.arange(1, K + 1) if pang else np.arange(first, K + 1)
    return fx, res, k, k + 1 if pang else k  # rows of the fixture, and the same steps in the toolbox's time


def _estimate_columns(law):
    """``{fixture column: (block, i, j)}``: ``phi_ij_l`` is block ``Ly + l`` (lag l of Δu), ``phiy_ij_l`` block l."""
    ly, lu = law.orders
    pairs = [(i, j) for i in range(2) for j in range(2)]
    out = {f"phi_{i + 1}{j + 1}_{lag}": (ly + lag, i, j) for lag in range(1, lu + 1) for i, j in pairs}
    out |= {f"phiy_{i + 1}{j + 1}_{lag}": (lag, i, j) for lag in range(1, ly + 1) for i, j in pairs}
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_mimo_forms_reproduce_the_books_code_closed_loop(name):
    fx, res, rows, t = _run(name)
    for c, signal in enumerate(("1", "2")):
        for what, arr in (("y", res.y), ("u", res.u)):
            assert_close(arr[0, t, c], fx[what + signal][rows], what + signal, atol=RELATIVE)
    columns = _estimate_columns(CASES[name][0].law)
    assert set(columns) <= set(fx), sorted(set(columns) - set(fx))
    for col, (block, i, j) in columns.items():
        assert_close(res.signals[f"phi_{block}"][0, t, i, j], fx[col][rows], col, atol=RELATIVE)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("change", [{"norm": "frobenius"}, {"reset": "vector", "b1": None, "b2": None,
                                                             "alpha": None}], ids=["frobenius", "vector-reset"])
def test_the_codes_norm_and_reset_are_what_makes_the_match(name, change):
    # With the Frobenius norm, or the single-channel rule of the whole stack, the runs part from the code's.
    fx, res, rows, t = _run(name, CASES[name][0].replace(**change))
    assert np.nanmax(np.abs(res.u[0, t] - np.stack([fx["u1"][rows], fx["u2"][rows]], axis=1))) > 1e-3
