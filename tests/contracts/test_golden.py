"""Golden runs: step-by-step y, u and phi of reviewed code, and the paper tables.

The fixtures were made by ``tests/make_golden.py`` (provenance in
``tests/fixtures/provenance.json``). A change that moves them must say so in its commit
and regenerate them on purpose.

The fixtures are compared at tolerances measured, not assumed
(``tests/fixtures/golden_tolerances.json``, written by ``make_golden.py
--tolerances-only``, see ``golden_sensitivity.py``): each case is run again with its
inputs, and every step's received output, increment, input and plant output, perturbed
by a relative 1e-15, and each signal's tolerance is 100 times the largest deviation that
caused, and at least 4 ulps of the signal's largest magnitude. A fixed 1e-12 was a habit,
not a measurement: a 1000-step run with a linear solve per step moves by more than that
from one machine's rounding to another's, and the cases' sensitivities differ by eight
orders of magnitude (an MFAC run behind the plain quantizer turns a 1e-15 change into
5e-7 of its scale), so no single number fits them all.
"""

import dataclasses
import json
import warnings

import golden_cases
import numpy as np
import pandas as pd
import pytest
from paths import FIXTURES

from toolbox.controllers import Law, LawRun
from toolbox.errors import TheoremConditionWarning

GOLDEN = np.load(FIXTURES / "golden.npz")
TOLERANCES = json.loads((FIXTURES / "golden_tolerances.json").read_text())


def _tolerance(name: str, signal: str) -> float:
    return TOLERANCES["cases"][name][signal]["tolerance"]


def _excess(signals: dict, name: str) -> dict:
    """``{signal: largest |run - fixture| / tolerance}`` (NaN where the NaN patterns differ)."""
    out = {}
    for signal, values in signals.items():
        expected = GOLDEN[f"{name}__{signal}"]
        if values.shape != expected.shape or not np.array_equal(np.isnan(values), np.isnan(expected)):
            out[signal] = np.inf
            continue
        out[signal] = float(np.nanmax(np.abs(values - expected), initial=0.0)) / _tolerance(name, signal)
    return out


def test_tolerances_cover_every_case_and_signal():
    assert sorted(TOLERANCES["cases"]) == sorted(golden_cases.cases())
    for name, signals in TOLERANCES["cases"].items():
        assert sorted(signals) == sorted(golden_cases.SIGNALS), name
    entries = [(name, signal, entry) for name, signals in TOLERANCES["cases"].items()
               for signal, entry in signals.items()]
    entries += [(f"{table}: {row}", column, entry) for table, rows in TOLERANCES["paper_tables"].items()
                for row, columns in rows.items() for column, entry in columns.items()]
    for where, what, entry in entries:
        # The file's own arithmetic: tolerance = max(factor * sensitivity, floor), a finite bound.
        assert entry["tolerance"] == max(entry["factor"] * entry["sensitivity"], entry["floor"]), (where, what)
        assert 0 < entry["tolerance"] < np.inf, (where, what)


@pytest.mark.parametrize("name", sorted(golden_cases.cases()))
def test_closed_loop_run_equals_its_golden_fixture(name):
    signals = golden_cases.run(golden_cases.cases()[name])
    for signal, values in signals.items():
        expected = GOLDEN[f"{name}__{signal}"]
        assert values.shape == expected.shape, signal
        np.testing.assert_allclose(values, expected, rtol=0, atol=_tolerance(name, signal),
                                   equal_nan=True, err_msg=f"{name}: {signal}")


def test_golden_cases_differ_from_each_other():
    # A fixture that two cases share would hide a parameter that is not passed on.
    u = {name: GOLDEN[f"{name}__u"][0] for name in golden_cases.cases()}
    names = sorted(u)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not np.allclose(u[a], u[b]), (a, b)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _EarlyReference(Law):
    """``inner`` reading the reference one step early: ``y*(t)`` where it reads ``y*(t+1)``."""

    inner: Law

    @property
    def horizon(self) -> int:
        return self.inner.horizon

    def start(self, batch, steps):
        return _EarlyReferenceRun(self.inner.start(batch, steps))


class _EarlyReferenceRun(LawRun):
    def __init__(self, inner):
        self.inner, self.shifted, self.source = inner, None, None

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        if self.source is not y_star:  # once per run: the law may cache on the array it is given
            self.shifted, self.source = np.concatenate([y_star[:1], y_star[:-1]]), y_star
        return self.inner.step(t, y_hat, dy_hat, u, self.shifted, arrived)

    def signals(self):
        return self.inner.signals()


def _mutants(controller):
    """Wrong versions of a golden case's law, as a reviewer could have missed them."""
    law = controller.law
    out = {
        "reference read one step early": dataclasses.replace(controller, law=_EarlyReference(inner=law)),
        "eta * 0.999": controller.replace(eta=law.eta * 0.999),
        "reset threshold eps * 10": controller.replace(eps=law.eps * 10),
    }
    if law.rho != 1.0:  # with rho = 1 leaving it out changes nothing
        out["rho left out"] = controller.replace(rho=1.0)
    return out


def test_tolerances_are_tight_enough_to_catch_wrong_math():
    # Tolerances derived from the sensitivity must still fail a run of wrong math: each of
    # these changes of the law must move every case it applies to past its tolerance in
    # at least one signal.
    caught = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        for name, (scenario, controller, seeds) in golden_cases.cases().items():
            for mutation, mutant in _mutants(controller).items():
                excess = _excess(golden_cases.run((scenario, mutant, seeds)), name)
                caught[name, mutation] = max(excess.values())
    missed = {key: ratio for key, ratio in caught.items() if not ratio > 1.0}
    assert not missed, f"wrong math within the golden tolerance (deviation / tolerance): {missed}"


def test_reproduced_paper_tables_equal_the_golden_tables(tmp_path):
    from toolbox.studies.paper import reproduce

    out = reproduce(out_dir=tmp_path, seeds=100)
    for name in ("table1", "table2"):
        expected = pd.read_csv(FIXTURES / f"paper_{name}.csv")
        got = out.summaries[name][expected.columns]
        assert list(got["controller"]) == list(expected["controller"])
        tolerances = TOLERANCES["paper_tables"][name]
        assert sorted(tolerances) == sorted(expected["controller"]), name
        numeric = [c for c in expected.columns if c != "controller"]
        for i, row in enumerate(expected["controller"]):
            assert sorted(tolerances[row]) == sorted(numeric), (name, row)
            for column in numeric:
                np.testing.assert_allclose(got[column].iloc[i], expected[column].iloc[i], rtol=0,
                                           atol=tolerances[row][column]["tolerance"],
                                           err_msg=f"{name}: {row}, {column}")
