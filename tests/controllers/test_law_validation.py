"""Which parameter values the data-driven laws accept, and the exact error for the rest.

test_controllers.py checks that a bad value raises a ParameterError whose text
contains the parameter's name; a name such as ``N`` is also found in ``None`` or
``XXNXX``, and no test sits on the accepted side of a bound. These tests pin the whole
message and the accepted boundary values, so a changed message or a comparison off at
its boundary (``>`` for ``>=``) fails.
"""

import re
import warnings

import numpy as np
import pytest

from toolbox.controllers import MFACLaw, PredictiveLaw
from toolbox.errors import ParameterError

ESTIMATOR = [  # (name, value, the message): EstimatorLaw / OutputLimits, shared by every law
    ("eta", 0.0, "invalid eta=0.0: expected in (0, 1]"),
    ("eta", 1.5, "invalid eta=1.5: expected in (0, 1]"),
    ("mu", 0.0, "invalid mu=0.0: expected > 0"),
    ("lam", 0.0, "invalid lam=0.0: expected > 0"),
    ("eps", 0.0, "invalid eps=0.0: expected > 0"),
    ("phi0", 0.0, "invalid phi0=0.0: expected a nonzero real number"),
    ("rho", 0.0, "invalid rho=0.0: expected in (0, 1]"),
    ("rho", 1.01, "invalid rho=1.01: expected in (0, 1]"),
    ("u_min", float("nan"), "invalid u_min=nan: expected a finite real number"),
    ("u_max", float("nan"), "invalid u_max=nan: expected a finite real number"),
]
PREDICTION = [  # PredictionParameters of law (22)
    ("N", 0, "invalid N=0: expected an integer >= 1"),
    ("Nu", 0, "invalid Nu=0: expected an integer in [1, 5]"),
    ("Nu", 6, "invalid Nu=6: expected an integer in [1, 5]"),
    ("n_p", 0, "invalid n_p=0: expected an integer >= 1"),
    ("N", 10**12, "invalid N=1000000000000: expected an integer in [1, 1000] (a window length; a longer one would "
                  "exhaust the memory)"),
    ("n_p", 1001, "invalid n_p=1001: expected an integer in [1, 1000] (a window length; a longer one would exhaust "
                  "the memory)"),
    ("delta", 0.0, "invalid delta=0.0: expected in (0, 1]"),
    ("delta", 1.5, "invalid delta=1.5: expected in (0, 1]"),
    ("M", 0.0, "invalid M=0.0: expected > 0"),
    ("M", -1.0, "invalid M=-1.0: expected > 0"),
    ("theta0", (0.3, 0.3), "invalid theta0=(0.3, 0.3): expected a sequence of length 3"),
    ("theta0", (10.0, 0.0, 0.0), "invalid theta0=(10.0, 0.0, 0.0): expected a vector with norm < M = 10"),
]


def build(law, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Theorem 2's warning is not the point here
        return law(**kw)


@pytest.mark.parametrize("law", [MFACLaw, PredictiveLaw])
@pytest.mark.parametrize("name, value, message", ESTIMATOR)
def test_estimator_parameters_are_rejected_with_their_exact_message(law, name, value, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        build(law, **{name: value})


@pytest.mark.parametrize("name, value, message", PREDICTION)
def test_prediction_parameters_are_rejected_with_their_exact_message(name, value, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        build(PredictiveLaw, **{name: value})


@pytest.mark.parametrize("kw", [
    dict(N=1, Nu=1),              # N >= 1: 1 is allowed
    dict(N=1000, n_p=1000),       # the window cap itself
    dict(N=5, Nu=5),              # Nu <= N
    dict(n_p=1, theta0=(0.5,)),
    dict(delta=1.0),              # delta in (0, 1]: 1 is allowed
    dict(M=0.5, theta0=(0.1, 0.1, 0.1)),  # M > 0: below 1 is allowed
    dict(M=1.0, theta0=(0.99, 0.0, 0.0)),  # norm just below M
    dict(eta=1.0, rho=1.0),
])
def test_boundary_values_are_accepted(kw):
    law = build(PredictiveLaw, **kw)
    for name, value in kw.items():
        assert getattr(law, name) == value


def test_theta0_with_norm_exactly_m_is_rejected():
    with pytest.raises(ParameterError, match=re.escape("invalid theta0=(1.0, 0.0, 0.0): expected a vector "
                                                       "with norm < M = 1")):
        build(PredictiveLaw, M=1.0, theta0=(1.0, 0.0, 0.0))


@pytest.mark.parametrize("law", [MFACLaw, PredictiveLaw])
@pytest.mark.parametrize("u_min, u_max", [(2.0, 1.0), (1.0, 1.0)])
def test_input_bounds_must_be_strictly_ordered(law, u_min, u_max):
    message = f"invalid u_min={u_min}: expected < u_max = {u_max}"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        build(law, u_min=u_min, u_max=u_max)


def test_a_law_with_stale_data_options_needs_the_arrival_history():
    run = build(PredictiveLaw, stale="hold").start(1, 5)
    z = np.zeros((6, 1))
    message = "invalid arrived=None: expected the arrival history: this law's stale-data options read it"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        run.step(2, z, z, np.zeros((7, 1)), np.zeros(12))
