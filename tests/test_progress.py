"""progress= on simulate, compare and run_study: off by default, a tqdm bar or a plain line per 10 %."""

import dataclasses
import io
import re

import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ParameterError
from toolbox.progress import Progress, progress_mode
from toolbox.studies import study_from_mapping
from toolbox.studies.runner import run_study


@pytest.fixture(scope="module")
def scenario():
    return dataclasses.replace(toolbox.scenarios.paper(), steps=200)


def _lines(err, prefix):
    """The plain progress lines (tqdm's redraws, split at their carriage returns, are not)."""
    return [line for line in err.splitlines() if re.match(rf"{prefix}: +\d+ % \(", line)]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_true_is_a_bar_on_a_terminal_and_lines_elsewhere():
    assert progress_mode(True, _Terminal()) == "bar"
    assert progress_mode(True, io.StringIO()) == "lines"
    assert progress_mode(False) is None and progress_mode("lines") == "lines" and progress_mode("bar") == "bar"
    for bad in ("yes", 1, 0.5):
        with pytest.raises(ParameterError, match="progress"):
            progress_mode(bad)


def test_simulate_is_quiet_by_default_and_the_same_with_progress(scenario, capsys):
    quiet = toolbox.simulate(scenario, MFAC.paper(), seeds=2)
    assert capsys.readouterr().err == ""
    shown = toolbox.simulate(scenario, MFAC.paper(), seeds=2, progress="lines")
    err = capsys.readouterr().err
    lines = _lines(err, "MFAC")
    assert len(lines) == 10 and "\r" not in err
    assert lines[0].startswith("MFAC:  10 % (20/200 steps") and lines[-1].startswith("MFAC: 100 % (200/200 steps")
    np.testing.assert_array_equal(quiet.y, shown.y)
    np.testing.assert_array_equal(quiet.u, shown.u)


def test_simulate_true_without_a_terminal_writes_lines(scenario, capsys):
    toolbox.simulate(scenario, MFAC.paper(), seeds=1, progress=True)  # captured stderr is no terminal
    assert len(_lines(capsys.readouterr().err, "MFAC")) == 10


def test_simulate_bar_is_tqdm(scenario, capsys):
    toolbox.simulate(scenario, MFAC.paper(), seeds=1, progress="bar")
    err = capsys.readouterr().err
    assert "\r" in err and "200/200" in err and not _lines(err, "MFAC")


def test_a_run_that_diverges_early_still_ends_at_100_percent(capsys):
    scenario = dataclasses.replace(toolbox.scenarios.paper(), steps=300, divergence_bound=1e-3)
    res = toolbox.simulate(scenario, MFAC.paper(), seeds=1, progress="lines")
    assert res.diverged.all()
    assert _lines(capsys.readouterr().err, "MFAC")[-1].startswith("MFAC: 100 % (300/300 steps")


def test_compare_counts_the_steps_of_every_controller(scenario, capsys):
    toolbox.compare(scenario, [MFAC.paper(), IMFAPC.paper()], seeds=1, progress="lines")
    lines = _lines(capsys.readouterr().err, "compare")
    assert len(lines) == 10 and lines[4].startswith("compare:  50 % (200/400 steps")
    toolbox.compare(scenario, [MFAC.paper()], seeds=1)
    assert capsys.readouterr().err == ""


def _study(seeds=10):
    return study_from_mapping({"study": {"name": "p", "seeds": seeds, "chunk_seeds": 1},
                               "scenarios": {"a": {"preset": "paper", "steps": 30}},
                               "controllers": [{"kind": "MFAC", "preset": "paper"}]})


def test_run_study_lines_per_chunk_tenth_and_reused_chunks_said_at_once(tmp_path, capsys):
    run_study(_study(), tmp_path, figures=False, progress="lines")
    lines = _lines(capsys.readouterr().err, "p")
    assert len(lines) == 10 and lines[-1].startswith("p: 100 % (10/10 chunks")
    run_study(_study(), tmp_path, figures=False, progress="lines")  # every chunk from the store
    assert [line.split(" (")[0] for line in _lines(capsys.readouterr().err, "p")] == ["p: 100 %"]
    run_study(_study(), tmp_path, figures=False)
    assert capsys.readouterr().err == ""


def test_bad_progress_values_are_refused_before_running(scenario, tmp_path):
    with pytest.raises(ParameterError, match="progress"):
        toolbox.simulate(scenario, MFAC.paper(), progress="loud")
    with pytest.raises(ParameterError, match="progress"):
        toolbox.compare(scenario, [MFAC.paper()], progress=2)
    with pytest.raises(ParameterError, match="progress"):
        run_study(_study(), tmp_path / "x", progress="loud")
    assert not (tmp_path / "x" / "store").exists()


def test_progress_with_fewer_units_than_tenths():
    stream = io.StringIO()
    import sys

    old, sys.stderr = sys.stderr, stream
    try:
        with Progress(3, "lines", desc="few", unit="chunk") as bar:
            for _ in range(3):
                bar.update()
    finally:
        sys.stderr = old
    assert [line.split(" (")[0] for line in stream.getvalue().splitlines()] == ["few:  33 %", "few:  66 %",
                                                                               "few: 100 %"]
