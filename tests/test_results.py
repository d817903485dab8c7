import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.metrics import mean_interval, summarize, tracking_metrics
from toolbox.results import Results


def test_metrics_match_their_definitions():
    t = np.arange(5)
    y_star = np.array([0.0, 1.0, 1.0, 1.0, 1.0])
    y = np.array([[9.0, 0.0, 0.5, 1.5, 1.0]])  # t = 0 is not counted
    u = np.array([[0.0, 1.0, -1.0, -1.0, 2.0]])
    m = tracking_metrics(t, y, y_star, u, np.array([4.0]))
    e = np.array([1.0, 0.5, -0.5, 0.0])
    assert m["mean_error"][0] == e.mean() and m["mae"][0] == np.abs(e).mean()
    assert m["rmse"][0] == pytest.approx(np.sqrt((e**2).mean()))
    assert m["iae"][0] == 2.0 and m["ise"][0] == 1.5
    assert m["itae"][0] == 1 * 1.0 + 2 * 0.5 + 3 * 0.5
    assert m["max_abs_error"][0] == 1.0 and m["tv_u"][0] == 1 + 2 + 0 + 3 and m["bits"][0] == 4


def test_mean_interval_is_a_student_t_interval():
    from scipy import stats

    x = np.array([1.0, 2.0, 4.0, 7.0])
    mean, half, n = mean_interval(x)
    assert mean == 3.5 and n == 4
    assert half == pytest.approx(stats.t.ppf(0.975, 3) * x.std(ddof=1) / 2)
    assert mean_interval([np.nan, 1.0, 1.0]) == (1.0, 0.0, 2)
    assert np.isnan(mean_interval([5.0])[1])


def test_metrics_frame_has_the_contract_columns(short_paper):
    r = toolbox.simulate(short_paper, IMFAPC.paper(), seeds=[4, 9])
    m = r.metrics()
    for col in ("controller", "seed", "mean_error", "mae", "rmse", "iae", "max_abs_error", "tv_u", "bits"):
        assert col in m.columns
    assert list(m["seed"]) == [4, 9] and (m["controller"] == "IMFAPC").all()
    s = summarize(m)
    assert s.loc[0, "runs"] == 2 and s.loc[0, "mae_mean"] == pytest.approx(m["mae"].mean())


def test_save_and_load_round_trip(tmp_path, short_paper):
    r = toolbox.simulate(short_paper, IMFAPC.paper(), seeds=[1, 2])
    path = r.save(tmp_path / "run")
    back = Results.load(path)
    for name in r.signals:
        np.testing.assert_array_equal(back.signals[name], r.signals[name])
    np.testing.assert_array_equal(back.seeds, r.seeds)
    assert back.metadata["scenario"] == r.metadata["scenario"]
    assert back.metadata["controller"]["label"] == "IMFAPC" and back.metadata["versions"]["numpy"]
    pd.testing.assert_frame_equal(back.metrics(), r.metrics())
    assert toolbox.serialization.from_dict(back.metadata["scenario"]) == short_paper


def test_signals_are_realization_first_and_unknown_names_fail(short_paper):
    r = toolbox.simulate(short_paper, IMFAPC.paper(), seeds=range(3))
    assert r.y.shape == r.u.shape == r.y_star.shape == r.h.shape == (3, 301)
    with pytest.raises(AttributeError, match="no signal 'z'"):
        _ = r.z


def test_plot_returns_a_figure(short_paper):
    r = toolbox.simulate(short_paper, IMFAPC.paper(), seeds=[0])
    fig = r.plot(signals=("y_star", "y", "u", "h"))
    assert len(fig.axes) == 3
