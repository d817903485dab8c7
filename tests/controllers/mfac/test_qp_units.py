"""Small direct checks of the constrained step's cvxpy problem (toolbox/controllers/mfac/qp.py).

The channel counts are refused by name; a bound on some inputs only is measured from
each input's own ``u(t-1)`` (the rows left are offset by their inputs' previous values);
the law's cvxpy path starts a run with the plant's channel counts.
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
])
def test_channel_counts_are_refused_with_their_whole_message(kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        PredictiveQP(3, 1, 1.0, **kw)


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
