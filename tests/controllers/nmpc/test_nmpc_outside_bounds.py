"""NMPC applies only inputs inside its own bounds, the hold fallback's too.

NMPC.nominal(u_min=1, u_max=2, du_max=0.1, N=3) starts from u = 0, outside its bounds: a
hold fallback that returned u(t-1) unclipped would apply u = 0 for the whole run, with
no warning. Every applied input, the hold fallback's too, goes through the one clip into
the feasible input range.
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
