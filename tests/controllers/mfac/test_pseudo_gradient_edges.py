"""The stacked pseudo-gradient estimator's diagonal-dominance reset exactly at its bounds
(toolbox/controllers/mfac/pseudo_gradient.py).

The rule keeps a diagonal element in the closed interval ``[b2, alpha b2]`` and an off-diagonal
one with ``|phi_ij| <= b1``; it resets outside. The bounds are powers of two (b1 = 0.5,
b2 = 0.25, alpha b2 = 2), so an element set exactly on a bound is exactly on it, and an update
with no regressor (ΔH = 0) leaves the estimate as it was set: the only change is the reset.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.mfac.pseudo_gradient import PseudoGradientEstimator

# m = 2, one lag (key block 0); every element of phi0 nonzero, so every sign is kept.
PHI0 = np.array([[1.0, 0.125], [0.125, 1.0]])


def _estimator(batch):
    return PseudoGradientEstimator(batch, eta=1.0, mu=1.0, eps=1e-3, phi0=PHI0, key=0, reset="dominance",
                                   b1=0.5, b2=0.25, alpha=8.0)


def test_the_dominance_bounds_themselves_are_inside():
    est = _estimator(2)
    on_bounds = np.array([[[2.0, 0.5], [0.5, 0.25]],    # diagonal at alpha b2 and at b2, off-diagonal at b1
                          [[0.25, 0.5], [0.5, 2.0]]])
    est.phi = on_bounds
    est.update(np.zeros((2, 2)), np.zeros((2, 2)))
    assert not est.reset.any()
    np.testing.assert_array_equal(est.phi, on_bounds)


def test_just_outside_the_dominance_bounds_each_element_returns_to_its_initial_value():
    est = _estimator(1)
    est.phi = np.array([[[np.nextafter(2.0, 3.0), np.nextafter(0.5, 1.0)],
                         [0.25, np.nextafter(0.25, 0.0)]]])
    est.update(np.zeros((1, 2)), np.zeros((1, 2)))
    assert est.reset.tolist() == [[[True, True], [False, True]]]
    np.testing.assert_array_equal(est.phi[0], [[1.0, 0.125], [0.25, 1.0]])


@pytest.mark.parametrize("rule", ["vector", "component", "dominance"])
@pytest.mark.parametrize("phi0", [np.array([0.5, 1.0]), PHI0], ids=["one-channel", "two-channels"])
def test_before_the_first_update_no_reset_is_reported_in_the_shape_an_update_reports(rule, phi0):
    bounds = dict(b1=0.5, b2=0.25, alpha=8.0) if rule == "dominance" else {}
    est = PseudoGradientEstimator(3, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, key=0, reset=rule, **bounds)
    before = est.reset
    assert before.dtype == np.bool_ and not before.any()
    m = 1 if phi0.ndim == 1 else phi0.shape[0]
    dy, dh = (np.zeros(3), np.zeros((3, 2))) if phi0.ndim == 1 else (np.zeros((3, m)), np.zeros((3, 2)))
    est.update(dy, dh)
    assert before.shape == est.reset.shape
