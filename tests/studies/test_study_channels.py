"""A study on a plant with several channels (toolbox/studies/runner.py): a row per
realization and channel and one for all, tables per channel, constraint metrics per input."""

import numpy as np
from channel_parts import Integral, mimo_scenario

import toolbox
from toolbox.studies import Study, StudyEntry
from toolbox.studies.runner import run_study


def test_a_study_on_a_plant_with_channels_has_rows_and_tables_per_channel(tmp_path):
    entries = (StudyEntry(toolbox.controllers.Controller(Integral()), ("m",)),
               StudyEntry(toolbox.controllers.Controller(Integral(k=0.2), label="slow"), ("m",)))
    study = Study(name="mimo", scenarios={"m": mimo_scenario()}, entries=entries, seeds=3, chunk_seeds=2,
                  bounds={"u_min": -1.0, "u_max": 1.0})
    out = run_study(study, tmp_path / "out", figures=False, store=False)
    assert out.runs["channel"].tolist() == ["0", "1", "all"] * 6
    assert out.summary[["controller", "channel"]].values.tolist() == [
        ["Integral", "0"], ["Integral", "1"], ["Integral", "all"], ["slow", "0"], ["slow", "1"], ["slow", "all"]]
    direct = toolbox.simulate(mimo_scenario(), entries[0].controller, seeds=[0, 1, 2])
    first = out.runs[out.runs["controller"] == "Integral"].reset_index(drop=True)
    np.testing.assert_array_equal(first["mae"], direct.metrics()["mae"])
    at_bound = toolbox.metrics.constraint_metrics(direct.u[:, :, 1], u_min=-1.0, u_max=1.0)["time_at_bound"]
    np.testing.assert_array_equal(first[first["channel"] == "1"]["time_at_bound"], at_bound)
    either = ((np.abs(direct.u[:, 1:]) >= 1.0 - 1e-6).any(axis=2)).mean(axis=1)
    np.testing.assert_array_equal(first[first["channel"] == "all"]["time_at_bound"], either)
    assert "| m | Integral | all |" in (tmp_path / "out" / "table.md").read_text()


def test_a_study_measures_each_input_against_its_own_bounds(tmp_path):
    """Bounds one per input (a plant whose inputs have different ranges): input c's rows are
    constraint_metrics of input c against its own pair, the "all" row counts a step at a bound
    when any input is at its own."""
    import pytest

    from toolbox.errors import ParameterError

    lo, hi = (-1.0, -0.3), (1.0, 0.2)
    entries = (StudyEntry(toolbox.controllers.Controller(Integral()), ("m",)),)
    study = Study(name="mimo", scenarios={"m": mimo_scenario()}, entries=entries, seeds=3, chunk_seeds=3,
                  bounds={"u_min": list(lo), "u_max": hi})
    assert study.bounds == {"u_min": lo, "u_max": hi}
    out = run_study(study, None, figures=False, store=False)
    direct = toolbox.simulate(mimo_scenario(), entries[0].controller, seeds=[0, 1, 2])
    for c in (0, 1):
        want = toolbox.metrics.constraint_metrics(direct.u[:, :, c], u_min=lo[c], u_max=hi[c])
        got = out.runs[out.runs["channel"] == str(c)]
        for name in ("time_at_bound", "violations"):
            np.testing.assert_array_equal(got[name], want[name])
    uu = direct.u[:, 1:]
    either = ((uu >= np.array(hi) - 1e-6) | (uu <= np.array(lo) + 1e-6)).any(axis=2).mean(axis=1)
    assert np.any(either > 0)  # the bounds are reached, so the check can fail
    np.testing.assert_array_equal(out.runs[out.runs["channel"] == "all"]["time_at_bound"], either)
    with pytest.raises(ParameterError, match="u_min"):
        Study(name="mimo", scenarios={"m": mimo_scenario()}, entries=entries, seeds=1, bounds={"u_min": (0.0, 2.0),
                                                                                              "u_max": (1.0, 1.0)})
    with pytest.raises(ParameterError, match="bounds"):
        Study(name="mimo", scenarios={"m": mimo_scenario()}, entries=entries, seeds=1, bounds={"u_min": (0.0, 0.0),
                                                                                              "u_max": (1.0, 1.0, 1.0)})
