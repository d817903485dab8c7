"""The gated estimator with Nu > 1: the AR predictor of law (22) advances only where
the packet arrived.

test_stale.py checks the gated PPD estimate (Nu = 1); with Nu > 1 the AR predictor
(18)-(21) is further estimator state that ``gate_estimator=True`` must freeze at a
stale step. Catches ``predictor.update(phi, where=self.advancing)`` with the gate
dropped: the predictor's theta and history are compared bit for bit, row by row,
across one lost packet.
"""

import numpy as np

from toolbox.controllers import PAPER_PARAMETERS, PredictiveLaw


def test_ar_predictor_is_frozen_in_the_rows_whose_packet_was_lost():
    law = PredictiveLaw(**(PAPER_PARAMETERS | {"Nu": 3, "gate_estimator": True}))
    steps = 8
    run = law.start(2, steps)
    t_axis = np.arange(steps + 1)
    y_hat = np.column_stack([0.3 * t_axis, 0.25 * t_axis]).astype(float)
    dy_hat = np.vstack([np.zeros(2), np.diff(y_hat, axis=0)])
    u = np.zeros((steps + 1, 2))
    y_star = np.full(steps + 1 + law.N, 5.0)
    arrived = np.ones((steps + 1, 2), dtype=bool)
    arrived[5, 1] = False  # row 1 loses the packet of t = 5
    for t in range(2, 5):
        u[t] = run.step(t, y_hat, dy_hat, u, y_star, arrived=arrived)
    theta, history = run.predictor.theta.copy(), run.predictor.history.copy()
    u[5] = run.step(5, y_hat, dy_hat, u, y_star, arrived=arrived)
    # row 1 (lost): theta(5) = theta(4) and the history of PPDs unchanged, bit for bit
    np.testing.assert_array_equal(run.predictor.theta[1], theta[1])
    np.testing.assert_array_equal(run.predictor.history[1], history[1])
    # row 0 (arrived): phi(5) shifted into the history, theta moved by (18)-(19)
    np.testing.assert_array_equal(run.predictor.history[0], [run.phi_log[5, 0], *history[0, :-1]])
    assert not np.array_equal(run.predictor.theta[0], theta[0])
