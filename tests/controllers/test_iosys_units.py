"""A law's I/O system piece by piece, on a two-line law written here (toolbox/controllers/iosys.py):
the reference preview's rows and its checks, the carried state flattened and restored (types,
shapes, new arrays, a path through None), the state vector's layout and labels, one update and
one output by hand, the cache of evaluated pairs, and every message. No closed loop runs here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolbox.controllers.iosys import LawSystem, carried_state, load_carried_state, reference_preview
from toolbox.errors import ParameterError


def test_the_preview_rows_are_the_reference_shifted_by_their_offset():
    np.testing.assert_array_equal(reference_preview([[1.0, 2.0], [3.0, 4.0]], 0), [[1.0, 2.0, 3.0, 4.0]])
    np.testing.assert_array_equal(reference_preview(range(4), 1), [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0]])
    assert reference_preview([5, 6, 7], 2).tolist() == [[5.0], [6.0], [7.0]]  # exactly horizon + 1 values
    assert reference_preview([5, 6, 7], 2).dtype == np.float64


def test_the_preview_names_what_it_lacks():
    with pytest.raises(ParameterError) as err:
        reference_preview([1.0, 2.0], 2)
    assert str(err.value) == "invalid values='2 values': expected at least horizon + 1 = 3 values"
    with pytest.raises(ParameterError) as err:
        reference_preview([1.0, 2.0], -1)
    assert str(err.value) == "invalid horizon=-1: expected an integer >= 0"


class _Inner:
    def __init__(self):
        self.w = np.array([[1.5, 2.5]])


class _Run:
    """u(t) = gain z with z += y*(t+1) - y_hat(t) + dy_hat(t); ``count`` (an int) the steps taken;
    ``inner.w`` moves by u(t-1); ``missing.x`` is a path through None."""

    carried = ("z", "count", "inner.w", "missing.x", "on")

    def __init__(self, gain=2.0, width=1):
        self.z = np.zeros(1)
        self.count = 0
        self.on = True
        self.inner = _Inner()
        self.missing = None
        self.gain, self.width, self.calls = gain, width, 0

    def step(self, t, y_hat, dy_hat, u, y_star, arrived):
        self.calls += 1
        self.seen = (t, y_hat[:, 0].copy(), dy_hat[:, 0].copy(), u[:, 0].copy(), y_star.copy(), arrived[:, 0].copy())
        self.z = self.z + y_star[t + 1] - y_hat[t] + dy_hat[t]
        self.count += 1
        self.inner.w = self.inner.w + u[t - 1]
        return np.repeat(self.gain * self.z, self.width)


def test_the_carried_state_is_flat_floats_without_the_paths_through_none():
    run = _Run()
    state = carried_state(run)
    assert list(state) == ["z", "count", "inner.w", "on"]
    assert {k: v.tolist() for k, v in state.items()} == {"z": [0.0], "count": [0.0], "inner.w": [1.5, 2.5],
                                                        "on": [1.0]}
    assert all(v.dtype == np.float64 and v.ndim == 1 for v in state.values())


def test_loading_restores_each_attributes_type_and_shape_in_a_new_array():
    run = _Run()
    old_w = run.inner.w
    load_carried_state(run, {"z": np.array([3.0]), "count": np.array([4.0]), "inner.w": np.array([7.0, 8.0]),
                             "on": np.array([0.0])})
    assert run.z.tolist() == [3.0] and run.count == 4 and type(run.count) is int
    assert run.on is False
    assert run.inner.w.shape == (1, 2) and run.inner.w.tolist() == [[7.0, 8.0]] and run.inner.w is not old_w
    assert old_w.tolist() == [[1.5, 2.5]]  # never written in place
    ints = _Run()
    ints.z = np.zeros(1, dtype=np.int64)
    load_carried_state(ints, {"z": np.array([2.0])})
    assert ints.z.dtype == np.int64


def _system(lookback=0, horizon=1, first_step=2, **kw):
    runs = []

    def start(batch, steps):
        runs.append((batch, steps))
        return _Run(**kw)

    sys = LawSystem(start, "gain", lookback, horizon, first_step)
    return sys, runs


def test_the_state_vector_layout_and_labels():
    """k, then the last W inputs, received outputs and increments (W = lookback, at least 2),
    then the carried arrays; inputs y and the preview y_star[0 ... N]."""
    sys, runs = _system(lookback=0, horizon=2)
    assert runs == [(1, 2)] and sys.W == 2 and sys.N == 2 and sys.first == 2
    assert sys.layout == {"z": 1, "count": 1, "inner.w": 2, "on": 1}
    assert sys.nstates == 1 + 3 * 2 + 5
    assert sys.state_labels == ["k", "u(k-2)", "u(k-1)", "y_hat(k-2)", "y_hat(k-1)", "dy_hat(k-2)", "dy_hat(k-1)",
                                "z", "count", "inner.w[0]", "inner.w[1]", "on"]
    assert sys.input_labels == ["y", "y_star[0]", "y_star[1]", "y_star[2]"]
    assert sys.label == "gain"
    wide, runs = _system(lookback=3, horizon=0)
    assert wide.W == 3 and runs == [(1, 3)] and wide.input_labels == ["y", "y_star[0]"]
    assert wide.state_labels[1:4] == ["u(k-3)", "u(k-2)", "u(k-1)"]


@pytest.mark.parametrize("kw, message", [
    (dict(first_step=1), "invalid first_step=1: expected an integer >= 2"),
    (dict(lookback=-1), "invalid lookback=-1: expected an integer >= 0"),
    (dict(horizon=-1), "invalid horizon=-1: expected an integer >= 0"),
])
def test_the_systems_arguments_get_their_whole_message(kw, message):
    with pytest.raises(ParameterError) as err:
        _system(**kw)
    assert str(err.value) == message


def test_a_run_without_carried_state_is_refused_by_name():
    class Bare:
        pass

    with pytest.raises(NotImplementedError) as err:
        LawSystem(lambda batch, steps: Bare(), "mine", 1, 1, 2)
    assert str(err.value) == (
        "mine: its run (Bare) declares no carried state, so it cannot become an I/O system; list the attributes "
        "that carry its state from one step to the next in LawRun.carried (see the interoperability page)")
    Bare.carried = ()
    assert LawSystem(lambda batch, steps: Bare(), "mine", 1, 1, 2).nstates == 1 + 3 * 2


def test_the_zero_state_starts_the_law_and_before_first_step_it_only_records():
    """At k = 0 the received output is 0 and the law's initial state is written; at k = 1 (before
    first_step = 3) the windows move, u = 0 and the carried state stays as it is in x."""
    sys, _ = _system(first_step=3)
    x0 = np.zeros(sys.nstates)
    x1 = sys.update(0, x0, np.array([5.0, 1.0, 1.0]))
    assert x1.tolist() == [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5, 2.5, 1.0]
    x1[7] = 9.0  # z as the state holds it
    x2 = sys.update(1, x1, np.array([0.25, 1.0, 1.0]))
    assert x2.tolist() == [2.0, 0.0, 0.0, 0.0, 0.25, 0.0, 0.25, 9.0, 0.0, 1.5, 2.5, 1.0]
    x3 = sys.update(2, x2, np.array([0.75, 1.0, 1.0]))
    assert x3.tolist() == [3.0, 0.0, 0.0, 0.25, 0.75, 0.25, 0.5, 9.0, 0.0, 1.5, 2.5, 1.0]
    assert sys.output(0, x0, np.ones(3)).tolist() == [0.0] and sys.output(2, x2, np.ones(3)).tolist() == [0.0]
    assert sys.run.calls == 0


def test_one_step_of_the_law_by_hand():
    """At k = first_step the run steps at t = W on windows rebuilt from x: y_hat(k) = y,
    dy_hat(k) = y - y_hat(k-1), the preview at y_star[W ...], arrivals from k = 1 on."""
    sys, _ = _system(first_step=2, horizon=1)
    # k = 2; u(0), u(1) = 0.5, 1.0; y_hat(0), y_hat(1) = 0, 2; dy_hat(0), dy_hat(1) = 0, 2; z = 1
    x = np.array([2.0, 0.5, 1.0, 0.0, 2.0, 0.0, 2.0, 1.0, 3.0, 1.5, 2.5, 1.0])
    inputs = np.array([3.5, 7.0, 4.0])  # y(2) = 3.5, y*(2) = 7, y*(3) = 4
    u = sys.output(2, x, inputs)
    # z = 1 + y*(3) - y_hat(2) + dy_hat(2) = 1 + 4 - 3.5 + 1.5 = 3; u = 2 z
    assert u.tolist() == [6.0]
    t, y_hat, dy_hat, u_hist, y_star, arrived = sys.run.seen
    assert t == 2 and y_hat.tolist() == [0.0, 2.0, 3.5] and dy_hat.tolist() == [0.0, 2.0, 1.5]
    assert u_hist.tolist() == [0.5, 1.0, 0.0, 0.0]
    assert y_star.tolist() == [0.0, 0.0, 7.0, 4.0, 0.0]
    assert arrived.tolist() == [False, True, True]
    assert sys.arrived.dtype == bool and sys.arrived.shape == (3, 1)  # what the run was handed
    nxt = sys.update(2, x, inputs)
    assert nxt.tolist() == [3.0, 1.0, 6.0, 2.0, 3.5, 2.0, 1.5, 3.0, 4.0, 2.5, 3.5, 1.0]
    assert sys.run.calls == 1  # the update found the output's step in the cache
    assert x.tolist() == [2.0, 0.5, 1.0, 0.0, 2.0, 0.0, 2.0, 1.0, 3.0, 1.5, 2.5, 1.0]  # pure


def test_arrivals_start_at_k_one_in_a_long_window():
    sys, _ = _system(lookback=4, first_step=2)
    x = np.zeros(sys.nstates)
    x[0] = 2.0
    sys.output(2, x, np.zeros(3))
    assert sys.run.seen[-1].tolist() == [False, False, False, True, True]


def test_evaluated_pairs_are_remembered_and_the_cache_is_emptied_when_full():
    """Another input gives another step; the same pair again is not recomputed; after more than
    eight pairs the cache starts over, and every value is still the law's own."""
    sys, _ = _system()
    x = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5, 2.5, 1.0])
    values = [sys.output(2, x, np.array([float(j), 0.0, 1.0]))[0] for j in range(10)]
    assert values == [2.0 * (1.0 - j + j) for j in range(10)]  # z = y* - y + (y - 0) = 1
    assert sys.run.calls == 10 and len(sys._cache) == 2
    sys.output(2, x, np.array([9.0, 0.0, 1.0]))
    assert sys.run.calls == 10
    sys.output(2, x, np.array([0.0, 0.0, 1.0]))  # emptied with the ninth pair: computed again
    assert sys.run.calls == 11
    changed = x.copy()
    changed[7] = 1.0
    assert sys.output(2, changed, np.array([9.0, 0.0, 1.0]))[0] == 4.0 and sys.run.calls == 12


def test_a_step_of_more_than_one_value_is_refused():
    sys, _ = _system(width=2)
    x = np.zeros(sys.nstates)
    x[0] = 2.0
    with pytest.raises(ParameterError) as err:
        sys.output(2, x, np.zeros(3))
    assert str(err.value) == "invalid law.step result shape=(2,): expected (1,): one value per realization"


def test_a_diverging_step_raises_no_floating_point_warning():
    sys, _ = _system(gain=1e308)
    x = np.zeros(sys.nstates)
    x[0], x[7] = 2.0, 10.0
    with np.errstate(all="raise"):
        assert sys.output(2, x, np.array([0.0, 0.0, 1.0])).tolist() == [math.inf]


def test_a_law_without_carried_arrays_has_an_empty_tail():
    class Plain:
        carried = ()

        def step(self, t, y_hat, dy_hat, u, y_star, arrived):
            return y_star[t + 1] - y_hat[t]

    sys = LawSystem(lambda batch, steps: Plain(), "plain", 0, 1, 2)
    x = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert sys.output(2, x, np.array([1.0, 0.0, 3.0])).tolist() == [2.0]
    assert sys.update(2, x, np.array([1.0, 0.0, 3.0])).tolist() == [3.0, 0.0, 2.0, 0.0, 1.0, 0.0, 1.0]
    assert sys.update(0, np.zeros(7), np.zeros(3)).tolist() == [1.0] + [0.0] * 6


@pytest.mark.parametrize("dt", [0, -1.0, math.inf, math.nan, False, "1", None])
def test_the_system_refuses_a_sample_time_that_is_no_time(dt):
    sys, _ = _system()
    with pytest.raises(ParameterError) as err:
        sys.system(dt, "s")
    assert str(err.value) == f"invalid dt={dt!r}: expected True (unspecified sample time) or a sample time > 0"


def test_the_system_has_the_labels_the_time_base_and_the_name():
    sys, _ = _system(horizon=2)
    io = sys.system(0.5, "ctrl")
    assert io.name == "ctrl" and io.dt == 0.5 and io.ninputs == 4 and io.noutputs == 1 and io.nstates == 12
    assert io.input_labels == sys.input_labels and io.output_labels == ["u"] and io.state_labels == sys.state_labels
    assert sys.system(True, "t").dt is True and sys.system(2, "i").dt == 2


def test_an_update_at_a_step_not_evaluated_before_takes_the_laws_step():
    """The update computes the law's step itself when no output call came first (nothing cached)."""
    sys, _ = _system(first_step=2, horizon=1)
    x = np.array([2.0, 0.5, 1.0, 0.0, 2.0, 0.0, 2.0, 1.0, 3.0, 1.5, 2.5, 1.0])
    nxt = sys.update(2, x, np.array([3.5, 7.0, 4.0]))
    assert nxt.tolist() == [3.0, 1.0, 6.0, 2.0, 3.5, 2.0, 1.5, 3.0, 4.0, 2.5, 3.5, 1.0] and sys.run.calls == 1
