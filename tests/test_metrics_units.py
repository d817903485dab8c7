"""The metrics of runs with several channels, worked by hand on small arrays.

``channel_metrics`` (one column per channel and one for all of them), ``rows_per_run``,
``per_input_bounds`` (a number for every input or one per input) and
``channel_constraint_metrics`` (the constraint metrics per input and over all inputs).
The errors and inputs are dyadic and the sample time 0.5, so every sum, mean and integral
below is exact and compared with ``==``; a root is the correctly rounded root of an exact
number, as the function computes it.
"""

import math
import re

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.metrics import (
    METRICS,
    OVERALL,
    channel_constraint_metrics,
    channel_metrics,
    per_input_bounds,
    rows_per_run,
    tracking_metrics,
)

NAN = math.nan
INF = math.inf
DT = 0.5
T = np.array([0.0, 0.5, 1.0])  # t = k dt, k = 0, 1, 2

# Two realizations, two outputs, three inputs. The errors e = y* - y at t = 1, 2:
#   b = 0: output 0: 1, -3    output 1: 2, 2
#   b = 1: output 0: 0, 0.5   output 1: -1, 0
E = np.array([[[1.0, 2.0], [-3.0, 2.0]], [[0.0, -1.0], [0.5, 0.0]]])  # (B, T, ny)
Y_STAR = np.array([[1.0, -2.0], [1.0, -2.0], [4.0, 8.0]])  # (T + 1, ny)
# y(0) = 100 on every channel: a metric that read t = 0 would be far off.
Y = np.concatenate([np.full((2, 1, 2), 100.0), Y_STAR[None, 1:] - E], axis=1)
# Inputs: b = 0: tv 1 + 2 = 3, 2 + 0 = 2, 4 + 4 = 8; b = 1: 0, 0, 0.5 + 0.25 = 0.75.
U = np.array([
    [[0.0, 0.0, 0.0], [1.0, -2.0, 4.0], [3.0, -2.0, 0.0]],
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.25]],
])
BITS = np.array([[3.0, 4.0], [5.0, 6.0]])

#: metric -> rows (b = 0, 1) of columns (output/input 0, 1, 2, all); NaN where the plant has no such channel.
BY_HAND = {
    "mean_error": [[-1.0, 2.0, NAN, 0.5], [0.25, -0.5, NAN, -0.125]],
    "mae": [[2.0, 2.0, NAN, 2.0], [0.25, 0.5, NAN, 0.375]],
    "rmse": [[np.sqrt(5.0), 2.0, NAN, np.sqrt(4.5)], [np.sqrt(0.125), np.sqrt(0.5), NAN, np.sqrt(0.3125)]],
    "iae": [[2.0, 2.0, NAN, 4.0], [0.25, 0.5, NAN, 0.75]],  # sum |e| * dt
    "ise": [[5.0, 4.0, NAN, 9.0], [0.125, 0.5, NAN, 0.625]],  # sum e^2 * dt
    # sum t |e| * dt with t = 0.5, 1: b = 0: (0.5 + 3) / 2, (1 + 2) / 2; b = 1: 0.5 / 2, 0.5 / 2
    "itae": [[1.75, 1.5, NAN, 3.25], [0.25, 0.25, NAN, 0.5]],
    "max_abs_error": [[3.0, 2.0, NAN, 3.0], [0.5, 1.0, NAN, 1.0]],
    "tv_u": [[3.0, 2.0, 8.0, 13.0], [0.0, 0.0, 0.75, 0.75]],
    "bits": [[3.0, 4.0, NAN, 7.0], [5.0, 6.0, NAN, 11.0]],
}


def test_each_channel_and_all_channels_by_hand():
    """Every metric of every column of a run with two outputs and three inputs, against the
    values worked by hand: the per-channel means and integrals over t = 1, 2 only, the
    overall column over both outputs together (not the mean of the channels' roots), the
    input variation per input and summed, NaN in the column of the missing third output."""
    labels, m = channel_metrics(T, Y, Y_STAR, U, BITS, dt=DT)
    assert labels == ["0", "1", "2", OVERALL] and OVERALL == "all"
    assert list(m) == list(METRICS)
    for name, expected in BY_HAND.items():
        assert m[name].shape == (2, 4) and m[name].dtype == np.float64, name
        np.testing.assert_array_equal(m[name], expected, err_msg=name)


def test_each_output_column_is_that_outputs_single_channel_metrics():
    """Column c of the per-output metrics equals :func:`tracking_metrics` of output c alone (with
    input c's variation where there is an input c), and a reference per realization
    ``(B, T + 1, ny)`` reads as the same reference repeated."""
    labels, m = channel_metrics(T, Y, np.broadcast_to(Y_STAR, Y.shape), U, BITS, dt=DT)
    for c in range(2):
        single = tracking_metrics(T, Y[:, :, c], Y_STAR[:, c], U[:, :, c], BITS[:, c], dt=DT)
        for name in METRICS:
            np.testing.assert_array_equal(m[name][:, c], single[name], err_msg=f"{name}[{c}]")


def test_more_outputs_than_inputs_leave_the_inputs_columns_nan():
    """Three outputs and one input: four columns; ``tv_u`` is input 0's variation in column 0
    and in the overall column and NaN in columns 1 and 2; the error metrics fill all three.
    No ``dt`` given: the integrals are plain sums (sample time 1)."""
    y = np.zeros((1, 3, 3))
    y[0, 1:] = [[1.0, 2.0, 4.0], [1.0, 2.0, 4.0]]  # e = -1, -2, -4 at both steps (y* = 0)
    u = np.array([[[0.0], [0.5], [-0.5]]])  # tv 0.5 + 1 = 1.5
    labels, m = channel_metrics(T, y, np.zeros((3, 3)), u, np.array([[1.0, 2.0, 3.0]]))  # dt = 1 by default
    assert labels == ["0", "1", "2", "all"]
    np.testing.assert_array_equal(m["tv_u"], [[1.5, NAN, NAN, 1.5]])
    np.testing.assert_array_equal(m["mean_error"], [[-1.0, -2.0, -4.0, -7 / 3]])
    np.testing.assert_array_equal(m["max_abs_error"], [[1.0, 2.0, 4.0, 4.0]])
    np.testing.assert_array_equal(m["itae"], [[1.5, 3.0, 6.0, 10.5]])  # t = 0.5, 1 (T's times) times dt = 1
    np.testing.assert_array_equal(m["iae"], [[2.0, 4.0, 8.0, 14.0]])
    np.testing.assert_array_equal(m["bits"], [[1.0, 2.0, 3.0, 6.0]])


@pytest.mark.parametrize("ny, nu, rows", [(1, 1, 1), (2, 1, 3), (1, 2, 3), (2, 2, 3), (1, 3, 4), (4, 2, 5)])
def test_rows_per_run(ny, nu, rows):
    """One row for a single-output single-input run, else one per channel (the more of outputs
    and inputs) and one for all."""
    assert rows_per_run(ny, nu) == rows


def test_per_input_bounds_spreads_numbers_and_splits_sequences():
    """A number goes to every input, a tuple or list gives input c its entry c, tol is always
    one number for all, and an absent bound stays absent."""
    out = per_input_bounds(dict(u_min=(-1.0, -2.0), u_max=3.0, du_max=[0.5, INF], tol=0.125), 2)
    assert out == [dict(u_min=-1.0, u_max=3.0, du_max=0.5, tol=0.125),
                   dict(u_min=-2.0, u_max=3.0, du_max=INF, tol=0.125)]
    assert per_input_bounds(dict(u_max=np.array([1.0, 2.0, 4.0])), 3) == [dict(u_max=1.0), dict(u_max=2.0),
                                                                            dict(u_max=4.0)]
    assert per_input_bounds({}, 2) == [{}, {}]


@pytest.mark.parametrize("bounds, nu, message", [
    (dict(u_min=(1.0, 2.0, 3.0)), 2, "invalid u_min=(1.0, 2.0, 3.0): expected a number, or one per input (2)"),
    (dict(u_max=[1.0]), 2, "invalid u_max=(1.0,): expected a number, or one per input (2)"),
    (dict(du_max=[1, 2]), 3, "invalid du_max=(1, 2): expected a number, or one per input (3)"),
    (dict(u_min=np.array([1.0, 2.0, 3.0])), 2,
     "invalid u_min=(1.0, 2.0, 3.0): expected a number, or one per input (2)"),
])
def test_per_input_bounds_of_another_length_are_refused(bounds, nu, message):
    """A sequence with another number of entries than inputs, by its name and whole message
    (an array's entries shown as plain numbers)."""
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        per_input_bounds(bounds, nu)


def test_a_tolerance_per_input_is_refused():
    """``tol`` is not split per input: a sequence reaches the single-input check whole and is
    refused there by name."""
    with pytest.raises(ParameterError, match=r"^invalid tol=\(0\.125, 0\.25\): expected a real number >= 0$"):
        channel_constraint_metrics(np.zeros((1, 3, 2)), 2, u_max=1.0, tol=(0.125, 0.25))


def test_constraint_metrics_per_input_and_over_all_inputs_by_hand():
    """Two inputs with their own lower and rate bounds and a shared upper bound, three columns
    and the overall one, worked by hand (tol = 0.125; t = 1, 2, 3):

    * b = 0, input 0 (bounds -1, 1, rate 0.5): u = 0.25, 0.875, 1.5: at the bound at t = 2
      (u = 1 - tol, |Δu| = 0.625 >= 0.5 - tol) and t = 3; one violation (0.5 over u_max; the
      rate's excess 0.125 = tol is none). Input 1 (bounds -2, 1, no rate bound): -1.875 each
      step, at -2 + tol throughout. All: at a bound at every step (the union, not each
      input's fraction), 1 violation, largest 0.5.
    * b = 1, input 0: u = 0.375, 0.375, -1.25: at t = 1 by its rate alone (|Δu| = 0.5 - tol)
      and at t = 3, one violation, largest 1.125 (the rate, |Δu| = 1.625); input 1: 0, 0.875,
      0: at t = 2 by u = 1 - tol alone, no violation. All: at every step (each step by
      one input at exactly a bound's edge), 1 violation, largest 1.125.
    * b = 2: input 0 never near a bound; input 1 NaN at t = 2: that input's metrics and
      the overall ones are NaN, input 0's are kept.

    Column 2 (no third input, width 3) is NaN."""
    u = np.array([
        [[0.0, 0.0], [0.25, -1.875], [0.875, -1.875], [1.5, -1.875]],
        [[0.0, 0.0], [0.375, 0.0], [0.375, 0.875], [-1.25, 0.0]],
        [[0.0, 0.0], [0.0, 0.0], [0.0, NAN], [0.0, 0.0]],
    ])
    m = channel_constraint_metrics(u, 3, u_min=(-1, -2), u_max=1.0, du_max=(0.5, INF), tol=0.125)
    assert list(m) == ["time_at_bound", "violations", "max_violation"]
    np.testing.assert_array_equal(m["time_at_bound"], [[2 / 3, 1.0, NAN, 1.0], [2 / 3, 1 / 3, NAN, 1.0],
                                                       [0.0, NAN, NAN, NAN]])
    np.testing.assert_array_equal(m["violations"], [[1.0, 0.0, NAN, 1.0], [1.0, 0.0, NAN, 1.0],
                                                    [0.0, NAN, NAN, NAN]])
    np.testing.assert_array_equal(m["max_violation"], [[0.5, 0.0, NAN, 0.5], [1.125, 0.0, NAN, 1.125],
                                                       [0.0, NAN, NAN, NAN]])


def test_overall_constraint_column_uses_the_defaults_of_absent_bounds():
    """Only ``u_max`` given and no ``tol``: the overall column reads an absent lower bound as
    -inf, an absent rate bound as inf and the tolerance as 1e-6, as each input's column does.
    Input 0 is 2e-6 below u_max at t = 1 (not at it) and 0.5e-6 below at t = 2 (at it); input 1
    is far from its only bound."""
    u = np.array([[[0.0, 0.0], [1.0 - 2e-6, -5.0], [1.0 - 0.5e-6, 0.5]]])
    m = channel_constraint_metrics(u, 2, u_max=1.0)
    np.testing.assert_array_equal(m["time_at_bound"], [[0.5, 0.0, 0.5]])
    np.testing.assert_array_equal(m["violations"], [[0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(m["max_violation"], [[0.0, 0.0, 0.0]])
