"""Golden runs: step-by-step y, u and phi of reviewed code, and the paper tables.

The fixtures were made by ``tests/make_golden.py`` (provenance in
``tests/fixtures/provenance.json``). A change that moves them must say so in its commit
and regenerate them on purpose.
"""


import golden_cases
import numpy as np
import pandas as pd
import pytest
from paths import FIXTURES

GOLDEN = np.load(FIXTURES / "golden.npz")


@pytest.mark.parametrize("name", sorted(golden_cases.cases()))
def test_closed_loop_run_equals_its_golden_fixture(name):
    signals = golden_cases.run(golden_cases.cases()[name])
    for signal, values in signals.items():
        expected = GOLDEN[f"{name}__{signal}"]
        assert values.shape == expected.shape, signal
        np.testing.assert_allclose(values, expected, rtol=golden_cases.RTOL, atol=golden_cases.ATOL,
                                   equal_nan=True, err_msg=f"{name}: {signal}")


def test_golden_cases_differ_from_each_other():
    # A fixture that two cases share would hide a parameter that is not passed on.
    u = {name: GOLDEN[f"{name}__u"][0] for name in golden_cases.cases()}
    names = sorted(u)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not np.allclose(u[a], u[b]), (a, b)


def test_reproduced_paper_tables_equal_the_golden_tables(tmp_path):
    from toolbox.studies.paper import reproduce

    out = reproduce(out_dir=tmp_path, seeds=100)
    for name in ("table1", "table2"):
        expected = pd.read_csv(FIXTURES / f"paper_{name}.csv")
        got = out.summaries[name][expected.columns]
        assert list(got["controller"]) == list(expected["controller"])
        numeric = [c for c in expected.columns if c != "controller"]
        np.testing.assert_allclose(got[numeric].to_numpy(float), expected[numeric].to_numpy(float),
                                   rtol=golden_cases.RTOL, atol=golden_cases.ATOL, err_msg=name)
