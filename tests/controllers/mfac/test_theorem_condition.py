"""Theorem 2's sufficient condition ``mu > eta**2 / 16`` at eta != 1.

The other warning tests use the paper's eta = 1, where eta**2 = eta**3 = eta: they
cannot tell the condition's exponent, and they sit far from its boundary; the
once-per-configuration test runs in a subprocess, so nothing in the test process
checks the registry. These pin the condition (exponent, divisor, strictness), the
numbers in the message, and the shared registry (``once=True``) in-process.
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


# The warning's shared registry (warn_caller(..., once=True)): the same
# configuration built from two modules warns once, not once per module.
def test_the_same_configuration_from_two_modules_warns_once():
    mu = 1.2345e-5  # a message no other test produces
    other_module = {"__name__": "another_users_module", "PredictiveLaw": PredictiveLaw, "mu": mu}
    with warnings.catch_warnings(record=True) as caught:
        warnings.filterwarnings("once", category=TheoremConditionWarning)  # the toolbox's default action
        PredictiveLaw(mu=mu)
        exec(compile("PredictiveLaw(mu=mu)", "another_users_module.py", "exec"), other_module)
        PredictiveLaw(mu=mu)
    shown = [w for w in caught if issubclass(w.category, TheoremConditionWarning) and f"mu={mu:g}" in str(w.message)]
    assert len(shown) == 1, [str(w.message) for w in shown]
