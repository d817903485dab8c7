"""The uniform quantizer with a step per output channel, and several quantizers side by side
over the realizations of one batch (``RealizationQuantizer``), on values worked by hand.

Steps are powers of two and the inputs dyadic, so every level and value below is exact.
"""

import math
import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import UniformQuantizer
from toolbox.network.quantizer import RealizationQuantizer

INF = math.inf


def test_a_step_per_channel_is_stored_as_a_tuple_of_floats():
    """A tuple, list or array of steps is kept as a tuple of floats, one per channel; a
    sequence of one step is that single step (it serves every channel)."""
    q = UniformQuantizer(step=(0.5, 2))
    assert q.step == (0.5, 2.0) and type(q.step) is tuple and all(type(s) is float for s in q.step)
    assert q.channels == 2
    assert UniformQuantizer(step=np.array([1, 4, 8])).step == (1.0, 4.0, 8.0)
    assert UniformQuantizer(step=[1, 4, 8]).channels == 3
    one = UniformQuantizer(step=[0.25])
    assert one.step == 0.25 and type(one.step) is float and one.channels is None
    assert one == UniformQuantizer(step=0.25)
    assert UniformQuantizer(step=0.5).channels is None and UniformQuantizer().channels is None


@pytest.mark.parametrize("step, message", [
    ((1.0, 0.0), "invalid step[1]=0.0: expected > 0"),
    ([-0.5, 1.0], "invalid step[0]=-0.5: expected > 0"),
    ((1.0, INF), "invalid step=(1.0, inf): expected a 1-D sequence of finite real numbers"),
    ((1.0, "a"), "invalid step=(1.0, 'a'): expected a sequence of real numbers"),
    (-1.0, "invalid step=-1.0: expected > 0"),
    ((), "invalid step=(): expected a number > 0, or one per output channel (none given)"),
    (np.array([]), "invalid step=array([], dtype=float64): expected a number > 0, or one per output channel "
                   "(none given)"),
])
def test_bad_steps_are_refused_by_name(step, message):
    """Each step of a sequence is checked by its index, the sequence by its whole value; an
    empty sequence (no channel to quantize) is refused."""
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        UniformQuantizer(step=step)


def test_a_step_per_channel_quantizes_each_column_with_its_own_step():
    """Rows of ``(B, 2)`` values with steps 0.5 and 2: level ``floor(|z| / step + 1/2)`` with
    its sign, ties away from zero, saturated at 3; the value is ``step * level`` per column."""
    q = UniformQuantizer(step=(0.5, 2.0), levels=3)
    z = np.array([[0.25, 1.0], [-0.75, -3.0], [10.0, 2.9], [-0.2, -100.0]])
    levels = q.index(z)
    np.testing.assert_array_equal(levels, [[1.0, 1.0], [-2.0, -2.0], [3.0, 1.0], [-0.0, -3.0]])
    assert np.signbit(levels[3, 0])  # copysign keeps the sign of a value that rounds to 0
    np.testing.assert_array_equal(q.value_of(levels), [[0.5, 2.0], [-1.0, -4.0], [1.5, 2.0], [0.0, -6.0]])
    np.testing.assert_array_equal(q(z), q.value_of(levels))
    # A level or a value given as one number serves every channel: step * level per channel.
    np.testing.assert_array_equal(q.value_of(3), [1.5, 6.0])
    np.testing.assert_array_equal(q.index(1.0), [2.0, 1.0])
    np.testing.assert_array_equal(q(1.0), [1.0, 2.0])
    unbounded = UniformQuantizer(step=(0.5, 2.0))
    np.testing.assert_array_equal(unbounded.index(z[2:]), [[20.0, 1.0], [-0.0, -50.0]])
    np.testing.assert_array_equal(unbounded(z[2:]), [[10.0, 2.0], [0.0, -100.0]])


def test_one_step_quantizes_a_value_by_hand():
    """The single-step path of ``index``, ``value_of`` and the call: step 0.25, top level 5."""
    q = UniformQuantizer(step=0.25, levels=5)
    z = np.array([0.125, -0.375, 0.3, 4.0])
    np.testing.assert_array_equal(q.index(z), [1.0, -2.0, 1.0, 5.0])
    np.testing.assert_array_equal(q.value_of(np.array([1.0, -2.0, 7.0])), [0.25, -0.5, 1.75])
    np.testing.assert_array_equal(q(z), [0.25, -0.5, 0.25, 1.25])


def test_realization_quantizer_gives_each_block_its_own_quantizer():
    """Two realizations with step 0.5 and top level 3, then one with step 2 unbounded: the
    steps and top levels laid out per realization, and each realization's levels and values
    those of its own quantizer alone."""
    a, b = UniformQuantizer(step=0.5, levels=3), UniformQuantizer(step=2.0)
    rq = RealizationQuantizer([a, b], [2, 1])
    np.testing.assert_array_equal(rq._step, [0.5, 0.5, 2.0])
    assert rq._step.dtype == np.float64
    np.testing.assert_array_equal(rq.levels, [3.0, 3.0, INF])
    assert rq.bounded is True
    z = np.array([10.0, -0.3, 7.0])
    np.testing.assert_array_equal(rq.index(z), [3.0, -1.0, 4.0])
    np.testing.assert_array_equal(rq(z), [1.5, -0.5, 8.0])
    np.testing.assert_array_equal(rq.value_of(np.array([1.0, 2.0, 3.0])), [0.5, 1.0, 6.0])
    for k, q in ((0, a), (1, a), (2, b)):
        assert rq(z)[k] == q(z[k : k + 1])[0]


def test_realization_quantizer_is_bounded_only_if_one_block_is():
    """Every block unbounded: no saturation at all; one bounded block among them: the
    saturation applies, elementwise, to its realizations only."""
    free = RealizationQuantizer([UniformQuantizer(step=1.0), UniformQuantizer(step=4.0)], [1, 1])
    assert free.bounded is False
    np.testing.assert_array_equal(free(np.array([100.0, 100.0])), [100.0, 100.0])
    mixed = RealizationQuantizer([UniformQuantizer(step=1.0), UniformQuantizer(step=4.0, levels=2)], [1, 1])
    assert mixed.bounded is True
    np.testing.assert_array_equal(mixed(np.array([100.0, 100.0])), [100.0, 8.0])


def test_realization_quantizer_with_channels_gives_each_row_its_steps():
    """Output channels: a quantizer with a step per channel and one with a single step, two
    realizations of the first and one of the second; the steps are ``(B, channels)`` and the
    top levels one per row, so each row saturates at its own quantizer's level."""
    a, b = UniformQuantizer(step=(0.5, 2.0), levels=2), UniformQuantizer(step=1.0, levels=4)
    rq = RealizationQuantizer([a, b], [2, 1], channels=2)
    np.testing.assert_array_equal(rq._step, [[0.5, 2.0], [0.5, 2.0], [1.0, 1.0]])
    np.testing.assert_array_equal(rq.levels, [[2.0], [2.0], [4.0]])
    z = np.array([[0.5, 2.0], [-9.0, 9.0], [3.0, -9.0]])
    np.testing.assert_array_equal(rq.index(z), [[1.0, 1.0], [-2.0, 2.0], [3.0, -4.0]])
    np.testing.assert_array_equal(rq(z), [[0.5, 2.0], [-1.0, 4.0], [3.0, -4.0]])
    np.testing.assert_array_equal(rq(z)[:2], a(z[:2]))
    np.testing.assert_array_equal(rq(z)[2:], b(z[2:]))
