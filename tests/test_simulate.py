import dataclasses

import control
import numpy as np
import pandas as pd
import pytest
from same_results import assert_same_results

import toolbox
from toolbox.controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC
from toolbox.errors import ParameterError
from toolbox.metrics import summarize
from toolbox.plants import Constant, ControlSystemPlant

SIGNALS = ("y", "u", "y_received", "dy_received", "y_compensated", "h", "d", "phi")


def _same(a, b):
    assert_same_results(a, b, SIGNALS)


@pytest.mark.parametrize("disturbance", [False, True])
def test_same_seed_same_results_bit_for_bit(disturbance):
    sc = toolbox.scenarios.paper(disturbance)
    _same(toolbox.simulate(sc, IMFAPC.paper(), seeds=[3, 7]), toolbox.simulate(sc, IMFAPC.paper(), seeds=[3, 7]))


@pytest.mark.parametrize("controller", [IMFAPC.paper(), QDDMFAPC.paper(), MFAC.paper(), IMFAPC.paper(Nu=3)])
def test_a_batch_equals_its_single_runs(controller):
    sc = toolbox.scenarios.paper(True)
    batch = toolbox.simulate(sc, controller, seeds=[0, 5, 11])
    for i, s in enumerate([0, 5, 11]):
        single = toolbox.simulate(sc, controller, seeds=[s])
        for name in SIGNALS:
            np.testing.assert_array_equal(getattr(batch, name)[i], getattr(single, name)[0], err_msg=name)


def test_imfapc_equals_mfapc_on_an_ideal_network_without_disturbance(paper_scenario):
    sc = toolbox.scenarios.ideal(paper_scenario)
    a = toolbox.simulate(sc, IMFAPC.paper(), seeds=range(2))
    b = toolbox.simulate(sc, MFAPC.paper(), seeds=range(2))
    for name in ("y", "u", "y_received", "phi"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_every_controller_meets_the_same_attack_and_disturbance(paper_scenario):
    sc = toolbox.scenarios.paper(True)
    runs = [toolbox.simulate(sc, c, seeds=range(4)) for c in (IMFAPC.paper(), QDDMFAPC.paper(), MFAC.paper())]
    for r in runs[1:]:
        np.testing.assert_array_equal(r.h, runs[0].h)
        np.testing.assert_array_equal(r.d, runs[0].d)
    assert not np.array_equal(runs[0].h[0], runs[0].h[1])
    # the attack of a seed does not depend on whether the scenario has a disturbance
    np.testing.assert_array_equal(toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=range(4)).h, runs[0].h)


def test_signals_follow_the_time_convention(paper_scenario):
    r = toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=[0])
    assert r.y.shape == (1, 1001) and r.y_star.shape == (1, 1001)
    np.testing.assert_array_equal(r.u[0, :5], 0.0)  # u(1..4) = 0 and u(0) unused
    np.testing.assert_array_equal(r.y[0, :6], 0.0)  # y(1..5) = 0
    assert r.u[0, 5] != 0.0  # the first computed input is u(5)
    # y(6) = 1.2 u(5) + 1.4 u(4) from zero initial outputs
    assert r.y[0, 6] == pytest.approx(1.2 * r.u[0, 5])
    assert r.y_star[0, 1] == 5.0 and r.y_star[0, 101] == -5.0


def test_ideal_network_removes_the_attack_and_the_quantizer(paper_scenario):
    r = toolbox.simulate(toolbox.scenarios.ideal(paper_scenario), MFAC.paper(), seeds=[0])
    assert r.h.all()
    np.testing.assert_array_equal(r.y_received, r.y)
    assert r.bits[0] == 64


#: Mean MAE over seeds 0..19 of the paper's scenarios, as measured (commit 2125ad9); the exact runs
#: are pinned by the golden fixtures, these are behaviour bounds: 5 % around the measured value.
#: Rounding-level changes move them by < 1e-7 (measured: lambda perturbed by 1e-12).
PAPER_MAE = {False: {"IMFAPC": 0.3142, "QDDMFAPC": 4.895}, True: {"IMFAPC": 0.4090, "QDDMFAPC": 5.166}}


@pytest.mark.parametrize("disturbance", [False, True])
def test_imfapc_beats_qddmfapc_by_the_measured_margin(disturbance):
    sc = toolbox.scenarios.paper(disturbance)
    mae = {c.label: toolbox.simulate(sc, c, seeds=range(20)).metrics()["mae"].mean()
           for c in (IMFAPC.paper(), QDDMFAPC.paper())}
    for label, measured in PAPER_MAE[disturbance].items():
        assert mae[label] == pytest.approx(measured, rel=0.05), (disturbance, label, mae)
    assert mae["QDDMFAPC"] > 10 * mae["IMFAPC"]  # measured: 15.6x and 12.6x


def test_imfapc_tracks_the_paper_reference_closely_once_settled(paper_scenario):
    r = toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=range(20))
    e = np.abs(r.error)
    settled = np.r_[60:100, 160:300, 360:500, 560:700, 760:900, 960:1001]
    # Away from the set-point steps the error is of the order of the decoder's resolution
    # upsilon(t-1)/2 = 1/(2(t-1)) (0.001 at t = 500), far below the quantizer step 1: measured median
    # 0.00065 (per seed 0.00054 ... 0.00083), 90th percentile 0.0028. Bounds: 10 % around the median,
    # and the 90th percentile below 0.004.
    assert np.median(e[:, settled]) == pytest.approx(0.00065, rel=0.1)
    assert np.quantile(e[:, settled], 0.9) < 0.004


def _stable_scenario(steps=200):
    plant = ControlSystemPlant(control.ss(0.5, 1.0, 1.0, 0.0, dt=True))
    return toolbox.Scenario(plant=plant, reference=Constant(1.0), steps=steps, divergence_bound=1e6)


def test_a_diverging_run_is_flagged_stopped_and_kept_in_the_tables():
    ctrl = MFAC(phi0=-1.0, lam=1.0, eta=0.5, mu=1.0)  # wrong PPD sign (kept by the resets): positive feedback
    ok = MFAC(phi0=1.0, lam=1.0, eta=0.5, mu=1.0)
    bad = toolbox.simulate(_stable_scenario(), ctrl, seeds=range(3))
    assert bad.diverged.all()
    k = int(bad.diverged_at[0])
    assert abs(bad.y[0, k]) > 1e6 and np.isnan(bad.y[0, k + 1:]).all() and np.isfinite(bad.y[0, :k]).all()
    m = bad.metrics()
    assert m["diverged"].all() and m["mae"].isna().all()
    good = toolbox.simulate(_stable_scenario(), ok, seeds=range(3)).metrics()
    assert not good["diverged"].any() and good["mae"].notna().all()
    summary = summarize(pd.concat([m, good], ignore_index=True))
    row = summary.set_index("controller").loc["MFAC"]
    assert row["runs"] == 6 and row["diverged"] == 3


def test_simulate_rejects_bad_arguments(paper_scenario):
    with pytest.raises(ParameterError, match="seeds"):
        toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=[-1])
    with pytest.raises(ParameterError, match="seeds"):
        toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=[])
    with pytest.raises(ParameterError, match="controller"):
        toolbox.simulate(paper_scenario, "IMFAPC")
    with pytest.raises(ParameterError, match="scenario"):
        toolbox.simulate(None, IMFAPC.paper())


def test_scenario_validates_its_fields(paper_scenario):
    with pytest.raises(ParameterError, match="steps"):
        dataclasses.replace(paper_scenario, steps=0)
    with pytest.raises(ParameterError, match="first_step"):
        dataclasses.replace(paper_scenario, first_step=1)
    with pytest.raises(ParameterError, match="plant"):
        dataclasses.replace(paper_scenario, plant=None)


@pytest.mark.parametrize("changes", [dict(steps=1), dict(steps=4), dict(first_step=50, steps=20)])
def test_a_horizon_shorter_than_the_first_step_blames_steps(paper_scenario, changes):
    # It used to blame first_step with the empty range ">= 2 <= 1".
    with pytest.raises(ParameterError) as err:
        dataclasses.replace(paper_scenario, **changes)
    first = changes.get("first_step", 5)
    assert err.value.name == "steps" and err.value.value == changes["steps"]
    assert str(err.value) == (f"invalid steps={changes['steps']}: expected an integer >= first_step = {first} (the "
                              "step at which the controller starts; lower first_step for a shorter run)")
    assert dataclasses.replace(paper_scenario, steps=5).steps == 5  # the first step itself is enough


def test_a_run_that_would_not_fit_in_memory_is_refused_before_any_array(paper_scenario):
    # 10**12: were the check gone, numpy would fail at once instead of filling the machine's memory.
    huge = dataclasses.replace(paper_scenario, steps=10**12)
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(huge, IMFAPC.paper(), seeds=2)
    assert err.value.name == "steps" and err.value.value == 10**12
    assert ("expected a size that fits in memory: 2 realization(s) × 1000000000001 steps (99 bytes per realization "
            "and step) would take at least 187.4 TiB, more than this machine's") in str(err.value)
    assert str(err.value).endswith("; lower steps or seeds")
    with pytest.raises(ParameterError) as err:  # many seeds: the array of seeds alone is too large
        toolbox.simulate(paper_scenario, IMFAPC.paper(), seeds=10**12)
    assert err.value.name == "seeds"
    assert "the array of 1000000000000 seeds would take at least 7.3 TiB" in str(err.value)


def test_the_size_check_blames_the_seeds_when_they_are_the_larger_size(monkeypatch, paper_scenario):
    import toolbox.validation

    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 2**20)  # 1 MiB
    short = dataclasses.replace(paper_scenario, steps=10)
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(short, IMFAPC.paper(), seeds=2000)
    assert err.value.name == "seeds" and err.value.value == 2000
    assert "2000 realization(s) × 11 steps" in str(err.value)
    assert toolbox.simulate(short, IMFAPC.paper(), seeds=2).y.shape == (2, 11)  # a small run still runs


def test_an_array_reference_must_cover_the_run(paper_scenario):
    from toolbox.plants import ArrayReference

    with pytest.raises(ParameterError, match="reference.data"):
        dataclasses.replace(paper_scenario, reference=ArrayReference(np.ones(500)))
    sc = dataclasses.replace(paper_scenario, steps=300, reference=ArrayReference(np.full(301, 2.0)))
    r = toolbox.simulate(sc, IMFAPC.paper(), seeds=[0])
    assert (r.y_star == 2.0).all() and np.isfinite(r.y).all()
