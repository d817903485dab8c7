"""OperatingPointLaw's shift checked step by step (toolbox/controllers/operating_point.py): a recording
inner law shows exactly which deviations it is handed (the rows filled since the last step, the
reference shifted once, the difference and arrival flags untouched) and that its input comes back
shifted; the operating point's checks and their whole messages; the channel shapes. No plant is run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from toolbox.controllers import LawRun, OperatingPointLaw, at_operating_point
from toolbox.controllers.base import Controller, Law
from toolbox.controllers.operating_point import OperatingPointRun
from toolbox.errors import ParameterError
from toolbox.network import Receiver


class _RecordingRun(LawRun):
    def __init__(self, law, ny, nu):
        self.law, self.ny, self.nu, self.calls = law, ny, nu, []
        self.channel_axis = law.channel_axis

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        self.calls.append(dict(t=t, y_hat=y_hat.copy(), dy_hat=dy_hat, u=u.copy(), y_star=y_star, arrived=arrived))
        out = np.full((y_hat.shape[1], self.nu), 0.25 * t) if (self.nu > 1 or self.channel_axis) else np.full(
            y_hat.shape[1], 0.25 * t)
        return out

    def signals(self):
        return {"recorded": np.array([len(self.calls)])}


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Recording(Law):
    """A law that takes any channels and records what its run is handed."""

    reads: int = 3
    channel_axis: bool = False
    refuse: bool = False

    @property
    def horizon(self):
        return self.reads

    def check_channels(self, ny, nu):
        if self.refuse:
            raise ParameterError("inner channels", (ny, nu), "none")

    def start(self, batch, steps, ny=1, nu=1):
        return _RecordingRun(self, ny, nu)


def _run(law, batch=2, steps=6, ny=1, nu=1):
    run = law.start(batch, steps, ny=ny, nu=nu)
    assert isinstance(run, OperatingPointRun)
    return run, run.inner


def test_the_inner_law_sees_the_deviations_of_the_rows_filled_so_far_and_its_input_is_shifted_back():
    """Single channel, two realizations. At step t the loop has filled y_hat up to row t and u up to row
    t - 1: the inner law gets those rows minus the point (the rows after them 0, its own history), Δŷ and
    the arrival flags as they are, y* - y_op; its output (0.25 t) comes back plus u_op."""
    law = OperatingPointLaw(law=_Recording(), y_op=4.0, u_op=3.0)
    run, inner = _run(law)
    steps = 6
    y_hat = np.zeros((steps + 1, 2))
    u = np.zeros((steps + 2, 2))
    dy_hat = np.zeros((steps + 1, 2))
    y_star = np.arange(steps + 4, dtype=float)
    arrived = np.ones((steps + 1, 2), dtype=bool)
    for t in (2, 3, 5):  # a step skipped: rows 4 and 5 of y_hat, 3 and 4 of u shifted at once
        y_hat[: t + 1] = 4.0 + np.arange(t + 1)[:, None] * np.array([1.0, -1.0])
        u[:t] = 3.0 + 0.5 * np.arange(t)[:, None]
        out = run.step(t, y_hat, dy_hat, u, y_star, arrived)
        np.testing.assert_array_equal(out, [3.0 + 0.25 * t] * 2)
        seen = inner.calls[-1]
        assert seen["t"] == t and seen["dy_hat"] is dy_hat and seen["arrived"] is arrived
        want_y = np.zeros((steps + 1, 2))
        want_y[: t + 1] = np.arange(t + 1)[:, None] * np.array([1.0, -1.0])
        np.testing.assert_array_equal(seen["y_hat"], want_y)
        want_u = np.zeros((steps + 2, 2))
        want_u[:t] = 0.5 * np.arange(t)[:, None]
        np.testing.assert_array_equal(seen["u"], want_u)
        np.testing.assert_array_equal(seen["y_star"], y_star - 4.0)
    assert run.signals()["recorded"].tolist() == [3]  # the inner run's records


def test_rows_already_shifted_are_not_read_again():
    """Only the rows filled since the last step are shifted: a row the loop changes afterwards (it never
    does) keeps its first deviation. The same step twice shifts nothing new."""
    run, inner = _run(OperatingPointLaw(law=_Recording(), y_op=1.0, u_op=2.0), batch=1)
    y_hat, u = np.full((7, 1), 1.5), np.full((8, 1), 2.5)
    run.step(3, y_hat, y_hat, u, np.zeros(10))
    y_hat[:], u[:] = 9.0, 9.0
    run.step(3, y_hat, y_hat, u, np.zeros(10))
    np.testing.assert_array_equal(inner.calls[-1]["y_hat"][:, 0], [0.5] * 4 + [0.0] * 3)
    np.testing.assert_array_equal(inner.calls[-1]["u"][:, 0], [0.5] * 3 + [0.0] * 5)
    run.step(4, y_hat, y_hat, u, np.zeros(10))
    np.testing.assert_array_equal(inner.calls[-1]["y_hat"][:, 0], [0.5] * 4 + [8.0] + [0.0] * 2)
    np.testing.assert_array_equal(inner.calls[-1]["u"][:, 0], [0.5] * 3 + [7.0] + [0.0] * 4)


def test_the_reference_is_shifted_once_per_array_and_again_for_another_array():
    """The loop hands the same reference array every step: it is shifted once and kept; a different array is
    shifted anew."""
    run, inner = _run(OperatingPointLaw(law=_Recording(), y_op=1.0, u_op=0.0), batch=1)
    y_hat, u = np.zeros((7, 1)), np.zeros((8, 1))
    ref = np.full(10, 3.0)
    run.step(1, y_hat, y_hat, u, ref)
    first = inner.calls[-1]["y_star"]
    run.step(2, y_hat, y_hat, u, ref)
    assert inner.calls[-1]["y_star"] is first  # the same array: not shifted again
    other = np.full(10, 5.0)
    run.step(3, y_hat, y_hat, u, other)
    np.testing.assert_array_equal(inner.calls[-1]["y_star"], np.full(10, 4.0))


def test_several_channels_are_shifted_channel_by_channel_and_a_number_is_every_channels():
    """ny = 2, nu = 3: the histories are (rows, B, channels), y_op per output, u_op one number for all."""
    law = OperatingPointLaw(law=_Recording(), y_op=(1.0, -2.0), u_op=0.5)
    run, inner = _run(law, batch=1, steps=4, ny=2, nu=3)
    assert run._y.shape == (5, 1, 2) and run._u.shape == (6, 1, 3)
    y_hat = np.ones((5, 1, 2))
    u = np.ones((6, 1, 3))
    ref = np.zeros((8, 2))
    out = run.step(2, y_hat, y_hat, u, ref)
    np.testing.assert_array_equal(out, np.full((1, 3), 0.5 + 0.5))
    np.testing.assert_array_equal(inner.calls[-1]["y_hat"][:3, 0], [[0.0, 3.0]] * 3)
    np.testing.assert_array_equal(inner.calls[-1]["u"][:2, 0], [[0.5] * 3] * 2)
    np.testing.assert_array_equal(inner.calls[-1]["y_star"], np.tile([-1.0, 2.0], (8, 1)))


def test_an_inner_run_with_the_channel_axis_gets_channel_last_histories_with_one_channel():
    """A run that asks for the channel axis gets (rows, B, 1) histories and returns (B, 1) even with one
    channel; one without it gets (rows, B)."""
    run, inner = _run(OperatingPointLaw(law=_Recording(channel_axis=True), y_op=2.0, u_op=1.0), batch=2, steps=3)
    assert run.channel_axis is True
    assert run._y.shape == (4, 2, 1) and run._u.shape == (5, 2, 1)
    out = run.step(1, np.full((4, 2, 1), 3.0), None, np.full((5, 2, 1), 4.0), np.zeros((6, 1)))
    np.testing.assert_array_equal(out, np.full((2, 1), 1.25))
    np.testing.assert_array_equal(inner.calls[-1]["y_hat"][:2], np.ones((2, 2, 1)))
    np.testing.assert_array_equal(inner.calls[-1]["u"][:1], np.full((1, 2, 1), 3.0))
    single, _ = _run(OperatingPointLaw(law=_Recording(), y_op=2.0, u_op=1.0), batch=2, steps=3)
    assert single.channel_axis is False and single._y.shape == (4, 2) and single._u.shape == (5, 2)


@pytest.mark.parametrize("value, want", [(4, (4.0,)), ((1, 2.5), (1.0, 2.5)), (np.array([[1.0], [2.0]]), (1.0, 2.0))])
def test_the_point_is_stored_as_a_tuple_of_floats(value, want):
    """A number, a sequence or an array becomes a flat tuple of Python floats (what check_channels counts)."""
    law = OperatingPointLaw(law=_Recording(), y_op=value, u_op=value)
    assert law.y_op == want and law.u_op == want
    assert all(type(v) is float for v in law.y_op + law.u_op)


@pytest.mark.parametrize("name, value, allowed", [
    ("y_op", "high", "a real number or one per channel"),
    ("u_op", [[1.0], [2.0, 3.0]], "a real number or one per channel"),
    ("y_op", (1.0, "x"), "a real number or one per channel"),
    ("u_op", (), "a finite number or one finite number per channel"),
    ("y_op", (1.0, np.nan), "a finite number or one finite number per channel"),
    ("u_op", np.inf, "a finite number or one finite number per channel"),
])
def test_a_bad_point_gets_its_whole_message(name, value, allowed):
    """Non-numbers, a ragged or empty point and non-finite values are refused, naming the field and the
    value."""
    with pytest.raises(ParameterError) as info:
        OperatingPointLaw(law=_Recording(), **{name: value})
    assert str(info.value) == f"invalid {name}={value!r}: expected {allowed}"


def test_a_non_law_gets_its_whole_message():
    """The wrapped object must be a Law: a name string is refused with the whole message."""
    with pytest.raises(ParameterError) as info:
        OperatingPointLaw(law="LQI")
    assert str(info.value) == "invalid law='LQI': expected a toolbox.controllers.Law (the law in deviation variables)"


@pytest.mark.parametrize("kw, ny, nu, message", [
    (dict(y_op=(1.0, 2.0, 3.0)), 2, 2, "invalid y_op=(1.0, 2.0, 3.0): expected one number, or one per output (2)"),
    (dict(u_op=(1.0, 2.0)), 2, 3, "invalid u_op=(1.0, 2.0): expected one number, or one per input (3)"),
    (dict(u_op=(1.0, 2.0)), 1, 1, "invalid u_op=(1.0, 2.0): expected one number, or one per input (1)"),
])
def test_a_point_of_another_length_than_the_channels_is_refused_at_the_start(kw, ny, nu, message):
    """At the start of a run a point must have one entry or one per channel: the message gives the channels'
    count."""
    law = OperatingPointLaw(law=_Recording(), **kw)
    with pytest.raises(ParameterError) as info:
        law.start(1, 5, ny=ny, nu=nu)
    assert str(info.value) == message


def test_the_channels_are_checked_by_the_inner_law_first_and_the_horizon_is_its():
    """The inner law's own check runs before the point's (its error comes first), and the wrapper reads as many
    reference values as the inner law."""
    law = OperatingPointLaw(law=_Recording(refuse=True, reads=7), y_op=(1.0, 2.0, 3.0))
    assert law.horizon == 7
    with pytest.raises(ParameterError, match="inner channels"):
        law.check_channels(2, 2)
    OperatingPointLaw(law=_Recording(), y_op=(1.0, 2.0), u_op=(1.0, 2.0, 3.0)).check_channels(2, 3)


def test_at_operating_point_keeps_the_receiver_and_the_label_unless_given():
    """The controller keeps its receiver and label (unless one is given) and its law is wrapped; a non-
    controller is refused with the whole message."""
    receiver = Receiver(compensation="zero", coding="plain")
    ctrl = Controller(law=_Recording(), receiver=receiver, label="mine")
    shifted = at_operating_point(ctrl, 1.0, (2.0, 3.0))
    assert isinstance(shifted.law, OperatingPointLaw) and shifted.law.law is ctrl.law
    assert (shifted.law.y_op, shifted.law.u_op) == ((1.0,), (2.0, 3.0))
    assert shifted.receiver is receiver and shifted.label == "mine"
    assert at_operating_point(ctrl, 0.0, 0.0, label="other").label == "other"
    with pytest.raises(ParameterError) as info:
        at_operating_point(ctrl.law, 0.0, 0.0)
    assert str(info.value) == f"invalid controller={ctrl.law!r}: expected a toolbox.controllers.Controller"


def test_started_without_channels_it_is_a_single_channel_run():
    """``start(batch, steps)`` (how the loop starts a law on a single-channel plant) is ny = nu = 1: the
    inner law is started with one output and one input, and the histories have no channel axis."""
    run = OperatingPointLaw(law=_Recording(), y_op=1.0, u_op=2.0).start(2, 4)
    assert (run.inner.ny, run.inner.nu) == (1, 1)
    assert run._y.shape == (5, 2) and run._u.shape == (6, 2)


class _DuckRun:
    """A run that is not a LawRun: no ``channel_axis`` attribute (the loop reads it as False)."""

    def __init__(self):
        self.calls = []

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        self.calls.append(y_hat.shape)
        return np.zeros(y_hat.shape[1])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Duck(Law):
    def start(self, batch, steps):
        return _DuckRun()


def test_an_inner_run_without_a_channel_axis_attribute_is_single_channel():
    """A run written without LawRun's ``channel_axis`` is taken as single-channel: (rows, B) histories, (B,)
    input."""
    run = OperatingPointLaw(law=_Duck(), y_op=1.0, u_op=0.5).start(3, 4)
    assert run.channel_axis is False
    out = run.step(1, np.ones((5, 3)), None, np.ones((6, 3)), np.zeros(8))
    assert run.inner.calls == [(5, 3)]
    np.testing.assert_array_equal(out, [0.5, 0.5, 0.5])
