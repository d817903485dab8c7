"""The receiver's run with output channels, a scaling schedule per realization and a
quantizer per realization, each compared with the runs it must equal (one realization,
one channel, one schedule at a time) or with values worked by hand.
"""

import numpy as np
import pytest

from toolbox.network import ConstantScaling, GeometricScaling, InverseTimeScaling, Receiver, UniformQuantizer
from toolbox.network.quantizer import RealizationQuantizer

STEPS = 12
RNG = np.random.default_rng(7)
# Outputs of 3 realizations x 2 channels over t = 1 ... STEPS, and their arrival flags.
Y = np.cumsum(RNG.normal(size=(STEPS, 3, 2)), axis=0)
H = RNG.random((STEPS, 3, 2)) < 0.7
H[0] = True


def feed(run, y, h):
    """The receiver's three outputs at t = 1 ... len(y), stacked along time."""
    out = [run.receive(t, y[t - 1], h[t - 1]) for t in range(1, len(y) + 1)]
    return [np.array(x) for x in zip(*out)]


def alone(receiver, y, h, quantizer, upsilon=None):
    """Outputs and bits of a run of the given realizations (and channels) by themselves."""
    run = receiver.start(y.shape[1] if y.ndim == 2 else y.shape[1:], len(y) + 1, quantizer, upsilon)
    return feed(run, y, h), run.bits()


SCHEDULES = [InverseTimeScaling(), ConstantScaling(0.5), GeometricScaling(initial=0.75, ratio=0.5, floor=0.125)]


def test_a_schedule_per_realization_gives_each_realization_the_run_of_its_own_schedule():
    """``upsilon`` of shape (steps + 1, B): realization b is coded with column b, exactly as a
    receiver with that schedule codes it alone (the three schedules give three different
    runs, so a column read for another realization shows)."""
    receiver = Receiver("hold", "encoder")
    q = UniformQuantizer(step=0.5)
    y, h = Y[:, :, 0], H[:, :, 0]
    ups = np.stack([s.values(STEPS + 1) for s in SCHEDULES], axis=1)
    (got, bits) = alone(receiver, y, h, q, upsilon=ups)
    for b, schedule in enumerate(SCHEDULES):
        (want, want_bits) = alone(Receiver("hold", "encoder", schedule), y[:, b : b + 1], h[:, b : b + 1], q)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g[:, b], w[:, 0])
        assert bits[b] == want_bits[0]
    assert not np.array_equal(got[1][:, 0], got[1][:, 1]) and not np.array_equal(got[1][:, 1], got[1][:, 2])


def test_a_schedule_per_realization_serves_every_channel_of_that_realization():
    """With ``(B, ny)`` outputs the column of realization b codes both of its channels:
    each (realization, channel) equals the one-channel run of that realization's schedule."""
    receiver = Receiver("zero", "encoder")
    q = UniformQuantizer(step=(0.5, 2.0))
    ups = np.stack([s.values(STEPS + 1) for s in SCHEDULES], axis=1)
    got, bits = alone(receiver, Y, H, q, upsilon=ups)
    assert got[1].shape == (STEPS, 3, 2) and bits.shape == (3, 2)
    for b, schedule in enumerate(SCHEDULES):
        for c, step in enumerate((0.5, 2.0)):
            want, want_bits = alone(Receiver("zero", "encoder", schedule), Y[:, b : b + 1, c], H[:, b : b + 1, c],
                                    UniformQuantizer(step=step))
            for g, w in zip(got, want):
                np.testing.assert_array_equal(g[:, b, c], w[:, 0])
            assert bits[b, c] == want_bits[0]


def test_one_schedule_for_all_realizations_and_channels():
    """A schedule of shape (steps + 1,) handed in (or the receiver's own, none handed in)
    codes every realization and channel alike: the run of the receiver with that schedule."""
    q = UniformQuantizer(step=0.5)
    half = ConstantScaling(0.5)
    got, bits = alone(Receiver("hold", "encoder"), Y, H, q, upsilon=half.values(STEPS + 1))
    want, want_bits = alone(Receiver("hold", "encoder", half), Y, H, q)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(bits, want_bits)
    # Its own 1/t schedule differs from 0.5 from t = 2 on, and so does the decoded output.
    own, _ = alone(Receiver("hold", "encoder"), Y, H, q)
    assert not np.array_equal(own[1], got[1])


def test_the_receivers_own_schedule_codes_by_hand():
    """No schedule handed in: the receiver's ``ConstantScaling(0.5)`` on y = 3, 3, 3 (every packet
    arriving, step 1). y's coder sends q(3 / 0.5) = 6 (y_hat = 3), then 0; Δy's sends 6 (the first
    increment 3), then q(-3 / 0.5) = -6 (Δy_c = 0, its state 3), then 0."""
    run = Receiver("hold", "encoder", ConstantScaling(0.5)).start(1, 3, UniformQuantizer())
    y_c, y_hat, dy_hat = feed(run, np.full((3, 1), 3.0), np.ones((3, 1), bool))
    np.testing.assert_array_equal(y_hat[:, 0], [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(dy_hat[:, 0], [3.0, 0.0, 0.0])
    np.testing.assert_array_equal(run.bits(), [8.0])  # levels 6 and 6: ceil(log2 13) = 4 bits each


def test_plain_coding_with_a_step_per_channel():
    """The plain quantizer on ``(B, 2)`` measurements with steps 0.5 and 2: y_hat is each
    channel's own ``step * level`` and dy_hat its difference; the bits count each
    channel's largest level."""
    run = Receiver("zero", "plain").start((1, 2), 2, UniformQuantizer(step=(0.5, 2.0)))
    y = np.array([[[0.75, 3.0]], [[-1.25, 9.0]]])
    y_c, y_hat, dy_hat = feed(run, y, np.ones_like(y, dtype=bool))
    # levels: 0.75 / 0.5 -> 2 (the tie away from 0), 3 / 2 -> 2; -1.25 / 0.5 -> -3, 9 / 2 -> 5
    np.testing.assert_array_equal(y_hat[:, 0], [[1.0, 4.0], [-1.5, 10.0]])
    np.testing.assert_array_equal(dy_hat[:, 0], [[1.0, 4.0], [-2.5, 6.0]])
    np.testing.assert_array_equal(run.bits(), [[3.0, 4.0]])  # ceil(log2 7), ceil(log2 11)


@pytest.mark.parametrize("coding, signals", [("plain", 1), ("encoder", 2)])
def test_bits_with_a_quantizer_per_realization(coding, signals):
    """Realization 0 quantized with a top level of 3 and realization 1 unbounded: the first
    reports its fixed ``ceil(log2 7) = 3`` bits per coded signal, the second the bits of the
    largest level it sent, as each realization's own quantizer reports them alone."""
    y, h = Y[:, :2, 0] * 4.0, H[:, :2, 0]
    bounded, free = UniformQuantizer(step=0.5, levels=3), UniformQuantizer(step=0.5)
    rq = RealizationQuantizer([bounded, free], [1, 1])
    got, bits = alone(Receiver("hold", coding, ConstantScaling(1.0)), y, h, rq)
    _, bits0 = alone(Receiver("hold", coding, ConstantScaling(1.0)), y[:, :1], h[:, :1], bounded)
    _, bits1 = alone(Receiver("hold", coding, ConstantScaling(1.0)), y[:, 1:], h[:, 1:], free)
    assert bits[0] == bits0[0] == 3.0 * signals
    assert bits[1] == bits1[0] and bits1[0] > 3.0 * signals  # it sent levels beyond 3


def test_bits_with_a_quantizer_per_realization_and_channels():
    """``(B, ny)`` with one top level per realization: a bounded realization reports its top level's
    bits on both channels, an unbounded one the largest level each channel sent."""
    rq = RealizationQuantizer([UniformQuantizer(step=1.0, levels=7), UniformQuantizer(step=1.0)], [1, 1], channels=2)
    run = Receiver("zero", "plain").start((2, 2), 1, rq)
    run.receive(1, np.array([[1.0, 2.0], [3.0, 40.0]]), np.ones((2, 2), bool))
    # bounded: ceil(log2 15) = 4 on both; unbounded: levels 3 and 40, ceil(log2 7) = 3, ceil(log2 81) = 7
    np.testing.assert_array_equal(run.bits(), [[4.0, 4.0], [3.0, 7.0]])


def test_no_quantizer_reports_64_bits_per_realization_and_channel():
    """Without a quantizer every coding falls back to none: 64 bits in the batch's shape."""
    run = Receiver("hold", "encoder").start((3, 2), 4, None)
    np.testing.assert_array_equal(run.bits(), np.full((3, 2), 64.0))
    assert run.coding == "none"
