"""Small direct checks of the batched constrained step's pieces
(toolbox/controllers/mfac/qp_batch.py).

``_every`` / ``_any`` reduce a realization's flags over its inputs (one per row);
``_columns`` writes a bound on the columns where it is finite, each realization's row
offset by its own values, or relaxed by its own slack; ``ConstrainedRun`` without channel
counts is the single-channel run.
"""

import math

import cvxpy as cp
import numpy as np

from toolbox.controllers import ConstrainedPredictiveLaw
from toolbox.controllers.mfac.qp_batch import ConstrainedRun, _any, _columns, _every


def test_flags_are_reduced_per_realization_over_its_inputs():
    flags = np.array([[True, False], [True, True], [False, False]])
    np.testing.assert_array_equal(_every(flags), [False, True, False])
    np.testing.assert_array_equal(_any(flags), [True, True, False])
    one = np.array([True, False])  # one input: the flags are already per realization
    assert _every(one) is one and _any(one) is one


def residual(constraints, expr, value):
    """Each constraint's violation at ``expr = value`` (0 where it holds)."""
    expr.value = value
    return [float(np.max(c.violation())) for c in constraints]


def test_a_bound_on_some_columns_is_offset_by_each_rows_own_values():
    x = cp.Variable((2, 3))
    bound = np.array([1.0, math.inf, 2.0])
    offset = np.array([[0.1, 9.0, 0.3], [0.5, 9.0, 0.7]])
    (con,) = _columns(x, "<=", bound, offset)
    assert con.args[0].shape == (2, 2)  # the two finite columns
    # At x = bound - offset (finite columns) the rows hold with equality; 0.01 more breaks them.
    edge = np.array([[0.9, 100.0, 1.7], [0.5, 100.0, 1.3]])
    assert residual([con], x, edge) == [0.0]
    np.testing.assert_allclose(residual([con], x, edge + [[0.0, 0.0, 0.01], [0.0, 0.0, 0.0]]), [0.01], atol=1e-12)


def test_a_bound_on_some_columns_is_relaxed_by_their_slack_only():
    x, s = cp.Variable((2, 3)), cp.Variable((2, 3))
    bound = np.array([math.inf, 1.0, 1.0])
    (con,) = _columns(x, ">=", bound, slack=s)
    s.value = np.array([[5.0, 0.5, 0.0], [5.0, 0.0, 0.25]])
    # Column 0 has no bound (its slack is not read); columns 1 and 2 may go down by their slack.
    holds = np.array([[-50.0, 0.5, 1.0], [-50.0, 1.0, 0.75]])
    assert residual([con], x, holds) == [0.0]
    np.testing.assert_allclose(residual([con], x, holds - [[0.0, 0.1, 0.0], [0.0, 0.0, 0.0]]), [0.1], atol=1e-12)


def test_a_run_without_channel_counts_is_the_single_channel_run():
    """``ConstrainedRun(config, batch, steps)`` takes one output and one input, as the law's ``start``
    without counts: one input per realization, equal to that run's step bit for bit (law (22)
    wants more than ``u_max`` = 0.2 from ``u(t-1)`` = 0 towards ``y*`` = 5: the bound)."""
    law = ConstrainedPredictiveLaw(N=3, Nu=1, u_max=0.2)
    run, started = ConstrainedRun(law, 2, 10), law.start(2, 10)
    assert (run.single, run.ny, run.nu) == (True, 1, 1)
    y, u, y_star = np.zeros((11, 2)), np.zeros((12, 2)), np.full(20, 5.0)
    out = run.step(5, y, y, u, y_star)
    assert out.shape == (2,)
    np.testing.assert_array_equal(out, started.step(5, y, y, u, y_star))
    np.testing.assert_array_equal(out, [0.2, 0.2])


def test_the_dense_problem_of_a_run_has_its_batch_horizons_channels_and_weights():
    """The dense path's problem a run builds: the run's batch, the law's horizons, the plant's two
    outputs and two inputs, and law (22)'s weight per column (``lam`` per input, tiled over the moves)."""
    run = ConstrainedPredictiveLaw(N=4, Nu=2, lam=(0.5, 2.0), u_max=(1.0, 2.0)).start(3, 10, ny=2, nu=2)
    d = run.dense
    assert (d.B, d.N, d.Nu, d.ny, d.nu, d.C) == (3, 4, 2, 2, 2, 4)
    np.testing.assert_array_equal(d.lam, [0.5, 2.0, 0.5, 2.0])
    np.testing.assert_array_equal(d.u_max, [1.0, 2.0])
