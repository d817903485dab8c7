"""The arrival flags a Network hands the loop, one output channel and several.

With one channel the flags are the attack model's draws from each seed's "attack"
stream. With several, a joint packet repeats its flag on every channel and independent
packets draw channel ``c`` from the seed's own stream for ``c`` (channel 0 from the
single-channel stream). Each case is compared with the attack model sampled directly.
"""

import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, GilbertElliottDoS, Network
from toolbox.random import streams

SEEDS = np.array([3, 11, 12])
STEPS = 40


def direct(attack, channel=0):
    """The attack model's flags drawn from the streams a Network must use."""
    return attack.sample(streams(SEEDS, "attack", channel=channel), STEPS)


@pytest.mark.parametrize("attack", [BernoulliDoS(0.6), GilbertElliottDoS(0.2, 0.4)])
def test_one_channel_gives_the_attack_models_draws(attack):
    h = Network(attack).arrivals(SEEDS, STEPS)
    assert h.shape == (len(SEEDS), STEPS + 1) and h.dtype == bool
    np.testing.assert_array_equal(h, direct(attack))
    np.testing.assert_array_equal(Network(attack).arrivals(SEEDS, STEPS, channels=1), h)


def test_a_joint_packet_repeats_its_flag_on_every_channel():
    attack = BernoulliDoS(0.5)
    h = Network(attack, packets="joint").arrivals(SEEDS, STEPS, channels=3)
    assert h.shape == (len(SEEDS), STEPS + 1, 3) and h.dtype == bool
    for c in range(3):
        np.testing.assert_array_equal(h[:, :, c], direct(attack))


def test_independent_packets_draw_each_channel_from_its_own_stream():
    attack = BernoulliDoS(0.5)
    h = Network(attack, packets="independent").arrivals(SEEDS, STEPS, channels=3)
    assert h.shape == (len(SEEDS), STEPS + 1, 3) and h.dtype == bool
    for c in range(3):
        np.testing.assert_array_equal(h[:, :, c], direct(attack, channel=c))
    # Three streams, 41 x 3 fair draws each: equal columns would mean one stream reused.
    assert not np.array_equal(h[:, :, 1], h[:, :, 0]) and not np.array_equal(h[:, :, 2], h[:, :, 1])


def test_independent_packets_with_one_channel_are_the_single_channel_flags():
    attack = BernoulliDoS(0.5)
    np.testing.assert_array_equal(
        Network(attack, packets="independent").arrivals(SEEDS, STEPS), Network(attack).arrivals(SEEDS, STEPS)
    )


def test_an_unknown_packet_mode_is_refused_by_name():
    message = "invalid network.packets='x': expected one of 'joint', 'independent'"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        Network(packets="x")


def test_independent_packets_fill_channel_zero_whatever_memory_the_array_gets():
    """The flags of independent packets are written into a fresh uninitialised array: channel 0
    must be the single-channel draw even when that array reuses a freed block of the same
    size that held the opposite flags (numpy hands small freed blocks back by size)."""
    attack = BernoulliDoS(0.5)
    seeds, steps, channels = np.array([5, 6]), 23, 2
    expected = np.stack([attack.sample(streams(seeds, "attack", channel=c), steps) for c in range(channels)], axis=2)
    for _ in range(3):
        poison = ~expected  # same shape and dtype as the array arrivals allocates
        del poison
        h = Network(attack, packets="independent").arrivals(seeds, steps, channels=channels)
        np.testing.assert_array_equal(h, expected)
    assert expected[:, :, 0].any() and not expected[:, :, 0].all()  # the opposite flags differ somewhere
