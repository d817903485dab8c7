"""Studies with a parameter grid: building, validation before any run, rows, tables, figures."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.cli import main
from toolbox.controllers import IMFAPC, MFAC, MFACLaw, PredictiveLaw
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.network import BernoulliDoS, ConstantScaling, InverseTimeScaling
from toolbox.studies import GridAxis, Study, StudyEntry, load_study, run_study, study_from_mapping

SHORT = '[scenarios.short]\npreset = "paper"\nsteps = 200\n'
TWO_CONTROLLERS = ('[[controllers]]\nkind = "MFAC"\npreset = "paper"\n'
                   '[[controllers]]\nkind = "IMFAPC"\npreset = "paper"\n')


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_grid_from_toml_resolves_dotted_keys_on_scenario_and_controllers(tmp_path):
    # Unquoted dotted keys (nested TOML tables) and quoted ones mean the same.
    path = write(tmp_path, '[study]\nseeds = 3\n' + SHORT + TWO_CONTROLLERS +
                 '[grid]\nnetwork.attack.arrival_prob = [0.2, 0.8]\n"controller.lam" = [5.0, 18.0, 30.0]\n')
    study = load_study(path)
    assert [a.key for a in study.grid] == ["network.attack.arrival_prob", "controller.lam"]
    assert len(study.point_values()) == 6 and len(study.chunks()) == 6
    for p, (h, lam) in enumerate(study.point_values()):
        scenario, ctrls = study.resolved("short", p)
        assert scenario.network.attack == BernoulliDoS(h)
        assert scenario.steps == 200 and scenario.network.quantizer.step == 1.0  # the rest untouched
        assert [c.lam for c in ctrls] == [lam, lam]
        assert [c.label for c in ctrls] == ["MFAC", "IMFAPC"]
        assert [type(c.law) for c in ctrls] == [MFACLaw, PredictiveLaw]
        assert ctrls[1].N == 5  # other preset values kept


def test_grid_values_can_be_configuration_tables_with_labels(tmp_path):
    path = write(tmp_path, '[study]\nseeds = 2\n' + SHORT + TWO_CONTROLLERS +
                 '[grid]\n"controller.receiver.scaling" = [{ kind = "InverseTimeScaling", label = "1/t" },'
                 ' { kind = "ConstantScaling", value = 0.25 }]\n')
    study = load_study(path)
    axis = study.grid[0]
    assert axis.values == (InverseTimeScaling(), ConstantScaling(0.25))
    assert axis.labels == ("1/t", "ConstantScaling(value=0.25)") and not axis.numeric
    _, ctrls = study.resolved("short", 1)
    assert all(c.receiver.scaling == ConstantScaling(0.25) for c in ctrls)
    assert ctrls[1].receiver.compensation == "hold"  # IMFAPC keeps its own receiver otherwise


@pytest.mark.parametrize(
    "grid, error, words",
    [
        ('"network.attack.nope" = [0.1]', ConfigurationError, ["network.attack.nope", "nope", "arrival_prob"]),
        ('"plant.gain" = [1.0]', ConfigurationError, ["plant.gain", "PaperPlant"]),
        ('"controller.N" = [3]', ConfigurationError, ["controller.N", "'MFAC'"]),
        ('"network.attack.arrival_prob" = []', ConfigurationError, ["network.attack.arrival_prob", "non-empty"]),
        ('"network.attack.arrival_prob" = [0.5, 1.5]', ParameterError,
         ["network.attack.arrival_prob", "1.5", "[0, 1]"]),
        ('"controller.lam" = [-1.0]', ParameterError, ["controller.lam", "-1"]),
        ('"network.quantizer.step" = [0.0]', ParameterError, ["network.quantizer.step", "> 0"]),
        ('"controller.receiver.scaling" = [{ kind = "ConstantScaling", value = 2.0 }]', ParameterError, ["value", "2"]),
    ],
)
def test_bad_grid_fails_when_loading_naming_the_key(tmp_path, grid, error, words):
    path = write(tmp_path, '[study]\nseeds = 2\n' + SHORT + TWO_CONTROLLERS + "[grid]\n" + grid + "\n")
    with pytest.raises(error) as info:
        load_study(path)
    for word in words:
        assert word in str(info.value)


def test_empty_grid_table_and_unknown_study_key_fail(tmp_path):
    with pytest.raises(ConfigurationError, match="empty"):
        load_study(write(tmp_path, '[study]\nseeds = 2\n' + SHORT + TWO_CONTROLLERS + "[grid]\n"))
    with pytest.raises(ConfigurationError, match="chunks"):
        load_study(write(tmp_path, '[study]\nchunks = 2\n' + SHORT + TWO_CONTROLLERS))
    with pytest.raises(ParameterError, match="chunk_seeds"):
        load_study(write(tmp_path, '[study]\nchunk_seeds = 0\n' + SHORT + TWO_CONTROLLERS))


def test_bad_study_file_fails_in_the_cli_before_any_run(tmp_path, capsys):
    path = write(tmp_path, '[study]\nseeds = 2\n' + SHORT + TWO_CONTROLLERS +
                 '[grid]\n"network.attack.arrival_prob" = [0.5, 2.0]\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    assert "network.attack.arrival_prob" in capsys.readouterr().err
    assert not out.exists()  # nothing ran, nothing was written


def test_duplicate_labels_are_refused():
    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=50)
    entries = (StudyEntry(MFAC.paper(label="x"), ("a",)), StudyEntry(IMFAPC.paper(label="x"), ("a",)))
    with pytest.raises(ConfigurationError, match="distinct"):
        Study("d", {"a": sc}, entries, (0,))


def test_grid_rows_equal_direct_simulation_in_study_order():
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=200)
    study = Study(
        "direct", {"short": base},
        (StudyEntry(MFAC.paper(), ("short",)), StudyEntry(IMFAPC.paper(), ("short",))),
        seeds=tuple(range(5)), grid={"network.attack.arrival_prob": [0.3, 0.9]}, chunk_seeds=2,
    )
    out = run_study(study)
    runs = out.runs
    assert len(runs) == 2 * 2 * 5 and out.computed == 2 * 3 and out.reused == 0 and out.store is None
    assert list(runs.columns[:4]) == ["scenario", "point", "network.attack.arrival_prob", "controller"]
    for p, h in enumerate((0.3, 0.9)):
        scenario = dataclasses.replace(base, network=dataclasses.replace(base.network, attack=BernoulliDoS(h)))
        for ctrl in (MFAC.paper(), IMFAPC.paper()):
            expected = toolbox.simulate(scenario, ctrl, seeds=range(5)).metrics()
            rows = runs[(runs["point"] == p) & (runs["controller"] == ctrl.name)]
            assert list(rows["seed"]) == [0, 1, 2, 3, 4]
            assert (rows["network.attack.arrival_prob"] == h).all()
            for col in ("mean_error", "rmse", "iae", "tv_u", "bits", "diverged_at"):
                np.testing.assert_array_equal(rows[col].to_numpy(), expected[col].to_numpy())


def test_sweep_tables_and_figures(tmp_path):
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=200)
    entries = (StudyEntry(MFAC.paper(), ("short",)), StudyEntry(IMFAPC.paper(), ("short",)))
    one = Study("one", {"short": base}, entries, tuple(range(4)), metrics=("rmse", "bits"),
                grid={"network.quantizer.step": [0.5, 1.0, 2.0]})
    out = run_study(one, tmp_path / "one", store=False)
    summary = pd.read_csv(tmp_path / "one" / "table.csv")
    assert len(summary) == 3 * 2 and (summary["runs"] == 4).all()
    assert list(summary["network.quantizer.step"]) == [0.5, 0.5, 1.0, 1.0, 2.0, 2.0]
    np.testing.assert_allclose(summary["rmse_mean"], out.summary["rmse_mean"], rtol=1e-12)
    md = (tmp_path / "one" / "table.md").read_text()
    assert "| short | 0.5 | IMFAPC |" in md and "±" in md
    assert r"$\pm$" in (tmp_path / "one" / "table.tex").read_text()
    for metric in ("rmse", "bits"):
        assert (tmp_path / "one" / f"short_{metric}_vs_network_quantizer_step.png").stat().st_size > 5_000
    # A coarser quantizer sends fewer levels: bits per sample cannot grow with the step.
    bits = summary[summary["controller"] == "MFAC"]["bits_mean"].to_numpy()
    assert np.all(np.diff(bits) <= 0) and bits[0] > bits[-1]

    two = Study("two", {"short": base}, entries, tuple(range(3)), metrics=("mae",),
                grid={"network.attack.arrival_prob": [0.5, 0.9], "controller.lam": [10.0, 18.0]})
    run_study(two, tmp_path / "two", store=False)
    assert (tmp_path / "two" / "short_mae_heatmap.png").stat().st_size > 5_000
    assert len(pd.read_csv(tmp_path / "two" / "table.csv")) == 4 * 2


def test_study_without_grid_keeps_its_table_layout(tmp_path):
    doc = {
        "study": {"name": "plain", "seeds": 3, "chunk_seeds": 2},
        "scenarios": {"a": {"preset": "paper", "steps": 150},
                      "b": {"preset": "paper", "steps": 150, "disturbance": True}},
        "controllers": [{"kind": "IMFAPC", "preset": "paper"}, {"kind": "MFAC", "preset": "paper", "scenarios": ["b"]}],
    }
    study = study_from_mapping(doc)
    out = run_study(study, tmp_path)
    assert list(out.summary[["scenario", "controller"]].itertuples(index=False, name=None)) == [
        ("a", "IMFAPC"), ("b", "IMFAPC"), ("b", "MFAC")]
    assert "point" not in out.runs.columns and len(out.runs) == 9
    assert list(out.runs["seed"]) == [0, 1, 2] * 3
    assert (tmp_path / "b_y.png").is_file() and (tmp_path / "table.md").is_file()


def test_grid_axis_checks_its_values():
    with pytest.raises(ConfigurationError, match="distinct"):
        GridAxis("controller.lam", (1.0, 2.0), ("a", "a"))
    with pytest.raises(ConfigurationError, match="dotted"):
        GridAxis("network..step", (1.0,))


def test_cli_progress_bar_over_chunks_is_off_with_quiet(tmp_path, capsys):
    path = write(tmp_path, '[study]\nseeds = 4\nchunk_seeds = 2\n' + SHORT + TWO_CONTROLLERS +
                 '[grid]\n"controller.lam" = [10.0, 18.0]\n')
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    captured = capsys.readouterr()
    assert "4/4" in captured.err and "chunk" in captured.err
    assert "chunks: 4 computed, 0 reused" in captured.out
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--no-figures", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "chunk/s" not in captured.err and "4/4" not in captured.err
    assert "chunks: 0 computed, 4 reused" in captured.out
    assert main(["run", str(path), "--scheduler", "tcp://127.0.0.1:1", "--quiet"]) == 2
    assert "--backend dask" in capsys.readouterr().err


BOUNDED = """
[study]
name = "bounded"
seeds = 3
bounds = { u_min = -4.0, u_max = 4.0, du_max = 1.0 }
[scenarios.short]
preset = "paper"
steps = 150
[[controllers]]
kind = "IMFAPC"
preset = "paper"
u_min = -4.0
u_max = 4.0
label = "saturated"
[[controllers]]
kind = "ConstrainedIMFAPC"
preset = "paper"
u_min = -4.0
u_max = 4.0
du_max = 1.0
"""


def test_study_bounds_add_constraint_metrics_to_every_row(tmp_path):
    from toolbox.controllers import ConstrainedPredictiveLaw
    from toolbox.metrics import constraint_metrics

    study = load_study(write(tmp_path, BOUNDED))
    out = run_study(study, tmp_path / "out", figures=False, progress=False)
    runs = out.runs.set_index("controller")
    for col in ("time_at_bound", "violations", "max_violation", "fallbacks"):
        assert col in out.runs.columns and f"{col}_mean" in out.summary.columns
    qp = runs.loc["ConstrainedIMFAPC"]
    assert (qp["violations"] == 0).all() and qp["fallbacks"].notna().all()
    assert runs.loc["saturated", "fallbacks"].isna().all()
    # the same numbers as measuring the simulation directly against the bounds
    sc = study.scenarios["short"]
    res = toolbox.simulate(sc, IMFAPC.paper(u_min=-4.0, u_max=4.0), seeds=study.seeds)
    direct = constraint_metrics(res.u, u_min=-4.0, u_max=4.0, du_max=1.0)
    np.testing.assert_array_equal(runs.loc["saturated", "violations"].to_numpy(), direct["violations"])
    assert direct["violations"].sum() > 0  # saturation knows nothing of the du bound
    assert isinstance(study.entries[1].controller.law, ConstrainedPredictiveLaw)


def test_bad_study_bounds_fail_before_any_run(tmp_path):
    with pytest.raises(ConfigurationError, match="'umax'"):
        load_study(write(tmp_path, BOUNDED.replace("u_max = 4.0, du_max", "umax = 4.0, du_max")))
    with pytest.raises(ParameterError, match="u_min"):
        load_study(write(tmp_path, BOUNDED.replace("u_min = -4.0, u_max = 4.0, du", "u_min = 5.0, u_max = 4.0, du")))
    with pytest.raises(ConfigurationError, match="time_at_bound"):
        load_study(write(tmp_path, BOUNDED.replace("bounds = {", 'metrics = ["time_at_bound"]\n#')))
