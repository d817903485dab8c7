"""Constraint metrics worked by hand: both bounds, the tolerance on either side, NaN
rows, infinite bounds, and the exact errors.

test_qp.py's check uses one upper-bound case; these cover the lower bound, a value
exactly at ``bound -/+ tol``, a row with NaN next to a clean row, and the validation
(the accepted bounds, the whole messages). The values are dyadic, so every comparison
below is exact and tells ``<=`` from ``<``.
"""

import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.metrics import constraint_metrics, fallback_counts


def test_lower_bound_and_du_bound_by_hand():
    # u_min = -1, u_max = 1, du_max = 0.625, tol = 0.125 (at: u <= -0.875 or |du| >= 0.5); t = 1..5:
    #   u = -0.25, -0.5 (inside, |du| = 0.25)
    #       -0.875 (= u_min + tol: at by u alone, |du| = 0.375)
    #       -1.5   (below u_min by 0.5: the one violation; |du| = 0.625 = du_max: not beyond it)
    #       -1.0   (= u_min: at, excess 0)
    u = np.array([[0.0, -0.25, -0.5, -0.875, -1.5, -1.0]])
    m = constraint_metrics(u, u_min=-1.0, u_max=1.0, du_max=0.625, tol=0.125)
    assert m["time_at_bound"][0] == 3 / 5
    assert m["violations"][0] == 1.0 and m["violations"].dtype == np.float64
    assert m["max_violation"][0] == 0.5


def test_tolerance_is_inclusive_at_and_exclusive_beyond():
    # u = u_max - tol counts as at the bound; an excess of exactly tol is not a violation
    u = np.array([[0.0, 0.875], [0.0, 1.125]])
    m = constraint_metrics(u, u_min=-1.0, u_max=1.0, tol=0.125)
    np.testing.assert_array_equal(m["time_at_bound"], [1.0, 1.0])
    np.testing.assert_array_equal(m["violations"], [0.0, 0.0])
    np.testing.assert_array_equal(m["max_violation"], [0.0, 0.125])
    m = constraint_metrics(np.array([[0.0, 0.5]]), du_max=0.625, tol=0.125)  # |du| = du_max - tol
    assert m["time_at_bound"][0] == 1.0


def test_a_nan_row_is_nan_and_the_other_rows_are_kept():
    u = np.array([[0.0, 2.0, np.nan, 0.0], [0.0, 2.0, 0.0, 0.0]])
    m = constraint_metrics(u, u_min=-1.0, u_max=1.0)
    for v in m.values():
        assert np.isnan(v[0])
    assert m["violations"][1] == 1.0 and m["max_violation"][1] == 1.0 and m["time_at_bound"][1] == 1 / 3


def test_no_bounds_and_the_shortest_run():
    m = constraint_metrics(np.array([[0.0, 5.0]]))  # T = 1 is allowed; infinite bounds never bind
    assert (m["time_at_bound"][0], m["violations"][0], m["max_violation"][0]) == (0.0, 0.0, 0.0)
    m = constraint_metrics([[0, 3]], u_max=2)  # lists of ints are read as floats
    assert m["max_violation"][0] == 1.0 and m["max_violation"].dtype == np.float64


@pytest.mark.parametrize("u, kw, message", [
    (np.zeros((1, 3)), dict(u_min=float("nan")), "invalid u_min=nan: expected a finite real number"),
    (np.zeros((1, 3)), dict(u_max=float("nan")), "invalid u_max=nan: expected a finite real number"),
    (np.zeros((1, 3)), dict(du_max=0.0), "invalid du_max=0.0: expected > 0"),
    (np.zeros((1, 3)), dict(tol=-1.0), "invalid tol=-1.0: expected >= 0"),
    (np.zeros((1, 3)), dict(u_min=1.0, u_max=1.0), "invalid u_min=1.0: expected < u_max = 1.0"),
    (np.zeros(3), {}, "invalid u=(3,): expected an array of shape (B, T + 1) with T >= 1"),
    (np.zeros((1, 1)), {}, "invalid u=(1, 1): expected an array of shape (B, T + 1) with T >= 1"),
    (np.zeros((2, 2, 2)), {}, "invalid u=(2, 2, 2): expected an array of shape (B, T + 1) with T >= 1"),
])
def test_invalid_arguments_are_rejected_with_their_exact_message(u, kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        constraint_metrics(u, **kw)


def test_constraint_table_has_one_row_per_realization(short_paper):
    import dataclasses

    import toolbox
    from toolbox.controllers import IMFAPC
    from toolbox.metrics import constraint_table

    res = toolbox.simulate(dataclasses.replace(short_paper, steps=40), IMFAPC.paper(), seeds=[3, 4])
    t = constraint_table(res, u_min=-4.0, u_max=4.0, du_max=1.0)
    assert t.columns.tolist() == ["controller", "seed", "time_at_bound", "violations", "max_violation"]
    assert t["controller"].tolist() == ["IMFAPC", "IMFAPC"] and t["seed"].tolist() == [3, 4]
    direct = constraint_metrics(res.u, u_min=-4.0, u_max=4.0, du_max=1.0)
    for name, values in direct.items():
        np.testing.assert_array_equal(t[name].to_numpy(), values)


def test_fallback_counts_count_every_step_that_was_not_the_solution_as_it_was():
    import types

    from toolbox.controllers.solvers import Fallback

    fb = np.array([[Fallback.NONE, Fallback.PROJECTED, Fallback.PLAN, Fallback.NONE, Fallback.LAW, Fallback.HOLD],
                   [Fallback.NONE] * 6])
    counts = fallback_counts(types.SimpleNamespace(signals={"fallback": fb}, seeds=[3, 4]))
    assert counts.dtype == float and counts.tolist() == [4.0, 0.0]
    none = fallback_counts(types.SimpleNamespace(signals={"phi": fb}, seeds=[3, 4, 5]))  # no optimizer
    assert none.shape == (3,) and np.isnan(none).all()
