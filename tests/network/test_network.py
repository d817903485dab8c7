import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from toolbox.errors import ParameterError
from toolbox.network import (
    BernoulliDoS,
    GilbertElliottDoS,
    Network,
    NoAttack,
    PeriodicDoS,
    ScheduleDoS,
    UniformQuantizer,
    bits_for_level,
)
from toolbox.random import streams

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@given(z=finite, step=st.floats(1e-3, 100.0))
def test_quantizer_error_is_at_most_half_a_step_when_unbounded(z, step):
    q = UniformQuantizer(step=step)
    assert abs(q(np.array([z]))[0] - z) <= step / 2 * (1 + 1e-12)


@given(z=finite, levels=st.integers(1, 50))
def test_quantizer_saturates_at_top_level_and_is_exact_inside(z, levels):
    q = UniformQuantizer(step=1.0, levels=levels)
    v = q(np.array([z]))[0]
    assert abs(v) <= levels
    if abs(z) < levels + 0.5:
        assert abs(v - z) <= 0.5
    else:
        assert v == math.copysign(levels, z)


@given(z=finite, step=st.floats(1e-3, 10.0))
def test_quantizer_is_odd(z, step):
    q = UniformQuantizer(step=step, levels=1000)
    assert q(np.array([-z]))[0] == -q(np.array([z]))[0]


def test_quantizer_matches_definition_9_at_the_thresholds():
    q = UniformQuantizer()
    z = np.array([0.0, 0.49, 0.5, 1.49, 1.5, -0.49, -0.5, -1.5, 2.2])
    np.testing.assert_array_equal(q(z), [0, 0, 1, 1, 2, 0, -1, -2, 2])


def test_quantizer_step_generalises_as_delta_times_q_of_z_over_delta():
    z = np.linspace(-7, 7, 1001)
    np.testing.assert_array_equal(UniformQuantizer(step=0.25)(z), 0.25 * UniformQuantizer()(z / 0.25))


@pytest.mark.parametrize("kwargs, name", [
    (dict(step=0.0), "step"), (dict(step=-1.0), "step"), (dict(levels=0), "levels"),
    (dict(levels=2.5), "levels"), (dict(step=float("nan")), "step"),
])
def test_quantizer_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        UniformQuantizer(**kwargs)


def test_bits_for_level():
    np.testing.assert_array_equal(bits_for_level(np.array([0, 1, 2, 3, 4, 127, 128])), [0, 2, 3, 3, 4, 8, 9])
    assert UniformQuantizer(levels=7).bits == 4
    assert UniformQuantizer().bits == math.inf


def test_bernoulli_rate_and_independence_across_seeds():
    h = BernoulliDoS(0.3).sample(streams(range(200), "attack"), 999)
    assert h.shape == (200, 1000) and h.dtype == bool
    assert abs(h.mean() - 0.3) < 0.01  # 200k draws: sd 0.001
    assert not np.array_equal(h[0], h[1])


def test_bernoulli_extremes():
    rngs = streams(range(3), "attack")
    assert BernoulliDoS(1.0).sample(rngs, 50).all()
    assert not BernoulliDoS(0.0).sample(streams(range(3), "attack"), 50).any()
    assert NoAttack().sample(rngs, 5).all()


@pytest.mark.parametrize("p", [-0.1, 1.1, float("nan"), "0.5", True])
def test_bernoulli_rejects_bad_probability(p):
    with pytest.raises(ParameterError, match="arrival_prob"):
        BernoulliDoS(p)


def test_schedule_is_used_as_given_and_checked_against_the_run():
    mask = np.array([1, 0, 1, 1, 0, 1])
    h = ScheduleDoS(mask).sample(streams(range(2), "attack"), 5)
    np.testing.assert_array_equal(h, np.vstack([mask, mask]).astype(bool))
    per_row = np.array([[1, 1, 0], [0, 1, 1]])
    np.testing.assert_array_equal(ScheduleDoS(per_row).sample(streams(range(2), "attack"), 2), per_row.astype(bool))
    with pytest.raises(ParameterError, match="mask"):
        ScheduleDoS(mask).sample(streams(range(2), "attack"), 10)
    with pytest.raises(ParameterError, match="mask"):
        ScheduleDoS(per_row).sample(streams(range(3), "attack"), 2)
    with pytest.raises(ParameterError, match="mask"):
        ScheduleDoS([0, 2, 1])


def test_gilbert_elliott_bursts_and_long_run_rate():
    model = GilbertElliottDoS(p_good_to_bad=0.05, p_bad_to_good=0.2, success_good=1.0, success_bad=0.0)
    h = model.sample(streams(range(100), "attack"), 1999)
    assert abs(h.mean() - model.stationary_success) < 0.02
    # bursty: the mean length of a run of losses is 1 / p_bad_to_good = 5 (i.i.d. at this rate: ~1.3)
    padded = np.concatenate([np.ones((100, 1), dtype=bool), h], axis=1).astype(int)
    loss_runs = (np.diff(padded, axis=1) == -1).sum()
    assert 4.0 < (~h).sum() / loss_runs < 6.0


def test_gilbert_elliott_rejects_bad_probabilities():
    with pytest.raises(ParameterError, match="p_bad_to_good"):
        GilbertElliottDoS(p_bad_to_good=1.5)


@pytest.mark.parametrize("random_phase", [True, False])
def test_periodic_dos_jams_at_most_duration_steps_per_period(random_phase):
    model = PeriodicDoS(period=20, duration=6, random_phase=random_phase, phase=3)
    h = model.sample(streams(range(10), "attack"), 199)
    lost = (~h).reshape(10, 10, 20).sum(axis=2)
    np.testing.assert_array_equal(lost, 6)
    if not random_phase:
        np.testing.assert_array_equal(np.flatnonzero(~h[0, :20]), np.arange(3, 9))


def test_periodic_dos_rejects_duration_longer_than_period():
    with pytest.raises(ParameterError, match="duration"):
        PeriodicDoS(period=5, duration=6)
    with pytest.raises(ParameterError, match="phase"):
        PeriodicDoS(period=5, duration=3, phase=3)


def test_network_checks_its_parts():
    with pytest.raises(ParameterError, match="network.attack"):
        Network(attack=0.5)
    with pytest.raises(ParameterError, match="network.quantizer"):
        Network(quantizer=1.0)


@pytest.mark.parametrize("bits", [2, 3, 4, 8, 16])
def test_quantizer_for_bits_uses_exactly_that_many_bits(bits):
    q = UniformQuantizer.for_bits(bits, step=0.5)
    assert q.levels == 2 ** (bits - 1) - 1 and q.step == 0.5
    assert q.bits == bits
    assert bits_for_level(q.levels + 1) == bits + 1  # one more level would cost a bit more


@pytest.mark.parametrize("bits", [1, 0, 2.5, 53])
def test_quantizer_for_bits_rejects_impossible_budgets(bits):
    with pytest.raises(ParameterError, match="bits"):
        UniformQuantizer.for_bits(bits)
