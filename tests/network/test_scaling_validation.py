"""What the encoder's scaling schedules accept, how they store it, and the exact error
for the rest.

In toolbox/network/coding.py the schedules' parameters are checked in (0, 1] (floor in
[0, initial]) and stored as plain floats; these pin the whole message, both ends of
each range and the stored type.
"""

import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import ConstantScaling, GeometricScaling


@pytest.mark.parametrize("schedule, kw, message", [
    (ConstantScaling, dict(value=0.0), "invalid value=0.0: expected in (0, 1]"),
    (ConstantScaling, dict(value=1.5), "invalid value=1.5: expected in (0, 1]"),
    (GeometricScaling, dict(initial=0.0), "invalid initial=0.0: expected in (0, 1]"),
    (GeometricScaling, dict(initial=1.5), "invalid initial=1.5: expected in (0, 1]"),
    (GeometricScaling, dict(ratio=0.0), "invalid ratio=0.0: expected in (0, 1]"),
    (GeometricScaling, dict(ratio=-0.5), "invalid ratio=-0.5: expected in (0, 1]"),
    (GeometricScaling, dict(ratio=1.5), "invalid ratio=1.5: expected in (0, 1]"),
    (GeometricScaling, dict(floor=-0.1), "invalid floor=-0.1: expected in [0, 1]"),
    (GeometricScaling, dict(initial=0.5, floor=0.6), "invalid floor=0.6: expected in [0, 0.5]"),
])
def test_invalid_parameters_are_rejected_with_their_exact_message(schedule, kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        schedule(**kw)


def test_boundary_values_are_accepted_and_used():
    np.testing.assert_array_equal(ConstantScaling(1.0).values(2), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(ConstantScaling(1e-9).values(1), [1e-9, 1e-9])
    g = GeometricScaling(initial=1.0, ratio=1.0, floor=1.0)  # no decay, floor = initial
    np.testing.assert_array_equal(g.values(3), [1.0, 1.0, 1.0, 1.0])
    g = GeometricScaling(initial=0.5, ratio=0.5, floor=0.0)  # floor 0: decays freely
    np.testing.assert_array_equal(g.values(3), [0.5, 0.25, 0.125, 0.0625])


def test_parameters_are_stored_as_plain_floats():
    assert type(ConstantScaling(np.float32(0.5)).value) is float
    g = GeometricScaling(np.float32(0.5), np.float32(0.5), np.float32(0.125))
    assert all(type(getattr(g, n)) is float for n in ("initial", "ratio", "floor"))
