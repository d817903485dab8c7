"""Per-input saturation of the partial and full forms: ``u_min`` and ``u_max`` take one number
for every input or, with several channels, one per input, as the compact form's do. Each input
stays within its own range; bounds equal on every input give the same bits as the one number;
a per-input bound that does not fit the plant is refused by name before the first step."""

from __future__ import annotations

import numpy as np
import pytest
from channel_parts import COUPLED_LAGGED

import toolbox
from toolbox.controllers import Controller, FullFormLaw, PartialFormLaw
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, SquareWave

SCENARIO = toolbox.Scenario(plant=COUPLED_LAGGED, reference=ChannelReference((SquareWave(1.0, 100), Constant(0.5))),
                            network=Network(BernoulliDoS(0.8), UniformQuantizer(step=(1e-3, 1e-3))), steps=300)
FORMS = [pytest.param(lambda **kw: Controller(law=PartialFormLaw(L=2, **kw)), id="partial"),
         pytest.param(lambda **kw: Controller(law=FullFormLaw(Ly=1, Lu=1, **kw)), id="full")]


@pytest.mark.parametrize("make", FORMS)
def test_each_input_stays_in_its_own_range_and_the_ranges_bind(make):
    """Input 0 in [-0.3, 0.4], input 1 in [-2, 2]: the unbounded law leaves input 0's range
    (so the bound matters) and never reaches input 1's; the bounded law keeps each in its own,
    touching input 0's."""
    free = toolbox.simulate(SCENARIO, make(), seeds=3)
    bounded = toolbox.simulate(SCENARIO, make(u_min=(-0.3, -2.0), u_max=(0.4, 2.0)), seeds=3)
    u_free, u = free.u[:, 1:], bounded.u[:, 1:]  # (B, T, 2); row 0 is the loop's history
    assert u_free[..., 0].max() > 0.4 and u_free[..., 0].min() < -0.3
    assert np.abs(u_free[..., 1]).max() < 2.0
    assert u[..., 0].min() >= -0.3 and u[..., 0].max() <= 0.4
    assert u[..., 1].min() >= -2.0 and u[..., 1].max() <= 2.0
    assert np.isclose(u[..., 0], 0.4).any() and np.isclose(u[..., 0], -0.3).any()
    assert u[..., 1].max() > 0.4 or u[..., 1].min() < -0.3  # input 1 is not held to input 0's range


@pytest.mark.parametrize("make", FORMS)
def test_the_same_bound_on_every_input_gives_the_bits_of_the_one_number(make):
    one = toolbox.simulate(SCENARIO, make(u_min=-0.3, u_max=0.4), seeds=2)
    each = toolbox.simulate(SCENARIO, make(u_min=(-0.3, -0.3), u_max=(0.4, 0.4)), seeds=2)
    np.testing.assert_array_equal(each.u, one.u)
    np.testing.assert_array_equal(each.y, one.y)


@pytest.mark.parametrize("make", FORMS)
@pytest.mark.parametrize("kw, message", [
    (dict(u_min=(-1.0, -1.0, -1.0)),
     "invalid u_min=(-1.0, -1.0, -1.0): expected a real number or a sequence of 2 (one per input), shape (2,); "
     "got shape (3,)"),
    (dict(u_min=(-1.0, 1.0), u_max=0.5), "invalid u_min=(-1.0, 1.0): expected < u_max = 0.5"),
    (dict(u_min=(-1.0, 1.0), u_max=(1.0, 2.0, 3.0)),
     "invalid u_max=(1.0, 2.0, 3.0): expected a real number or a sequence of 2 (one per input), shape (2,); "
     "got shape (3,)"),
])
def test_a_per_input_bound_that_does_not_fit_the_plant_is_refused_by_name(make, kw, message):
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(SCENARIO, make(**kw), seeds=1)
    assert str(err.value) == message


def test_per_input_bounds_of_one_length_are_compared_on_construction_and_on_every_input():
    with pytest.raises(ParameterError) as err:
        PartialFormLaw(L=2, u_min=(0.0, 1.0), u_max=(1.0, 1.0))
    assert str(err.value) == "invalid u_min=(0.0, 1.0): expected < u_max = (1.0, 1.0)"
    law = FullFormLaw(Ly=1, Lu=1, u_min=[0, -1], u_max=(1, np.inf))
    assert law.u_min == (0.0, -1.0) and law.u_max == (1.0, np.inf) and law.saturated
    assert not FullFormLaw(Ly=1, Lu=1, u_min=(-np.inf, -np.inf)).saturated


def test_a_sequence_of_two_bounds_on_a_single_channel_plant_is_refused():
    scenario = toolbox.scenarios.paper()
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(scenario, Controller(law=PartialFormLaw(L=3, u_min=(-1.0, -2.0))), seeds=1)
    assert err.value.name == "u_min" and "one per input" in str(err.value)
