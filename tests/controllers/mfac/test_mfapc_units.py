"""Small units of the compact form and of law (22), checked directly: the norm of the compact
law's weight ``lam + ||Φ||^2`` (toolbox/controllers/mfac/compact.py), the unconstrained step
of (22) with a weight per realization or per input (toolbox/controllers/mfac/prediction.py)
and the run of (22) taking its numbers per realization (toolbox/controllers/mfac/predictive.py).
No closed loop is run here.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers.mfac.compact import MFACLaw, squared_norm
from toolbox.controllers.mfac.estimation import ARPredictor
from toolbox.controllers.mfac.prediction import prediction_matrix, predictive_increments, predictive_step_nu1
from toolbox.controllers.mfac.predictive import PredictiveLaw
from toolbox.errors import ParameterError

# -- the compact law's norm ----------------------------------------------------------------------


def test_an_unknown_norm_is_refused_under_its_own_name():
    """``norm`` outside {"frobenius", "spectral"} fails construction, and the error names
    ``norm`` (the field a user set), with the value and the choices."""
    with pytest.raises(ParameterError) as err:
        MFACLaw(norm="l1")
    assert err.value.name == "norm"
    assert err.value.value == "l1"
    assert "'frobenius', 'spectral'" in str(err.value)


def test_squared_norm_defaults_to_the_frobenius_norm_of_every_block():
    """Without ``norm`` and ``blocks`` every trailing ``p × q`` block of a stack (here three
    2 × 2 blocks, a 3-D array) gives the sum of its squared elements, shape ``(B, 1, 1)``.
    The elements are small integers, so the sums are exact."""
    phi = np.array([[[1.0, 2.0], [3.0, 4.0]],
                    [[0.0, -1.0], [2.0, 0.0]],
                    [[5.0, 0.0], [0.0, -2.0]]])
    out = squared_norm(phi)
    assert out.shape == (3, 1, 1)
    np.testing.assert_array_equal(out[:, 0, 0], [30.0, 5.0, 29.0])


def test_squared_norm_of_blocks_in_a_deeper_stack_reads_the_last_two_axes():
    """A stack with two leading axes ``(B, K, p, q)`` (the run's shape) gives one number
    per block, shape ``(B, K, 1, 1)``, for both norms; the spectral one of a diagonal block
    is its largest squared diagonal element (the Frobenius sums are exact for these
    integers; the singular values are computed, so to a few units of rounding)."""
    phi = np.zeros((2, 3, 2, 2))
    phi[..., 0, 0] = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    phi[..., 1, 1] = -2.0
    frob = squared_norm(phi, "frobenius")
    spec = squared_norm(phi, "spectral")
    assert frob.shape == spec.shape == (2, 3, 1, 1)
    np.testing.assert_array_equal(frob[..., 0, 0], [[5.0, 8.0, 13.0], [20.0, 29.0, 40.0]])
    np.testing.assert_allclose(spec[..., 0, 0], [[4.0, 4.0, 9.0], [16.0, 25.0, 36.0]], rtol=1e-15)


def test_spectral_squared_norm_of_a_three_dimensional_stack_is_the_largest_singular_value_squared():
    """The spectral norm of each 2 × 2 block of a ``(B, p, q)`` stack is its largest singular
    value squared, the number numpy's SVD gives (the same LAPACK routine, so equal to the
    last bit), and it differs from the Frobenius norm where the block has rank two."""
    phi = np.array([[[1.0, 2.0], [3.0, 4.0]], [[2.0, 0.0], [0.0, 1.0]]])
    out = squared_norm(phi, "spectral")
    assert out.shape == (2, 1, 1)
    expected = np.linalg.svd(phi, compute_uv=False)[:, 0] ** 2
    np.testing.assert_array_equal(out[:, 0, 0], expected)
    assert out[1, 0, 0] == 4.0  # diag(2, 1): 2^2, where the Frobenius norm gives 5
    assert squared_norm(phi, "frobenius")[1, 0, 0] == 5.0


@pytest.mark.parametrize("shape", [(2, 1), (1, 2)], ids=["column", "row"])
def test_spectral_squared_norm_of_a_column_or_a_row_goes_through_the_singular_value(shape):
    """Only a 1 × 1 block skips the singular values under ``norm="spectral"``: a 2 × 1 block
    (two outputs, one input) and a 1 × 2 block (one output, two inputs) give the largest
    singular value squared, bit for bit as numpy's SVD has it. For the elements 1 and 3 that is
    10.000000000000002 on this platform where the sum of the squares is exactly 10, so a
    run with the spectral norm reproduces the singular-value formula's bits, not the sum's."""
    phi = np.array([1.0, 3.0]).reshape(1, *shape)
    out = squared_norm(phi, "spectral")
    expected = np.linalg.svd(phi, compute_uv=False)[:, 0] ** 2
    np.testing.assert_array_equal(out[:, 0, 0], expected)
    assert squared_norm(phi, "frobenius")[0, 0, 0] == 10.0
    np.testing.assert_allclose(out[0, 0, 0], 10.0, rtol=4e-16)  # the same number up to rounding


def test_squared_norm_of_a_one_by_one_block_is_the_square_under_both_norms():
    """A 1 × 1 block is ``phi * phi`` under either norm, bit for bit (the single-channel law)."""
    phi = np.array([0.1, -0.7, 3.3]).reshape(3, 1, 1)
    np.testing.assert_array_equal(squared_norm(phi, "spectral"), phi * phi)
    np.testing.assert_array_equal(squared_norm(phi, "frobenius"), phi * phi)


def test_squared_norm_without_blocks_squares_every_number():
    """``blocks=False`` squares each number on its own, whatever the array's shape (no block
    axes are summed), bit for bit."""
    phi = np.array([[0.5, -3.0, 0.1], [2.0, 0.0, -0.7]])
    out = squared_norm(phi, "frobenius", blocks=False)
    assert out.shape == phi.shape
    np.testing.assert_array_equal(out, phi * phi)
    np.testing.assert_array_equal(out[0, :2], [0.25, 9.0])


# -- law (22) with Nu = 1: the closed form ---------------------------------------------------------


@pytest.mark.parametrize("q", [1, 2])
def test_closed_form_with_nu_1_takes_one_block_without_a_batch_axis(q):
    """``phi`` of shape ``(p, q)`` (the ``...`` of ``(..., p, q)`` empty) is one block, not
    ``p`` single-channel realizations: its first move is the general solve of (22) with
    ``G1`` the block repeated ``N`` times (a ``q × q`` system; one input: a division), to
    rounding (1e-12: a 2 × 2 solve against a 10 × 2 one)."""
    rng = np.random.default_rng(11)
    phi = rng.uniform(0.2, 2.0, (2, q))
    err = rng.normal(size=(5, 2))
    lam = np.array([1.0, 4.0][:q])
    closed = predictive_step_nu1(phi, err.sum(axis=0), 5, lam)
    general = predictive_increments(prediction_matrix(phi[None, None], 5), err.reshape(1, 10), lam[None])[0]
    assert closed.shape == (q,)
    np.testing.assert_allclose(closed, general, rtol=1e-12)


@pytest.mark.parametrize("q", [1, 2])
def test_closed_form_with_nu_1_and_blocks_takes_one_weight_as_a_plain_number(q):
    """``lam`` may be one float for every input of a block run (a scalar, not an array):
    the step is the one with that weight repeated per input, bit for bit (both add the same
    number to the same diagonal)."""
    rng = np.random.default_rng(12)
    phi = rng.uniform(0.2, 2.0, (4, 2, q))
    error_sum = rng.normal(size=(4, 2))
    scalar = predictive_step_nu1(phi, error_sum, 5, 3.0)
    per_input = predictive_step_nu1(phi, error_sum, 5, np.full(q, 3.0))
    assert scalar.shape == (4, q)
    np.testing.assert_array_equal(scalar, per_input)


# -- the run of (22) with one number per realization ------------------------------------------------

STEPS = 12


def _closed_loop(run, batch):
    """``u`` of a run on ``y(t+1) = 0.6 y(t) + 0.5 u(t)`` from rest, tracking 1 (no network)."""
    y_star = np.ones(STEPS + 10)
    y, dy, u = (np.zeros((STEPS + 1, batch)) for _ in range(3))
    for t in range(2, STEPS):
        u[t] = run.step(t, y, dy, u, y_star)
        y[t + 1] = 0.6 * y[t] + 0.5 * u[t]
        dy[t + 1] = y[t + 1] - y[t]
    return u[:STEPS]


@pytest.mark.parametrize("Nu", [1, 2, 3])
def test_lam_per_realization_gives_each_realization_the_run_of_its_own_lam(Nu):
    """A run of (22) given ``lam`` per realization computes, in realization ``b``, what a
    run of the law at ``lam[b]`` computes, bit for bit, with ``Nu = 1`` (the closed form)
    and ``Nu > 1`` (the weight enters the solve once per move). The two weights (0.5 and
    4) give inputs that differ by more than 0.1, so a weight taken from the wrong
    realization, or on one move only, shows."""
    lams = [0.5, 4.0]
    run = PredictiveLaw(N=5, Nu=Nu, lam=1.0).start(2, STEPS)
    run.take_realization_values({"lam": np.array(lams)})
    u = _closed_loop(run, 2)
    assert np.abs(u[:, 0] - u[:, 1]).max() > 0.1
    for b, lam in enumerate(lams):
        alone = _closed_loop(PredictiveLaw(N=5, Nu=Nu, lam=lam).start(1, STEPS), 1)
        np.testing.assert_array_equal(u[:, b], alone[:, 0])


def test_numbers_per_realization_other_than_lam_leave_the_weights_of_the_moves_alone():
    """``eta`` and ``rho`` per realization, with ``Nu = 3``, are each realization's own run bit
    for bit (``lam`` stays the law's for every move)."""
    values = {"eta": np.array([0.3, 0.9]), "rho": np.array([0.4, 1.0])}
    run = PredictiveLaw(N=5, Nu=3, lam=2.0).start(2, STEPS)
    run.take_realization_values(values)
    u = _closed_loop(run, 2)
    for b in range(2):
        law = PredictiveLaw(N=5, Nu=3, lam=2.0, eta=values["eta"][b], rho=values["rho"][b])
        np.testing.assert_array_equal(u[:, b], _closed_loop(law.start(1, STEPS), 1)[:, 0])


# -- the estimate's sequence the constrained step builds G1 from -------------------------------------


def test_phi_sequence_is_the_estimate_then_the_ar_predictions_of_the_next_moves():
    """``phi_sequence`` (what the constrained step stacks into ``G1``) is ``Φ̂(t)`` followed by
    the AR predictor's ``Nu - 1`` predictions after it has taken ``Φ̂(t)``: bit for bit an
    ``ARPredictor`` of the law's settings fed the same estimates, step after step."""
    law = PredictiveLaw(N=5, Nu=3)
    run = law.start(2, STEPS)
    ar = ARPredictor(2, n_p=law.n_p, delta=law.delta, M=law.M, theta0=law.theta0, phi0=law.phi0, eps=law.eps)
    for phi in (np.array([1.0, 0.5]), np.array([0.8, 0.7]), np.array([1.2, 0.4])):
        sequence = run.phi_sequence(phi)
        ar.update(phi)
        assert sequence.shape == (2, 3)
        np.testing.assert_array_equal(sequence[:, 0], phi)
        np.testing.assert_array_equal(sequence[:, 1:], ar.predict(2))
    assert not np.array_equal(sequence[:, 1], sequence[:, 0])  # the predictions are not the estimate repeated


def test_phi_sequence_with_channels_has_the_plant_s_shape_per_move():
    """On a 2 × 2 plant the sequence is ``(B, Nu, ny, nu)``: move 0 the estimate matrix itself,
    the later moves each element's prediction; with ``Nu = 1`` the estimate alone."""
    phi = np.array([[[1.0, 0.1], [0.2, 0.9]], [[0.7, 0.0], [0.3, 1.1]]])
    sequence = PredictiveLaw(N=5, Nu=2).start(2, STEPS, ny=2, nu=2).phi_sequence(phi)
    assert sequence.shape == (2, 2, 2, 2)
    np.testing.assert_array_equal(sequence[:, 0], phi)
    assert not np.array_equal(sequence[:, 1], phi)
    single = PredictiveLaw(N=5, Nu=1).start(2, STEPS).phi_sequence(np.array([0.4, 0.6]))
    np.testing.assert_array_equal(single, [[0.4], [0.6]])
