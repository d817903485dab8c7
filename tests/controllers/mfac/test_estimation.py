import numpy as np

from toolbox.controllers.mfac.estimation import ARPredictor, PPDEstimator
from toolbox.controllers.mfac.prediction import prediction_matrix, predictive_increments, predictive_step_nu1


def test_ppd_update_matches_equation_16():
    est = PPDEstimator(1, eta=0.8, mu=0.5, eps=1e-3, phi0=1.5)
    du, dy = np.array([0.4]), np.array([0.9])
    phi = est.update(dy, du)
    expected = 1.5 + 0.8 * 0.4 / (0.5 + 0.16) * (0.9 - 1.5 * 0.4)
    assert phi[0] == expected and not est.reset[0]


def test_ppd_resets_fire_exactly_on_the_three_conditions():
    eps, phi0 = 1e-2, 1.5
    est = PPDEstimator(4, eta=1.0, mu=1e-4, eps=eps, phi0=phi0)
    est.phi = np.array([1.0, 1.0, 1.0, 1.0])
    # rows: small du; update lands on |phi| <= eps; update flips the sign; regular update
    du = np.array([eps / 2, 1.0, 1.0, 1.0])
    dy = np.array([5.0, 0.005, -2.0, 1.2])
    raw = est.phi + du / (1e-4 + du**2) * (dy - est.phi * du)
    assert abs(raw[1]) <= eps and raw[2] < 0 and raw[3] > eps
    phi = est.update(dy, du)
    np.testing.assert_array_equal(est.reset, [True, True, True, False])
    np.testing.assert_array_equal(phi[:3], phi0)
    assert phi[3] == raw[3]


def test_ppd_reset_keeps_a_negative_sign():
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=-2.0)
    est.update(np.array([10.0]), np.array([1.0]))  # -2 + 0.5 * (10 + 2) = 4 > 0
    assert est.reset[0] and est.phi[0] == -2.0


def test_ar_update_matches_equations_18_19_and_resets_on_norm_M():
    ar = ARPredictor(2, n_p=3, delta=0.5, M=10.0, theta0=(0.3, 0.3, 0.3), phi0=1.5, eps=1e-3)
    hist = np.array([[1.0, 2.0, 3.0], [100.0, 100.0, 100.0]])
    ar.history = hist.copy()
    ar.theta = np.array([[0.3, 0.3, 0.3], [3.0, 3.0, 3.0]])
    phi = np.array([2.0, 5000.0])
    theta_before = ar.theta.copy()
    ar.update(phi)
    expected0 = theta_before[0] + hist[0] / (0.5 + hist[0] @ hist[0]) * (2.0 - hist[0] @ theta_before[0])
    np.testing.assert_allclose(ar.theta[0], expected0, rtol=1e-15)
    raw1 = theta_before[1] + hist[1] / (0.5 + hist[1] @ hist[1]) * (5000.0 - hist[1] @ theta_before[1])
    assert np.linalg.norm(raw1) >= 10.0
    np.testing.assert_array_equal(ar.reset, [False, True])
    np.testing.assert_array_equal(ar.theta[1], [0.3, 0.3, 0.3])
    np.testing.assert_array_equal(ar.history[0], [2.0, 1.0, 2.0])


def test_ar_prediction_feeds_predicted_values_forward_and_resets_bad_ones():
    ar = ARPredictor(2, n_p=2, delta=1.0, M=10.0, theta0=(0.5, 0.5), phi0=1.0, eps=1e-3)
    ar.theta = np.array([[0.5, 0.25], [-1.0, 0.0]])
    ar.history = np.array([[2.0, 4.0], [2.0, 4.0]])
    p = ar.predict(3)
    # row 0: 0.5*2 + 0.25*4 = 2; then 0.5*2 + 0.25*2 = 1.5; then 0.5*1.5 + 0.25*2 = 1.25
    np.testing.assert_allclose(p[0], [2.0, 1.5, 1.25])
    np.testing.assert_array_equal(p[1], [1.0, 1.0, 1.0])  # sign flips -> phi0; and again from there


def test_prediction_matrix_is_lower_triangular_with_phi_per_column():
    phi = np.array([[1.0, 2.0, 3.0]])
    G = prediction_matrix(phi, 5)[0]
    expected = np.array([[1, 0, 0], [1, 2, 0], [1, 2, 3], [1, 2, 3], [1, 2, 3]], float)
    np.testing.assert_array_equal(G, expected)


def test_law_22_with_nu_1_matches_its_closed_form():
    rng = np.random.default_rng(0)
    phi = rng.uniform(0.2, 3.0, (50, 1))
    err = rng.normal(size=(50, 5))
    general = predictive_increments(prediction_matrix(phi, 5), err, 18.0)[:, 0]
    closed = predictive_step_nu1(phi[:, 0], err.sum(axis=1), 5, 18.0)
    np.testing.assert_allclose(general, closed, rtol=1e-12)


def test_law_22_solves_the_regularised_least_squares_problem():
    rng = np.random.default_rng(1)
    phi = rng.uniform(0.5, 2.0, (1, 3))
    G = prediction_matrix(phi, 6)[0]
    err = rng.normal(size=6)
    lam = 2.0
    # independent route: stack [G; sqrt(lam) I] and solve by least squares
    A = np.vstack([G, np.sqrt(lam) * np.eye(3)])
    ref = np.linalg.lstsq(A, np.concatenate([err, np.zeros(3)]), rcond=None)[0]
    np.testing.assert_allclose(predictive_increments(G[None], err[None], lam)[0], ref, rtol=1e-10)
