"""The PPD estimator (16)-(17) and the AR predictor (18)-(21) exactly on their reset
thresholds, and with some rows held back (``where``).

The hand-worked steps in test_hand_worked.py stay clear of the thresholds, and the
gated updates are checked only through whole runs. Values here are dyadic, so every
sum is exact and ``|phi| = eps`` / ``||theta|| = M`` hold bit for bit: each reset test
tells ``<=`` from ``<`` and ``>=`` from ``>``, and the rows held back check the gated
updates row by row.
"""

import numpy as np

from toolbox.controllers.mfac.estimation import ARPredictor, PPDEstimator


def ppd(**kw):
    return PPDEstimator(1, **({"eta": 1.0, "mu": 1.0, "eps": 0.25, "phi0": 1.0} | kw))


def test_ppd_estimate_equal_to_eps_is_reset():
    # (16): phi = 1 + 1 * 1 / (1 + 1) * (dy - 1 * 1) = 0.25 for dy = -0.5: |phi| = eps -> phi0 (17)
    est = ppd()
    np.testing.assert_array_equal(est.update(np.array([-0.5]), np.array([1.0])), [1.0])
    assert est.reset.tolist() == [True]
    # just above eps: kept (dy = -0.25 gives 0.375)
    est = ppd()
    np.testing.assert_array_equal(est.update(np.array([-0.25]), np.array([1.0])), [0.375])
    assert est.reset.tolist() == [False]


def test_ppd_input_increment_equal_to_eps_is_reset():
    # du = eps = 0.25 exactly: reset, whatever (16) gives (here 1 + 0.25/1.0625 * 1 != phi0)
    est = ppd()
    np.testing.assert_array_equal(est.update(np.array([1.25]), np.array([0.25])), [1.0])
    assert est.reset.tolist() == [True]
    est = ppd()
    np.testing.assert_allclose(est.update(np.array([1.25]), np.array([0.5])),
                               [1 + 0.5 / 1.25 * (1.25 - 0.5)], rtol=1e-15)


def test_ppd_rows_held_back_keep_their_estimate_and_report_no_reset():
    est = PPDEstimator(3, eta=1.0, mu=1.0, eps=0.25, phi0=1.0)
    dy, du = np.array([-0.5, 1.25, 1.25]), np.array([1.0, 0.5, 0.5])  # row 0 would reset
    phi = est.update(dy, du, where=np.array([False, True, False]))
    np.testing.assert_array_equal(phi, [1.0, 1 + 0.5 / 1.25 * 0.75, 1.0])
    assert est.reset.tolist() == [False, False, False]
    phi = est.update(dy, du, where=np.array([True, False, False]))
    np.testing.assert_array_equal(phi, [1.0, 1 + 0.5 / 1.25 * 0.75, 1.0])
    assert est.reset.tolist() == [True, False, False]


def ar(batch=1, **kw):
    return ARPredictor(batch, **({"n_p": 3, "delta": 0.5, "M": 5.0, "theta0": (0.125, 0.125, 0.125),
                                  "phi0": 1.0, "eps": 0.25} | kw))


def test_ar_theta_with_norm_equal_to_m_is_reset():
    # history (1, 1, 1), theta (3, 4, 0): phi = 7 gives innovation 0, theta stays with norm 5 = M -> theta0
    pred = ar()
    pred.theta = np.array([[3.0, 4.0, 0.0]])
    pred.update(np.array([7.0]))
    np.testing.assert_array_equal(pred.theta, [[0.125, 0.125, 0.125]])
    assert pred.reset.tolist() == [True]
    pred = ar(M=5.5)  # norm 5 < M: kept
    pred.theta = np.array([[3.0, 4.0, 0.0]])
    pred.update(np.array([7.0]))
    np.testing.assert_array_equal(pred.theta, [[3.0, 4.0, 0.0]])


def test_ar_prediction_equal_to_eps_is_replaced_by_phi0():
    pred = ar()
    pred.theta = np.array([[0.25, 0.0, 0.0]])  # p = 0.25 * 1 = eps -> phi0 (21)
    np.testing.assert_array_equal(pred.predict(1), [[1.0]])
    pred.theta = np.array([[0.5, 0.0, 0.0]])  # p = 0.5, then 0.25 -> phi0
    np.testing.assert_array_equal(pred.predict(2), [[0.5, 1.0]])


def test_ar_rows_held_back_keep_theta_and_history_and_report_no_reset():
    pred = ar(batch=3)
    # rows 0 and 1 would reset with phi = 7 (theta (3, 4, 0), see above); row 2 starts from theta0
    pred.theta = np.array([[3.0, 4.0, 0.0], [3.0, 4.0, 0.0], [0.125, 0.125, 0.125]])
    pred.update(np.array([7.0, 7.0, 7.0]), where=np.array([False, True, True]))
    # row 2, (18): theta + hist / (delta + |hist|^2) * (phi - hist . theta) = 0.125 + (7 - 0.375) / 3.5
    np.testing.assert_array_equal(pred.theta[:2], [[3.0, 4.0, 0.0], [0.125, 0.125, 0.125]])
    np.testing.assert_allclose(pred.theta[2], np.full(3, 0.125 + 6.625 / 3.5), rtol=1e-15)
    np.testing.assert_array_equal(pred.history, [[1.0, 1.0, 1.0], [7.0, 1.0, 1.0], [7.0, 1.0, 1.0]])
    assert pred.reset.tolist() == [False, True, False]  # row 2 advanced without a reset
