"""The constrained step's bounds per channel at their edges (toolbox/controllers/mfac/qp_bounds.py):
the checks entry by entry with their whole messages, the expansion to a plant's channels, the
columns along ΔU, and the weighted input-change term. No QP is solved here.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest

from toolbox.controllers.mfac.qp_bounds import ChannelBounds, channel_bounds, check_bounds, weighted_squares
from toolbox.errors import ParameterError

INF = math.inf
FREE = dict(u_min=-INF, u_max=INF, du_max=INF, y_min=-INF, y_max=INF, slack_weight=1.0)


def _error(**kw):
    with pytest.raises(ParameterError) as err:
        check_bounds(**(FREE | kw))
    return err.value


def test_unbounded_and_per_channel_bounds_pass():
    check_bounds(**FREE)
    check_bounds(u_min=(0.0, -1.0), u_max=(1.0, 0.0), du_max=(0.5, INF), y_min=-1.0, y_max=(1.0, 2.0),
                 slack_weight=1e-9)


@pytest.mark.parametrize("kw, message", [
    (dict(u_min=0.0, u_max=0.0), "invalid u_min=0.0: expected < u_max = 0.0"),
    (dict(u_min=1.0, u_max=0.0), "invalid u_min=1.0: expected < u_max = 0.0"),
    (dict(u_min=INF), "invalid u_min=inf: expected < u_max = inf"),
    (dict(u_max=-INF), "invalid u_min=-inf: expected < u_max = -inf"),
    (dict(u_min=0.0, u_max=(1.0, 0.0)), "invalid u_min=0.0: expected < u_max = (1.0, 0.0) (entry 1)"),
    (dict(u_min=(0.0, 1.0), u_max=(1.0, 1.0)), "invalid u_min=(0.0, 1.0): expected < u_max = (1.0, 1.0) (entry 1)"),
    (dict(u_min=(2.0, 0.0), u_max=1.0), "invalid u_min=(2.0, 0.0): expected < u_max = 1.0 (entry 0)"),
    (dict(u_min=(0.0, 1.0), u_max=(1.0, 2.0, 3.0)),
     "invalid u_max=(1.0, 2.0, 3.0): expected as many values as u_min (2), or one number"),
    (dict(u_min=(0.0, 0.0, 0.0), u_max=(1.0, 2.0)),
     "invalid u_max=(1.0, 2.0): expected as many values as u_min (3), or one number"),
    (dict(y_min=1.0, y_max=1.0), "invalid y_min=1.0: expected < y_max = 1.0"),
    (dict(y_min=(0.0, 0.0), y_max=(1.0, 2.0, 3.0)),
     "invalid y_max=(1.0, 2.0, 3.0): expected as many values as y_min (2), or one number"),
    (dict(du_max=0.0), "invalid du_max=0.0: expected > 0"),
    (dict(du_max=(1.0, 0.0)), "invalid du_max[1]=0.0: expected > 0"),
    (dict(slack_weight=0.0), "invalid slack_weight=0.0: expected > 0"),
    (dict(slack_weight=INF), "invalid slack_weight=inf: expected a finite real number > 0"),
    (dict(u_min=math.nan), "invalid u_min=nan: expected a finite real number"),
    (dict(u_max=math.nan), "invalid u_max=nan: expected a finite real number"),
    (dict(y_min=math.nan), "invalid y_min=nan: expected a finite real number"),
    (dict(y_max=math.nan), "invalid y_max=nan: expected a finite real number"),
    (dict(y_max=(1.0, math.nan)), "invalid y_max[1]=nan: expected a finite real number"),
])
def test_bad_bounds_get_their_whole_message(kw, message):
    assert str(_error(**kw)) == message


def test_a_one_entry_sequence_against_a_longer_one_is_compared_entry_by_entry():
    check_bounds(**(FREE | dict(u_min=(0.0,), u_max=(1.0, 2.0))))
    err = _error(u_min=(1.5,), u_max=(2.0, 1.0))
    assert str(err) == "invalid u_min=(1.5,): expected < u_max = (2.0, 1.0) (entry 1)"


def test_the_bounds_expand_to_the_plants_channels_as_floats():
    b = channel_bounds(0, (1, 2), 0.5, -1, (1, 3, 5), ny=3, nu=2)
    for got, want in [(b.u_min, [0.0, 0.0]), (b.u_max, [1.0, 2.0]), (b.du_max, [0.5, 0.5]),
                      (b.y_min, [-1.0, -1.0, -1.0]), (b.y_max, [1.0, 3.0, 5.0])]:
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("kw, message", [
    (dict(du_max=(1, 2, 3)), "invalid du_max=(1, 2, 3): expected a real number or a sequence of 2 (one per input), "
                             "shape (2,); got shape (3,)"),
    (dict(u_min=(0, 0, 0)), "invalid u_min=(0, 0, 0): expected a real number or a sequence of 2 (one per input), "
                            "shape (2,); got shape (3,)"),
    (dict(u_max=(1, 1, 1)), "invalid u_max=(1, 1, 1): expected a real number or a sequence of 2 (one per input), "
                            "shape (2,); got shape (3,)"),
    (dict(y_min=(-1, -1)), "invalid y_min=(-1, -1): expected a real number or a sequence of 3 (one per output), "
                           "shape (3,); got shape (2,)"),
    (dict(y_max=(1, 1)), "invalid y_max=(1, 1): expected a real number or a sequence of 3 (one per output), "
                         "shape (3,); got shape (2,)"),
    (dict(u_min=1.0, u_max=1.0), "invalid u_min=1.0: expected < u_max = 1.0"),
])
def test_bounds_of_another_length_than_the_plants_channels_are_named(kw, message):
    bounds = dict(u_min=-1.0, u_max=1.0, du_max=1.0, y_min=-1.0, y_max=1.0) | kw
    with pytest.raises(ParameterError) as err:
        channel_bounds(**bounds, ny=3, nu=2)
    assert str(err.value) == message


@pytest.mark.parametrize("y_min, y_max, expected", [
    ((-INF, -INF), (INF, INF), False),
    ((-INF, -1.0), (INF, INF), True),
    ((-INF, -INF), (INF, 2.0), True),
])
def test_output_bounds_are_there_when_any_output_has_a_finite_bound(y_min, y_max, expected):
    b = channel_bounds(-1.0, 1.0, 1.0, y_min, y_max, ny=2, nu=1)
    assert b.output_bounds is expected


def test_the_columns_repeat_the_bounds_once_per_move_and_are_none_when_all_are_infinite():
    np.testing.assert_array_equal(ChannelBounds.columns(np.array([1.0, INF]), 3), [1.0, INF, 1.0, INF, 1.0, INF])
    np.testing.assert_array_equal(ChannelBounds.columns(np.array([2.0]), 1), [2.0])
    assert ChannelBounds.columns(np.array([INF, INF]), 2) is None
    assert ChannelBounds.columns(np.array([-INF]), 2) is None


def test_the_input_change_term_weights_each_column_with_its_own_lambda():
    du = np.array([[1.0, -2.0], [3.0, 0.5]])  # two moves of two inputs
    # One weight: lam (1 + 4 + 9 + 0.25); per input: 0.5 (1 + 9) + 2 (4 + 0.25).
    assert weighted_squares(0.5, cp.Constant(du)).value == pytest.approx(0.5 * 14.25, rel=1e-15)
    assert weighted_squares(np.array([0.5, 2.0]), cp.Constant(du)).value == pytest.approx(5.0 + 8.5, rel=1e-14)
    x = cp.Variable((2, 2))
    assert weighted_squares(np.array([0.5, 2.0]), x).is_convex()
