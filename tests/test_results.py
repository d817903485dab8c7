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


def test_diverged_time_is_the_divergence_step_in_the_plants_time_unit_and_nan_where_none():
    """``diverged_time`` = ``diverged_at * dt`` (the time of ``t`` at that step) for the runs that
    diverged and NaN for the rest; with a sample time of 0.5 a step of 7 is time 3.5, so a
    missing ``* dt`` or a -1 read as a step would show."""
    import control

    from toolbox.controllers import MFAC
    from toolbox.plants import Constant, ControlSystemPlant

    plant = ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, dt=0.5))
    scenario = toolbox.Scenario(plant=plant, reference=Constant(1.0), steps=200, divergence_bound=1e6)
    bad = toolbox.simulate(scenario, MFAC(phi0=-1.0, lam=1.0, eta=0.5, mu=1.0), seeds=2)  # positive feedback
    good = toolbox.simulate(scenario, MFAC(phi0=1.0, lam=1.0, eta=0.5, mu=1.0), seeds=2)
    assert bad.dt == 0.5 and bad.diverged.all() and not good.diverged.any()
    np.testing.assert_array_equal(bad.diverged_time, 0.5 * bad.diverged_at)
    np.testing.assert_array_equal(bad.diverged_time, bad.t[bad.diverged_at])
    assert np.isnan(good.diverged_time).all() and good.diverged_time.shape == (2,)
    mixed = Results("c", [1, 2], {k: v for k, v in bad.signals.items()}, bad.bits, [7, -1], {}, dt=0.5)
    np.testing.assert_array_equal(mixed.diverged_time, [3.5, np.nan])
