import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from toolbox.errors import ParameterError
from toolbox.network import ConstantScaling, Decoder, Encoder, GeometricScaling, InverseTimeScaling, UniformQuantizer


def _run_pair(values, quantizer, upsilon):
    enc, dec = Encoder(quantizer, values.shape[1]), Decoder(values.shape[1])
    decoded, states, sigmas = [], [], []
    for k, z in enumerate(values, start=1):
        sigma = enc.encode(z, upsilon[k - 1])
        decoded.append(dec.decode(sigma, upsilon[k - 1]))
        states.append(enc.state.copy())
        sigmas.append(sigma)
    return np.array(decoded), np.array(states), np.array(sigmas), enc


@given(seed=st.integers(0, 2**32 - 1), step=st.floats(0.05, 2.0))
@settings(max_examples=50, deadline=None)
def test_encoder_and_decoder_stay_in_lock_step_and_error_is_bounded(seed, step):
    rng = np.random.default_rng(seed)
    values = np.cumsum(rng.normal(0, 3, (300, 4)), axis=0)
    upsilon = InverseTimeScaling().values(300)
    decoded, states, _, _ = _run_pair(values, UniformQuantizer(step=step), upsilon)
    np.testing.assert_array_equal(decoded, states)  # y_hat(t) = m(t), every step, bit for bit
    err = np.abs(decoded - values)
    bound = upsilon[:300, None] * step / 2  # y_hat(k) - z(k) = upsilon(k-1) * eps, |eps| <= step/2
    assert np.all(err <= bound * (1 + 1e-9) + 1e-12)


def test_decoded_error_can_exceed_the_bound_only_when_the_quantizer_saturates():
    values = np.array([[0.0], [50.0], [50.0], [50.0]])
    q = UniformQuantizer(step=1.0, levels=3)
    decoded, _, sigmas, enc = _run_pair(values, q, np.ones(5))
    assert np.max(np.abs(sigmas)) == 3  # saturated
    np.testing.assert_array_equal(decoded[:, 0], [0, 3, 6, 9])
    assert enc.max_level[0] == 3


def test_bits_count_the_largest_level_sent():
    values = np.array([[0.2], [2.7], [-4.1]])
    _, _, sigmas, enc = _run_pair(values, UniformQuantizer(), np.ones(4))
    np.testing.assert_array_equal(sigmas[:, 0], [0, 3, -7])
    assert enc.max_level[0] == 7


def test_schedules():
    np.testing.assert_array_equal(InverseTimeScaling().values(4), [1, 1, 1 / 2, 1 / 3, 1 / 4])
    np.testing.assert_array_equal(ConstantScaling(0.5).values(2), [0.5, 0.5, 0.5])
    g = GeometricScaling(initial=1.0, ratio=0.5, floor=0.1).values(5)
    np.testing.assert_allclose(g, [1, 0.5, 0.25, 0.125, 0.1, 0.1])
    assert np.all(GeometricScaling(initial=1.0, ratio=0.01, floor=0.0).values(500) > 0)


@pytest.mark.parametrize("factory, name", [
    (lambda: ConstantScaling(0.0), "value"), (lambda: ConstantScaling(1.5), "value"),
    (lambda: GeometricScaling(initial=0.0), "initial"), (lambda: GeometricScaling(ratio=1.2), "ratio"),
    (lambda: GeometricScaling(initial=0.5, floor=0.6), "floor"),
])
def test_schedules_reject_bad_values(factory, name):
    with pytest.raises(ParameterError, match=name):
        factory()
