"""Sums over a small axis in a fixed order, each realization's row kept to itself.

The forms of MFAC, LQI, DeePC and the python-control plants add their window or
state terms with these functions so that a seed's numbers do not depend on its batch;
the order of the additions is part of the result's last bits, so it is checked here
with values where a different order gives a different float.
"""

from __future__ import annotations

import numpy as np

from toolbox.rowwise import ordered_sum, rows_dot, rows_times


def test_ordered_sum_adds_left_to_right():
    """(1e16 + 1) + 1 - 1e16 is 0.0 in float64 (each +1 is lost), 2.0 in any other order."""
    big = np.array([1e16])
    one = np.array([1.0])
    terms = [big, one, one, -big]
    assert ordered_sum(terms)[0] == ((1e16 + 1.0) + 1.0) - 1e16 == 0.0
    assert ordered_sum(iter(terms))[0] == 0.0  # any iterable, read once
    assert ordered_sum([one, one, one, one, -one])[0] == 3.0  # every term after the second counts, with its sign


def test_ordered_sum_of_two_and_of_one_term():
    a, b = np.array([1.0, 2.0]), np.array([10.0, 20.0])
    np.testing.assert_array_equal(ordered_sum([a, b]), [11.0, 22.0])
    np.testing.assert_array_equal(ordered_sum([a, -b]), [-9.0, -18.0])


def test_ordered_sum_of_one_term_is_a_float_copy():
    """A single term comes back as a new float array: the caller may add into it in place."""
    x = np.array([1, 2, 3])
    out = ordered_sum([x])
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])
    y = np.array([1.5, 2.5])
    got = ordered_sum([y])
    got += 1.0
    np.testing.assert_array_equal(y, [1.5, 2.5])  # the input is not changed
    assert not np.shares_memory(got, y)


def test_ordered_sum_does_not_change_its_inputs():
    a, b, c = np.array([1.0]), np.array([2.0]), np.array([4.0])
    assert ordered_sum([a, b, c])[0] == 7.0
    assert (a[0], b[0], c[0]) == (1.0, 2.0, 4.0)


def test_rows_dot_is_the_matrix_vector_product_in_column_order():
    x = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    v = np.array([1.0, 10.0, 100.0])
    np.testing.assert_array_equal(rows_dot(x, v), [321.0, 654.0])
    # the column order fixes the last bits: 1e16 + 1 + 1 - 1e16 = 0, as the columns are added
    big = np.array([[1e16, 1.0, 1.0, -1e16]])
    assert rows_dot(big, np.ones(4))[0] == 0.0


def test_rows_dot_gives_a_row_the_same_bits_in_any_batch():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(257, 7))
    v = rng.normal(size=7)
    whole = rows_dot(x, v)
    for b in (0, 100, 256):
        assert rows_dot(x[b : b + 1], v)[0] == whole[b]


def test_rows_times_is_the_matrix_product_in_row_order():
    x = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    m = np.array([[1.0, 10.0, 100.0], [1000.0, 10000.0, 100000.0]])
    np.testing.assert_array_equal(rows_times(x, m), x @ m)
    assert rows_times(x, m).shape == (3, 3)
    rng = np.random.default_rng(4)
    xs = rng.normal(size=(130, 5))
    ms = rng.normal(size=(5, 4))
    whole = rows_times(xs, ms)
    np.testing.assert_allclose(whole, xs @ ms, rtol=1e-13, atol=1e-13)
    for b in (0, 64, 129):
        np.testing.assert_array_equal(rows_times(xs[b : b + 1], ms)[0], whole[b])
