"""One check that two runs are the same bit for bit (the determinism and equivalence tests share it)."""

from __future__ import annotations

import numpy as np


def assert_same_results(a, b, signals, bits: bool = True) -> None:
    """Assert that the signals (and, with ``bits``, the bits) of two Results are identical, NaN equal to NaN."""
    for name in signals:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    if bits:
        np.testing.assert_array_equal(a.bits, b.bits)
