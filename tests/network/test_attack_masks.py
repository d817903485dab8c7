"""Arrival masks of the attack models, worked out by hand or from a fixed seed.

The statistical tests in test_network.py (rates, burst lengths, "at most D jammed
steps per period") cannot tell an off-by-one in a mask's length, a stream read in the
wrong order or a burst offset that never reaches 0 or P - D from the correct model.
These tests pin the masks themselves; the comment above each says what it catches.
"""

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, GilbertElliottDoS, NoAttack, PeriodicDoS
from toolbox.random import streams

MODELS = [
    NoAttack(),
    BernoulliDoS(0.4),
    GilbertElliottDoS(),
    PeriodicDoS(period=5, duration=2),
    PeriodicDoS(period=5, duration=2, random_phase=False, phase=3),
]


# The mask's length: steps + 1 entries (not steps + 2 from np.ones / np.empty / the final
# slice), from ceil((steps + 1) / P) periods (ceil((steps - 1) / P) would fall short).
@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("steps", [0, 3, 4, 9, 11])
def test_every_model_gives_one_entry_per_time_step(model, steps):
    h = model.sample(streams(range(3), "attack"), steps)
    assert h.shape == (3, steps + 1)
    assert h.dtype == bool


# The Gilbert-Elliott chain: which of the two uniforms moves the state, which decides
# arrival; every column filled, none left as np.empty garbage.
def gilbert_elliott_by_hand(model, seed, steps):
    """The documented model for one realization: two uniforms per step from the attack
    stream, row 0 moves the state (from t = 1 on), row 1 decides arrival."""
    u = streams([seed], "attack")[0].random((2, steps + 1))
    bad, h = False, []
    for t in range(steps + 1):
        if t > 0 and u[0, t] < (model.p_bad_to_good if bad else model.p_good_to_bad):
            bad = not bad
        h.append(u[1, t] < (model.success_bad if bad else model.success_good))
    return np.array(h)


@pytest.mark.parametrize("model", [
    GilbertElliottDoS(p_good_to_bad=0.2, p_bad_to_good=0.4, success_good=1.0, success_bad=0.0),
    GilbertElliottDoS(p_good_to_bad=0.3, p_bad_to_good=0.5, success_good=0.9, success_bad=0.2),
])
def test_gilbert_elliott_mask_for_fixed_seeds_equals_the_chain_walked_by_hand(model):
    h = model.sample(streams([4, 5, 6], "attack"), 60)
    expected = np.vstack([gilbert_elliott_by_hand(model, s, 60) for s in (4, 5, 6)])
    np.testing.assert_array_equal(h, expected)


def test_gilbert_elliott_that_switches_every_step_alternates_from_the_good_state():
    # p = 1 both ways: good at t = 0, bad at t = 1, ...; arrivals 1, 0, 1, 0, ... whatever the seed.
    model = GilbertElliottDoS(p_good_to_bad=1.0, p_bad_to_good=1.0, success_good=1.0, success_bad=0.0)
    h = model.sample(streams(range(2), "attack"), 9)
    np.testing.assert_array_equal(h, np.tile([True, False], (2, 5)))


# PeriodicDoS with a fixed phase: offsets, duration, number of periods.
def test_periodic_dos_with_fixed_phase_by_hand():
    # P = 5, D = 2, phase 3: steps 3, 4 of every period jammed; 12 steps -> 3 periods, cut.
    h = PeriodicDoS(period=5, duration=2, random_phase=False, phase=3).sample(streams([0], "attack"), 11)
    np.testing.assert_array_equal(h[0].astype(int), [1, 1, 1, 0, 0, 1, 1, 1, 0, 0, 1, 1])
    h0 = PeriodicDoS(period=4, duration=1, random_phase=False).sample(streams([0], "attack"), 6)
    np.testing.assert_array_equal(h0[0].astype(int), [0, 1, 1, 1, 0, 1, 1])  # default phase 0


# The range of the random burst offset, integers(0, P - D + 1): 0 and P - D both occur.
def test_periodic_dos_random_offsets_take_every_value_from_0_to_p_minus_d():
    period, duration, n = 6, 2, 400
    h = PeriodicDoS(period=period, duration=duration).sample(streams(range(2), "attack"), n * period - 1)
    jammed = ~h.reshape(2, n, period)
    start = jammed.argmax(axis=2)  # first jammed step of each period
    np.testing.assert_array_equal(jammed.sum(axis=2), duration)
    # 800 draws from 5 values: each value is missed with probability < 1e-70.
    np.testing.assert_array_equal(np.unique(start), np.arange(period - duration + 1))


def test_periodic_dos_random_offsets_are_the_attack_streams_integers():
    # The offsets are rng.integers(0, P - D + 1, n_periods) of each realization's attack stream.
    period, duration, n = 7, 3, 5
    h = PeriodicDoS(period=period, duration=duration).sample(streams([1, 2], "attack"), n * period - 1)
    for row, seed in zip(h, (1, 2)):
        starts = streams([seed], "attack")[0].integers(0, period - duration + 1, n)
        expected = np.ones(n * period, dtype=bool)
        for k, s in enumerate(starts):
            expected[k * period + s : k * period + s + duration] = False
        np.testing.assert_array_equal(row, expected)


# The phase's accepted range: from 0 (not 1) to P - D.
def test_periodic_dos_accepts_phase_from_0_to_p_minus_d():
    assert PeriodicDoS().phase == 0  # the documented default constructs
    assert PeriodicDoS(period=5, duration=2, phase=0).phase == 0
    assert PeriodicDoS(period=5, duration=2, phase=3).phase == 3
    with pytest.raises(ParameterError, match="phase"):
        PeriodicDoS(period=5, duration=2, phase=4)
    with pytest.raises(ParameterError, match="phase"):
        PeriodicDoS(period=5, duration=2, phase=-1)
