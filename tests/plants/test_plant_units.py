"""The plant side of a scenario, function by function, without a closed loop
(toolbox/plants/base.py, benchmark.py, references.py, disturbances.py): the plant
contract's defaults and its adapter for the earlier contract, the initial row of a
history, the benchmark equations at hand-picked histories, every reference's values
at its edges, and the disturbances' windows and channels, with the whole messages.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import (
    ArrayReference,
    ChannelDisturbance,
    ChannelReference,
    Constant,
    CubicPlant,
    NoDisturbance,
    PaperDisturbance,
    PaperPlant,
    Sinusoid,
    SquareWave,
    Steps,
)
from toolbox.plants.base import HistoryPlant, Plant, PlantRun, initial_row, start_plant
from toolbox.random import streams


def _message(make):
    with pytest.raises(ParameterError) as err:
        make()
    return str(err.value)


# --- the plant contract (base.py) ------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Doubler(HistoryPlant):
    def step(self, t, y, u):
        return 2.0 * y[t] + u[t]


def test_a_plant_declares_one_channel_no_input_a_unit_sample_time_and_starts_at_zero():
    """The documented defaults of Plant and PlantRun: one output and one input, the input 0
    held before the first step, a sample time of 1, an initial output of 0, and the base
    ``start`` returning None (the earlier contract's "no state"); a history plant is its own run."""
    plant = _Doubler()
    assert (plant.ny, plant.nu) == (1, 1)
    assert plant.initial_input == 0.0 and plant.sample_time == 1.0
    assert plant.initial_output(7) == 0.0
    assert PlantRun.channel_axis is False and plant.channel_axis is False
    assert Plant().start(3) is None
    assert plant.start(4) is plant
    assert start_plant(plant, 4) is plant


class _Earlier(Plant):
    """The earlier contract: ``step(t, y, u, state)`` on the plant, ``start`` returns the state."""

    def __init__(self, with_initial=True):
        if with_initial:
            self.initial_output = lambda t, state: state["y0"] + t

    def start(self, batch):
        return {"y0": 10.0, "gain": 3.0, "batch": batch}

    def step(self, t, y, u, state):
        return state["gain"] * u[t] + t


def test_an_earlier_contract_plant_runs_through_the_adapter_with_its_state():
    """start_plant wraps a plant whose ``start`` returns its state: the run's step and initial
    output get that state (and the time), an initial output it lacks is 0, and the
    DeprecationWarning names the plant and the two ways to follow the current contract."""
    with pytest.warns(DeprecationWarning) as record:
        run = start_plant(_Earlier(), 2)
    assert isinstance(run, PlantRun)
    assert str(record[0].message) == (
        "_Earlier follows the earlier plant contract (step(t, y, u, state) on the plant); return a PlantRun "
        "from start(batch), or subclass HistoryPlant (see the Extending page)")
    assert run.state == {"y0": 10.0, "gain": 3.0, "batch": 2}
    assert run.initial_output(4) == 14.0
    u = np.array([[0.0, 0.0], [1.0, -2.0]])
    np.testing.assert_array_equal(run.step(1, None, u), [4.0, -5.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert start_plant(_Earlier(with_initial=False), 2).initial_output(4) == 0.0


def test_a_plant_whose_start_returns_no_run_and_that_has_no_step_is_refused_by_name():
    """A plant of neither contract gets a ParameterError naming ``plant.start``, what it returned
    and the class whose ``start`` should return a PlantRun."""
    class _NoRun(Plant):
        def start(self, batch):
            return [batch]

    assert _message(lambda: start_plant(_NoRun(), 2)) == (
        "invalid plant.start='list': expected a toolbox.plants.PlantRun from _NoRun.start(batch)")


@pytest.mark.parametrize("value, row, want", [
    (1.5, (3,), [1.5, 1.5, 1.5]),
    ([1.0, 2.0, 3.0], (3,), [1.0, 2.0, 3.0]),
    ([4.0], (3,), [4.0, 4.0, 4.0]),
    ([[1.0], [2.0], [3.0]], (3,), [1.0, 2.0, 3.0]),
    ([1.0, 2.0], (3, 2), [[1.0, 2.0]] * 3),
    ([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]], (3, 2), [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]),
    (np.int64(2), (2,), [2.0, 2.0]),
])
def test_the_initial_row_takes_a_number_a_row_or_a_column_and_broadcasts_it(value, row, want):
    """initial_row accepts a number, one value per realization (as a row or a column of one),
    one per channel, or the whole (B, channels) row, and returns float rows of the loop's shape."""
    got = initial_row(value, row)
    assert got.shape == row and got.dtype == np.float64
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("value, row, name, message", [
    ([1.0, 2.0], (3,), "plant.initial_output",
     "invalid plant.initial_output result shape=(2,): expected a number or shape (1,) or (3,) or (3, 1)"),
    ([[1.0, 2.0]], (3,), "plant.initial_output",
     "invalid plant.initial_output result shape=(1, 2): expected a number or shape (1,) or (3,) or (3, 1)"),
    ([1.0, 2.0, 3.0], (3, 2), "plant.initial_input",
     "invalid plant.initial_input result shape=(3,): expected a number or shape (2,) or (3, 2)"),
    ([1.0, 2.0], (2, 3), "plant.initial_input",  # shortest first: (3,) before (2, 3), which sorts lower
     "invalid plant.initial_input result shape=(2,): expected a number or shape (3,) or (2, 3)"),
    ("abc", (2,), "plant.initial_output", "invalid plant.initial_output='str': expected real numbers, shape (2,)"),
    ({"a": 1}, (2, 2), "plant.initial_input",
     "invalid plant.initial_input='dict': expected real numbers, shape (2, 2)"),
])
def test_an_initial_row_of_another_shape_is_refused_with_the_shapes_allowed(value, row, name, message):
    """Anything but the allowed shapes, or what is not numbers, names the part it came from
    and lists the shapes it could have had (shortest first)."""
    assert _message(lambda: initial_row(value, row, name)) == message


def test_the_initial_row_names_the_initial_output_unless_told_otherwise():
    """The default name is the plant's initial output (the loop's first use of it)."""
    assert _message(lambda: initial_row([1.0, 2.0], (3,))).startswith("invalid plant.initial_output result shape=")


# --- the benchmark plants (benchmark.py) --------------------------------------------------------

def test_the_first_regime_by_hand():
    """The first regime at y(t) = 0.7, y(t-1) = -0.4, u(t) = 1.1, u(t-1) = 0.3, each term
    written out (a sign or coefficient off changes the value by far more than 1e-14)."""
    s = 0.5 * (0.7 - 0.4)
    want = 2.5 * 0.7 * -0.4 / (1 + 0.49 + 0.16) + 0.7 * math.sin(s) * math.cos(s) + 1.2 * 1.1 + 1.4 * 0.3
    assert PaperPlant.regime_one(0.7, -0.4, 1.1, 0.3) == pytest.approx(want, rel=1e-14, abs=0)
    # y(t-1) alone in the fraction and the sine: the two arguments are not interchangeable
    s = 0.5 * (0.2 + 0.9)
    want = 2.5 * 0.2 * 0.9 / (1 + 0.04 + 0.81) + 0.7 * math.sin(s) * math.cos(s) + 1.2 * -0.5 + 1.4 * 2.0
    assert PaperPlant.regime_one(0.2, 0.9, -0.5, 2.0) == pytest.approx(want, rel=1e-14, abs=0)


def test_the_second_regime_by_hand():
    """The second regime's six coefficients, each on a value of its own."""
    got = PaperPlant.regime_two(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert got == pytest.approx(-0.1 - 0.4 - 0.9 + 4.4 + 7.0 + 0.06, rel=1e-14)


def test_the_second_regime_reads_the_history_clamped_at_time_zero():
    """After an early switch the step reads y(t-3) and u(t-2) from time 0 when they would lie
    before it (t = 1, 2), and from the history itself later (t = 4)."""
    plant = PaperPlant(switch_time=0)
    y = np.array([[10.0], [20.0], [30.0], [40.0], [50.0]])
    u = np.array([[1.0], [2.0], [3.0], [4.0], [5.0]])
    assert plant.step(1, y, u)[0] == pytest.approx(-0.1 * 20 - 0.2 * 10 - 0.3 * 10 + 1.1 * 2 + 1.4 * 1 + 0.01 * 1)
    assert plant.step(2, y, u)[0] == pytest.approx(-0.1 * 30 - 0.2 * 20 - 0.3 * 10 + 1.1 * 3 + 1.4 * 2 + 0.01 * 1)
    assert plant.step(4, y, u)[0] == pytest.approx(-0.1 * 50 - 0.2 * 40 - 0.3 * 20 + 1.1 * 5 + 1.4 * 4 + 0.01 * 3)


def test_the_switch_time_is_the_last_step_of_the_first_regime():
    """``t <= switch_time`` is the first regime (switch_time itself included), the step after it the second."""
    y = np.array([[0.0], [0.5], [0.3]])
    u = np.array([[0.0], [0.2], [0.1]])
    first = PaperPlant.regime_one(0.3, 0.5, 0.1, 0.2)
    second = PaperPlant.regime_two(0.3, 0.5, 0.0, 0.1, 0.2, 0.0)
    assert PaperPlant(switch_time=2).step(2, y, u)[0] == pytest.approx(first, rel=1e-14)
    assert PaperPlant(switch_time=1).step(2, y, u)[0] == pytest.approx(second, rel=1e-14)


def test_the_switch_time_is_a_checked_integer():
    """switch_time is stored as an int and refused below 0 with its whole message."""
    plant = PaperPlant(switch_time=np.int64(7))
    assert plant.switch_time == 7 and type(plant.switch_time) is int
    assert PaperPlant(switch_time=0).switch_time == 0
    assert _message(lambda: PaperPlant(switch_time=-1)) == "invalid switch_time=-1: expected an integer >= 0"


def test_the_cubic_plant_by_hand():
    """y(t+1) = y(t) / (1 + y(t)^2) + u(t)^3 at y(t) = 2, u(t) = -1.5, read from the histories' row t."""
    assert CubicPlant.equation(2.0, -1.5) == pytest.approx(2.0 / 5.0 - 3.375, rel=1e-14)
    y = np.array([[9.0], [2.0]])
    u = np.array([[9.0], [-1.5]])
    assert CubicPlant().step(1, y, u)[0] == pytest.approx(2.0 / 5.0 - 3.375, rel=1e-14)


# --- references (references.py) -------------------------------------------------------------

def test_the_square_wave_rounds_half_away_from_zero_with_its_own_amplitude_and_period():
    """y*(k) = A (-1)^round((k - 1) / P) with MATLAB's round: at k = 0 (t = -1, x = -0.25) the
    sign is +, it flips at t = P/2 and again at 3P/2 (ties go away from zero)."""
    v = SquareWave(amplitude=2.0, half_period=4.0).values(12)
    #            t: -1   0    1    2    3    4    5    6    7    8    9    10
    np.testing.assert_array_equal(v, [2, 2, 2, -2, -2, -2, -2, 2, 2, 2, 2, -2])
    assert v.dtype == np.float64
    # at t = -P/2 (k = 1 - P/2) round(-0.5) = -1: the sign before time 0 is negative there
    np.testing.assert_array_equal(SquareWave(1.0, 2.0).values(1), [-1.0])


def test_a_square_wave_of_a_non_integer_half_period():
    """The period need not be a whole number of steps: x = t / 2.5 rounds to 1 for 1.25 <= t < 3.75,
    so only t = 2, 3 (k = 3, 4) are negative."""
    np.testing.assert_array_equal(SquareWave(1.0, 2.5).values(7), [1, 1, 1, -1, -1, 1, 1])


@pytest.mark.parametrize("make, message", [
    (lambda: SquareWave(half_period=0.0), "invalid half_period=0.0: expected > 0"),
    (lambda: SquareWave(amplitude=math.inf), "invalid amplitude=inf: expected a finite real number"),
    (lambda: Sinusoid(period=0.0), "invalid period=0.0: expected > 0"),
    (lambda: Sinusoid(amplitude=math.nan), "invalid amplitude=nan: expected a finite real number"),
    (lambda: Sinusoid(phase=math.inf), "invalid phase=inf: expected a finite real number"),
    (lambda: Sinusoid(offset=-math.inf), "invalid offset=-inf: expected a finite real number"),
    (lambda: Constant(math.nan), "invalid value=nan: expected a finite real number"),
    (lambda: Steps(initial=math.inf), "invalid initial=inf: expected a finite real number"),
    (lambda: Steps(times=[3, 1], levels=[1.0, 2.0]), "invalid times=[3, 1]: expected increasing integers >= 0"),
    (lambda: Steps(times=(1, 1), levels=(1.0, 2.0)), "invalid times=(1, 1): expected increasing integers >= 0"),
    (lambda: Steps(times=(True,), levels=(1.0,)), "invalid times=(True,): expected increasing integers >= 0"),
    (lambda: Steps(times=(1.0,), levels=(1.0,)), "invalid times=(1.0,): expected increasing integers >= 0"),
    (lambda: Steps(times=(-1,), levels=(1.0,)), "invalid times=(-1,): expected increasing integers >= 0"),
    (lambda: Steps(times=5, levels=(1.0,)), "invalid times=5: expected increasing integers >= 0"),
    (lambda: Steps(times=(1, 2), levels=(1.0,)), "invalid levels=(1.0,): expected 2 numbers, one per time"),
    (lambda: Steps(times=(1,), levels=1.0), "invalid levels=1.0: expected 1 numbers, one per time"),
    (lambda: Steps(times=(1, 2), levels=(1.0, math.nan)), "invalid levels[1]=nan: expected a finite real number"),
    (lambda: ArrayReference([[1.0, 2.0]]), "invalid data=(1, 2): expected a non-empty 1-D array of finite values"),
    (lambda: ArrayReference([]), "invalid data=(0,): expected a non-empty 1-D array of finite values"),
    (lambda: ArrayReference([1.0, math.inf]), "invalid data=(2,): expected a non-empty 1-D array of finite values"),
])
def test_bad_references_get_their_whole_message(make, message):
    """Each reference's check names its field, the value and what is allowed."""
    assert _message(make) == message


def test_the_references_store_their_checked_values():
    """Fields are stored as the floats, ints and tuples they were checked as (lists become tuples,
    an array reference is a read-only float copy)."""
    s = Sinusoid(amplitude=1, period=4, phase=0, offset=2)
    assert all(type(v) is float for v in (s.amplitude, s.period, s.phase, s.offset))
    w = SquareWave(amplitude=3, half_period=2)
    assert type(w.amplitude) is float and type(w.half_period) is float
    assert type(Constant(2).value) is float
    st = Steps(initial=1, times=[0, 4], levels=[2, 3])
    assert st.times == (0, 4) and st.levels == (2.0, 3.0) and type(st.initial) is float
    assert all(type(v) is float for v in st.levels)
    a = ArrayReference([1, 2])
    assert a.data.dtype == np.float64 and not a.data.flags.writeable


def test_the_sinusoid_by_hand_with_phase_and_offset():
    """y*(k) = offset + A sin(2 pi k / period + phase) at k = 0 ... 3."""
    v = Sinusoid(amplitude=2.0, period=8.0, phase=0.5, offset=-1.0).values(4)
    np.testing.assert_allclose(v, [-1.0 + 2.0 * math.sin(2 * math.pi * k / 8.0 + 0.5) for k in range(4)],
                               rtol=0, atol=1e-15)


def test_steps_from_time_zero_and_past_the_end():
    """A change at time 0 replaces the initial value from the start; one past the end changes nothing."""
    np.testing.assert_array_equal(Steps(1.0, (0, 2, 9), (4.0, 5.0, 6.0)).values(4), [4.0, 4.0, 5.0, 5.0])
    assert Steps(1.0, (0,), (4.0,)).values(3).dtype == np.float64


def test_an_array_reference_holds_its_last_value_and_is_cut_to_the_length_asked():
    """Shorter than the data: its first values; longer: the last value held."""
    ref = ArrayReference([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ref.values(2), [1.0, 2.0])
    np.testing.assert_array_equal(ref.values(3), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ref.values(5), [1.0, 2.0, 3.0, 3.0, 3.0])


def test_array_references_are_equal_by_their_data_and_not_hashable():
    """Equality compares the data (not identity), with nothing else equal to it."""
    assert ArrayReference([1.0, 2.0]) == ArrayReference(np.array([1.0, 2.0]))
    assert ArrayReference([1.0, 2.0]) != ArrayReference([1.0, 3.0])
    assert ArrayReference([1.0]) != Constant(1.0)
    with pytest.raises(TypeError):
        hash(ArrayReference([1.0]))


def test_a_channel_reference_stacks_its_parts_one_column_per_channel():
    """Its values are (length, ny), channel c the values of part c; it counts its channels
    and stores its parts as a tuple."""
    ref = ChannelReference([Constant(1.0), Steps(0.0, (1,), (2.0,)), ArrayReference([5.0, 6.0])])
    assert ref.channels == 3 and isinstance(ref.references, tuple)
    np.testing.assert_array_equal(ref.values(3), [[1.0, 0.0, 5.0], [1.0, 2.0, 6.0], [1.0, 2.0, 6.0]])
    assert Constant(1.0).channels == 1


def test_channel_references_are_equal_by_their_parts_and_not_hashable():
    """Two channel references with equal parts are equal; other parts, or another kind, are not."""
    a = ChannelReference((Constant(1.0), Constant(2.0)))
    assert a == ChannelReference([Constant(1.0), Constant(2.0)])
    assert a != ChannelReference((Constant(1.0), Constant(3.0)))
    assert a != Constant(1.0)
    with pytest.raises(TypeError):
        hash(a)


@pytest.mark.parametrize("parts", [
    (Constant(1.0),), (), "ab", (Constant(1.0), 2.0), Constant(1.0), 5,
    (Constant(1.0), ChannelReference((Constant(1.0), Constant(2.0)))),
])
def test_a_channel_reference_needs_two_single_channel_references(parts):
    """One part, none, a string, a part that is not a Reference, a nested channel reference, or
    a single reference or number instead of a sequence is refused with the whole message."""
    assert _message(lambda: ChannelReference(parts)) == (
        f"invalid references={parts!r}: expected a sequence of at least two single-channel References, "
        "one per output channel")


# --- disturbances (disturbances.py) ---------------------------------------------------------------

def test_the_paper_disturbance_at_the_edges_of_its_windows():
    """The sine is on for sin_start <= t <= sin_end (both ends in), the noise for
    noise_start < t <= noise_end (the start out), each scaled by its own amplitude."""
    d = PaperDisturbance(sin_amplitude=3.0, sin_period=8.0, sin_start=2, sin_end=4, noise_amplitude=0.5,
                         noise_start=6, noise_end=8).sample(streams([0, 1], "disturbance"), 10)
    assert d.shape == (2, 11)
    t = np.arange(11)
    np.testing.assert_allclose(d[:, 2:5], np.tile(3.0 * np.sin(2 * np.pi * t[2:5] / 8.0), (2, 1)), rtol=1e-15)
    np.testing.assert_array_equal(d[:, [0, 1, 5, 6, 9, 10]], 0.0)
    noise = np.stack([rng.random(2) for rng in streams([0, 1], "disturbance")])
    np.testing.assert_array_equal(d[:, 7:9], 0.5 * noise)


def test_a_paper_disturbance_whose_noise_window_lies_past_the_run_draws_nothing():
    """No step in the noise window: no draw, only the sine (and a single-step window draws one value)."""
    d = PaperDisturbance(sin_start=0, sin_end=1, sin_period=4.0, noise_start=50, noise_end=60).sample(
        streams([3], "disturbance"), 5)
    np.testing.assert_allclose(d, [[0.0, 2.0, 0.0, 0.0, 0.0, 0.0]], atol=1e-15)
    one = PaperDisturbance(sin_start=0, sin_end=0, noise_start=2, noise_end=3, noise_amplitude=1.0).sample(
        streams([3], "disturbance"), 5)
    assert one[0, 3] == streams([3], "disturbance")[0].random(1)[0]


@pytest.mark.parametrize("kw, message", [
    (dict(sin_period=0.0), "invalid sin_period=0.0: expected > 0"),
    (dict(sin_amplitude=math.nan), "invalid sin_amplitude=nan: expected a finite real number"),
    (dict(noise_amplitude=math.inf), "invalid noise_amplitude=inf: expected a finite real number"),
    (dict(sin_start=-1), "invalid sin_start=-1: expected an integer >= 0"),
    (dict(sin_end=-1), "invalid sin_end=-1: expected an integer >= 0"),
    (dict(noise_start=-1), "invalid noise_start=-1: expected an integer >= 0"),
    (dict(noise_end=-1), "invalid noise_end=-1: expected an integer >= 0"),
    (dict(sin_end=299), "invalid sin_end=299: expected >= sin_start = 300"),
    (dict(noise_end=599), "invalid noise_end=599: expected >= noise_start = 600"),
])
def test_bad_paper_disturbances_get_their_whole_message(kw, message):
    """Each check names its field and the bound it breaks (equal window ends are allowed)."""
    assert _message(lambda: PaperDisturbance(**kw)) == message
    PaperDisturbance(sin_start=5, sin_end=5, noise_start=7, noise_end=7)


def test_the_paper_disturbance_stores_checked_values():
    """Amplitudes and period as floats, the window ends as ints."""
    d = PaperDisturbance(sin_amplitude=1, sin_period=2, noise_amplitude=3, sin_start=np.int64(1), sin_end=2,
                         noise_start=3, noise_end=4)
    assert all(type(getattr(d, n)) is float for n in ("sin_amplitude", "sin_period", "noise_amplitude"))
    assert all(type(getattr(d, n)) is int for n in ("sin_start", "sin_end", "noise_start", "noise_end"))


def test_no_disturbance_is_zero_on_any_number_of_channels():
    """NoDisturbance fits every channel count: zeros of (B, steps + 1), or (B, steps + 1, ny)."""
    assert NoDisturbance().channels is None
    d = NoDisturbance().realize([0, 1], 4)
    assert d.shape == (2, 5) and not d.any()
    d3 = NoDisturbance().realize([0, 1], 4, channels=3)
    assert d3.shape == (2, 5, 3) and not d3.any()


def test_a_single_channel_disturbance_realizes_from_the_disturbance_stream():
    """realize with one channel is ``sample`` on the seeds' disturbance streams."""
    dist = PaperDisturbance(sin_start=0, sin_end=0, noise_start=0, noise_end=3)
    assert dist.channels == 1
    np.testing.assert_array_equal(dist.realize([4, 9], 5), dist.sample(streams([4, 9], "disturbance"), 5))


def test_a_single_channel_disturbance_on_several_channels_is_refused():
    """A one-channel disturbance on a plant with two outputs names the counts and the fix."""
    assert _message(lambda: PaperDisturbance().realize([0], 5, channels=2)) == (
        "invalid disturbance='1 channel(s)': expected a disturbance of 2 output channel(s) "
        "(toolbox.plants.ChannelDisturbance: one per channel), or none")


def test_a_channel_disturbance_draws_each_channel_from_its_own_stream():
    """Channel c of a ChannelDisturbance is its part sampled on the channel-c streams (channel 0 the
    single-output stream); ``sample`` is channel 0's."""
    part = PaperDisturbance(sin_start=0, sin_end=0, noise_start=0, noise_end=4)
    dist = ChannelDisturbance([part, NoDisturbance(), part])
    assert dist.channels == 3 and isinstance(dist.disturbances, tuple)
    d = dist.realize([2, 5], 4, channels=3)
    assert d.shape == (2, 5, 3)
    for c in (0, 2):
        np.testing.assert_array_equal(d[..., c], part.sample(streams([2, 5], "disturbance", channel=c), 4))
    np.testing.assert_array_equal(d[..., 1], 0.0)
    assert not np.array_equal(d[..., 0], d[..., 2])
    np.testing.assert_array_equal(dist.sample(streams([2, 5], "disturbance"), 4), d[..., 0])


def test_a_channel_disturbance_on_another_number_of_channels_is_refused():
    """Two parts on a plant of three outputs (or of one) name both counts."""
    dist = ChannelDisturbance((NoDisturbance(), PaperDisturbance()))
    assert _message(lambda: dist.realize([0], 5, channels=3)) == (
        "invalid disturbance='2 channel(s)': expected a disturbance of 3 output channel(s) "
        "(toolbox.plants.ChannelDisturbance: one per channel), or none")
    assert _message(lambda: dist.realize([0], 5)).startswith(
        "invalid disturbance='2 channel(s)': expected a disturbance of 1 output channel(s)")


@pytest.mark.parametrize("parts", [(), "ab", (1.0,), (ChannelDisturbance((NoDisturbance(), NoDisturbance())),),
                                   NoDisturbance(), 5])
def test_a_channel_disturbance_needs_single_channel_parts(parts):
    """No part, a string, a non-disturbance, a part of several channels, or a single disturbance
    or number instead of a sequence is refused with the whole message."""
    assert _message(lambda: ChannelDisturbance(parts)) == (
        f"invalid disturbances={parts!r}: expected a non-empty sequence of single-channel Disturbances, "
        "one per output channel")
    assert ChannelDisturbance([NoDisturbance()]).channels == 1
