"""Theorem 2's sufficient condition ``mu > eta**2 / 16`` at eta != 1.

The other warning tests use the paper's eta = 1, where eta**2 = eta**3 = eta: they
cannot tell the condition's exponent, and they sit far from its boundary. Guards the
theorem-warning mutant class of the mutation run (comparisons/benchmarks/MUTATION.md):
the condition (exponent, divisor, strictness) and the numbers in the message.
"""

import warnings

import pytest

from toolbox.controllers import PredictiveLaw
from toolbox.errors import TheoremConditionWarning


def theorem_warnings(**kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # bypass the once-per-configuration registry
        PredictiveLaw(**kw)
    return [str(w.message) for w in caught if issubclass(w.category, TheoremConditionWarning)]


@pytest.mark.parametrize("mu, warns", [
    (0.015, True),      # < 0.5**2 / 16 = 0.015625 (but > 0.5**3 / 16 = 0.0078125)
    (0.015625, True),   # on the bound: the condition is strict
    (0.016, False),     # just above it
    (0.25, False),
])
def test_condition_at_eta_one_half(mu, warns):
    got = theorem_warnings(eta=0.5, mu=mu)
    assert len(got) == (1 if warns else 0), got


def test_message_gives_mu_and_the_bound():
    (msg,) = theorem_warnings(eta=0.5, mu=0.015)
    assert msg == ("PredictiveLaw: mu=0.015 <= eta^2/16=0.015625 breaks Theorem 2's condition mu > eta^2/16; "
                   "the paper's boundedness guarantee does not apply (the run proceeds)")


def test_condition_at_eta_one_tenth():
    # bound 0.01 / 16 = 6.25e-4 (eta**3 / 16 would be 6.25e-5)
    assert len(theorem_warnings(eta=0.1, mu=6e-4)) == 1
    assert theorem_warnings(eta=0.1, mu=7e-4) == []
