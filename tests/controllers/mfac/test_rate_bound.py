"""``du_max`` on the saturated data-driven laws: a rate bound on the applied input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC, MFAPC, controller_from_mapping
from toolbox.errors import ParameterError
from toolbox.serialization import from_dict, to_dict

pytestmark = pytest.mark.filterwarnings("ignore::toolbox.errors.TheoremConditionWarning")


def _attacked(steps=300):
    return dataclasses.replace(toolbox.scenarios.paper(), steps=steps)


@pytest.mark.parametrize("preset, kw", [
    (IMFAPC.paper, {}),
    (IMFAPC.paper, {"Nu": 3, "u_min": -3.0, "u_max": 3.0}),
    (IMFAPC.robust, {}),
    (MFAC.paper, {}),
    (MFAPC.paper, {"rho": 0.5}),
])
def test_du_max_binds_at_every_step(preset, kw):
    sc, du_max = _attacked(), 0.3
    bounded = toolbox.simulate(sc, preset(du_max=du_max, **kw), seeds=[0, 1, 2])
    free = toolbox.simulate(sc, preset(**kw), seeds=[0, 1, 2])
    first = sc.first_step
    du = np.abs(np.diff(bounded.u, axis=1)[:, first - 1:])  # u(t) - u(t-1), t >= first
    assert du.max() <= du_max + 1e-12
    assert np.abs(np.diff(free.u, axis=1)[:, first - 1:]).max() > 2 * du_max  # without it the law moves more
    assert np.isclose(du, du_max, rtol=0, atol=1e-12).any()  # ... so the bound is active somewhere
    if "u_min" in kw:
        assert bounded.u.min() >= kw["u_min"] and bounded.u.max() <= kw["u_max"]


def test_du_max_none_or_inf_is_the_law_as_printed():
    sc = _attacked(200)
    base = toolbox.simulate(sc, IMFAPC.paper(), seeds=[0, 1])
    assert IMFAPC.paper(du_max=None) == IMFAPC.paper()
    for ctrl in (IMFAPC.paper(du_max=None), IMFAPC.paper(du_max=math.inf)):
        np.testing.assert_array_equal(toolbox.simulate(sc, ctrl, seeds=[0, 1]).u, base.u)


@pytest.mark.parametrize("bad", [0, 0.0, -1.0, float("nan"), "fast", True])
def test_bad_du_max_is_a_parameter_error(bad):
    with pytest.raises(ParameterError) as info:
        IMFAPC.paper(du_max=bad)
    assert info.value.name == "du_max"


def test_du_max_is_stored_as_the_float_it_was_checked_as():
    law = IMFAPC.paper(du_max=1).law
    assert type(law.du_max) is float and law.du_max == 1.0
    assert type(MFAC.paper(du_max=np.float32(0.25)).law.du_max) is float


def test_du_max_in_a_study_file_round_trips():
    ctrl = controller_from_mapping({"kind": "MFAC", "preset": "paper", "du_max": 0.5})
    assert ctrl.law.du_max == 0.5
    assert from_dict(to_dict(ctrl)) == ctrl


def test_at_nu_1_the_rate_bounded_saturated_law_is_the_constrained_qp_step():
    """ConstrainedIMFAPC at Nu = 1 is law (22) clipped into the feasible interval: the saturated
    law with du_max gives the same closed loop without a QP (to the QP's tolerance)."""
    pytest.importorskip("cvxpy")
    from toolbox.controllers import ConstrainedIMFAPC

    sc, bounds = _attacked(150), dict(u_min=-4.0, u_max=4.0, du_max=1.0)
    clipped = toolbox.simulate(sc, IMFAPC.paper(**bounds), seeds=[0, 1, 2])
    qp = toolbox.simulate(sc, ConstrainedIMFAPC.paper(**bounds), seeds=[0, 1, 2])
    np.testing.assert_allclose(clipped.u, qp.u, atol=1e-6)
    assert np.abs(np.diff(clipped.u, axis=1)).max() == pytest.approx(1.0)  # the rate bound is active
