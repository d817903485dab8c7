"""MFAC reads y*(t+1) at odd steps too.

The hand-worked MFAC step in test_hand_worked.py is at t = 4, where ``t | 1 == t + 1``:
an index ``y_star[t | 1]`` (reading y*(t) at every odd t) passes it and the selected
golden runs. This step is at t = 3, where y*(3) and y*(4) differ.
"""

import numpy as np

from toolbox.controllers import MFACLaw


def test_mfac_step_at_an_odd_time_reads_the_next_reference_sample():
    # t = 3, a fresh run (phi(2) = phi0 = 2); u(1) = 0.25, u(2) = 1, dy_hat(3) = -1, y_hat(3) = 1.
    # (16): du = 0.75, phi(3) = 2 + 0.5 * 0.75 / (0.75 + 0.5625) * (-1 - 2 * 0.75) = 2 - 5/7 = 9/7.
    # MFAC: u(3) = u(2) + rho * phi / (lam + phi^2) * (y*(4) - y_hat(3))
    #            = 1 + 0.5 * (9/7) / (1.75 + 81/49) * (7 - 1) = 1 + 756/667 = 1423/667.
    # With y*(3) = 2 in place of y*(4) = 7 it would be 1 + 126/667.
    law = MFACLaw(eta=0.5, mu=0.75, lam=1.75, eps=1e-3, phi0=2.0, rho=0.5)
    steps = 8
    y_hat = np.zeros((steps + 1, 1))
    dy_hat = np.zeros((steps + 1, 1))
    u = np.zeros((steps + 2, 1))
    y_hat[1:4, 0] = [0.0, 2.0, 1.0]
    dy_hat[1:4, 0] = [0.0, 2.0, -1.0]
    u[1:3, 0] = [0.25, 1.0]
    y_star = np.array([0.0, 0.0, 0.0, 2.0, 7.0, 8.0, 10.0, 16.0, 20.0, 20.0, 20.0])
    run = law.start(1, steps)
    u_t = run.step(3, y_hat, dy_hat, u, y_star)
    np.testing.assert_allclose(run.phi_log[3], [9 / 7], rtol=1e-15)
    np.testing.assert_allclose(u_t, [1423 / 667], rtol=1e-14)
