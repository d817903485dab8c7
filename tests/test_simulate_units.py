"""The closed loop and the seeds, on toy parts whose every number is worked by hand
(toolbox/simulate.py, toolbox/random.py): the time convention of each signal, the
divergence stop, the progress count, the size check, the per-realization results of a
plant or a law and their messages, the bits of a run stopped inside a shared batch,
and the seeds and random streams. Each run here is a few steps of a linear plant.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers.base import Controller, Law, LawRun
from toolbox.errors import ParameterError
from toolbox.network import Network, Receiver, UniformQuantizer
from toolbox.plants import ArrayReference, ChannelReference, Constant
from toolbox.plants.base import HistoryPlant
from toolbox.random import ROLES, normalize_seeds, streams
from toolbox.simulate import (
    BYTES_PER_STEP,
    _channel_views,
    _per_realization,
    _stop_diverged,
    _stop_runs,
    _with_channel_axis,
    check_run_size,
    run_bytes,
    run_loop,
)

# --- toy parts -------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Linear(HistoryPlant):
    """y(t+1) = a y(t) + u(t), a per realization (a tuple) or one for all; y(0 ... first) = y0."""

    a: tuple = (0.5,)
    y0: float = 0.0
    u0: float = 0.0

    def step(self, t, y, u):
        return np.asarray(self.a) * y[t] + u[t]

    def initial_output(self, t):
        return self.y0

    @property
    def initial_input(self):
        return self.u0


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Echo(Law):
    """u(t) = y*(t+1) - y_hat(t) (+ u(t-1) when ``incremental``); its run logs what it saw."""

    incremental: bool = False
    reach: int = 1

    @property
    def horizon(self):
        return self.reach

    def start(self, batch, steps):
        return _EchoRun(self.incremental)


class _EchoRun(LawRun):
    def __init__(self, incremental):
        self.incremental, self.seen = incremental, []

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        self.seen.append((t, y_star.shape, arrived[t].copy(), dy_hat[t].copy()))
        return y_star[t + 1] - y_hat[t] + (u[t - 1] if self.incremental else 0.0)


def _scenario(steps=5, first_step=2, reference=(0.0, 1.0, 2.0, 3.0, 4.0, 5.0), **plant):
    return toolbox.Scenario(plant=_Linear(**plant), reference=ArrayReference(list(reference)), steps=steps,
                            first_step=first_step, network=Network.ideal())


class _Bar:
    """A progress bar that records its updates."""

    def __init__(self, mode="lines"):
        self.mode, self.updates = mode, []

    def update(self, n=1):
        self.updates.append(n)


# --- the loop ---------------------------------------------------------------------------------

def test_the_loop_by_hand_on_a_linear_plant():
    """y(t+1) = 0.5 y(t) + u(t) with u(t) = y*(t+1) - y(t) from t = 2, y* = k: u(2) = 3 - 0,
    y(3) = 3, u(3) = 4 - 3, y(4) = 1.5 + 1, u(4) = 5 - 2.5, y(5) = 1.25 + 2.5, and u(5) with y*
    held at 5 past the data. The received signals are the output (ideal network), Δy its
    increment, every packet arrived, no disturbance, 64 bits (unquantized), none diverged."""
    r = toolbox.simulate(_scenario(), Controller(_Echo()), seeds=[3, 8])
    np.testing.assert_array_equal(r.y, [[0.0, 0.0, 0.0, 3.0, 2.5, 3.75]] * 2)
    np.testing.assert_array_equal(r.u, [[0.0, 0.0, 3.0, 1.0, 2.5, 1.25]] * 2)
    np.testing.assert_array_equal(r.y_received, r.y)
    np.testing.assert_array_equal(r.y_compensated, r.y)
    np.testing.assert_array_equal(r.dy_received, [[0.0, 0.0, 0.0, 3.0, -0.5, 1.25]] * 2)
    np.testing.assert_array_equal(r.y_star, [[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]] * 2)
    assert r.h.all() and r.h.shape == (2, 6) and not r.d.any() and r.d.shape == (2, 6)
    np.testing.assert_array_equal(r.bits, [64.0, 64.0])
    np.testing.assert_array_equal(r.diverged_at, [-1, -1])
    np.testing.assert_array_equal(r.seeds, [3, 8])
    assert r.controller == "_Echo" and r.channel_bits is None


def test_before_the_first_step_the_output_is_the_initial_output_and_the_input_the_initial_input():
    """y(0 ... first) hold the plant's initial output, u(0 ... first - 1) its initial input; the law's
    first step is at first_step, and an incremental law steps from the initial input."""
    sc = _scenario(first_step=3, y0=2.0, u0=1.0)
    r = toolbox.simulate(sc, Controller(_Echo(incremental=True)), seeds=[0])
    # u(3) = u(2) + y*(4) - y(3) = 1 + 4 - 2 = 3, y(4) = 1 + 3 = 4; u(4) = 3 + 5 - 4 = 4, y(5) = 2 + 4 = 6;
    # u(5) = 4 + 5 - 6 = 3
    np.testing.assert_array_equal(r.y, [[2.0, 2.0, 2.0, 2.0, 4.0, 6.0]])
    np.testing.assert_array_equal(r.u, [[1.0, 1.0, 1.0, 3.0, 4.0, 3.0]])


def test_the_initial_output_is_asked_at_the_first_step():
    """initial_output(t) is called with t = first_step, and its value fills y(0 ... first_step)."""
    @dataclasses.dataclass(frozen=True)
    class _Ramp(_Linear):
        def initial_output(self, t):
            return 0.5 * t

    sc = dataclasses.replace(_scenario(first_step=3), plant=_Ramp())
    r = toolbox.simulate(sc, Controller(_Echo()), seeds=[0])
    # y(0 ... 3) = 1.5; u(3) = y*(4) - y(3) = 2.5, y(4) = 0.75 + 2.5
    np.testing.assert_array_equal(r.y[0, :5], [1.5, 1.5, 1.5, 1.5, 3.25])


def test_a_negative_initial_input_is_held_and_the_law_steps_from_it():
    """A negative initial input is written into the history too (only 0 is left as allocated)."""
    r = toolbox.simulate(_scenario(first_step=3, u0=-2.0), Controller(_Echo(incremental=True)), seeds=[0])
    # u(3) = -2 + y*(4) - y(3) = -2 + 4 - 0 = 2, y(4) = 0 + 2
    np.testing.assert_array_equal(r.u[0, :4], [-2.0, -2.0, -2.0, 2.0])
    np.testing.assert_array_equal(r.y[0, :5], [0.0, 0.0, 0.0, 0.0, 2.0])


def test_the_law_sees_the_reference_through_its_horizon_and_the_arrival_flags():
    """The reference handed to the law covers steps + horizon + 2 values (y*(0) ... y*(T + N + 1)),
    the flags of time t are those of the draws, and Δy is the received increment."""
    ctrl = Controller(_Echo(reach=3))
    sc = _scenario()
    law_seen = []
    original = _Echo.start

    def start(self, batch, steps):
        run = original(self, batch, steps)
        law_seen.append(run)
        return run

    arrivals = np.array([[True, True, False, True, False, True], [True, False, True, True, True, False]])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_Echo, "start", start)
        r = run_loop(sc, ctrl, np.array([0, 1]), _Bar(None), arrivals=arrivals)
    seen = law_seen[0].seen
    assert [s[0] for s in seen] == [2, 3, 4, 5]
    assert all(s[1] == (5 + 3 + 2,) for s in seen)
    for t, _, flags, _ in seen:
        assert flags.dtype == np.bool_  # flags, as the laws' stale-data options read them (~h)
        np.testing.assert_array_equal(flags, arrivals[:, t])
    np.testing.assert_array_equal(r.h, arrivals)
    assert r.y_star.shape == (2, 6)


def test_given_arrivals_and_disturbance_replace_the_scenarios_draws():
    """Arrivals and a disturbance handed to the loop are those it runs with: the hold-last
    receiver keeps y(2) = 3 while the packet of t = 3 is lost, and d(t) is added to y(t+1)."""
    sc = _scenario()
    d = np.array([[0.0, 0.0, 1.0, 0.0, 0.5, 0.0]])
    h = np.array([[True, True, True, False, True, True]])
    r = run_loop(sc, Controller(_Echo()), np.array([0]), _Bar(None), arrivals=h, disturbance=d)
    # u(2) = 3, y(3) = 3 + d(2) = 4; h(3) = 0: y_hat(3) = y(2) = 0, u(3) = 4 - 0 = 4, y(4) = 2 + 4 = 6;
    # u(4) = 5 - 6 = -1, y(5) = 3 - 1 + d(4) = 2.5; u(5) = 5 - 2.5
    np.testing.assert_array_equal(r.y, [[0.0, 0.0, 0.0, 4.0, 6.0, 2.5]])
    np.testing.assert_array_equal(r.y_received, [[0.0, 0.0, 0.0, 0.0, 6.0, 2.5]])
    np.testing.assert_array_equal(r.u, [[0.0, 0.0, 3.0, 4.0, -1.0, 2.5]])
    np.testing.assert_array_equal(r.d, d)


def test_a_given_quantizer_replaces_the_networks():
    """A quantizer handed to the loop quantizes what the plain-coded receiver delivers."""
    sc = _scenario(reference=(0.0, 1.0, 2.2, 3.3, 4.4, 5.5))
    ctrl = Controller(_Echo(), receiver=Receiver("hold", "plain"))
    r = run_loop(sc, ctrl, np.array([0]), _Bar(None), quantizer=UniformQuantizer(step=2.0))
    # u(2) = 3.3 - 0, y(3) = 3.3 -> received 4 (level 2); u(3) = 4.4 - 4 = 0.4 (inexact in binary)
    assert r.y[0, 3] == pytest.approx(3.3) and r.y_received[0, 3] == 4.0
    assert r.u[0, 3] == pytest.approx(0.4)
    np.testing.assert_array_equal(r.y_received[0, :3], 0.0)


def test_a_realization_that_leaves_the_bound_is_stopped_where_it_left_it():
    """Three realizations of y(t+1) = a y(t) + u(t) with u(t) = 1 - y(t) (y* = 1), so
    y(t+1) = (a - 1) y(t) + 1 from y(2) = 0: a = 0.5 stays inside the bound 10, a = 4 gives
    1, 4, 13 (leaves at y(5)), a = -11 gives 1, -11 (leaves at y(4), below -10). diverged_at is
    the step of the value that left; y keeps it and is NaN after, every other float signal is
    NaN from that step on, and the realization inside runs to the end."""
    sc = toolbox.Scenario(plant=_Linear(a=(0.5, 4.0, -11.0)), reference=Constant(1.0), steps=8, first_step=2,
                          divergence_bound=10.0, network=Network.ideal())
    r = toolbox.simulate(sc, Controller(_Echo()), seeds=3)
    np.testing.assert_array_equal(r.diverged_at, [-1, 5, 4])
    np.testing.assert_array_equal(r.y[1, :6], [0.0, 0.0, 0.0, 1.0, 4.0, 13.0])
    np.testing.assert_array_equal(r.y[2, :5], [0.0, 0.0, 0.0, 1.0, -11.0])
    assert np.isnan(r.y[1, 6:]).all() and np.isnan(r.y[2, 5:]).all() and np.isfinite(r.y[0]).all()
    for name in ("u", "y_received", "dy_received", "y_compensated"):
        arr = getattr(r, name)
        assert np.isnan(arr[1, 5:]).all() and np.isfinite(arr[1, :5]).all(), name
        assert np.isnan(arr[2, 4:]).all() and np.isfinite(arr[2, :4]).all(), name
        assert np.isfinite(arr[0]).all(), name
    np.testing.assert_array_equal(r.h, True)  # the arrival flags are kept whole
    # the realization inside: y(t+1) = 1 - 0.5 y(t) from y(2) = 0 converges to 2/3
    np.testing.assert_allclose(r.y[0, -1], 2.0 / 3.0 * (1.0 - (-0.5) ** 6), rtol=1e-14)


def test_a_law_s_own_records_are_blanked_from_the_step_its_realization_stopped():
    """A record the law keeps (its signals, time-major) is NaN from diverged_at on for a stopped
    realization, like the loop's own signals, and whole for the one that runs to the end."""
    class _Recording(_EchoRun):
        def __init__(self, steps, batch):
            super().__init__(False)
            self.gain = np.zeros((steps + 1, batch))

        def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
            self.gain[t] = t
            return super().step(t, y_hat, dy_hat, u, y_star, arrived)

        def signals(self):
            return {"gain": self.gain}

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _RecordingLaw(_Echo):
        def start(self, batch, steps):
            return _Recording(steps, batch)

    sc = toolbox.Scenario(plant=_Linear(a=(0.5, 4.0)), reference=Constant(1.0), steps=8, first_step=2,
                          divergence_bound=10.0, network=Network.ideal())
    r = toolbox.simulate(sc, Controller(_RecordingLaw()), seeds=2)
    # as above: a = 4 gives y = 1, 4, 13 and leaves at y(5)
    np.testing.assert_array_equal(r.diverged_at, [-1, 5])
    np.testing.assert_array_equal(r.gain[0], [0, 0, 2, 3, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(r.gain[1, :5], [0, 0, 2, 3, 4])
    assert np.isnan(r.gain[1, 5:]).all()


def test_a_realization_stopped_earlier_stays_stopped_while_another_leaves():
    """When a second realization leaves the bound later, the first keeps its own step and stays
    NaN (its row is not re-flagged), and an output exactly at the bound is inside."""
    sc = toolbox.Scenario(plant=_Linear(a=(5.0, 3.0, 2.0)), reference=Constant(1.0), steps=10, first_step=2,
                          divergence_bound=9.0, network=Network.ideal())
    r = toolbox.simulate(sc, Controller(_Echo()), seeds=3)
    # y(t+1) = (a - 1) y(t) + 1: a = 5: 1, 5, 21 (t+1 = 5); a = 3: 1, 3, 7, 15 (6); a = 2: 1, 2, ... 8 = y(10), and the
    # last step's y(11) = 9, computed and dropped, is at the bound
    np.testing.assert_array_equal(r.diverged_at, [5, 6, -1])
    np.testing.assert_array_equal(r.y[0, :6], [0.0, 0.0, 0.0, 1.0, 5.0, 21.0])
    np.testing.assert_array_equal(r.y[1, :7], [0.0, 0.0, 0.0, 1.0, 3.0, 7.0, 15.0])
    assert np.isnan(r.y[0, 6:]).all() and np.isnan(r.y[1, 7:]).all()
    assert r.y[2, -1] == 8.0


def test_a_non_finite_output_is_a_divergence():
    """NaN compares false with the bound: a plant that returns NaN stops its realization."""
    @dataclasses.dataclass(frozen=True)
    class _Nan(HistoryPlant):
        def step(self, t, y, u):
            return np.where(np.arange(2) == 1, np.nan, 0.0) if t == 3 else np.zeros(2)

    sc = toolbox.Scenario(plant=_Nan(), reference=Constant(0.0), steps=6, first_step=2, network=Network.ideal())
    r = toolbox.simulate(sc, Controller(_Echo()), seeds=2)
    np.testing.assert_array_equal(r.diverged_at, [-1, 4])
    assert np.isfinite(r.y[0]).all()


def test_the_progress_counts_every_step_once_and_the_steps_left_when_every_realization_stops():
    """A bar gets one update per step; if every realization diverges at t = 3 of 8 the five
    steps left count as done at once. A bar whose mode is None is never updated."""
    bar = _Bar()
    run_loop(_scenario(), Controller(_Echo()), np.array([0]), bar)
    assert bar.updates == [1] * 5
    sc = toolbox.Scenario(plant=_Linear(a=(20.0,)), reference=Constant(1.0), steps=8, first_step=2,
                          divergence_bound=10.0, network=Network.ideal())
    bar = _Bar()
    r = run_loop(sc, Controller(_Echo()), np.array([0]), bar)
    # y(3) = 1, y(4) = 19 leaves at t = 3
    assert r.diverged_at[0] == 4 and bar.updates == [1, 1, 1, 5]
    quiet = _Bar(None)
    run_loop(sc, Controller(_Echo()), np.array([0]), quiet)
    assert quiet.updates == []


def test_a_run_that_stops_after_its_last_step_adds_no_steps_left():
    """Every realization leaving the bound at the last step ends the loop with nothing left to count."""
    sc = toolbox.Scenario(plant=_Linear(a=(20.0,)), reference=Constant(1.0), steps=3, first_step=2,
                          divergence_bound=10.0, network=Network.ideal())
    bar = _Bar()
    r = run_loop(sc, Controller(_Echo()), np.array([0]), bar)
    assert r.diverged_at[0] == 4 and bar.updates == [1, 1, 1]


def test_the_bits_of_a_run_stopped_inside_a_shared_batch_are_those_it_had_sent():
    """Two runs side by side (runs=(1, 1)) with a plain quantizer: the first diverges early and
    its bits are those counted until it stopped, as a run of it alone reports; the second's
    are its own."""
    net = Network(quantizer=UniformQuantizer(step=1.0))
    sc = toolbox.Scenario(plant=_Linear(a=(3.0, 0.5)), reference=Constant(1.0), steps=8, first_step=2,
                          divergence_bound=50.0, network=net)
    ctrl = Controller(_Echo(), receiver=Receiver("hold", "plain"))
    both = run_loop(sc, ctrl, np.array([0, 1]), _Bar(None), runs=(1, 1))
    alone = run_loop(dataclasses.replace(sc, plant=_Linear(a=(3.0,))), ctrl, np.array([0]), _Bar(None))
    together = run_loop(sc, ctrl, np.array([0, 1]), _Bar(None))
    assert both.diverged_at[0] == alone.diverged_at[0] > 0 and both.diverged_at[1] == -1
    assert both.bits[0] == alone.bits[0]
    assert together.bits[0] > alone.bits[0]  # the stopped row's levels went on growing in the batch
    assert both.bits[1] == together.bits[1]


def test_law_values_reach_the_run_and_the_base_run_takes_none():
    """Per-realization law numbers are handed to the run before the first step; the base run
    refuses any (naming them), and an empty mapping is no values."""
    with pytest.raises(ParameterError) as err:
        run_loop(_scenario(), Controller(_Echo()), np.array([0]), _Bar(None), law_values={"gain": np.ones(1)})
    assert str(err.value) == "invalid realization values=['gain']: expected none: _EchoRun takes no law number " \
                             "per realization"
    run_loop(_scenario(), Controller(_Echo()), np.array([0]), _Bar(None), law_values={})


def test_simulate_refuses_what_is_not_a_scenario_or_a_controller_by_name():
    """The whole messages of simulate's two type checks."""
    with pytest.raises(ParameterError) as err:
        toolbox.simulate("paper", Controller(_Echo()))
    assert str(err.value) == "invalid scenario='str': expected a toolbox Scenario"
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(_scenario(), _Echo())
    assert str(err.value) == "invalid controller='_Echo': expected a toolbox controller"


def test_simulate_takes_a_count_of_seeds_and_a_progress_mode():
    """seeds=K runs the seeds 0 ... K-1; progress=False runs the same numbers as without it."""
    r = toolbox.simulate(_scenario(), Controller(_Echo()), seeds=3, progress=False)
    np.testing.assert_array_equal(r.seeds, [0, 1, 2])
    assert r.y.shape == (3, 6)


def test_simulate_by_default_runs_seed_zero_and_shows_nothing(capsys):
    """Without seeds one realization, seed 0; without progress nothing on standard error."""
    r = toolbox.simulate(_scenario(), Controller(_Echo()))
    np.testing.assert_array_equal(r.seeds, [0])
    np.testing.assert_array_equal(r.y, [[0.0, 0.0, 0.0, 3.0, 2.5, 3.75]])
    assert capsys.readouterr().err == ""


def test_simulate_shows_its_progress_in_steps_under_the_controller_s_name(capsys):
    """progress="lines": a line per tenth of the T = 5 steps, each one step, named by the controller's
    label and counted in steps; the numbers are those of a run without progress."""
    import re

    r = toolbox.simulate(_scenario(), Controller(_Echo(), label="echo"), seeds=[0], progress="lines")
    np.testing.assert_array_equal(r.y, [[0.0, 0.0, 0.0, 3.0, 2.5, 3.75]])
    lines = [re.sub(r", [0-9.]+ s\)$", ")", line) for line in capsys.readouterr().err.splitlines()]
    assert lines == [f"echo: {p:3d} % ({k}/5 steps)" for k, p in ((1, 20), (2, 40), (3, 60), (4, 80), (5, 100))]


# --- results of one value per realization --------------------------------------------------------

@pytest.mark.parametrize("value, shape, want", [
    ([1, 2], (2,), [1.0, 2.0]),
    ([[1.0, 2.0], [3.0, 4.0]], (2, 2), [[1.0, 2.0], [3.0, 4.0]]),
])
def test_a_result_of_the_right_shape_is_taken_as_floats(value, shape, want):
    """A list of one value per realization (and channel) becomes a float array of that shape."""
    got = _per_realization(value, shape, "law.step")
    assert got.dtype == np.float64 and got.shape == shape
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("value, shape, message", [
    (1.0, (3,), "invalid law.step result shape=(): expected (3,): one real number per realization (a result "
                "is never broadcast over the batch)"),
    ([1.0], (3,), "invalid law.step result shape=(1,): expected (3,): one real number per realization (a result "
                  "is never broadcast over the batch)"),
    ([1.0, 2.0], (2, 2), "invalid law.step result shape=(2,): expected (2, 2): one real number per realization "
                         "and channel (a result is never broadcast over the batch)"),
    ("ab", (2,), "invalid law.step='str': expected one real number per realization, shape (2,)"),
    ({"a": 1}, (2, 3), "invalid law.step='dict': expected one real number per realization and channel, "
                       "shape (2, 3)"),
])
def test_a_result_of_another_shape_or_not_numbers_is_refused(value, shape, message):
    """Never broadcast: a scalar or one value for a batch is an error naming both shapes."""
    with pytest.raises(ParameterError) as err:
        _per_realization(value, shape, "law.step")
    assert str(err.value) == message


def test_a_plant_or_law_that_returns_a_scalar_is_refused_in_the_loop():
    """The loop checks each part's result shape and names the part."""
    @dataclasses.dataclass(frozen=True)
    class _Scalar(HistoryPlant):
        def step(self, t, y, u):
            return 0.0

    sc = dataclasses.replace(_scenario(), plant=_Scalar())
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(sc, Controller(_Echo()), seeds=2)
    assert str(err.value).startswith("invalid plant.step result shape=(): expected (2,)")

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _ListLaw(Law):
        def start(self, batch, steps):
            return _ListRun()

    class _ListRun(LawRun):
        def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
            return [0.5, 0.25]  # a list of the right length is taken

    r = toolbox.simulate(_scenario(), Controller(_ListLaw()), seeds=2)
    np.testing.assert_array_equal(r.u[:, 2:], [[0.5] * 4, [0.25] * 4])


# --- the array helpers ---------------------------------------------------------------------------

def test_a_single_output_array_gains_a_channel_axis_only_in_a_run_with_channels():
    """Unchanged (the same object) without channels or when the axis is there; else a last axis of one."""
    a = np.zeros((2, 5))
    assert _with_channel_axis(a, False) is a
    assert _with_channel_axis(a, True).shape == (2, 5, 1)
    b = np.zeros((2, 5, 3))
    assert _with_channel_axis(b, True) is b
    ref = np.zeros(7)
    assert _with_channel_axis(ref, True, axis=1).shape == (7, 1)
    ref2 = np.zeros((7, 2))
    assert _with_channel_axis(ref2, True, axis=1) is ref2


def test_a_channel_axis_run_in_a_single_channel_loop_sees_views_with_one_channel():
    """A run that sets channel_axis gets (..., 1) views of the same arrays (writing through
    them writes the loop's history); any other run, or a loop with channels, the arrays themselves."""
    class _Axis:
        channel_axis = True

    y, u = np.zeros((4, 2)), np.ones((4, 2))
    vy, vu = _channel_views(_Axis(), False, y, u)
    assert vy.shape == (4, 2, 1) and vu.shape == (4, 2, 1)
    vy[1, 0, 0] = 7.0
    assert y[1, 0] == 7.0
    same = _channel_views(_Axis(), True, y, u)
    assert same[0] is y and same[1] is u
    plain = _channel_views(object(), False, y, u)
    assert plain[0] is y and plain[1] is u


def test_stopping_blanks_each_row_from_its_own_step_and_keeps_the_output_that_left():
    """Row 1 stopped at step 2, row 0 never: y keeps y[2] and is NaN after, a float record is
    NaN from step 2, a bool or int record is left as it is."""
    y = np.arange(10.0).reshape(5, 2)
    u = np.arange(10.0).reshape(5, 2)
    flags = np.ones((5, 2), dtype=bool)
    counts = np.ones((5, 2), dtype=np.int64)
    _stop_diverged(np.array([-1, 2]), y, u, flags, counts)
    np.testing.assert_array_equal(y[:, 0], [0, 2, 4, 6, 8])
    np.testing.assert_array_equal(y[:3, 1], [1, 3, 5])
    assert np.isnan(y[3:, 1]).all()
    np.testing.assert_array_equal(u[:2, 1], [1, 3])
    assert np.isnan(u[2:, 1]).all() and np.isfinite(u[:, 0]).all()
    assert flags.all() and (counts == 1).all()


def test_stopping_at_step_zero_blanks_the_whole_row():
    """diverged_at = 0 is a stop (>= 0), from the first row on for the other signals."""
    y, u = np.ones((3, 1)), np.ones((3, 1))
    _stop_diverged(np.array([0]), y, u)
    assert y[0, 0] == 1.0 and np.isnan(y[1:, 0]).all() and np.isnan(u[:, 0]).all()


def test_the_bits_of_each_run_are_kept_once_when_its_last_realization_stops():
    """_stop_runs keeps a copy of a run's bits when every realization of it has stopped, once:
    later calls (after the counts have grown) do not overwrite it; a run still going is not kept."""
    class _Receiver:
        def __init__(self):
            self.counts = np.array([1.0, 2.0, 3.0, 4.0, 5.0])

        def bits(self):
            return self.counts

    rec = _Receiver()
    edges = np.array([0, 2, 3, 5])
    kept = {}
    _stop_runs(edges, np.array([False, False, True, False, True]), kept, rec)
    assert list(kept) == [0]
    np.testing.assert_array_equal(kept[0], [1.0, 2.0])
    rec.counts[:] = 10.0
    assert kept[0][0] == 1.0  # a copy
    _stop_runs(edges, np.array([False, False, False, False, True]), kept, rec)
    assert sorted(kept) == [0, 1]
    np.testing.assert_array_equal(kept[0], [1.0, 2.0])
    np.testing.assert_array_equal(kept[1], [10.0])
    _stop_runs(edges, np.zeros(5, dtype=bool), kept, rec)
    np.testing.assert_array_equal(kept[2], [10.0, 10.0])


# --- the size of a run ---------------------------------------------------------------------------

def test_the_bytes_of_a_run_by_hand():
    """(steps + 2) B bytes-per-step for the histories plus (steps + horizon + 2) floats of reference."""
    assert BYTES_PER_STEP == 99
    assert run_bytes(10, 3) == 12 * 3 * 99 + 12 * 8
    assert run_bytes(10, 3, horizon=5) == 12 * 3 * 99 + 17 * 8


def test_the_size_check_blames_the_larger_size_and_says_what_to_lower(monkeypatch):
    """More steps than seeds (or as many) blames the steps, more seeds the seeds; the message gives
    the realizations × steps + 1, the bytes per step and the names to lower."""
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 1000)
    with pytest.raises(ParameterError) as err:
        check_run_size(5, 5, steps_name="T", seeds_name="K")
    assert err.value.name == "T" and err.value.value == 5
    assert str(err.value) == ("invalid T=5: expected a size that fits in memory: 5 realization(s) × 6 steps "
                              "(99 bytes per realization and step) would take at least 3.4 KiB, more than this "
                              "machine's 1000 bytes; lower T or K")
    with pytest.raises(ParameterError) as err:
        check_run_size(2, 6)
    assert (err.value.name, err.value.value) == ("seeds", 6)
    assert str(err.value).endswith("; lower steps or seeds")
    check_run_size(1, 1, 0)  # 3 * 99 + 3 * 8 = 321 bytes fit
    with pytest.raises(ParameterError):
        check_run_size(1, 1, 100)  # the horizon's reference: 321 + 800 bytes do not


def test_the_size_check_counts_no_horizon_by_default(monkeypatch):
    """Without a horizon the reference counted is steps + 2 values: a memory of exactly
    run_bytes(1, 1) = 321 bytes holds one realization of one step, one byte less does not."""
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 321)
    check_run_size(1, 1)
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 320)
    with pytest.raises(ParameterError):
        check_run_size(1, 1)


def test_the_loop_checks_the_size_with_the_laws_horizon(monkeypatch):
    """The loop's check counts the reference the law reads ahead: a memory of exactly the bytes of
    a horizon of 3 runs it, a horizon of 4 is refused (blaming the steps, the larger size)."""
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: run_bytes(5, 2, 3))
    run_loop(_scenario(), Controller(_Echo(reach=3)), np.array([0, 1]), _Bar(None))
    with pytest.raises(ParameterError) as err:
        run_loop(_scenario(), Controller(_Echo(reach=4)), np.array([0, 1]), _Bar(None))
    assert err.value.name == "steps"


# --- seeds and streams (random.py) ---------------------------------------------------------------

def test_the_roles_have_fixed_stream_numbers():
    """The documented roles and their numbers (a study's draws depend on them)."""
    assert ROLES == {"attack": 0, "disturbance": 1, "plant": 2, "controller": 3}


def test_each_seed_gets_the_generator_of_its_role_and_channel():
    """streams() is SeedSequence(seed, spawn_key=(role,)) for channel 0 and (role, channel) for
    another channel: compare the first draws with generators built by hand."""
    for role, number in ROLES.items():
        got = [g.random() for g in streams([5, 11], role)]
        want = [np.random.default_rng(np.random.SeedSequence(s, spawn_key=(number,))).random() for s in (5, 11)]
        assert got == want
    got = streams(np.array([5]), "attack", channel=2)[0].random()
    assert got == np.random.default_rng(np.random.SeedSequence(5, spawn_key=(0, 2))).random()
    assert streams([5], "attack", channel=np.int64(1))[0].random() == \
        np.random.default_rng(np.random.SeedSequence(5, spawn_key=(0, 1))).random()
    assert streams([], "plant") == []


@pytest.mark.parametrize("seeds, want", [
    (1, [0]), (3, [0, 1, 2]), (np.int64(2), [0, 1]), ([7], [7]), ((4, 0, 9), [4, 0, 9]),
    (np.array([3, 1], dtype=np.uint8), [3, 1]), (range(2, 5), [2, 3, 4]),
])
def test_seeds_are_a_count_or_distinct_non_negative_integers(seeds, want):
    """A count K gives 0 ... K-1; a sequence is kept in its order; always int64."""
    got = normalize_seeds(seeds)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seeds, message", [
    (0, "invalid seeds=0: expected a number of realizations K >= 1 (seeds 0 ... K-1), or a non-empty sequence "
        "of seeds"),
    (-2, "invalid seeds=-2: expected a number of realizations K >= 1 (seeds 0 ... K-1), or a non-empty sequence "
         "of seeds"),
    (True, "invalid seeds=True: expected a number of realizations K >= 1 or a non-empty 1-D sequence of "
           "non-negative integers"),
    ([], "invalid seeds=[]: expected a number of realizations K >= 1 or a non-empty 1-D sequence of non-negative "
         "integers"),
    ([1, -1], "invalid seeds=[1, -1]: expected a number of realizations K >= 1 or a non-empty 1-D sequence of "
              "non-negative integers"),
    ([1.0, 2.0], "invalid seeds=[1.0, 2.0]: expected a number of realizations K >= 1 or a non-empty 1-D sequence "
                 "of non-negative integers"),
    ([[1, 2]], "invalid seeds=[[1, 2]]: expected a number of realizations K >= 1 or a non-empty 1-D sequence of "
               "non-negative integers"),
    ("12", "invalid seeds='12': expected a number of realizations K >= 1 or a non-empty 1-D sequence of "
           "non-negative integers"),
    (b"1", "invalid seeds=b'1': expected a number of realizations K >= 1 or a non-empty 1-D sequence of "
           "non-negative integers"),
    ([3, 1, 3, 1, 2], "invalid seeds=[3, 1, 3, 1, 2]: expected distinct seeds, each one realization; "
                      "repeated: [1, 3]"),
])
def test_bad_seeds_get_their_whole_message(seeds, message):
    """Each way seeds can be wrong, with the whole message (a repeated seed lists every repeat once)."""
    with pytest.raises(ParameterError) as err:
        normalize_seeds(seeds)
    assert str(err.value) == message


def test_a_count_of_seeds_too_large_for_memory_is_refused(monkeypatch):
    """K seeds take 8 K bytes: refused when that exceeds the machine's memory, naming the array."""
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 80)
    np.testing.assert_array_equal(normalize_seeds(10), np.arange(10))
    with pytest.raises(ParameterError) as err:
        normalize_seeds(11)
    assert str(err.value) == ("invalid seeds=11: expected a size that fits in memory: the array of 11 seeds "
                              "would take at least 88 bytes, more than this machine's 80 bytes; lower seeds")


# --- channels ------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Pair(HistoryPlant):
    """Two channels side by side: y_c(t+1) = a_c y_c(t) + u_c(t)."""

    a: tuple = (0.5, 0.5)

    @property
    def ny(self):
        return 2

    @property
    def nu(self):
        return 2

    def step(self, t, y, u):
        return np.asarray(self.a) * y[t] + u[t]


@dataclasses.dataclass(frozen=True, kw_only=True)
class _EchoPair(_Echo):
    def check_channels(self, ny, nu):
        pass

    def start(self, batch, steps, **channels):
        return _EchoRun(False)


def _pair(a=(0.5, 0.5), bound=1e6, steps=6):
    return toolbox.Scenario(plant=_Pair(a), reference=ChannelReference((Constant(1.0), Constant(2.0))), steps=steps,
                            first_step=2, divergence_bound=bound, network=Network.ideal())


def test_a_run_with_channels_by_hand():
    """y_c(t+1) = 0.5 y_c(t) + y*_c - y_c(t) per channel: 1 then 0.5 on channel 0, 2 then 1 on channel 1;
    the reference is (B, T + 1, 2), the bits per channel 64 and summed 128."""
    r = toolbox.simulate(_pair(), Controller(_EchoPair()), seeds=[0])
    np.testing.assert_array_equal(r.y[0, :5, 0], [0.0, 0.0, 0.0, 1.0, 0.5])
    np.testing.assert_array_equal(r.y[0, :5, 1], [0.0, 0.0, 0.0, 2.0, 1.0])
    assert r.y_star.shape == (1, 7, 2) and (r.y_star[0, :, 1] == 2.0).all()
    np.testing.assert_array_equal(r.channel_bits, [[64.0, 64.0]])
    np.testing.assert_array_equal(r.bits, [128.0])


def test_one_channel_leaving_the_bound_stops_its_realization():
    """A realization stops when any of its channels leaves the bound: channel 1 of y(t+1) =
    4 y(t) + 2 - y(t) goes 2, 8, 26 > 20 at y(5); channel 0 stays inside, and both channels are NaN after."""
    r = toolbox.simulate(_pair(a=(0.5, 4.0), bound=20.0), Controller(_EchoPair()), seeds=[0, 1])
    np.testing.assert_array_equal(r.diverged_at, [5, 5])
    np.testing.assert_array_equal(r.y[0, :6, 1], [0.0, 0.0, 0.0, 2.0, 8.0, 26.0])
    assert np.isnan(r.y[:, 6:, :]).all() and np.isnan(r.u[:, 5:, :]).all()
    assert np.isfinite(r.y[:, :6, 0]).all()


def test_with_channels_only_the_realization_that_leaves_the_bound_is_stopped():
    """Two realizations of two channels, a per realization and channel: realization 1's channel 1
    (a = 4) goes 2, 8, 26 > 20 at y(5) and stops it; realization 0 (a = 0.5 on both) runs to the end."""
    r = toolbox.simulate(_pair(a=((0.5, 0.5), (0.5, 4.0)), bound=20.0), Controller(_EchoPair()), seeds=[0, 1])
    np.testing.assert_array_equal(r.diverged_at, [-1, 5])
    np.testing.assert_array_equal(r.y[1, :6, 1], [0.0, 0.0, 0.0, 2.0, 8.0, 26.0])
    assert np.isfinite(r.y[0]).all() and np.isnan(r.y[1, 6:]).all()


def test_the_size_check_of_a_run_with_channels_counts_each_channel(monkeypatch):
    """Two channels need the bytes of twice the realizations: a memory of one seed's two channels runs
    one seed and refuses two."""
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: run_bytes(6, 2, 1))
    run_loop(_pair(), Controller(_EchoPair()), np.array([0]), _Bar(None))
    with pytest.raises(ParameterError) as err:
        run_loop(_pair(), Controller(_EchoPair()), np.array([0, 1]), _Bar(None))
    assert err.value.name == "steps" and "4 realization(s) × 7 steps" in str(err.value)


def test_a_given_scaling_schedule_replaces_the_receivers():
    """upsilon handed to the loop, one column per realization, is the encoder's schedule: column 0
    the receiver's own 1/t gives its run, column 1 a constant 0.5 the run of ConstantScaling(0.5)."""
    from toolbox.network import ConstantScaling, InverseTimeScaling

    sc = dataclasses.replace(_scenario(reference=(0.0, 0.3, 0.7, 1.1, 0.2, 0.9)),
                             network=Network(quantizer=UniformQuantizer(step=1.0)))
    own = Receiver("hold", "encoder", InverseTimeScaling())
    ups = np.stack([InverseTimeScaling().values(5), np.full(6, 0.5)], axis=1)
    both = run_loop(sc, Controller(_Echo(), receiver=own), np.array([0, 1]), _Bar(None), upsilon=ups)
    first = run_loop(sc, Controller(_Echo(), receiver=own), np.array([0]), _Bar(None))
    half = run_loop(sc, Controller(_Echo(), receiver=Receiver("hold", "encoder", ConstantScaling(0.5))),
                    np.array([1]), _Bar(None))
    np.testing.assert_array_equal(both.y_received[0], first.y_received[0])
    np.testing.assert_array_equal(both.y_received[1], half.y_received[0])
    assert not np.array_equal(first.y_received[0], half.y_received[0])


# --- the histories each part sees ----------------------------------------------------------------

class _Shapes:
    """The shapes and dtypes of the arrays a run was handed at each call."""

    def __init__(self):
        self.calls = []

    def record(self, t, *arrays):
        self.calls.append((t, *((a.shape, a.dtype.kind) for a in arrays)))


@dataclasses.dataclass(frozen=True, eq=False)
class _WatchedPlant(HistoryPlant):
    """y(t+1) = the sum of u(t) over the inputs, on every output; records what each step is handed."""

    outputs: int = 1
    inputs: int = 1
    shapes: _Shapes = dataclasses.field(default_factory=_Shapes)

    @property
    def ny(self):
        return self.outputs

    @property
    def nu(self):
        return self.inputs

    def step(self, t, y, u):
        self.shapes.record(t, y, u)
        if u.ndim == 2:
            return u[t].copy()
        return np.repeat(u[t].sum(axis=-1, keepdims=True), self.outputs, axis=-1)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class _WatchedLaw(Law):
    """u(t) = 0; its run records what each step is handed."""

    shapes: _Shapes = dataclasses.field(default_factory=_Shapes)
    reach: int = 2

    @property
    def horizon(self):
        return self.reach

    def check_channels(self, ny, nu):
        pass

    def start(self, batch, steps, **channels):
        return _WatchedRun(self.shapes)


class _WatchedRun(LawRun):
    def __init__(self, shapes):
        self.shapes = shapes

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        self.shapes.record(t, y_hat, dy_hat, u, y_star, arrived)
        return np.zeros(u.shape[1:])


@pytest.mark.parametrize("ny, nu", [(1, 1), (2, 2), (1, 2)])
def test_each_part_is_handed_the_documented_histories(ny, nu):
    """T = 6, B = 3, horizon 2, first step 3: the plant gets y and u of (T + 2, B) ((T + 2, B, ny) and
    (T + 2, B, nu) when the run has channels: more than one output or input); the law y_hat, dy_hat
    and arrived (bool) of (T + 1, B), u of (T + 2, B) and y* of (T + N + 2,) (each with its channel
    axis), at every step from the first on. The results keep the channel axes, the arrival flags and
    the disturbance too."""
    plant, law = _WatchedPlant(ny, nu), _WatchedLaw()
    reference = Constant(1.0) if ny == 1 else ChannelReference((Constant(1.0), Constant(2.0)))
    sc = toolbox.Scenario(plant=plant, reference=reference, steps=6, first_step=3, network=Network.ideal())
    r = toolbox.simulate(sc, Controller(law), seeds=3)
    cy, cu = ((), ()) if (ny, nu) == (1, 1) else ((ny,), (nu,))
    assert plant.shapes.calls == [(t, ((8, 3, *cy), "f"), ((8, 3, *cu), "f")) for t in range(3, 7)]
    assert law.shapes.calls == [(t, ((7, 3, *cy), "f"), ((7, 3, *cy), "f"), ((8, 3, *cu), "f"), ((10, *cy), "f"),
                                 ((7, 3, *cy), "b")) for t in range(3, 7)]
    for name in ("y", "y_received", "y_compensated", "dy_received", "y_star", "h", "d"):
        assert getattr(r, name).shape == (3, 7, *cy), name
    assert r.u.shape == (3, 7, *cu)


def test_a_run_that_is_no_law_run_subclass_takes_squeezed_arrays():
    """A law's run that does not subclass LawRun (only its step and signals methods): one without
    channel_axis gets the single-channel arrays as they are and its (B,) results are taken."""
    class _DuckRun:
        def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
            return y_star[t + 1] - y_hat[t]

        def signals(self):
            return {}

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _DuckLaw(Law):
        def start(self, batch, steps):
            return _DuckRun()

    r = toolbox.simulate(_scenario(), Controller(_DuckLaw()), seeds=[0, 1])
    np.testing.assert_array_equal(r.y, [[0.0, 0.0, 0.0, 3.0, 2.5, 3.75]] * 2)


def test_an_output_that_overflows_is_a_divergence_without_a_numpy_warning():
    """y(t+1) = 1e300 y(t) + u(t) overflows to inf at y(5) (1e300 x 1 is finite, 1e300 x 1e300 is not):
    the realization is stopped there like any other that leaves the bound, and numpy's overflow
    and invalid-value warnings stay silent (the loop ignores them while it runs)."""
    import warnings

    sc = toolbox.Scenario(plant=_Linear(a=(1e300, 0.5)), reference=Constant(1.0), steps=6, first_step=2,
                          divergence_bound=1e301, network=Network.ideal())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = toolbox.simulate(sc, Controller(_Echo()), seeds=2)
    # y(3) = 1, y(4) = 1e300 + 1 - 1 = 1e300, y(5) = 1e300 * 1e300 = inf
    assert r.y[0, 4] == 1e300 and r.y[0, 5] == np.inf
    np.testing.assert_array_equal(r.diverged_at, [5, -1])
