"""The MFAC book's plants at their edges (toolbox/plants/book.py): the past before the first step
given as a flat sequence for one channel, the whole messages of bad pasts and parameters, the
bounds of the parameters, and the stored forms (what a study file writes back).

The hand-worked step uses dyadic numbers, so every product and sum is exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import BookExample51Plant, BookExample52Plant, BookExample53Plant, BookExample54Plant


def _error(make):
    with pytest.raises(ParameterError) as err:
        make()
    return err.value


def test_one_channels_past_given_as_numbers_is_read_at_the_first_step():
    # Example 5.3: y(t+1) = y(t) u1(t)^2 + a(t) u2(t) - b(t) u1(t-1) y(t-1)^2 + u2(t-1)^2.
    plant = BookExample53Plant(y0=0.5, y_before=(0.25,), u_before=((0.5, 0.75),))
    assert plant.y_before == ((0.25,),) and plant.u_before == ((0.5, 0.75),)
    run = plant.start(1)
    t = 2
    y = np.full((4, 1, 1), 0.5)  # the loop's history up to t: y0
    u = np.zeros((4, 1, 2))
    u[t] = [0.5, 0.25]
    a, b = plant.coefficients(t)
    # y(t-1) = 0.25 and u(t-1) = (0.5, 0.75) come from the given past, not the loop's history.
    expected = 0.5 * 0.25 + a * 0.25 - b * 0.5 * 0.0625 + 0.5625
    assert run.step(t, y, u)[0, 0] == expected


@pytest.mark.parametrize("make, message", [
    (lambda: BookExample53Plant(y_before=[["a"]]),
     "invalid y_before=[['a']]: expected finite values of the steps before the first, oldest first, "
     "shape (n, 1) with n <= 1 (or (1,) of numbers)"),
    (lambda: BookExample53Plant(y_before=(0.25, 0.5)),
     "invalid y_before=(0.25, 0.5): expected at most 1 step(s): the plant reads 1 step(s) back, "
     "shape (n, 1) with n <= 1 (or (1,) of numbers)"),
    (lambda: BookExample54Plant(y_before=(0, 1)),
     "invalid y_before=(0, 1): expected finite values of the steps before the first, oldest first, "
     "shape (n, 2) with n <= 2"),
    (lambda: BookExample54Plant(u_before=((0, 0), (1, 1), (2, 2))),
     "invalid u_before=((0, 0), (1, 1), (2, 2)): expected at most 2 step(s): the plant reads 2 step(s) back, "
     "shape (n, 2) with n <= 2"),
    (lambda: BookExample53Plant(a_step=0), "invalid a_step=0: expected an integer >= 1"),
    (lambda: BookExample53Plant(b_scale=0.0), "invalid b_scale=0.0: expected > 0"),
    (lambda: BookExample52Plant(period=0.0), "invalid period=0.0: expected > 0"),
])
def test_bad_pasts_and_parameters_get_their_whole_message(make, message):
    assert str(_error(make)) == message


def test_an_error_names_the_value_given():
    value = [[0.0, 1.0, 2.0]]
    assert _error(lambda: BookExample54Plant(y_before=value)).value is value
    value = ((0.0, 0.0),) * 3
    assert _error(lambda: BookExample54Plant(y_before=value)).value is value


def test_the_parameters_lowest_values_are_allowed():
    plant = BookExample53Plant(a_step=1, b_scale=0.5)
    assert plant.coefficients(3) == (3.0, np.sin(6.0))
    assert BookExample52Plant(period=0.5).coefficients(1) == (1.0 + 0.1 * math.sin(2.0 * math.pi / 0.5),
                                                              1.0 + 0.1 * math.cos(2.0 * math.pi / 0.5))


def test_parameters_are_stored_in_the_form_they_were_checked_as():
    assert BookExample51Plant(y0=0.5).y0 == (0.5,)
    assert BookExample54Plant(y0=1).y0 == (1.0, 1.0)
    plant = BookExample53Plant(a_step=np.int64(25), b_scale=100)
    assert type(plant.a_step) is int and type(plant.b_scale) is float
    plant = BookExample52Plant(x0=[1, 0, 0, 0], period=150, amplitude=0)
    assert plant.x0 == (1.0, 0.0, 0.0, 0.0) and type(plant.x0) is tuple and all(type(v) is float for v in plant.x0)
    assert type(plant.period) is float and type(plant.amplitude) is float


def test_before_time_zero_a_past_not_given_is_the_loops_row_zero():
    # Example 5.4 reads two steps back; the toolbox's loop steps from t = 1 with its row 0 at rest, so
    # u(t-1) = u(0) = 0 and u(t-2) = u(-1) reads row 0 too (0), never the input of the step itself.
    run = BookExample54Plant().start(1)
    y, u = np.zeros((3, 1, 2)), np.zeros((3, 1, 2))
    u[1] = [0.5, 0.25]
    first = (2.5 * 0.0 * 0.0 / (1.0 + 0.0 + 0.0 + 0.0) + 0.7 * np.sin(0.0) * np.cos(0.0) + 0.09 * 0.5 * 0.0
             + 1.2 * 0.5 + 1.6 * 0.0 + 0.5 * 0.25)
    second = 5.0 * 0.0 * 0.0 / (1.0 + 0.0 + 0.0 + 0.0) + 0.25 + 1.1 * 0.0 + 1.4 * 0.0 + 0.5 * 0.5
    np.testing.assert_array_equal(run.step(1, y, u), [[first, second]])


@pytest.mark.parametrize("make, message", [
    (lambda: BookExample54Plant(y0=(0, 0, 0)),
     "invalid y0=(0, 0, 0): expected a real number or a sequence of 2 (one per output), shape (2,); got shape (3,)"),
    (lambda: BookExample54Plant(y0=(0, float("nan"))),
     "invalid y0=(0.0, nan): expected finite real numbers, one or 2 (one per output)"),
])
def test_a_bad_initial_output_gets_the_whole_message(make, message):
    assert str(_error(make)) == message


def test_the_pasts_are_stored_as_rows_of_floats():
    plant = BookExample54Plant(y_before=[[0, 1]], u_before=np.array([[1, 2], [3, 4]]))
    assert plant.y_before == ((0.0, 1.0),) and plant.u_before == ((1.0, 2.0), (3.0, 4.0))
    assert all(type(v) is float for row in plant.y_before + plant.u_before for v in row)
