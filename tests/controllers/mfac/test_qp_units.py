"""Small direct checks of the constrained step's cvxpy problem (toolbox/controllers/mfac/qp.py).

The problem's own arguments are refused with their whole messages; a bound on some inputs
only is measured from each input's own ``u(t-1)`` (the rows left are offset by their inputs'
previous values), and a soft bound on some outputs only relaxed by each output's own slack
from its own ``y_hat(t)``; the law builds its QP, bounds and run for the plant's channel
counts (one channel by default).
"""

import math
import re

import numpy as np
import pytest

from toolbox.controllers import ConstrainedIMFAPC
from toolbox.controllers.mfac.qp import PredictiveQP
from toolbox.errors import ParameterError

#: Clarabel's default tolerances leave the move within about 1e-8 of the optimum here.
MOVE_TOL = 1e-6


@pytest.mark.parametrize("kw, message", [
    ({"ny": 0}, "invalid ny=0: expected an integer >= 1"),
    ({"nu": 0}, "invalid nu=0: expected an integer >= 1"),
    ({"N": 0}, "invalid N=0: expected an integer >= 1"),
    ({"Nu": 0}, "invalid Nu=0: expected an integer in [1, 3]"),
    ({"Nu": 4}, "invalid Nu=4: expected an integer in [1, 3]"),
    ({"lam": 0.0}, "invalid lam=0.0: expected > 0"),
    ({"lam": (1.0, 2.0, 3.0), "nu": 2},
     "invalid lam=(1.0, 2.0, 3.0): expected a real number or a sequence of 2 (one per input), shape (2,); "
     "got shape (3,)"),
    ({"slack_weight": 0.0}, "invalid slack_weight=0.0: expected > 0"),
    ({"solver": "SCS"}, "invalid solver='SCS': expected one of 'CLARABEL', 'OSQP'"),
    ({"max_iter": 0}, "invalid max_iter=0: expected an integer >= 1"),
], ids=["ny", "nu", "N", "Nu-0", "Nu-above-N", "lam", "lam-length", "slack_weight", "solver", "max_iter"])
def test_arguments_are_refused_with_their_whole_message(kw, message):
    """Each refusal of the QP's own arguments, whole: the channel counts, the horizons
    (``Nu`` in ``[1, N]``), ``lam > 0`` (open at 0) and one per input, ``slack_weight > 0``
    (open at 0), the solver's choices and ``max_iter >= 1``."""
    args = {"N": 3, "Nu": 1, "lam": 1.0} | kw
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        PredictiveQP(args.pop("N"), args.pop("Nu"), args.pop("lam"), **args)


def test_a_bound_on_one_input_counts_from_that_inputs_previous_value():
    """u_max = 0.3 on input 0 only, u(t-1) = (0.1, -0.4): input 0 may move 0.2 up; input 1,
    unbounded, takes its unconstrained move (the problem is decoupled: G1 diagonal)."""
    N, G = 2, np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    E = np.array([4.0, 2.0, 4.0, 2.0])
    qp = PredictiveQP(N, 1, 1.0, ny=2, nu=2, u_max=(0.3, math.inf))
    res = qp.solve(G, E, (0.1, -0.4))
    # Input 1 alone: minimise 2 (2 - du)^2 + du^2, so du = 4/3.
    np.testing.assert_allclose(res.du, [0.2, 4.0 / 3.0], rtol=0, atol=MOVE_TOL)
    assert [c.size for c in qp.problem.constraints] == [1]  # the one finite row


def test_the_cvxpy_path_starts_a_run_with_the_plants_channels():
    law = ConstrainedIMFAPC.paper(qp_path="cvxpy", u_min=-1.0, u_max=1.0).law
    run = law.start(3, 10, 2, 2)
    assert (run.batch, run.ny, run.nu) == (3, 2, 2)


def test_a_soft_bound_on_one_output_each_side_by_hand():
    """N = Nu = 1, two outputs, two inputs, ``G1 = I``, ``lam = 1``, slack weight 2:
    ``y_max = 0.5`` on output 0 only, ``y_min = -0.5`` on output 1 only, from
    ``y_hat(t) = (0.2, -0.3)`` with ``E = (4, -4)``. Each input then minimises
    ``(e - du)^2 + du^2 + 2 s`` alone; where its bound binds with ``s > 0`` the stationary
    point is ``du = (e -+ 1) / 2``: ``1.5`` (predicted 1.7, slack 1.2) and ``-1.5`` (predicted
    -1.8, slack 1.3), total slack 2.5; unbounded, each would move ``e / 2 = +-2``. Only the
    finite side of each output gets rows, each with its own output's slack and ``y_hat``."""
    G, E = np.eye(2), np.array([4.0, -4.0])
    qp = PredictiveQP(1, 1, 1.0, ny=2, nu=2, y_max=(0.5, math.inf), y_min=(-math.inf, -0.5), slack_weight=2.0)
    res = qp.solve(G, E, (0.0, 0.0), (0.2, -0.3))
    assert res.solved
    np.testing.assert_allclose(res.du, [1.5, -1.5], rtol=0, atol=MOVE_TOL)
    assert res.slack == pytest.approx(2.5, abs=MOVE_TOL)
    assert [c.size for c in qp.problem.constraints] == [1, 1]  # one row per finite side


def test_the_law_builds_its_qp_for_the_channels_it_is_given():
    """``law.qp()`` is the single-channel problem (``ny = nu = 1``); ``law.qp(2, 3)`` has two
    outputs and three inputs: its Parameter holds ``G1`` (``N ny × Nu nu``), ``E``,
    ``u(t-1)`` and ``y_hat(t)``, and ``ΔU`` the ``Nu nu`` moves."""
    law = ConstrainedIMFAPC.paper(qp_path="cvxpy", Nu=2, y_max=5.0).law
    one = law.qp()
    assert (one.ny, one.nu) == (1, 1) and one.theta.size == 5 * 2 + 5 + 1 + 1
    qp = law.qp(2, 3)
    R, C = 5 * 2, 2 * 3
    assert (qp.ny, qp.nu) == (2, 3) and qp.theta.size == R * C + R + 3 + 2 and qp.du.size == C


def test_the_laws_bounds_and_runs_default_to_one_channel():
    """``channel_bounds()`` expands the bounds to one input and one output, ``(1,)`` each;
    ``channel_bounds(2, 3)`` to three inputs and two outputs. A run started without counts
    (either QP path) has one output and one input."""
    law = ConstrainedIMFAPC.paper(u_min=-1.0, u_max=2.0, du_max=0.5).law
    b = law.channel_bounds()
    assert [getattr(b, k).shape for k in ("u_min", "u_max", "du_max", "y_min", "y_max")] == [(1,)] * 5
    b = law.channel_bounds(2, 3)
    assert [getattr(b, k).shape for k in ("u_min", "u_max", "du_max", "y_min", "y_max")] == [(3,)] * 3 + [(2,)] * 2
    np.testing.assert_array_equal(b.u_max, [2.0, 2.0, 2.0])
    for path in ("dense", "cvxpy"):
        run = ConstrainedIMFAPC.paper(qp_path=path, u_max=2.0).law.start(2, 5)
        assert (run.batch, run.ny, run.nu) == (2, 1, 1)
