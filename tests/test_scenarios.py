"""The process scenario presets and preset keywords in study files (toolbox/scenarios.py)."""

import numpy as np
import pytest

import toolbox
from toolbox.errors import ParameterError
from toolbox.plants import CSTR, QuadrupleTank


@pytest.mark.parametrize("point", ["minimum_phase", "non_minimum_phase"])
def test_the_quadruple_tank_preset_starts_at_its_operating_point_and_steps_each_level(point):
    sc = toolbox.scenarios.quadruple_tank(point)
    assert isinstance(sc.plant, QuadrupleTank) and sc.plant.operating_point == point
    ref = sc.reference.values(sc.steps + 1)
    np.testing.assert_array_equal(ref[0], sc.plant.operating_output)
    np.testing.assert_allclose(ref[100] - ref[0], [1.0, 0.0])
    np.testing.assert_allclose(ref[200] - ref[0], [1.0, -0.5])
    np.testing.assert_array_equal(ref[-1], ref[0])
    assert sc.network == toolbox.network.Network.ideal()


def test_the_attacked_presets_drop_and_quantize_each_output_on_its_own():
    tank = toolbox.scenarios.quadruple_tank(attacked=True)
    assert tank.network.packets == "independent" and tank.network.quantizer.step == (0.02, 0.02)
    assert toolbox.scenarios.quadruple_tank(attacked=True, packets="joint").network.packets == "joint"
    reactor = toolbox.scenarios.cstr(attacked=True)
    assert isinstance(reactor.plant, CSTR) and reactor.network.quantizer.step == (0.005, 0.1)
    with pytest.raises(ParameterError, match="invalid attacked='yes'"):
        toolbox.scenarios.cstr(attacked="yes")


def test_the_cstr_set_points_are_a_steady_state_inside_do_mpcs_input_bounds():
    """At F = 6.97 1/h, Q_dot = -2574 kW the reactor rests at C_b = 0.6, T_R = 130 (the
    preset's set points): its derivatives there are below 1e-3 of each state's scale."""
    from scipy.optimize import fsolve

    plant = toolbox.scenarios.cstr().plant

    def balance(z):
        d = plant.derivative(np.r_[z[0], 0.6, 130.0, z[1]].reshape(-1, 1), np.array([[z[2], z[3]]]))[:, 0]
        return d

    z = fsolve(balance, [0.8, 120.0, 20.0, -2000.0])
    assert 5 <= z[2] <= 100 and -8500 <= z[3] <= 0
    np.testing.assert_allclose(z[2:], [6.97, -2574], rtol=1e-3)


def test_a_study_file_passes_a_presets_own_keywords_to_it():
    sc = toolbox.scenarios.from_mapping({"preset": "quadruple_tank", "operating_point": "non_minimum_phase",
                                         "attacked": True, "steps": 100})
    assert sc.plant.operating_point == "non_minimum_phase" and sc.steps == 100
    assert sc.network.attack == toolbox.network.BernoulliDoS(0.8)
    table = toolbox.scenarios.from_mapping({"preset": "paper", "disturbance": {"kind": "NoDisturbance"}})
    assert table.disturbance == toolbox.plants.NoDisturbance()  # a table replaces the field
