"""Probe 7 of the trust issue: NMPC outside its own bounds.

NMPC.nominal(u_min=1, u_max=2, du_max=0.1, N=3) applied u = 0 for the whole run: the
hold fallback returned u(t-1) unclipped, with no warning. The NMPC/optimizer rewrite
(issue 9) owns the fix ("one clip into the feasible input range; the hold fallback must
respect the bounds too"); until it lands this test is expected to fail. ``strict=True``
turns the fix into a failure of this mark: remove the mark when issue 9 is merged.
"""

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import NMPC

pytest.importorskip("casadi")


@pytest.mark.xfail(strict=True, reason="issue 9: NMPC's hold fallback returns u(t-1) unclipped; remove this mark "
                                       "when the NMPC rewrite lands")
def test_nmpc_applies_only_inputs_inside_its_bounds():
    scenario = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper()), steps=30)
    res = toolbox.simulate(scenario, NMPC.nominal(u_min=1.0, u_max=2.0, du_max=0.1, N=3), seeds=[0])
    applied = res.u[0, scenario.first_step:]
    assert np.all(applied >= 1.0 - 1e-9) and np.all(applied <= 2.0 + 1e-9), applied
