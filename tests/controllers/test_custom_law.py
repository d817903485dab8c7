"""A law of one's own built from the data-driven parts, without the stale-data options.

The shipped laws all mix in StaleDataOptions, which defines ``acts_on_stale_data``; a
law that does not (the extension contract of toolbox.controllers.mfac.law) must get a
run that neither asks for nor keeps the arrival history.
"""

import dataclasses

import numpy as np

from toolbox.controllers import DataDrivenRun, EstimatorLaw, OutputLimits


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProportionalLaw(OutputLimits, EstimatorLaw):
    """u(t) = u(t-1) + rho * (y*(t+1) - y_hat(t)) / phi(t): a toy law, no stale-data options."""

    def start(self, batch, steps):
        return ProportionalRun(self, batch, steps)


class ProportionalRun(DataDrivenRun):
    def increment(self, t, phi, y_hat_t, y_star):
        return (y_star[t + 1] - y_hat_t) / phi


def test_a_law_without_stale_data_options_runs_without_the_arrival_history():
    law = ProportionalLaw(eta=0.5, mu=1.0, eps=1e-6, phi0=2.0, rho=0.5)
    run = law.start(1, 4)
    assert run.acts_on_stale_data is False
    y_hat = np.array([[0.0], [0.0], [1.0], [0.0], [0.0]])
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.array([[0.0], [0.5], [0.0], [0.0], [0.0]])
    y_star = np.full(6, 3.0)
    u_t = run.step(2, y_hat, dy_hat, u, y_star)  # no arrived=: not needed
    # (16) with phi(1) = 2, du = u(1) - u(0) = 0.5, dy = 1: phi = 2 + 0.5*0.5/1.25*(1 - 1) = 2
    np.testing.assert_array_equal(run.phi_log[2], [2.0])
    np.testing.assert_array_equal(u_t, [0.5 + 0.5 * (3.0 - 1.0) / 2.0])  # u(1) + rho * (y* - y_hat) / phi


@dataclasses.dataclass(frozen=True, kw_only=True)
class UnlimitedLaw(EstimatorLaw):
    """A law without OutputLimits (no u_min, u_max, rho): its run has its own step."""

    def start(self, batch, steps):
        return UnlimitedRun(self, batch, steps)


class UnlimitedRun(DataDrivenRun):
    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        phi = self.estimate(t, dy_hat, u)
        return u[t - 1] + (y_star[t + 1] - y_hat[t]) / phi


def test_a_law_without_output_limits_starts_a_run_that_reads_no_limits():
    run = UnlimitedLaw(phi0=2.0).start(1, 4)
    y_hat = np.zeros((5, 1))
    u = np.zeros((5, 1))
    u_t = run.step(2, y_hat, np.zeros((5, 1)), u, np.full(6, 3.0))
    np.testing.assert_array_equal(u_t, [1.5])  # phi stays 2 (no input change): 0 + 3 / 2
