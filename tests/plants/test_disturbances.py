import numpy as np
import pytest

from toolbox.errors import ParameterError
from toolbox.plants import NoDisturbance, PaperDisturbance
from toolbox.random import streams


def test_paper_disturbance_matches_section_4_2():
    d = PaperDisturbance().sample(streams(range(3), "disturbance"), 1000)
    t = np.arange(1001)
    sin_window = (t >= 300) & (t <= 400)
    np.testing.assert_allclose(d[:, sin_window], 2 * np.sin(2 * np.pi * t[sin_window] / 50) * np.ones((3, 1)))
    noise = d[:, (t > 600) & (t <= 700)]
    assert noise.shape == (3, 100) and (noise >= 0).all() and (noise < 2).all()
    assert not np.array_equal(noise[0], noise[1])  # drawn per realization
    assert (d[:, ~sin_window & ~((t > 600) & (t <= 700))] == 0).all()
    assert (NoDisturbance().sample(streams(range(2), "disturbance"), 5) == 0).all()


def test_the_same_seed_draws_the_same_disturbance():
    a = PaperDisturbance().sample(streams([4, 5], "disturbance"), 800)
    b = PaperDisturbance().sample(streams([4, 5], "disturbance"), 800)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kwargs, name", [
    (dict(sin_period=0.0), "sin_period"), (dict(sin_start=-1), "sin_start"), (dict(sin_end=100), "sin_end"),
    (dict(noise_end=500), "noise_end"), (dict(noise_amplitude=float("nan")), "noise_amplitude"),
])
def test_paper_disturbance_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        PaperDisturbance(**kwargs)
