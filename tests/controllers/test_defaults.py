"""Documented defaults that the presets never reach.

Every preset passes its parameters explicitly, so a default that only a bare
construction uses (``PredictiveLaw(Nu=3)``, ``Receiver.naive()``, a factory's
argument) is invisible to the closed-loop tests. These pin them, and the receiver's
bits and error messages for an unquantized channel / a bad field. The comment above
each test says what it catches.
"""

import re

import numpy as np
import pytest

from toolbox.controllers import PredictiveLaw
from toolbox.errors import ParameterError
from toolbox.network import ConstantScaling, GeometricScaling, InverseTimeScaling, Receiver, UniformQuantizer


# theta0 = (1/n_p, ..., 1/n_p) when None (the 1.0 / n_p, the "is None" test), and the
# normalised theta0 is the one stored in the field.
@pytest.mark.parametrize("n_p", [1, 3, 4])
def test_default_theta0_is_one_over_n_p_per_entry(n_p):
    law = PredictiveLaw(Nu=3, n_p=n_p)
    assert isinstance(law.theta0, tuple)
    np.testing.assert_allclose(law.theta0, np.full(n_p, 1.0 / n_p), rtol=1e-15, atol=0)
    assert PredictiveLaw(Nu=3, n_p=n_p, theta0=None).theta0 == law.theta0


def test_given_theta0_is_stored_as_a_tuple_of_floats():
    law = PredictiveLaw(Nu=3, theta0=np.array([0.3, 0.2, 0.1]))
    assert law.theta0 == (0.3, 0.2, 0.1)
    assert type(law.theta0) is tuple and all(type(v) is float for v in law.theta0)


# The AR predictor of a Nu > 1 run starts from the law's theta0 (default or given).
@pytest.mark.parametrize("theta0", [None, (0.5, 0.25, 0.125)])
def test_a_nu_3_run_starts_its_ar_predictor_from_theta0(theta0):
    law = PredictiveLaw(Nu=3, theta0=theta0)
    run = law.start(2, 10)
    expected = np.full(3, 1 / 3) if theta0 is None else np.array(theta0)
    np.testing.assert_allclose(run.predictor.theta, np.vstack([expected, expected]), rtol=1e-15, atol=0)
    assert PredictiveLaw(Nu=1).start(2, 10).predictor is None  # Nu = 1: the closed form, no predictor


# The receiver factories pass on every argument (one dropped would let the class
# default apply).
def test_naive_receiver_is_zero_on_loss_with_the_plain_quantizer():
    assert Receiver.naive() == Receiver("zero", "plain")
    assert Receiver.naive().coding == "plain" and Receiver.naive().channels == 1


@pytest.mark.parametrize("scaling", [ConstantScaling(0.5), GeometricScaling(initial=1.0, ratio=0.9)])
def test_imfapc_receiver_keeps_the_scaling_it_is_given(scaling):
    r = Receiver.imfapc(scaling)
    assert r == Receiver("hold", "encoder", scaling)
    # the run decodes with this schedule: upsilon(0..4) of the encoder/decoder
    np.testing.assert_array_equal(r.start(1, 4, UniformQuantizer()).upsilon, scaling.values(4))


def test_imfapc_receiver_defaults_to_inverse_time_scaling():
    assert Receiver.imfapc() == Receiver("hold", "encoder", InverseTimeScaling())
    np.testing.assert_array_equal(Receiver.imfapc().scaling.values(4), [1.0, 1.0, 0.5, 1 / 3, 0.25])


# Reported only: the bits of an unquantized channel (64, one IEEE double, as a float array).
@pytest.mark.parametrize("coding", ["encoder", "plain", "none"])
def test_an_unquantized_channel_reports_64_bits_per_sample(coding):
    bits = Receiver("hold", coding).start(3, 5, None).bits()
    assert bits.dtype == np.float64
    np.testing.assert_array_equal(bits, [64.0, 64.0, 64.0])


# The receiver's errors name the field, the value and what is allowed, word for word.
@pytest.mark.parametrize("kw, message", [
    (dict(compensation="x"), "invalid receiver.compensation='x': expected one of 'hold', 'zero'"),
    (dict(coding="y"), "invalid receiver.coding='y': expected one of 'encoder', 'plain', 'none'"),
    (dict(scaling=0.5), "invalid receiver.scaling=0.5: expected a ScalingSchedule"),
])
def test_receiver_errors_give_the_field_the_value_and_the_choices(kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        Receiver(**kw)
