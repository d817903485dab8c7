"""The PPD estimator and the AR predictor function by function
(toolbox/controllers/mfac/estimation.py): the ordered sum over an input axis, the state of a
fresh estimator and predictor (floats, flags, shapes), the three reset rules at their bounds
for one channel and for non-square blocks, the size of ``Δu`` with several inputs, and a
predictor on blocks with rows held back against one predictor per element. Every test calls
the estimator directly; no law is run here.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.mfac.estimation import ARPredictor, PPDEstimator, summed

# --- summed ----------------------------------------------------------------------------------

def test_one_term_is_returned_as_it_is():
    """An axis of length one needs no sum: the array itself comes back (no copy)."""
    terms = np.arange(6.0).reshape(2, 3, 1)
    assert summed(terms) is terms
    assert summed(terms.reshape(1, 6), axis=0) is not None and summed(terms.reshape(1, 6), axis=0).shape == (1, 6)


def test_the_terms_are_added_in_index_order_along_the_axis_keeping_it():
    """Two and three terms, along the last axis and along the first: the sum keeps the axis (of
    length one), and the terms are added first to last (1e16 + 1 - 1e16 is 0 in that order,
    1 in the order last to first)."""
    x = np.array([[1.0, 2.0], [3.0, 5.0]])
    np.testing.assert_array_equal(summed(x), [[3.0], [8.0]])
    np.testing.assert_array_equal(summed(x, axis=0), [[4.0, 7.0]])
    three = np.array([[1e16, 1.0, -1e16], [1.0, 2.0, 4.0]])
    np.testing.assert_array_equal(summed(three), [[0.0], [7.0]])
    np.testing.assert_array_equal(summed(three.T.copy(), axis=0), [[0.0, 7.0]])
    cube = np.arange(24.0).reshape(2, 3, 4)
    np.testing.assert_array_equal(summed(cube, axis=1), cube.sum(axis=1, keepdims=True))


# --- a fresh estimator and predictor -----------------------------------------------------------

def test_a_fresh_estimator_holds_floats_and_no_reset():
    """Integers given as phi0 become float estimates (a number per realization, or the blocks);
    the reset flags of a fresh estimator are all False booleans of the estimate's shape; the
    rule is "sign" unless another is asked for."""
    est = PPDEstimator(3, eta=1.0, mu=1.0, eps=1e-3, phi0=2)
    assert est.reset_rule == "sign"
    assert est.phi.dtype == np.float64 and est.phi.tolist() == [2.0, 2.0, 2.0]
    assert est.reset.dtype == np.bool_ and est.reset.shape == (3,) and not est.reset.any()
    assert est.state_shape == () and (est.K, est.p, est.q) == (1, 1, 1)
    blocks = np.array([[[1, 0, 2], [0, 3, 0]]])  # K = 1 block of 2 outputs x 3 inputs, integers
    est = PPDEstimator(2, eta=1.0, mu=1.0, eps=1e-3, phi0=blocks)
    assert est.phi.dtype == np.float64 and est.phi.shape == (2, 1, 2, 3)
    np.testing.assert_array_equal(est.phi[1], blocks)
    assert est.reset.dtype == np.bool_ and est.reset.shape == (2, 1, 2, 3) and not est.reset.any()
    assert est.state_shape == (1, 2, 3) and (est.K, est.p, est.q) == (1, 2, 3)


def test_a_fresh_predictor_holds_floats_and_no_reset():
    """Integer phi0 and theta0 become float histories and parameters; the reset flags are all
    False booleans of the estimate's shape (a number per realization, or the blocks)."""
    ar = ARPredictor(2, n_p=3, delta=0.5, M=10.0, theta0=(1, 0, 0), phi0=2, eps=1e-3)
    assert ar.theta.dtype == np.float64 and ar.theta.tolist() == [[1.0, 0.0, 0.0]] * 2
    assert ar.history.dtype == np.float64 and ar.history.tolist() == [[2.0, 2.0, 2.0]] * 2
    assert ar.phi0.dtype == np.float64 and ar.theta0.dtype == np.float64
    assert ar.reset.dtype == np.bool_ and ar.reset.shape == (2,) and not ar.reset.any()
    blocks = np.array([[[1, 0], [0, 2]]])
    ar = ARPredictor(2, n_p=3, delta=0.5, M=10.0, theta0=(1, 0, 0), phi0=blocks, eps=1e-3)
    assert ar.theta.shape == ar.history.shape == (2, 1, 2, 2, 3)
    assert ar.history.dtype == np.float64 and ar.theta.dtype == np.float64
    np.testing.assert_array_equal(ar.history[1, 0, 1, 1], [2.0, 2.0, 2.0])
    assert ar.reset.dtype == np.bool_ and ar.reset.shape == (2, 1, 2, 2) and not ar.reset.any()
    # the prediction of a fresh predictor: theta0 = (1, 0, 0) repeats the last estimate
    np.testing.assert_array_equal(ar.predict(2)[0, 0], [[[1.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 2.0]]])


# --- the sign rule -----------------------------------------------------------------------------

def test_one_channel_started_at_one_keeps_its_sign():
    """phi0 = 1 has a sign to keep: an update to -1 (|phi| > eps, |Δu| > eps) is reset to 1."""
    est = PPDEstimator(2, eta=1.0, mu=1.0, eps=1e-3, phi0=1.0)
    # row 0: 1 + 1 / 2 * (-3 - 1) = -1, reset; row 1: 1 + 1 / 2 * (3 - 1) = 2, kept
    phi = est.update(np.array([-3.0, 3.0]), np.array([1.0, 1.0]))
    assert phi.tolist() == [1.0, 2.0] and est.reset.tolist() == [True, False]


def test_one_channel_started_at_zero_has_no_sign_to_keep():
    """An estimate started at 0 (the estimator taken on its own) may take either sign; only
    the two thresholds reset it (to 0)."""
    est = PPDEstimator(3, eta=1.0, mu=1.0, eps=1e-3, phi0=0.0)
    # 0 + 1 / 2 * dy: -1 and 1 are kept; 1e-4 <= eps is reset
    phi = est.update(np.array([-2.0, 2.0, 2e-4]), np.array([1.0, 1.0, 1.0]))
    assert phi.tolist() == [-1.0, 1.0, 0.0] and est.reset.tolist() == [False, False, True]


def test_several_inputs_reset_on_the_norm_of_du_not_on_one_input():
    """With two inputs the threshold reads ||Δu(t-1)||: Δu = (0, 1) has norm 1 > eps, so no
    element is reset although one input did not move; Δu = (6e-4, 8e-4), norm 1e-3 <= eps, resets
    every element (each input's |Δu| alone would be below eps too). The innovation is zero, so the
    estimate stays where it was set."""
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=np.array([[[1.0, 1.0]]]))
    est.phi = np.array([[[[2.0, 3.0]]]])
    phi = est.update(np.array([3.0]), np.array([0.0, 1.0]))  # Φ Δu = 3: no innovation
    np.testing.assert_array_equal(phi, [[[[2.0, 3.0]]]])
    assert not est.reset.any()
    est.phi = np.array([[[[2.0, 3.0]]]])
    phi = est.update(np.array([2.0 * 6e-4 + 3.0 * 8e-4]), np.array([6e-4, 8e-4]))
    np.testing.assert_array_equal(phi, [[[[1.0, 1.0]]]])
    assert est.reset.all()
    # and a norm above eps made of two inputs each below it: no reset
    est.phi = np.array([[[[2.0, 3.0]]]])
    est.update(np.array([2.0 * 9e-4 + 3.0 * 9e-4]), np.array([9e-4, 9e-4]))
    assert not est.reset.any()


def test_rows_held_back_report_no_reset_and_advancing_rows_only_their_own():
    """With ``where`` on blocks, a row held back keeps its estimate and reports no reset; a row
    that advances reports the elements it reset and only those."""
    phi0 = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    est = PPDEstimator(3, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0)
    est.phi = np.array([[[[2.0, 0.5], [0.5, 2.0]]]] * 3)
    dy = np.array([[2.0, 0.5], [-20.0, 0.5], [-20.0, 0.5]])  # rows 1, 2: the first output's row flips sign
    du = np.array([[1.0, 0.0]] * 3)
    phi = est.update(dy, du, where=np.array([True, True, False]))
    # row 0: no innovation; row 1: Φ_00 = 2 + 1 / 2 * (-22) = -9 flips (reset to 1), Φ_01 = 0.5 (0 has no sign)
    np.testing.assert_array_equal(phi[0, 0], [[2.0, 0.5], [0.5, 2.0]])
    np.testing.assert_array_equal(phi[1, 0], [[1.0, 0.5], [0.5, 2.0]])
    np.testing.assert_array_equal(phi[2, 0], [[2.0, 0.5], [0.5, 2.0]])
    np.testing.assert_array_equal(est.reset[:, 0], [[[False, False], [False, False]],
                                                    [[True, False], [False, False]],
                                                    [[False, False], [False, False]]])


# --- the bounds and dominance rules at their bounds ---------------------------------------------

def _held(est, phi):
    """Update with Δu = 0 from the estimate ``phi``: the estimate stays (no gain), so only the
    reset rule acts (neither "bounds" nor "dominance" reads Δu)."""
    est.phi = np.array(phi, dtype=float)
    q = est.q
    du = np.zeros(est.phi.shape[0] if est.state_shape == () else (est.phi.shape[0], est.K * q))
    dy = np.zeros(est.phi.shape[0] if est.state_shape == () else (est.phi.shape[0], est.K * est.p))
    return est.update(dy, du)


def test_bounds_on_one_channel_keep_the_size_within_eps_and_phi_max():
    """One channel is its own diagonal: reset below eps and above phi_max, kept on both bounds,
    with no sign test (-0.5 started at 0.5 is kept)."""
    est = PPDEstimator(6, eta=1.0, mu=1.0, eps=1e-3, phi0=0.5, reset="bounds", phi_max=4.0)
    phi = _held(est, [5e-4, 1e-3, -0.5, 4.0, 4.5, -4.5])
    assert est.reset.tolist() == [True, False, False, False, True, True]
    assert phi.tolist() == [0.5, 1e-3, -0.5, 4.0, 0.5, 0.5]


@pytest.mark.parametrize("phi0, phi, reset", [
    # one output, two inputs: element (0, 0) is the diagonal, (0, 1) is not bounded
    ([[0.5, 0.5]], [[10.0, 10.0]], [[True, False]]),
    ([[0.5, 0.5]], [[1e-4, 1e-4]], [[True, False]]),
    ([[0.5, 0.5]], [[2.0, 1e-4]], [[False, False]]),
    # two outputs, one input: element (0, 0) again
    ([[0.5], [0.5]], [[10.0], [10.0]], [[True], [False]]),
    ([[0.5], [0.5]], [[2.0], [1e-4]], [[False], [False]]),
])
def test_bounds_on_non_square_blocks_bound_only_the_diagonal(phi0, phi, reset):
    """The MFAC book's MISO rule on a 1 x 2 (and a 2 x 1) estimate: only phi_00 is kept within
    [eps, phi_max]; the other element is free."""
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=np.array([phi0]), reset="bounds", phi_max=4.0)
    got = _held(est, [[phi]])
    np.testing.assert_array_equal(est.reset[0, 0], reset)
    np.testing.assert_array_equal(got[0, 0], np.where(reset, phi0, phi))


def test_dominance_at_its_bounds():
    """b2 = 0.5 and alpha = 4 (alpha * b2 = 2, alpha / b2 = 8), b1 = 0.25: a diagonal element on
    b2 or on alpha * b2 is kept, below b2 or above 2 reset; an off-diagonal element on b1 kept,
    above it reset."""
    phi0 = np.array([[[1.0, 0.1], [0.1, 1.0]]])
    est = PPDEstimator(4, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, reset="dominance", b1=0.25, b2=0.5, alpha=4.0)
    cases = np.array([
        [[0.5, 0.25], [0.25, 2.0]],  # all on their bounds: kept
        [[0.49, 0.1], [0.1, 2.01]],  # diagonal below b2, above alpha * b2
        [[1.0, 0.26], [0.26, 1.0]],  # off-diagonal above b1
        [[3.0, 0.1], [0.1, 1.0]],  # between alpha * b2 and alpha / b2: reset
    ])
    got = _held(est, cases[:, None])
    np.testing.assert_array_equal(est.reset[:, 0], [
        [[False, False], [False, False]],
        [[True, False], [False, True]],
        [[False, True], [True, False]],
        [[True, False], [False, False]],
    ])
    np.testing.assert_array_equal(got[:, 0], np.where(est.reset[:, 0], phi0[0], cases))


# --- the predictor on blocks ---------------------------------------------------------------------

def test_a_predictor_on_blocks_with_rows_held_back_is_one_predictor_per_element():
    """Two blocks of 1 x 2 (K = 2): every element's theta, history, reset flag and prediction
    equal those of a predictor of that element alone, with the same rows held back; one element
    resets theta on ||theta|| >= M at the first step, and the prediction replaces a sign change."""
    phi0 = np.array([[[1.0, 0.5]], [[-1.0, 0.2]]])  # (K, p, q) = (2, 1, 2)
    kw = dict(n_p=2, delta=0.5, M=3.0, theta0=(0.6, 0.3), eps=1e-3)
    block = ARPredictor(3, phi0=phi0, **kw)
    singles = {(k, j): ARPredictor(3, phi0=phi0[k, 0, j], **kw) for k in range(2) for j in range(2)}
    steps = [  # (phi, where): the estimate (B, K, p, q) and the rows (B, K) that advance
        (np.array([[[[1.2, 0.4]], [[-0.9, 40.0]]]] * 3), np.array([[True, True], [True, False], [False, True]])),
        (np.array([[[[1.1, -0.3]], [[-1.3, 0.1]]]] * 3), np.array([[True, True], [False, True], [True, True]])),
    ]
    for phi, where in steps:
        block.update(phi, where=where)
        for (k, j), single in singles.items():
            single.update(phi[:, k, 0, j], where=where[:, k])
        for (k, j), single in singles.items():
            np.testing.assert_array_equal(block.theta[:, k, 0, j], single.theta)
            np.testing.assert_array_equal(block.history[:, k, 0, j], single.history)
            np.testing.assert_array_equal(block.reset[:, k, 0, j], single.reset)
    assert block.reset.shape == (3, 2, 1, 2)
    assert singles[1, 1].reset.tolist() == [False, False, False]
    predicted = block.predict(3)
    assert predicted.shape == (3, 2, 1, 2, 3)
    for (k, j), single in singles.items():
        np.testing.assert_array_equal(predicted[:, k, 0, j], single.predict(3))
    held = ARPredictor(2, phi0=phi0, **kw)
    held.update(steps[0][0][:2], where=np.array([[False, False], [False, True]]))
    np.testing.assert_array_equal(held.history[0], ARPredictor(2, phi0=phi0, **kw).history[0])
    assert not held.reset[0].any()


def test_the_norm_of_theta_is_taken_per_element():
    """The reset on ||theta|| >= M reads each element's own n_p parameters (two realizations
    and two elements, one of each over M), not a norm over the batch or the elements."""
    phi0 = np.array([[[1.0, 1.0]]])
    ar = ARPredictor(2, n_p=2, delta=1.0, M=2.0, theta0=(0.5, 0.25), phi0=phi0, eps=1e-3)
    ar.theta = np.array([[[[[1.5, 0.0], [0.0, 0.5]]]], [[[[0.5, 0.0], [1.5, 1.0]]]]])
    ar.history = np.zeros((2, 1, 1, 2, 2))  # no gain: theta stays as set
    ar.update(np.zeros((2, 1, 1, 2)))
    np.testing.assert_array_equal(ar.reset[:, 0, 0], [[False, False], [False, False]])
    ar.theta = np.array([[[[[1.5, 1.5], [0.0, 0.5]]]], [[[[0.5, 0.0], [1.6, 1.2]]]]])
    ar.history = np.zeros((2, 1, 1, 2, 2))
    ar.update(np.zeros((2, 1, 1, 2)))
    np.testing.assert_array_equal(ar.reset[:, 0, 0], [[True, False], [False, True]])
    np.testing.assert_array_equal(ar.theta[0, 0, 0], [[0.5, 0.25], [0.0, 0.5]])
    np.testing.assert_array_equal(ar.theta[1, 0, 0], [[0.5, 0.0], [0.5, 0.25]])


def test_a_prediction_of_the_wrong_sign_is_replaced_for_phi0_one():
    """phi0 = 1 has a sign to keep: a negative prediction becomes 1 and feeds the next one."""
    ar = ARPredictor(1, n_p=2, delta=1.0, M=10.0, theta0=(0.5, 0.5), phi0=1.0, eps=1e-3)
    ar.theta = np.array([[-1.0, 0.5]])
    ar.history = np.array([[2.0, 2.0]])
    # -2 + 1 = -1 -> 1; then -1 + 1 = 0 -> 1 (|p| <= eps); then -1 + 0.5 = -0.5 -> 1
    np.testing.assert_array_equal(ar.predict(3), [[1.0, 1.0, 1.0]])
    ar.theta = np.array([[1.0, -0.25]])
    np.testing.assert_array_equal(ar.predict(2), [[1.5, 1.0]])  # 2 - 0.5; 1.5 - 0.5
