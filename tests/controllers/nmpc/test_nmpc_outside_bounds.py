"""Probe 7 of the trust issue: NMPC outside its own bounds.

NMPC.nominal(u_min=1, u_max=2, du_max=0.1, N=3) applied u = 0 for the whole run: the
hold fallback returned u(t-1) unclipped, with no warning. The NMPC/optimizer rewrite
(issue 9) fixed it: every applied input, the hold fallback's too, goes through the one
clip into the feasible input range.
"""

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import NMPC

pytest.importorskip("casadi")


def test_nmpc_applies_only_inputs_inside_its_bounds():
    scenario = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper()), steps=30)
    res = toolbox.simulate(scenario, NMPC.nominal(u_min=1.0, u_max=2.0, du_max=0.1, N=3), seeds=[0])
    applied = res.u[0, scenario.first_step:]
    assert np.all(applied >= 1.0 - 1e-9) and np.all(applied <= 2.0 + 1e-9), applied
