import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from toolbox.errors import ParameterError
from toolbox.network import ConstantScaling, Receiver, UniformQuantizer


def _feed(receiver, y, h, quantizer):
    run = receiver.start(y.shape[1], y.shape[0], quantizer)
    out = [run.receive(t, y[t - 1], h[t - 1]) for t in range(1, y.shape[0] + 1)]
    return [np.array(x) for x in zip(*out)], run


def test_hold_returns_exactly_the_last_delivered_output():
    rng = np.random.default_rng(1)
    y = rng.normal(size=(200, 3))
    h = rng.random((200, 3)) < 0.4
    h[0] = False  # nothing arrived yet: the initial output 0
    (y_c, y_hat, dy_hat), _ = _feed(Receiver("hold", "none"), y, h, None)
    for b in range(3):
        last = 0.0
        for k in range(200):
            last = y[k, b] if h[k, b] else last
            assert y_c[k, b] == last
    np.testing.assert_array_equal(y_hat, y_c)
    np.testing.assert_array_equal(dy_hat, np.diff(y_c, axis=0, prepend=0.0))


def test_zero_compensation_reads_a_lost_packet_as_zero():
    y = np.arange(1.0, 7.0)[:, None]
    h = np.array([1, 0, 1, 0, 0, 1], dtype=bool)[:, None]
    (y_c, _, _), _ = _feed(Receiver("zero", "none"), y, h, None)
    np.testing.assert_array_equal(y_c[:, 0], [1, 0, 3, 0, 0, 6])


def test_plain_coding_quantizes_and_differences():
    y = np.array([[0.4], [1.6], [-2.2]])
    h = np.ones_like(y, dtype=bool)
    (y_c, y_hat, dy_hat), run = _feed(Receiver("zero", "plain"), y, h, UniformQuantizer())
    np.testing.assert_array_equal(y_hat[:, 0], [0, 2, -2])
    np.testing.assert_array_equal(dy_hat[:, 0], [0, 2, -4])
    assert run.bits()[0] == 3  # largest level 2 -> ceil(log2 5)


def test_encoder_channels_track_y_and_its_increment():
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=(400, 2)), axis=0)
    h = rng.random((400, 2)) < 0.5
    (y_c, y_hat, dy_hat), run = _feed(Receiver("hold", "encoder"), y, h, UniformQuantizer())
    ups = 1.0 / np.maximum(np.arange(400), 1.0)  # upsilon(k - 1) for k = 1..400
    assert np.all(np.abs(y_hat - y_c) <= ups[:, None] / 2 + 1e-12)
    dy_c = np.diff(y_c, axis=0, prepend=0.0)
    assert np.all(np.abs(dy_hat - dy_c) <= ups[:, None] / 2 + 1e-12)
    assert np.all(run.bits() >= 2)


def test_bounded_quantizer_reports_its_fixed_bits_for_both_channels():
    y = np.ones((5, 1))
    _, run = _feed(Receiver(scaling=ConstantScaling(1.0)), y, np.ones((5, 1), bool), UniformQuantizer(levels=7))
    assert run.bits()[0] == 8  # two channels of ceil(log2 15) = 4 bits


def test_without_quantizer_every_coding_passes_values_through():
    rng = np.random.default_rng(0)
    y, h = rng.normal(size=(50, 2)), np.ones((50, 2), bool)
    outs = [_feed(Receiver("hold", c), y, h, None)[0] for c in ("encoder", "plain", "none")]
    for other in outs[1:]:
        for a, b in zip(outs[0], other):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kwargs, name", [
    (dict(compensation="last"), "compensation"), (dict(coding="delta"), "coding"), (dict(scaling=0.5), "scaling"),
])
def test_receiver_rejects_bad_choices(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        Receiver(**kwargs)


ABLATION = {  # preset name: (compensation, coding) its name stands for
    "QDDMFAPC": ("zero", "plain"),
    "MFAPC": ("hold", "plain"),
    "EncodedMFAPC": ("zero", "encoder"),
    "IMFAPC": ("hold", "encoder"),
}


@pytest.mark.parametrize("name", ABLATION)
def test_each_ablation_preset_compensates_as_its_name_says(name):
    import warnings

    from toolbox.controllers import presets
    from toolbox.errors import TheoremConditionWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        receiver = getattr(presets, name).paper().receiver
    compensation, coding = ABLATION[name]
    y = np.arange(1.0, 7.0)[:, None]
    h = np.array([1, 0, 1, 0, 0, 1], dtype=bool)[:, None]
    (y_c, y_hat, _), _ = _feed(receiver, y, h, UniformQuantizer())
    expect = [1, 1, 3, 3, 3, 6] if compensation == "hold" else [1, 0, 3, 0, 0, 6]
    np.testing.assert_array_equal(y_c[:, 0], expect)
    if coding == "plain":  # integers pass the unit quantizer unchanged
        np.testing.assert_array_equal(y_hat[:, 0], expect)
    # bits on a known signal: y = 3 throughout, every packet arriving. The plain quantizer
    # sends q(3) = 3 (3 bits); each encoder channel sends level 3 once (y: 3/upsilon(0);
    # Δy: the first increment 3), then 0: 3 + 3 bits.
    _, run = _feed(receiver, np.full((50, 1), 3.0), np.ones((50, 1), bool), UniformQuantizer())
    assert run.bits()[0] == (3 if coding == "plain" else 6)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), levels=st.sampled_from([1, 3, 7, 127]),
       compensation=st.sampled_from(["hold", "zero"]), coding=st.sampled_from(["plain", "encoder"]),
       scale=st.sampled_from([0.1, 10.0, 1e4]))
def test_a_bounded_quantizer_never_sends_a_level_beyond_its_top_and_reports_its_bits(
        seed, levels, compensation, coding, scale):
    rng = np.random.default_rng(seed)
    y = scale * np.cumsum(rng.normal(size=(300, 3)), axis=0)  # fast enough to saturate small L_q
    h = rng.random((300, 3)) < 0.6
    receiver = Receiver(compensation, coding)
    sent = []

    class Spy(UniformQuantizer):  # records every level the receiver's coders send
        def index(self, z):
            level = super().index(z)
            sent.append(level)
            return level

    _, run = _feed(receiver, y, h, Spy(step=0.5, levels=levels))
    sent = np.concatenate(sent)
    assert np.all(np.abs(sent) <= levels) and np.all(sent == np.round(sent))
    assert np.all(run.bits() == receiver.channels * np.ceil(np.log2(2 * levels + 1)))
