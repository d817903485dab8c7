"""The quantizer's documented defaults, stored types and exact errors.

From toolbox/network/quantizer.py: ``for_bits``'s default step 1, the parameters
stored as plain floats, and the whole text of each error.
"""

import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import UniformQuantizer


def test_for_bits_defaults_to_step_one():
    q = UniformQuantizer.for_bits(3)
    assert q == UniformQuantizer(step=1.0, levels=3.0)
    np.testing.assert_array_equal(q(np.array([0.4, 0.6, 2.6, 9.0])), [0.0, 1.0, 3.0, 3.0])
    assert UniformQuantizer.for_bits(3, step=0.5).step == 0.5


def test_parameters_are_stored_as_plain_floats():
    q = UniformQuantizer(step=np.float32(0.5), levels=7)
    assert type(q.step) is float and type(q.levels) is float and q.levels == 7.0


@pytest.mark.parametrize("make, message", [
    (lambda: UniformQuantizer(step=0.0), "invalid step=0.0: expected > 0"),
    (lambda: UniformQuantizer(levels=0), "invalid levels=0: expected >= 1"),
    (lambda: UniformQuantizer(levels=2.5), "invalid levels=2.5: expected an integer >= 1 or inf"),
    (lambda: UniformQuantizer.for_bits(1), "invalid bits=1: expected an integer in [2, 52]"),
    (lambda: UniformQuantizer.for_bits(53), "invalid bits=53: expected an integer in [2, 52]"),
])
def test_invalid_parameters_are_rejected_with_their_exact_message(make, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        make()
