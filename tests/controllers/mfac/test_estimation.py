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


# --- the pseudo-Jacobian matrix -----------------------------------------------------------------------------------

def test_matrix_update_is_the_matrix_form_of_equation_16():
    rng = np.random.default_rng(2)
    phi0 = np.array([[[1.5, 0.8, 0.6], [0.7, 1.2, 0.9]]])  # one block, 2 outputs x 3 inputs
    est = PPDEstimator(4, eta=0.7, mu=0.5, eps=1e-6, phi0=phi0)
    est.phi = phi0 + rng.uniform(-0.05, 0.05, (4, 1, 2, 3))
    before = est.phi.copy()
    du = rng.uniform(0.1, 0.3, (4, 1, 3))
    dy = np.einsum("bkij,bkj->bki", before, du) + rng.normal(size=(4, 1, 2)) * 0.01  # small innovations
    phi = est.update(dy, du)
    assert not est.reset.any()
    for b in range(4):
        P, d = before[b, 0], du[b, 0]
        expected = P + 0.7 * np.outer(dy[b, 0] - P @ d, d) / (0.5 + d @ d)
        np.testing.assert_allclose(phi[b, 0], expected, rtol=1e-13, atol=1e-15)
    assert phi.shape == (4, 1, 2, 3)


def test_one_by_one_block_is_the_scalar_estimator_bit_for_bit():
    rng = np.random.default_rng(3)
    du, dy = rng.normal(size=50), rng.normal(size=50)
    scalar = PPDEstimator(50, eta=0.8, mu=0.3, eps=1e-2, phi0=1.5)
    block = PPDEstimator(50, eta=0.8, mu=0.3, eps=1e-2, phi0=np.full((1, 1, 1), 1.5))
    for _ in range(5):
        a, b = scalar.update(dy, du), block.update(dy.reshape(50, 1, 1), du.reshape(50, 1, 1))
        np.testing.assert_array_equal(a, b.reshape(50))
        np.testing.assert_array_equal(scalar.reset, block.reset.reshape(50))
    assert scalar.reset.any() and not scalar.reset.all()


def test_sign_reset_element_by_element_and_zero_initial_elements_take_either_sign():
    phi0 = np.array([[[1.0, 0.0], [0.0, -1.0]]])
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0)
    # du = (1, 0): column 0 moves by (dy - phi du) / 2; dy = (-3, 2): phi00 -> 1 + (-3 - 1)/2 = -1 (flipped),
    # phi10 -> 0 + (2 - 0)/2 = 1 (started at 0: kept, either sign); column 1 does not move
    phi = est.update(np.array([[[-3.0, 2.0]]]), np.array([[[1.0, 0.0]]]))
    np.testing.assert_array_equal(phi[0, 0], [[1.0, 0.0], [1.0, -1.0]])
    # phi01 stays 0, which |phi| <= eps resets to 0 (flagged, value unchanged)
    np.testing.assert_array_equal(est.reset[0, 0], [[True, True], [False, False]])
    # a small element started at 0 is reset to 0; ||du|| <= eps resets every element
    est.phi = np.array([[[[1.0, 5e-4], [0.5, -1.0]]]])
    est.update(np.zeros((1, 1, 2)), np.zeros((1, 1, 2)))
    np.testing.assert_array_equal(est.phi[0, 0], phi0[0])
    assert est.reset.all()


def test_dominance_reset_bounds_the_diagonal_and_the_off_diagonal_elements():
    phi0 = np.array([[[1.0, 0.2], [-0.1, 1.0]]])
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, reset="dominance", b1=0.5, b2=0.25, alpha=8.0)
    cases = [  # (a candidate estimate, which elements are reset)
        ([[0.2, 0.2], [-0.1, 1.0]], [[True, False], [False, False]]),  # |phi00| < b2
        ([[2.5, 0.2], [-0.1, 1.0]], [[True, False], [False, False]]),  # |phi00| > alpha b2 = 2
        ([[-1.0, 0.2], [-0.1, 1.0]], [[True, False], [False, False]]),  # sign of a diagonal element
        ([[1.0, 0.6], [-0.1, 1.0]], [[False, True], [False, False]]),  # |phi01| > b1
        ([[1.0, 0.2], [0.1, 1.0]], [[False, False], [True, False]]),  # sign of an off-diagonal element
        ([[0.25, 0.5], [-0.5, 2.0]], [[False, False], [False, False]]),  # every bound met exactly: kept
    ]
    for candidate, reset in cases:
        got = est._reset(np.array([[candidate]]), np.zeros((1, 1, 1, 2)), np.zeros((1, 1, 1, 1)))
        np.testing.assert_array_equal(got[0, 0], reset, err_msg=str(candidate))


def test_ar_predictor_runs_every_element_of_the_blocks_on_its_own():
    phi0 = np.array([[[1.5, 0.2], [0.1, 1.0]]])
    block = ARPredictor(3, n_p=3, delta=0.5, M=10.0, theta0=(0.3, 0.3, 0.3), phi0=phi0, eps=1e-3)
    rng = np.random.default_rng(4)
    phis = phi0 + rng.uniform(-0.05, 0.05, (6, 3, 1, 2, 2))
    singles = {(i, j): ARPredictor(3, n_p=3, delta=0.5, M=10.0, theta0=(0.3, 0.3, 0.3), phi0=phi0[0, i, j],
                                   eps=1e-3) for i in range(2) for j in range(2)}
    for phi in phis:
        block.update(phi)
        for (i, j), single in singles.items():
            single.update(phi[:, 0, i, j])
    predicted = block.predict(2)
    assert predicted.shape == (3, 1, 2, 2, 2)
    for (i, j), single in singles.items():
        np.testing.assert_array_equal(block.theta[:, 0, i, j], single.theta)
        np.testing.assert_array_equal(predicted[:, 0, i, j], single.predict(2))


def test_block_prediction_matrix_is_block_lower_triangular():
    phi = np.arange(1.0, 13.0).reshape(1, 3, 2, 2)  # Nu = 3 moves of 2 x 2 blocks
    G = prediction_matrix(phi, 4)[0]
    assert G.shape == (8, 6)
    for r in range(4):
        for c in range(3):
            expected = phi[0, c] if r >= c else np.zeros((2, 2))
            np.testing.assert_array_equal(G[2 * r : 2 * r + 2, 2 * c : 2 * c + 2], expected)


def test_law_22_with_blocks_solves_its_regularised_least_squares_problem_with_a_weight_per_input():
    rng = np.random.default_rng(5)
    phi = rng.uniform(0.2, 1.5, (1, 2, 2, 3))  # Nu = 2, 2 outputs x 3 inputs
    G = prediction_matrix(phi, 4)[0]
    err = rng.normal(size=8)
    lam = np.tile([1.0, 2.0, 3.0], 2)  # per input, for both moves
    A = np.vstack([G, np.diag(np.sqrt(lam))])
    ref = np.linalg.lstsq(A, np.concatenate([err, np.zeros(6)]), rcond=None)[0]
    np.testing.assert_allclose(predictive_increments(G[None], err[None], lam[None])[0], ref, rtol=1e-10)


def test_law_22_with_nu_1_and_blocks_matches_the_general_solve():
    rng = np.random.default_rng(6)
    for q in (1, 2):
        phi = rng.uniform(0.2, 2.0, (20, 2, q))
        err = rng.normal(size=(20, 5, 2))
        lam = np.array([1.0, 4.0][:q])
        general = predictive_increments(prediction_matrix(phi[:, None], 5), err.reshape(20, 10), lam)
        closed = predictive_step_nu1(phi, err.sum(axis=1), 5, lam)
        np.testing.assert_allclose(closed, general, rtol=1e-12)


def test_bounds_reset_keeps_the_diagonal_within_eps_and_phi_max_without_a_sign_test():
    phi0 = np.array([[[0.5, 0.1], [0.1, 0.5]]])
    est = PPDEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, reset="bounds", phi_max=50.0)
    cases = [  # (a candidate estimate, which elements are reset)
        ([[-0.4, -0.3], [80.0, 0.5]], [[False, False], [False, False]]),  # signs and off-diagonal sizes: free
        ([[5e-4, 0.1], [0.1, 60.0]], [[True, False], [False, True]]),  # |phi_ii| < eps, |phi_ii| > phi_max
        ([[1e-3, 0.1], [0.1, 50.0]], [[False, False], [False, False]]),  # on the bounds: kept
    ]
    for candidate, reset in cases:
        got = est._reset(np.array([[candidate]]), np.zeros((1, 1, 1, 2)), np.zeros((1, 1, 1, 1)))
        np.testing.assert_array_equal(got[0, 0], reset, err_msg=str(candidate))
    # Δu = 0 does not reset (the update leaves the estimate as it is)
    np.testing.assert_array_equal(est.update(np.ones((1, 1, 2)), np.zeros((1, 1, 2))), phi0[None])
