"""The process-plant studies (comparisons/process_plants/) run and write their tables; the
claims they rest on hold (the ideal network gives every seed the same run; the tuning scores
only design seeds)."""

import dataclasses
import sys
import warnings

import numpy as np
import pytest
from paths import ROOT

import toolbox

HERE = ROOT / "comparisons" / "process_plants"


@pytest.fixture(scope="module")
def plants():
    sys.path.insert(0, str(HERE))
    try:
        import plants as module
        import process_plants
        import tune
        yield module, process_plants, tune
    finally:
        sys.path.remove(str(HERE))


@pytest.mark.parametrize("name", ["tank_minimum_phase", "tank_non_minimum_phase", "cstr"])
def test_each_study_runs_and_writes_its_tables(plants, name, tmp_path, capsys):
    module, process_plants, _ = plants
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert process_plants.main(["--quick", "--out", str(tmp_path), "--only", name]) == 0
    labels = [c.label for c in module.controllers(module.SETUPS[name]())]
    table = (tmp_path / name / "table.md").read_text()
    paired = (tmp_path / name / "paired.md").read_text()
    for label in labels:
        for channel in ("0", "1", "all"):
            assert f"| {label} | {channel} |" in table
        if label != process_plants.BASELINE:
            assert f"| all | {label} |" in paired
    assert {"NMPC exact", "NMPC mismatched", "DeePC", "PID (AMIGO)", "LQI", "MFAC", "IMFAPC"} <= set(labels)
    for net in ("ideal", "attacked"):
        runs = __import__("pandas").read_csv(tmp_path / name / net / "runs.csv")
        # every controller is bounded to the inputs' ranges: no row may leave them
        assert set(runs.controller) == set(labels) and (runs.violations.fillna(0) == 0).all()
        for group in process_plants.GROUPS:
            assert (tmp_path / name / net / group / "table.md").exists()
    assert (tmp_path / "timing_data_driven_model_based.json").exists()


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_a_worker_count_below_one_is_one_error_line(plants, workers, capsys):
    """``--workers`` takes a whole number >= 1; anything else stops before a study runs, with
    the option named."""
    _, process_plants, _ = plants
    with pytest.raises(SystemExit) as stop:
        process_plants.main(["--quick", "--workers", workers, "--only", "cstr", "--out", "/nonexistent"])
    assert stop.value.code == 2
    assert f"--workers: a whole number >= 1, not {workers}" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["tank_non_minimum_phase", "cstr"])
def test_the_ideal_network_gives_every_seed_the_same_run(plants, name):
    """Why the studies run the ideal network once: nothing in it draws a random number (no
    attack, no quantizer, no disturbance), so every seed is the same run, bit for bit."""
    module = plants[0]
    setup = module.SETUPS[name]()
    scenario = dataclasses.replace(setup.ideal, steps=40)
    for controller in (module.data_driven(setup, "IMFAPC", **module.TUNED[name]["IMFAPC"]),
                       module.model_based(setup)[-1]):
        res = toolbox.simulate(scenario, controller, seeds=[0, 1, 7])
        np.testing.assert_array_equal(res.y[1:], np.broadcast_to(res.y[0], res.y[1:].shape))
        np.testing.assert_array_equal(res.u[1:], np.broadcast_to(res.u[0], res.u[1:].shape))


def test_the_tuning_scores_design_seeds_only_and_refuses_diverged_points(plants, monkeypatch):
    module, _, tune = plants
    setup = module.SETUPS["cstr"]()
    short = dataclasses.replace(setup, ideal=dataclasses.replace(setup.ideal, steps=30),
                                attacked=dataclasses.replace(setup.attacked, steps=30))
    seen = []
    real = toolbox.simulate
    monkeypatch.setattr(toolbox, "simulate", lambda sc, c, seeds: seen.append(tuple(seeds)) or real(sc, c, seeds=seeds))
    row = tune.score(short, module.data_driven(short, "MFAC", kappa=1.0, mu=1.0), seeds=(100, 101))
    assert seen == [(100,), (100, 101)] and not set(module.DESIGN_SEEDS) & set(range(100))
    assert row["candidate"] and np.isfinite(row["score"])
    chosen = tune.choose(__import__("pandas").DataFrame([
        {"study": "cstr", "controller": "MFAC", "kappa": 1.0, "mu": 1.0, "score": 0.1, "ideal_score": 0.1,
         "attacked_score": 0.1, "candidate": False},
        {"study": "cstr", "controller": "MFAC", "kappa": 3.0, "mu": 1.0, "score": 0.2, "ideal_score": 0.2,
         "attacked_score": 0.2, "candidate": True}]))
    assert chosen.chosen.iloc[0] == {"kappa": 3.0, "mu": 1.0}  # the lower score diverged somewhere
