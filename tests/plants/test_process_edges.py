"""The process plants at their edges (toolbox/plants/process.py): the quadruple tank's measured
levels, the whole messages of bad parameters, the stored forms.

The levels are ``y_i = kc h_i`` of tanks 1 and 2 (kc = 0.5 V/cm on the rig): the products are
exact for the dyadic levels used here.
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants.process import CSTR, QUADRUPLE_TANK_POINTS, QuadrupleTank, quadruple_tank_levels


def test_the_sensors_report_tanks_one_and_two_times_kc():
    assert quadruple_tank_levels([12.5, 6.25, 1.5, 3.0], {"kc": 0.5}, None) == [6.25, 3.125]
    assert quadruple_tank_levels([2.0, 4.0, 8.0, 16.0], {"kc": 0.25}, None) == [0.5, 1.0]


@pytest.mark.parametrize("point", sorted(QUADRUPLE_TANK_POINTS))
def test_the_tank_starts_from_its_operating_points_measured_levels(point):
    h = QUADRUPLE_TANK_POINTS[point]["h"]
    np.testing.assert_array_equal(QuadrupleTank(operating_point=point).start(2).initial_output(1),
                                  [[0.5 * h[0], 0.5 * h[1]]] * 2)


@pytest.mark.parametrize("make, message", [
    (lambda: QuadrupleTank(ny=1), "invalid ny, nu=(1, 2): expected (2, 2): two measured levels, two pumps"),
    (lambda: QuadrupleTank(v_max=0.0), "invalid v_max=0.0: expected > 0"),
    (lambda: QuadrupleTank(operating_point="x"),
     "invalid operating_point='x': expected one of 'minimum_phase', 'non_minimum_phase'"),
    (lambda: CSTR(nu=3), "invalid ny, nu=(2, 3): expected (2, 2): C_b and T_R measured, F and Q_dot moved"),
    (lambda: CSTR(inputs0=(1.0,)), "invalid inputs0=(1.0,): expected two numbers, (F, Q_dot)"),
    (lambda: CSTR(inputs0="ab"), "invalid inputs0='ab': expected two numbers, (F, Q_dot)"),
    (lambda: CSTR(inputs0=("a", 1.0)), "invalid inputs0[0]='a': expected a real number"),
    (lambda: CSTR(inputs0=(1.0, "a")), "invalid inputs0[1]='a': expected a real number"),
])
def test_bad_parameters_get_their_whole_message(make, message):
    with pytest.raises(ParameterError) as err:
        make()
    assert str(err.value) == message


def test_an_unknown_cstr_parameter_is_named_with_the_known_ones():
    with pytest.raises(ParameterError) as err:
        CSTR(params={"zz": 1.0, "yy": 2.0})
    assert err.value.name == "params" and err.value.value == "yy"  # the first in sorted order
    assert err.value.allowed.startswith("a parameter of the CSTR: one of K0_ab, K0_bc, ")


def test_parameters_are_stored_as_the_floats_they_were_checked_as():
    assert type(QuadrupleTank(v_max=5).v_max) is float
    assert QuadrupleTank(v_max=5).params["v_max"] == 5.0
    plant = CSTR(inputs0=[5, 10])
    assert plant.inputs0 == (5.0, 10.0) and all(type(v) is float for v in plant.inputs0)


def test_any_positive_pump_limit_is_allowed_and_the_operating_point_leaves_its_levels_and_voltages_out():
    assert QuadrupleTank(v_max=0.5).params["v_max"] == 0.5
    params = QuadrupleTank(operating_point="non_minimum_phase").params
    point = QUADRUPLE_TANK_POINTS["non_minimum_phase"]
    assert "h" not in params and "v" not in params  # the state and the input, not parameters
    assert all(params[k] == point[k] for k in point if k not in ("h", "v"))
