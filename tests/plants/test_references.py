import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import ArrayReference, Constant, Sinusoid, SquareWave


def test_square_wave_follows_matlab_round():
    v = SquareWave(5.0, 200.0).values(1002)
    # y*(t+1) = 5 (-1)^round(t/200): t = 0..99 -> +5, t = 100 (round(0.5) = 1) -> -5, t = 300 -> +5
    assert v[1] == 5 and v[100] == 5 and v[101] == -5 and v[300] == -5 and v[301] == 5 and v[1001] == -5
    assert set(np.unique(v)) == {-5.0, 5.0}


def test_constant_sinusoid_array():
    np.testing.assert_array_equal(Constant(2.0).values(3), [2, 2, 2])
    s = Sinusoid(amplitude=2.0, period=4.0, offset=1.0).values(5)
    np.testing.assert_allclose(s, [1, 3, 1, -1, 1], atol=1e-12)
    np.testing.assert_array_equal(ArrayReference([1.0, 2.0, 3.0]).values(5), [1, 2, 3, 3, 3])


@pytest.mark.parametrize("factory, name", [
    (lambda: SquareWave(half_period=0), "half_period"), (lambda: Sinusoid(period=-1), "period"),
    (lambda: Constant(float("inf")), "value"), (lambda: ArrayReference([]), "data"),
    (lambda: ArrayReference([1.0, float("nan")]), "data"),
])
def test_references_reject_bad_values(factory, name):
    with pytest.raises(ParameterError, match=name):
        factory()


def test_steps_hold_each_level_from_its_time_on():
    from toolbox.plants import Steps

    np.testing.assert_array_equal(Steps(1.0, (3, 5), (2.0, -1.0)).values(7), [1, 1, 1, 2, 2, -1, -1])
    np.testing.assert_array_equal(Steps(0.5).values(3), [0.5, 0.5, 0.5])


@pytest.mark.parametrize("kw, name", [(dict(times=(5, 3), levels=(1.0, 2.0)), "times"),
                                      (dict(times=(-1,), levels=(1.0,)), "times"),
                                      (dict(times=(1, 2), levels=(1.0,)), "levels")])
def test_steps_refuse_times_out_of_order_and_levels_of_another_count(kw, name):
    from toolbox.plants import Steps

    with pytest.raises(ParameterError, match=f"invalid {name}="):
        Steps(**kw)
