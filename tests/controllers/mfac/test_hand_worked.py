"""One step of each equation, worked out by hand and driven through the real code path.

Every expected number below was computed on paper from the equations of the theory
page (docs/theory.md), not by re-typing the code's formula. The inputs are chosen so
that the arithmetic is exact in binary floating point where possible (denominators
that are powers of two), and so that each plausible off-by-one or dropped factor
gives a *different* number: every test computes the wrong variants too and asserts
that they differ from the right one, so it demonstrably tells them apart.

The shared step (batch of one, t = 4, a fresh run, so phi_hat(t-1) = phi0 = 2):

    k          1     2     3     4     5     6     7     8
    u(k)     0.25  1.0   1.5    -     (u(4) is what the law returns)
    y_hat(k)  0    2     1     4
    dy_hat(k) 0    2    -1     3
    y*(k)     0    0     2     7     8    10    16    20

so Δu(t-1) = u(3) - u(2) = 0.5, Δu(t-2) = 0.75, Δy_hat(t) = 3, Δy_hat(t-1) = -1,
and y*(t) = 7 differs from y*(t+1) = 8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolbox.controllers import MFACLaw, PredictiveLaw
from toolbox.controllers.mfac.estimation import ARPredictor
from toolbox.network import GeometricScaling, InverseTimeScaling, Receiver, UniformQuantizer

T = 4
STEPS = 10


def histories(u_rows=((0.25, 1.0, 1.5),)):
    """The table above, time-major, one column per realization in ``u_rows``."""
    batch = len(u_rows)
    y_hat = np.zeros((STEPS + 1, batch))
    dy_hat = np.zeros((STEPS + 1, batch))
    u = np.zeros((STEPS + 2, batch))
    y_hat[1:5] = np.array([0.0, 2.0, 1.0, 4.0])[:, None]
    dy_hat[1:5] = np.array([0.0, 2.0, -1.0, 3.0])[:, None]
    u[1:4] = np.array(u_rows, dtype=float).T
    y_star = np.array([0.0, 0.0, 0.0, 2.0, 7.0, 8.0, 10.0, 16.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0])
    return y_hat, dy_hat, u, y_star


def differ(right, *wrong):
    """Every wrong variant gives another number than the right one."""
    for w in wrong:
        assert not math.isclose(w, right, rel_tol=1e-9, abs_tol=1e-12), (w, right)


# --------------------------------------------------------------------------- PPD (16)-(17)
def test_ppd_update_16_17_by_hand():
    # eta = 0.5, mu = 0.75, phi0 = 2; row 0: Δu(t-1) = 0.5, so mu + Δu^2 = 0.75 + 0.25 = 1 and
    # phi(4) = 2 + 0.5 * 0.5 / 1 * (3 - 2 * 0.5) = 2 + 0.25 * 2 = 2.5.
    # Row 1: u(2) = u(3) = 1.5, so Δu(t-1) = 0 <= eps: reset to phi0 = 2 (Δu(t-2) = 1.25 would not reset).
    law = MFACLaw(eta=0.5, mu=0.75, lam=1.75, eps=1e-3, phi0=2.0, rho=0.5)
    y_hat, dy_hat, u, y_star = histories(((0.25, 1.0, 1.5), (0.25, 1.5, 1.5)))
    run = law.start(2, STEPS)
    run.step(T, y_hat, dy_hat, u, y_star)
    assert run.phi_log[T, 0] == 2.5
    assert run.phi_log[T, 1] == 2.0
    assert run.estimator.reset.tolist() == [False, True]

    # The wrong readings, worked out the same way:
    denominator_mu_plus_du = 2 + 0.5 * 0.5 / (0.75 + 0.5) * (3 - 2 * 0.5)  # mu + Δu: 2.4
    du_t_minus_2 = 2 + 0.5 * 0.75 / (0.75 + 0.75**2) * (3 - 2 * 0.75)  # Δu(t-2) = 0.75: 2.428...
    dy_t_minus_1 = 2 + 0.25 * (-1 - 2 * 0.5)  # Δy_hat(t-1) = -1: 1.5
    eta_ignored = 2 + 1.0 * 0.5 / 1.0 * (3 - 2 * 0.5)  # eta -> 1: 3.0
    du_of_t = 2 + 0.5 * -1.5 / (0.75 + 2.25) * (3 + 2 * 1.5)  # Δu(t) = u(4) - u(3) = -1.5 (u(4) not yet known): 0.5
    frozen = 2.0  # phi never updated from phi0
    differ(2.5, denominator_mu_plus_du, du_t_minus_2, dy_t_minus_1, eta_ignored, du_of_t, frozen)
    # and in row 1 the reset must read Δu(t-1): Δu(t-2) = 1.25 gives a regular update
    differ(2.0, 2 + 0.5 * 1.25 / (0.75 + 1.5625) * (3 - 2 * 1.25))


# --------------------------------------------------------------------------- MFAC
def test_mfac_step_by_hand():
    # phi(4) = 2.5 (previous test); lam + phi^2 = 1.75 + 6.25 = 8; e = y*(5) - y_hat(4) = 8 - 4 = 4;
    # u(4) = u(3) + rho * phi / 8 * e = 1.5 + 0.5 * 2.5 / 8 * 4 = 1.5 + 0.625 = 2.125.
    law = MFACLaw(eta=0.5, mu=0.75, lam=1.75, eps=1e-3, phi0=2.0, rho=0.5)
    y_hat, dy_hat, u, y_star = histories()
    u_t = law.start(1, STEPS).step(T, y_hat, dy_hat, u, y_star)
    assert u_t[0] == 2.125

    reads_y_star_t = 1.5 + 0.5 * 2.5 / 8 * (7 - 4)  # y*(t) = 7: 1.96875
    rho_ignored = 1.5 + 2.5 / 8 * 4  # 2.75
    old_phi = 1.5 + 0.5 * 2.0 / (1.75 + 4.0) * 4  # phi(t-1) = phi0 = 2: 2.1956...
    old_y = 1.5 + 0.5 * 2.5 / 8 * (8 - 1)  # y_hat(t-1) = 1: 2.59375
    from_u_t_minus_2 = 1.0 + 0.625  # u(t-2) as the base: 1.625
    differ(2.125, reads_y_star_t, rho_ignored, old_phi, old_y, from_u_t_minus_2)


# --------------------------------------------------------------------------- law (22), Nu = 1
def test_law_22_nu_1_step_by_hand():
    # N = 3, lam = 1.25, rho = 0.5, phi(4) = 2.5: N phi^2 + lam = 18.75 + 1.25 = 20;
    # sum_{j=1..3} (y*(4+j) - y_hat(4)) = (8 + 10 + 16) - 3 * 4 = 22;
    # Δu = 2.5 * 22 / 20 = 2.75; u(4) = 1.5 + 0.5 * 2.75 = 2.875.
    law = PredictiveLaw(N=3, Nu=1, eta=0.5, mu=0.75, lam=1.25, eps=1e-3, phi0=2.0, rho=0.5)
    y_hat, dy_hat, u, y_star = histories()
    u_t = law.start(1, STEPS).step(T, y_hat, dy_hat, u, y_star)
    assert u_t[0] == 2.875

    window_t_to_t_plus_n_minus_1 = 1.5 + 0.5 * 2.5 * ((7 + 8 + 10) - 12) / 20  # y*(4..6): 2.3125
    window_t_plus_2 = 1.5 + 0.5 * 2.5 * ((10 + 16 + 20) - 12) / 20  # y*(6..8): 3.625
    rho_ignored = 1.5 + 2.75  # 4.25
    no_n_in_denominator = 1.5 + 0.5 * 2.5 * 22 / (6.25 + 1.25)  # phi^2 + lam: 5.1666...
    horizon_n_minus_1 = 1.5 + 0.5 * 2.5 * ((8 + 10) - 8) / (2 * 6.25 + 1.25)  # only y*(5), y*(6)
    differ(2.875, window_t_to_t_plus_n_minus_1, window_t_plus_2, rho_ignored, no_n_in_denominator,
           horizon_n_minus_1)


# --------------------------------------------------------------------------- law (22), Nu = 2
def test_law_22_nu_2_step_by_hand():
    # phi(4) = a = 2.5. AR (18)-(20), n_p = 2, delta = 1, theta0 = (0.5, 0.25), history
    # Phi(3) = [phi0, phi0] = [2, 2]: ||Phi||^2 = 8, innovation 2.5 - (1 + 0.5) = 1,
    # theta(4) = (0.5 + 2/9, 0.25 + 2/9) = (13/18, 17/36);
    # phi(5) = b = 13/18 * 2.5 + 17/36 * 2 = (65 + 34)/36 = 11/4 = 2.75.
    # G1 = [[a, 0], [a, b], [a, b]], E = Y*_3(5) - 1 y_hat(4) = [8, 10, 16] - 4 = [4, 6, 12].
    # G1'G1 + lam I (lam = 1.25) = [[3a^2 + 1.25, 2ab], [2ab, 2b^2 + 1.25]] = [[20, 13.75], [13.75, 16.375]],
    # det = 327.5 - 189.0625 = 138.4375 = 2215/16; G1'E = [a * 22, b * 18] = [55, 49.5].
    # ΔU_0 = (16.375 * 55 - 13.75 * 49.5) / det = 220 / 138.4375 = 704/443,
    # ΔU_1 = (20 * 49.5 - 13.75 * 55) / det = 233.75 / 138.4375 = 748/443;
    # u(4) = 1.5 + 0.5 * 704/443 = 1.5 + 352/443.
    law = PredictiveLaw(N=3, Nu=2, n_p=2, delta=1.0, M=10.0, theta0=(0.5, 0.25), eta=0.5, mu=0.75, lam=1.25,
                        eps=1e-3, phi0=2.0, rho=0.5)
    y_hat, dy_hat, u, y_star = histories()
    run = law.start(1, STEPS)
    u_t = run.step(T, y_hat, dy_hat, u, y_star)
    right = 1.5 + 352 / 443
    assert u_t[0] == pytest.approx(right, rel=1e-15, abs=0)
    np.testing.assert_allclose(run.predictor.theta[0], [13 / 18, 17 / 36], rtol=1e-15)

    def first_move(G, E, lam=1.25):
        return np.linalg.solve(G.T @ G + lam * np.eye(2), G.T @ E)

    a, b = 2.5, 2.75
    G = np.array([[a, 0], [a, b], [a, b]])
    E = np.array([4.0, 6.0, 12.0])
    window_t = 1.5 + 0.5 * first_move(G, np.array([7.0, 8.0, 10.0]) - 4)[0]  # y*(t ... t+N-1)
    last_move = 1.5 + 0.5 * 748 / 443  # applies ΔU_1 instead of ΔU_0
    rho_ignored = 1.5 + 704 / 443
    no_ar = 1.5 + 0.5 * first_move(np.array([[a, 0], [a, a], [a, a]]), E)[0]  # phi(t+1) := phi(t)
    upper = 1.5 + 0.5 * first_move(np.array([[a, b], [0, b], [0, 0]]), E)[0]  # G1 transposed pattern
    old_y = 1.5 + 0.5 * first_move(G, E + 3)[0]  # y_hat(t-1) = 1
    differ(right, window_t, last_move, rho_ignored, no_ar, upper, old_y)


# --------------------------------------------------------------------------- AR (18)-(21)
def test_ar_update_and_prediction_18_21_by_hand():
    # Phi(t-1) = [phi(t-1), phi(t-2)] = [1.5, 1.0], theta(t-1) = (0.5, 0.25), delta = 0.75, phi(t) = 2:
    # delta + ||Phi||^2 = 0.75 + 2.25 + 1 = 4; innovation 2 - (0.75 + 0.25) = 1;
    # theta(t) = (0.5 + 1.5/4, 0.25 + 1/4) = (0.875, 0.5).
    # phi(t+1) = 0.875 * 2 + 0.5 * 1.5 = 2.5; phi(t+2) = 0.875 * 2.5 + 0.5 * 2 = 3.1875 (uses the prediction).
    ar = ARPredictor(1, n_p=2, delta=0.75, M=10.0, theta0=(0.5, 0.25), phi0=1.0, eps=1e-3)
    ar.history = np.array([[1.5, 1.0]])
    ar.update(np.array([2.0]))
    assert ar.theta[0].tolist() == [0.875, 0.5]
    assert ar.history[0].tolist() == [2.0, 1.5]
    assert ar.predict(2)[0].tolist() == [2.5, 3.1875]

    # wrong readings:
    shifted_first = np.array([0.5, 0.25]) + np.array([2.0, 1.5]) / (0.75 + 6.25) * (2 - (1.0 + 0.375))  # Phi(t)
    no_delta = np.array([0.5, 0.25]) + np.array([1.5, 1.0]) / 3.25 * 1.0
    for theta in (shifted_first, no_delta):
        differ(0.875, theta[0])
    differ(2.5, 0.875 * 1.5 + 0.5 * 1.0,  # predicts from the unshifted window [phi(t-1), phi(t-2)]
           0.5 * 2 + 0.875 * 1.5)  # theta applied in reverse order
    differ(3.1875, 2.5,  # phi(t+2) from [phi(t), phi(t-1)] again: predictions not fed forward
           0.5 * 2.5 + 0.25 * 2.0)  # theta(t-1) used for the prediction

    # (19)'s reset fires at ||theta(t)|| >= M: ||(0.875, 0.5)|| = sqrt(1.015625) = 1.00778 ...
    for M, reset in ((1.0, True), (1.0078125, False)):
        ar = ARPredictor(1, n_p=2, delta=0.75, M=M, theta0=(0.5, 0.25), phi0=1.0, eps=1e-3)
        ar.history = np.array([[1.5, 1.0]])
        ar.update(np.array([2.0]))
        assert ar.reset[0] == reset
        assert ar.theta[0].tolist() == ([0.5, 0.25] if reset else [0.875, 0.5])
    # (21): a predicted value of the wrong sign is replaced by phi(1) (here phi0 = 1)
    ar = ARPredictor(1, n_p=2, delta=0.75, M=10.0, theta0=(0.5, 0.25), phi0=1.0, eps=1e-3)
    ar.theta, ar.history = np.array([[-1.0, 0.5]]), np.array([[2.0, 1.0]])
    # phi(t+1) = -1 * 2 + 0.5 * 1 = -1.5 -> 1; phi(t+2) = -1 * 1 + 0.5 * 2 = 0 (<= eps) -> 1
    assert ar.predict(2)[0].tolist() == [1.0, 1.0]
    differ(1.0, -1.0 * -1.5 + 0.5 * 2.0)  # the unreset -1.5 fed forward would give 2.5


# --------------------------------------------------------------------------- encoder/decoder (10)-(13)
def test_encoder_decoder_10_13_with_hold_by_hand():
    # upsilon(k) = 2^-k (GeometricScaling(1, 0.5, floor 0)), unit quantizer q(z) = round half away from zero.
    # The value received at time t is coded with upsilon(t-1). h = 1, 1, 1, 0, 1.
    # Columns: y channel (y_c - m)/ups -> sigma -> m; Δy channel Δy_c, (Δy_c - m)/ups -> sigma -> m.
    #  t  y    y_c   upsilon(t-1)   y channel              Δy channel
    #  1  2.3  2.3   1              2.3  ->  2  -> 2       2.3,  2.3 ->  2  -> 2
    #  2  2.9  2.9   0.5            1.8  ->  2  -> 3       0.6, -2.8 -> -3  -> 0.5
    #  3  2.6  2.6   0.25          -1.6  -> -2  -> 2.5    -0.3, -3.2 -> -3  -> -0.25
    #  4  7.0  2.6   0.125 (lost)   0.8  ->  1  -> 2.625   0,    2.0 ->  2  -> 0
    #  5  2.0  2.0   0.0625       -10    -> -10 -> 2      -0.6, -9.6 -> -10 -> -0.625
    y = np.array([2.3, 2.9, 2.6, 7.0, 2.0])
    h = np.array([True, True, True, False, True])
    run = Receiver("hold", "encoder", GeometricScaling(1.0, 0.5, 0.0)).start(1, 5, UniformQuantizer())
    got = np.array([[float(x[0]) for x in run.receive(t, y[t - 1 : t], h[t - 1 : t])] for t in range(1, 6)])
    y_c, y_hat, dy_hat = got.T
    np.testing.assert_array_equal(y_c, [2.3, 2.9, 2.6, 2.6, 2.0])
    assert y_hat.tolist() == [2.0, 3.0, 2.5, 2.625, 2.0]
    assert dy_hat.tolist() == [2.0, 0.5, -0.25, 0.0, -0.625]
    # largest levels sent: 10 on both channels -> 2 * ceil(log2 21) = 10 bits
    assert run.bits()[0] == 10

    # wrong readings, by the same recursion with the slip in it:
    def code(values, ups):
        m, out = 0.0, []
        for z, v in zip(values, ups):
            m += v * math.copysign(math.floor(abs((z - m) / v) + 0.5), z - m)
            out.append(m)
        return out

    right = code(y_c, [1, 0.5, 0.25, 0.125, 0.0625])
    assert right == y_hat.tolist()  # the helper agrees where it should
    assert code(y_c, [0.5, 0.25, 0.125, 0.0625, 0.03125]) != right  # upsilon(t): [2.5, 3.0, 2.625, ...]
    assert code([2.3, 2.9, 2.6, 7.0, 2.0], [1, 0.5, 0.25, 0.125, 0.0625]) != right  # current y on loss
    assert code([2.3, 2.9, 2.6, 0.0, 2.0], [1, 0.5, 0.25, 0.125, 0.0625]) != right  # zero on loss


def test_hold_last_on_a_known_mask():
    # y(t) = 1, 2, ..., 8; h = 0 1 0 0 1 1 0 1; nothing arrived at t = 1: the initial output 0.
    y = np.arange(1.0, 9.0)
    h = np.array([0, 1, 0, 0, 1, 1, 0, 1], dtype=bool)
    hold = Receiver("hold", "none").start(1, 8, None)
    zero = Receiver("zero", "none").start(1, 8, None)
    y_c = [float(hold.receive(t, y[t - 1 : t], h[t - 1 : t])[0][0]) for t in range(1, 9)]
    y_z = [float(zero.receive(t, y[t - 1 : t], h[t - 1 : t])[0][0]) for t in range(1, 9)]
    assert y_c == [0.0, 2.0, 2.0, 2.0, 5.0, 6.0, 6.0, 8.0]
    assert y_z == [0.0, 2.0, 0.0, 0.0, 5.0, 6.0, 0.0, 8.0]
    assert y_c != y.tolist()  # "hold" that passes the current (lost) y on would give 1, 2, ..., 8
    assert y_c != [0.0, 2.0, 2.0, 3.0, 5.0, 6.0, 6.0, 8.0]  # holding y(t-1) instead of the last arrival


# --------------------------------------------------------------------------- the decoding error, exactly
@pytest.mark.parametrize("step", [1.0, 0.25])
def test_decoding_error_is_upsilon_t_minus_1_times_a_half_bounded_eps(step):
    # y_hat(t) - y_c(t) = upsilon(t-1) eps(t), |eps| <= step/2 (unsaturated), with the paper's 1/t.
    # The signal starts with y(2) - y(1) = 0.4 step, whose coding error 0.4 step exceeds upsilon(2)/2
    # relative to upsilon(2) = 1/2: so the same check with upsilon(t) must fail there.
    rng = np.random.default_rng(11)
    n = 300
    y = np.concatenate([[0.0, 0.4 * step], 0.4 * step + np.cumsum(rng.normal(0, 2, n - 2))])
    h = rng.random(n) < 0.6
    h[:3] = True
    run = Receiver("hold", "encoder").start(1, n, UniformQuantizer(step=step))
    ups = InverseTimeScaling().values(n)
    rows = []
    for t in range(1, n + 1):
        y_c, y_hat, dy_hat = (float(x[0]) for x in run.receive(t, y[t - 1 : t], h[t - 1 : t]))
        (enc_y, enc_dy), (dec_y, dec_dy) = run.encoders, run.decoders
        # lock-step (10)/(11) on both channels: the decoder's value is the encoder's m(t), bit for bit
        assert y_hat == enc_y.state[0] == dec_y.value[0]
        assert dy_hat == enc_dy.state[0] == dec_dy.value[0]
        rows.append((t, y_c, y_hat, dy_hat))
    t, y_c, y_hat, dy_hat = map(np.array, zip(*rows))
    dy_c = np.diff(y_c, prepend=0.0)
    half = step / 2 * (1 + 1e-9)
    for decoded, sent in ((y_hat, y_c), (dy_hat, dy_c)):
        eps = (decoded - sent) / ups[t - 1]
        assert np.all(np.abs(eps) <= half)
        # the increments the decoder adds are upsilon(t-1) times a whole number of steps
        levels = np.diff(decoded, prepend=0.0) / ups[t - 1] / step
        np.testing.assert_allclose(levels, np.round(levels), atol=1e-6)
        assert np.abs(levels).max() > 1  # not trivially zero
        # dividing by upsilon(t) instead breaks the bound (at t = 2 at least)
        wrong = (decoded - sent) / ups[t]
        assert np.abs(wrong[1]) > step / 2 and np.any(np.abs(wrong) > half)
