"""The contract checks' verdicts word for word (toolbox/checks.py): each breach of the plant and
the law contract with its whole sentence, the trial batch, length, amplitude and tolerance the
checks use, the single-channel views of a channel-axis run, and the steps a law is driven through.
Every part checked is a few lines written here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import Controller, Law, LawRun
from toolbox.errors import ContractError
from toolbox.plants import HistoryPlant, Plant, PlantRun


def _violations(check, part, **kw):
    with pytest.raises(ContractError) as err:
        check(part, **kw)
    assert err.value.part == type(part).__name__
    return err.value.violations


# --- plants -------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Plant(HistoryPlant):
    """y(t+1) = 0.5 y(t) + u(t), with a breach chosen by ``mode``."""

    mode: str = "ok"
    dt: object = 1.0
    limit: float = np.inf

    @property
    def sample_time(self):
        return self.dt

    def initial_output(self, t):
        if self.mode == "initial raises":
            raise RuntimeError("no initial output")
        return {"initial shape": np.zeros(2), "initial nan": np.nan, "initial row": np.full(3, 0.25)}.get(self.mode,
                                                                                                          0.0)

    def step(self, t, y, u):
        if self.mode == "step raises" and t == 3:
            raise ValueError("bad step")
        if self.mode == "float":
            return 0.5
        if self.mode == "text":
            return np.array(["a"] * y.shape[1])
        if self.mode == "nan":
            return np.where(np.arange(y.shape[1]) == 1, np.nan, 0.0)
        if self.mode == "writer" and t == 2:
            y[t] = 1.0
        if self.mode == "mixer":
            return 0.5 * y[t] + u[t] + 1e-3 * (u[t].sum() - u[t])
        if self.mode == "late" and t > 12:
            return np.full(y.shape[1], np.inf)
        if np.any(np.abs(u[t]) > self.limit):
            raise ValueError("input out of range")
        return 0.5 * y[t] + u[t]


class _Start(Plant):
    """A plant whose start fails or returns something else than a run."""

    def __init__(self, result, with_step=False):
        self.result = result
        if with_step:
            self.step = lambda t, y, u: 0.5 * y[t]

    def start(self, batch):
        if isinstance(self.result, Exception):
            raise self.result
        return self.result


def test_a_plant_that_keeps_the_contract_passes():
    toolbox.check_plant(_Plant())
    toolbox.check_plant(_Plant(dt=0.1))
    toolbox.check_plant(_Plant(dt=2))


def test_an_initial_row_of_the_batch_size_is_refused_for_each_realization_alone():
    """The batch of 3 takes a row of three initial outputs; each realization run alone gets the
    same row, not one value: all three are named."""
    assert _violations(toolbox.check_plant, _Plant(mode="initial row")) == [
        f"initial_output(1) for realization {b} alone is array([0.25, 0.25, 0.25]): expected a finite scalar or "
        "shape (1,)" for b in range(3)]


@pytest.mark.parametrize("dt", [0.0, -1.0, np.inf, np.nan, "1", None])
def test_a_bad_sample_time_is_named_and_the_run_still_checked(dt):
    assert _violations(toolbox.check_plant, _Plant(dt=dt)) == [f"sample_time is {dt!r}: expected a finite number > 0"]


@pytest.mark.parametrize("mode, says", [
    ("initial raises", "initial_output(1) raised RuntimeError: no initial output"),
    ("initial shape", "initial_output(1) for the batch is array([0., 0.]): expected a finite scalar or shape (3,)"),
    ("initial nan", "initial_output(1) for the batch is array(nan): expected a finite scalar or shape (3,)"),
    ("step raises", "step(3, y, u) raised ValueError: bad step"),
    ("float", "step(1, y, u) for the batch returned shape float: expected (3,)"),
    ("text", "step(1, y, u) for the batch returned dtype <U1: expected real numbers"),
    ("nan", "step(1, y, u) for the batch returned non-finite values array([ 0., nan,  0.]) for finite, small inputs"),
    ("writer", "step(2, y, u) changed the histories it was handed: a run keeps its state itself"),
])
def test_each_breach_of_the_plant_contract_has_its_sentence(mode, says):
    assert _violations(toolbox.check_plant, _Plant(mode=mode)) == [says]


def test_a_plant_whose_rows_mix_is_named_with_the_largest_difference():
    """The first realization that differs alone, the batch size and the gap (``.3g``)."""
    (says,) = _violations(toolbox.check_plant, _Plant(mode="mixer"))
    assert says.startswith("realization 0 gets other outputs in a batch of 3 than alone (max difference ")
    assert says.endswith("): a row must not depend on the other rows")
    gap = float(says.split("max difference ")[1].split(")")[0])
    assert 1e-4 < gap < 1e-2
    assert _violations(toolbox.check_plant, _Plant(mode="mixer"), batch=2)[0].startswith(
        "realization 0 gets other outputs in a batch of 2 than alone")
    toolbox.check_plant(_Plant(mode="mixer"), rtol=1.0)  # within the tolerance given


def test_the_trial_length_and_the_amplitude_are_those_asked_for():
    """12 steps and inputs within ±0.5 by default: a plant that breaks at step 13 or on inputs
    above 0.6 passes, and fails when asked for longer runs or larger inputs."""
    toolbox.check_plant(_Plant(mode="late"))
    assert _violations(toolbox.check_plant, _Plant(mode="late"), steps=13)[0].startswith(
        "step(13, y, u) for the batch returned non-finite values")
    toolbox.check_plant(_Plant(limit=0.5))
    assert _violations(toolbox.check_plant, _Plant(limit=0.5), amplitude=1.0)[0].endswith(
        "raised ValueError: input out of range")


def test_what_is_no_plant_or_starts_no_run_is_named():
    assert _violations(toolbox.check_plant, object()) == ["is a object, not a toolbox.plants.Plant"]
    assert _violations(toolbox.check_plant, _Start(KeyError("k"))) == ["start(3) raised KeyError: 'k'"]
    assert _violations(toolbox.check_plant, _Start(None), batch=4) == [
        "start(4) returned a NoneType, not a toolbox.plants.PlantRun"]
    assert _violations(toolbox.check_plant, _Start([], with_step=True)) == [
        "start(3) returned a list, not a toolbox.plants.PlantRun (the earlier step(t, y, u, state) contract: "
        "subclass HistoryPlant or return a PlantRun)"]


class _AxisRun(PlantRun):
    """A run that takes channel-last arrays even with one channel."""

    channel_axis = True

    def __init__(self, seen):
        self.seen = seen

    def step(self, t, y, u):
        self.seen.append((y.shape, u.shape))
        return 0.5 * y[t] + u[t]


class _AxisPlant(Plant):
    def __init__(self):
        self.seen = []

    def start(self, batch):
        return _AxisRun(self.seen)


def test_a_channel_axis_run_gets_and_returns_a_last_axis_of_one():
    plant = _AxisPlant()
    toolbox.check_plant(plant)
    assert plant.seen[0] == ((14, 3, 1), (14, 3, 1)) and plant.seen[-1] == ((14, 1, 1), (14, 1, 1))
    assert len(plant.seen) == 12 * 4  # the batch, then each of the three realizations alone


# --- laws ---------------------------------------------------------------------------------

class _Run(LawRun):
    def __init__(self, law, batch, steps):
        self.law, self.batch, self.steps = law, batch, steps
        self.times = []

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        mode = self.law.mode
        self.law.log.append((t, y_hat.shape, u.shape, y_star.shape, None if arrived is None else arrived.shape))
        if mode == "raises" and t == 4:
            raise ArithmeticError("step four")
        if mode == "text":
            return np.array(["x"] * self.batch)
        if mode == "nan":
            return np.full(self.batch, np.nan)
        if mode == "arrived writer":
            arrived[t] = ~arrived[t]
        if mode == "u past t":
            return u[t]  # u(t) is not yet filled: NaN here
        if mode == "mixer":
            return y_star[t + 1] - y_hat[t] + 1e-3 * y_hat[t].sum()
        return y_star[t + 1] - y_hat[t]

    def signals(self):
        if self.law.mode == "signals raises":
            raise RuntimeError("no records")
        if self.law.mode == "record shape":
            return {"ok": np.zeros((self.steps + 1, self.batch)), "short": np.zeros((self.steps, self.batch)),
                    "flat": np.zeros(3)}
        return {"ok": np.zeros((self.steps + 1, self.batch, 2))}


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Law(Law):
    mode: str = "ok"
    log: list = dataclasses.field(default_factory=list, compare=False)
    N: object = 1

    @property
    def horizon(self):
        return self.N

    def start(self, batch, steps, **channels):
        if self.mode == "start raises":
            raise OSError("cannot start")
        if self.mode == "no step":
            return object()
        return _Run(self, batch, steps)


def test_a_law_that_keeps_the_contract_is_driven_from_step_2_through_the_last():
    law = _Law()
    toolbox.check_law(law, steps=6)
    batch_times = [entry[0] for entry in law.log[:5]]
    assert batch_times == [2, 3, 4, 5, 6] and len(law.log) == 5 * 4  # the batch, then three rows alone
    t, y_shape, u_shape, star_shape, arrived_shape = law.log[0]
    assert (y_shape, u_shape, star_shape, arrived_shape) == ((7, 3), (8, 3), (9,), (7, 3))
    assert law.log[-1][1:3] == ((7, 1), (8, 1))
    toolbox.check_law(Controller(law=_Law(N=np.int64(2))), batch=2, steps=3)


@pytest.mark.parametrize("N", [0, -1, 1.0, "1", None])
def test_a_bad_horizon_is_the_only_breach_named(N):
    assert _violations(toolbox.check_law, _Law(N=N)) == [f"horizon is {N!r}: expected an integer >= 1"]


@pytest.mark.parametrize("mode, says", [
    ("start raises", "start(3, 20) raised OSError: cannot start"),
    ("no step", "start(3, 20) returned a object without a step method"),
    ("raises", "step(4, ...) raised ArithmeticError: step four"),
    ("text", "step(2, ...) for the batch returned dtype <U1: expected real numbers; it may read y_hat, dy_hat or u "
             "past time t (NaN there in this check)"),
    ("nan", "step(2, ...) for the batch returned non-finite values array([nan, nan, nan]) for finite, small inputs; "
            "it may read y_hat, dy_hat or u past time t (NaN there in this check)"),
    ("u past t", "step(2, ...) for the batch returned non-finite values array([nan, nan, nan]) for finite, small "
                 "inputs; it may read y_hat, dy_hat or u past time t (NaN there in this check)"),
    ("arrived writer", "step(2, ...) changed the histories it was handed (y_hat, dy_hat, y_star or arrived)"),
    ("signals raises", "signals() raised RuntimeError: no records"),
])
def test_each_breach_of_the_law_contract_has_its_sentence(mode, says):
    assert _violations(toolbox.check_law, _Law(mode=mode)) == [says]


def test_every_record_of_a_wrong_shape_is_named():
    assert _violations(toolbox.check_law, _Law(mode="record shape"), steps=5) == [
        "signals()['short'] has shape (5, 3): expected (6, 3, ...) time-major",
        "signals()['flat'] has shape (3,): expected (6, 3, ...) time-major"]


def test_a_law_whose_rows_mix_is_named_and_passes_within_a_tolerance():
    (says,) = _violations(toolbox.check_law, _Law(mode="mixer"))
    assert says.startswith("realization 0 gets other inputs in a batch of 3 than alone (max difference ")
    toolbox.check_law(_Law(mode="mixer"), rtol=1.0)


def test_what_is_no_law_is_named():
    assert _violations(toolbox.check_law, 3.5) == ["is a float, not a toolbox.controllers.Law"]


class _Recorder(LawRun):
    """Keeps a copy of everything each step is handed (and the channels it was started with)."""

    def __init__(self, log, batch, steps, channels, axis=False):
        self.log, self.batch, self.steps = log, batch, steps
        self.log.append(("start", batch, steps, channels))
        self.channel_axis = axis

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        self.log.append((t, y_hat.copy(), dy_hat.copy(), u.copy(), y_star.copy(), arrived.copy()))
        return np.zeros(y_hat.shape[1:-1] + u.shape[-1:] if self.channel_axis else u.shape[1:])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Recording(Law):
    log: list = dataclasses.field(default_factory=list, compare=False)
    axis: bool = False
    refuse: tuple = ()

    def check_channels(self, ny, nu):
        if (ny, nu) in self.refuse:
            raise ValueError(f"not {ny} x {nu}")

    def start(self, batch, steps, **channels):
        return _Recorder(self.log, batch, steps, channels, self.axis)


def test_the_trial_signals_are_reproducible_and_as_documented():
    """y_hat uniform in [-1, 1) from the check's own seed (the same in every check), dy_hat its
    increments from 0, arrivals drawn next (about 80 %), y* a square wave of period 10 starting
    with five steps at +1; the future blanked at NaN, u filled with the law's past results."""
    from toolbox.checks import _SEED

    law = _Recording()
    toolbox.check_law(law, steps=12)
    start, *steps = law.log[:12]
    assert start == ("start", 3, 12, {})
    t, y_hat, dy_hat, u, y_star, arrived = steps[-1]
    assert t == 12
    rng = np.random.default_rng(_SEED)
    expected = rng.uniform(-1.0, 1.0, (13, 3))
    np.testing.assert_array_equal(y_hat, expected)  # nothing after t = 12 to blank
    np.testing.assert_array_equal(dy_hat, np.diff(expected, axis=0, prepend=0.0))
    np.testing.assert_array_equal(arrived, rng.random((13, 3)) < 0.8)
    assert 0.5 < arrived.mean() < 1.0 and y_hat.min() < -0.5 and y_hat.max() > 0.5
    assert y_star.tolist() == [1.0] * 5 + [-1.0] * 5 + [1.0] * 5
    assert u.shape == (14, 3) and (u[:12] == 0).all() and np.isnan(u[12:]).all()
    t, y_hat, *_ = steps[0]
    assert t == 2 and np.isnan(y_hat[3:]).all() and not np.isnan(y_hat[:3]).any()
    again = _Recording()
    toolbox.check_law(again, steps=12)
    np.testing.assert_array_equal(again.log[11][1], law.log[11][1])


def test_a_law_with_channels_is_started_and_driven_with_them():
    """``start(batch, steps, ny=, nu=)``; y_hat and arrivals per output, u per input, and the
    reference of channel c is (c + 1) times the wave."""
    law = _Recording()
    toolbox.check_law(law, ny=2, nu=3, steps=10)
    assert law.log[0] == ("start", 3, 10, {"ny": 2, "nu": 3})
    t, y_hat, dy_hat, u, y_star, arrived = law.log[-1]
    assert y_hat.shape == (11, 1, 2) and dy_hat.shape == (11, 1, 2) and arrived.shape == (11, 1, 2)
    assert u.shape == (12, 1, 3) and y_star.shape == (13, 2)
    wave = [1.0] * 5 + [-1.0] * 5 + [1.0] * 3
    assert y_star[:, 0].tolist() == wave and y_star[:, 1].tolist() == [2 * w for w in wave]


@pytest.mark.parametrize("channels", [(2, 1), (1, 2)])
def test_a_law_that_refuses_the_channels_asked_for_is_named(channels):
    law = _Recording(refuse=(channels,))
    ny, nu = channels
    assert _violations(toolbox.check_law, law, ny=ny, nu=nu) == [
        f"check_channels({ny}, {nu}) refused the channels: not {ny} x {nu}"]


def test_a_channel_axis_law_gets_a_last_axis_of_one():
    law = _Recording(axis=True)
    toolbox.check_law(law, steps=4)
    t, y_hat, dy_hat, u, y_star, arrived = law.log[-1]
    assert y_hat.shape == (5, 1, 1) and u.shape == (6, 1, 1) and y_star.shape == (7, 1) and arrived.shape == (5, 1, 1)


class _Plain:
    """A run that is no LawRun: a step and nothing else (no signals method)."""

    def step(self, t, y_hat, dy_hat, u, y_star, arrived):
        return np.zeros(u.shape[1])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _PlainLaw(Law):
    mode: str = "ok"

    def start(self, batch, steps):
        if self.mode == "five":
            run = _Plain()
            run.step = lambda t, y_hat, dy_hat, u, y_star: np.zeros(u.shape[1])
            return run
        if self.mode == "float":
            run = _Plain()
            run.step = lambda t, y_hat, dy_hat, u, y_star, arrived: 0.5
            return run
        return _Plain()


def test_a_run_without_signals_passes_and_the_old_step_and_a_wrong_shape_are_named():
    """No ``signals`` method: no records to check; a five-argument step and a float result get
    their sentences (a wrong shape does not say the law may read the future)."""
    toolbox.check_law(_PlainLaw())
    assert _violations(toolbox.check_law, _PlainLaw(mode="five")) == [
        "_Plain.step takes no 'arrived' argument: the contract is step(t, y_hat, dy_hat, u, y_star, arrived)"]
    assert _violations(toolbox.check_law, _PlainLaw(mode="float")) == [
        "step(2, ...) for the batch returned shape float: expected (3,)"]


def test_a_step_whose_signature_cannot_be_read_is_taken_to_accept_the_arrivals():
    """A builtin without a signature (``max`` here) cannot be inspected: assume it takes them."""
    from toolbox.checks import _takes_arrivals

    assert _takes_arrivals(max) is True
    assert _takes_arrivals(lambda t, y_hat, dy_hat, u, y_star: None) is False
    assert _takes_arrivals(lambda t, y_hat, dy_hat, u, y_star, arrived=None: None) is True


class _SeeingRun(PlantRun):
    """Records the first-step argument of ``initial_output`` and every step's histories."""

    def __init__(self, log, y0, ny=1, gain=0.0):
        self.log, self.y0, self.ny, self.gain = log, y0, ny, gain

    def initial_output(self, t):
        self.log.append(("initial", t))
        return self.y0

    def step(self, t, y, u):
        self.log.append((t, y.copy(), u.copy()))
        out = 0.5 * y[t] + (u[t] if self.ny == 1 else u[t][:, :1])
        return out + self.gain * (out.sum(axis=0) - out)  # gain != 0: a row depends on the others


class _SeeingPlant(Plant):
    def __init__(self, y0=0.25, ny=1, gain=0.0):
        self.log, self.y0, self._ny, self.gain = [], y0, ny, gain

    @property
    def ny(self):
        return self._ny

    def start(self, batch):
        return _SeeingRun(self.log, self.y0, self._ny, self.gain)


def test_the_trial_inputs_and_the_initial_rows_of_a_plant_check():
    """Inputs uniform in [-amplitude, amplitude) from the check's seed, 0 at t = 0 and 1;
    ``initial_output(1)`` fills rows 0 and 1 of y, the rows after are the plant's own."""
    from toolbox.checks import _SEED

    plant = _SeeingPlant(y0=0.25)
    toolbox.check_plant(plant, amplitude=2.0)
    assert plant.log[0] == ("initial", 1)
    t, y, u = plant.log[1]
    assert t == 1 and y[:2].tolist() == [[0.25] * 3] * 2 and (y[2:] == 0).all()
    expected = np.random.default_rng(_SEED).uniform(-2.0, 2.0, (14, 3))
    expected[:2] = 0.0
    t, y, u = plant.log[12]
    assert t == 12
    np.testing.assert_array_equal(u, expected)
    assert u[2:].min() < -1.0 and u[2:].max() > 1.0


def test_an_initial_output_that_is_no_number_is_named():
    """``None`` reads as NaN: a named breach, not a crash."""
    assert _violations(toolbox.check_plant, _SeeingPlant(y0=None)) == [
        "initial_output(1) for the batch is array(nan): expected a finite scalar or shape (3,)"]


def test_a_plant_with_channels_may_give_one_initial_output_per_channel():
    toolbox.check_plant(_SeeingPlant(y0=np.array([0.25, -0.5]), ny=2))
    assert _violations(toolbox.check_plant, _SeeingPlant(y0=np.zeros(3), ny=2)) == [
        "initial_output(1) for the batch is array([0., 0., 0.]): expected a finite scalar or shape (3, 2)"]


def test_rows_are_compared_only_when_nothing_else_broke():
    """A plant with a bad sample time whose rows also mix is named for the sample time alone."""
    assert _violations(toolbox.check_plant, _Plant(mode="mixer", dt=0.0)) == [
        "sample_time is 0.0: expected a finite number > 0"]


def test_the_tolerance_is_relative_only():
    """Rows that differ by about 1e-12 (relative and absolute) fail ``rtol=1e-15``: no absolute
    tolerance lets a small difference through."""
    plant = _SeeingPlant(y0=0.0, gain=1e-12)
    (says,) = _violations(toolbox.check_plant, plant, rtol=1e-15)
    assert says.startswith("realization 0 gets other outputs in a batch of 3 than alone")
    toolbox.check_plant(_SeeingPlant(y0=0.0, gain=1e-12), rtol=1e-6)


class _IntRun(LawRun):
    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return np.zeros(u.shape[1], dtype=np.int64)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _IntLaw(Law):
    def start(self, batch, steps):
        return _IntRun()


def test_integer_results_are_real_numbers():
    toolbox.check_law(_IntLaw())


class _ThreeRun(LawRun):
    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return np.zeros(3)  # right for the trial batch of three only


@dataclasses.dataclass(frozen=True, kw_only=True)
class _ThreeLaw(Law):
    def start(self, batch, steps):
        return _ThreeRun()


def test_a_law_right_only_for_the_batch_size_is_named_for_each_realization_alone():
    assert _violations(toolbox.check_law, _ThreeLaw()) == [
        f"step(2, ...) for realization {b} alone returned shape (3,): expected (1,)" for b in range(3)]
