"""OperatingPointLaw: a law in deviation variables run on a plant's absolute signals."""

import numpy as np
import pytest

import toolbox
from toolbox.controllers import LQI, MFAC, PID, OperatingPointLaw, at_operating_point
from toolbox.errors import ParameterError
from toolbox.plants import ChannelReference, ODEPlant, Steps

A = ((-0.05, 0.0, 0.03), (0.0, -0.04, 0.0), (0.0, 0.0, -0.06))
B = ((0.1, 0.02), (0.01, 0.08), (0.0, 0.05))
X_OP, U_OP = (4.0, 5.0, 2.0), (3.0, 1.5)


def _linear(x, u, p, xp):
    dx = [xi - p[f"x{i}"] for i, xi in enumerate(x)]
    du = [ui - p[f"u{j}"] for j, ui in enumerate(u)]
    return [sum(A[i][k] * dx[k] for k in range(3)) + sum(B[i][j] * du[j] for j in range(2)) for i in range(3)]


def _two_levels(x, p, xp):
    return [x[0], x[1]]


def _plant(offset: bool) -> ODEPlant:
    """The same linear ODE around (X_OP, U_OP), or in deviations around 0."""
    point = dict(zip(("x0", "x1", "x2", "u0", "u1"), (*X_OP, *U_OP))) if offset else dict.fromkeys(
        ("x0", "x1", "x2", "u0", "u1"), 0.0)
    return ODEPlant(rhs=_linear, output=_two_levels, x0=X_OP if offset else (0.0, 0.0, 0.0), dt=1.0, params=point,
                    substeps=2, ny=2, nu=2)


def _scenario(plant, y0):
    ref = ChannelReference((Steps(y0[0], (10,), (y0[0] + 1.0,)), Steps(y0[1], (40,), (y0[1] - 0.5,))))
    return toolbox.Scenario(plant=plant, reference=ref, steps=120, first_step=3)


@pytest.mark.parametrize("make", [
    lambda lin, lo, hi: LQI(model=lin, q_i=1.0, r=0.1, u_min=lo, u_max=hi),
    lambda lin, lo, hi: PID(model=lin, u_min=lo, u_max=hi),
])
def test_the_shifted_law_on_the_plant_is_the_law_on_the_deviation_plant(make):
    """Both runs do the same operations on numbers that differ by the offsets (4 and 5 V on
    the outputs): their rounding differs by ~1e-15 relative per step, carried through a
    stable loop of 120 steps; 1e-9 bounds it with room (measured below 1e-13). The bounds
    bind (u_max 0.6 above the point) so the saturation is shifted too."""
    deviation = _plant(offset=False)
    lin = toolbox.plants.process.linearize(deviation, (0.0, 0.0, 0.0), (0.0, 0.0))
    inner = make(lin, (-3.0, -1.5), (0.6, 0.6))
    ref = toolbox.simulate(_scenario(deviation, (0.0, 0.0)), inner, seeds=[0])
    shifted = at_operating_point(inner, X_OP[:2], U_OP)
    assert shifted.label == inner.label and shifted.receiver == inner.receiver
    got = toolbox.simulate(_scenario(_plant(offset=True), X_OP[:2]), shifted, seeds=[0])
    np.testing.assert_allclose(got.y[0] - np.array(X_OP[:2]), ref.y[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.u[0, 3:] - np.array(U_OP), ref.u[0, 3:], rtol=0, atol=1e-9)
    assert np.max(got.u[0, 3:, 0]) == pytest.approx(U_OP[0] + 0.6)  # the shifted bound is reached
    assert set(got.signals) >= set(ref.signals) - {"y", "u"}


def test_without_the_shift_a_deviation_law_drives_the_plant_away_from_its_point():
    """The reason the wrapper exists: LQI on the absolute signals starts from u = -K x_hat
    with its observer at 0 while y sits at 4 and 5; it leaves the operating point at once."""
    plant = _plant(offset=True)
    lin = toolbox.plants.process.linearize(plant, X_OP, U_OP)
    raw = toolbox.simulate(_scenario(plant, X_OP[:2]), LQI(model=lin, q_i=1.0, r=0.1), seeds=[0])
    assert np.abs(raw.u[0, 3] - np.array(U_OP)).max() > 1.0


def test_a_point_of_the_wrong_length_or_a_non_law_is_refused_by_name():
    with pytest.raises(ParameterError, match="law"):
        OperatingPointLaw(law="LQI", y_op=0.0, u_op=0.0)
    with pytest.raises(ParameterError, match="y_op"):
        OperatingPointLaw(law=MFAC().law, y_op=(1.0, np.nan), u_op=0.0)
    law = OperatingPointLaw(law=LQI(model=toolbox.plants.process.linearize(_plant(False), (0, 0, 0), (0, 0))).law,
                            y_op=(1.0, 2.0, 3.0), u_op=0.0)
    with pytest.raises(ParameterError, match="y_op"):
        law.start(1, 10, ny=2, nu=2)
    with pytest.raises(ParameterError, match="controller"):
        at_operating_point(law, 0.0, 0.0)
