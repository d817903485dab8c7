"""The paper's reproduction without reproducing the paper (toolbox/studies/paper.py): the
tables, the runs and Figures 2-10 of the paper's two scenarios cut to 40 steps (the plant
sampled every 0.5 time units), the figures kept in memory instead of written. What each
figure draws and how (its size, the width, style and transparency of each line, its
legend, its time axis), which seeds the tables count when the figure seed is just past
them, and what the reproduction logs.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

import toolbox.scenarios
import toolbox.studies.paper as paper_study
from toolbox.plants import PaperPlant

STEPS = 40
_REAL_PAPER = toolbox.scenarios.paper


@dataclasses.dataclass(frozen=True)
class _HalfStepPaperPlant(PaperPlant):
    """The paper's plant sampled every 0.5 time units, so that its time grid t = k / 2 differs
    from the step index k (the figures must draw against t)."""

    @property
    def sample_time(self):
        return 0.5


def _short_paper(disturbance=False):
    return dataclasses.replace(_REAL_PAPER(disturbance=disturbance), steps=STEPS, plant=_HalfStepPaperPlant())


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def reproduced(tmp_path, monkeypatch):
    """One reproduction of the paper's scenarios cut to 40 steps, seeds 0 and 1 and the figure seed
    2; returns its output, the figures by file name (recorded, not written) and the log records.
    Each test runs its own (a shared one would be run inside the first test alone)."""
    saved, handler = [], _Records()
    logger = logging.getLogger("toolbox.studies.paper")
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    monkeypatch.setattr(paper_study, "paper", _short_paper)
    monkeypatch.setattr(paper_study, "save_figure", lambda fig, path: saved.append((fig, path)) or path)
    try:
        out = paper_study.reproduce(tmp_path / "o", seeds=2, figure_seed=2)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    return out, {path.name: fig for fig, path in saved}, handler.records


def _style(line):
    return line.get_label(), line.get_linewidth(), line.get_linestyle(), line.get_alpha()


def test_each_figure_has_its_size_lines_and_legend(reproduced):
    """Figures 2 and 6-7 are one short panel (7.5 x 2.6 in), 3 and 8 two panels of 2.8 in, 4-5 and
    9-10 one panel of 3 in; y* dashed black at width 1, y at 1, the received output at 0.8 and
    alpha 0.8, the inputs and errors at 0.9, the disturbance at 1; every panel but Fig. 6 has a
    legend; a method's panel is titled on the left in the medium font."""
    _, figs, _ = reproduced
    sizes = {"fig02.png": 2.6, "fig03.png": 5.6, "fig04.png": 3.0, "fig05.png": 3.0, "fig06.png": 2.6,
             "fig07.png": 2.6, "fig08.png": 5.6, "fig09.png": 3.0, "fig10.png": 3.0}
    assert sorted(figs) == sorted(sizes)
    for name, height in sizes.items():
        np.testing.assert_allclose(figs[name].get_size_inches(), [7.5, height], rtol=1e-12, err_msg=name)
    for name in ("fig03.png", "fig08.png"):
        for ax, received in zip(figs[name].axes, ("y_c (hold-last compensation)", "y_DoS = h·y (zero on loss)")):
            assert [_style(ln) for ln in ax.get_lines()] == [("y*", 1.0, "--", None), ("y", 1.0, "-", None),
                                                             (received, 0.8, "-", 0.8)]
            assert ax.get_lines()[0].get_color() == "k"
            assert ax.get_legend() is not None
            assert ax._left_title.get_fontsize() == pytest.approx(ax.title.get_fontsize() * 10 / 12)
    for name in ("fig04.png", "fig05.png", "fig09.png", "fig10.png"):
        (ax,) = figs[name].axes
        assert [_style(ln) for ln in ax.get_lines()] == [("IMFAPC", 0.9, "-", None), ("QDDMFAPC", 0.9, "-", None)]
        assert ax.get_legend() is not None and ax.get_xlabel() == "time step t"
    (ax,) = figs["fig06.png"].axes
    assert [ln.get_linewidth() for ln in ax.get_lines()] == [1.0] and ax.get_legend() is None
    for name in ("fig02.png", "fig07.png"):
        (ax,) = figs[name].axes
        assert ax.get_xlabel() == "time step t" and ax.get_legend() is not None


def test_the_figures_draw_time_on_the_x_axis(reproduced):
    """Every line is drawn against the results' time t = k dt (here dt = 0.5), not the step index k:
    the arrival rate, the disturbance, the outputs, the inputs and errors."""
    out, figs, _ = reproduced
    t = out.results["table1"]["IMFAPC"].t
    np.testing.assert_array_equal(t, 0.5 * np.arange(STEPS + 1))
    for name, fig in figs.items():
        for ax in fig.axes:
            for ln in ax.get_lines():
                if ln.get_label().startswith("mean "):  # the arrival rate's mean, a horizontal line
                    continue
                np.testing.assert_array_equal(ln.get_xdata(), t, err_msg=f"{name}: {ln.get_label()}")


def test_a_figure_seed_just_past_the_table_s_seeds_is_left_out_of_the_tables(reproduced):
    """seeds = 2 and figure_seed = 2: the seed is run for the figures (the third realization) but
    the tables and runs count the seeds 0 and 1 only."""
    out, figs, _ = reproduced
    for name in ("table1", "table2"):
        assert list(out.results[name]["IMFAPC"].seeds) == [0, 1, 2]
        assert (out.summaries[name]["runs"] == 2).all()
    assert sorted(out.runs["seed"].unique()) == [0, 1] and len(out.runs) == 2 * 4 * 2
    assert figs["fig02.png"].axes[0].get_title() == "Fig. 2: DoS attacks without disturbance (seed 2)"
    ys = figs["fig03.png"].axes[0].get_lines()[1].get_ydata()
    np.testing.assert_array_equal(ys, out.results["table1"]["IMFAPC"].y[2])


def test_the_reproduction_logs_each_table_with_its_seeds(reproduced):
    """One INFO line per table, naming it and the number of seeds it counts (the figure seed
    past them not counted)."""
    _, _, records = reproduced
    assert [r.getMessage() for r in records] == ["reproduce: table1 (2 seeds)", "reproduce: table2 (2 seeds)"]
    assert [r.levelno for r in records] == [logging.INFO, logging.INFO]


def test_by_default_the_reproduction_writes_to_results_paper_with_100_seeds(tmp_path, monkeypatch):
    """reproduce() without arguments: the folder results/paper under the working directory, 100
    seeds in the tables (400 runs per table), the figures drawn from seed 0."""
    saved = []
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(paper_study, "paper", _short_paper)
    monkeypatch.setattr(paper_study, "save_figure", lambda fig, path: saved.append((fig, path)) or path)
    out = paper_study.reproduce()
    assert out.files[0] == paper_study.Path("results/paper/table1.md")
    assert (tmp_path / "results" / "paper" / "runs.csv").is_file()
    assert len(out.runs) == 2 * 4 * 100 and list(out.results["table1"]["IMFAPC"].seeds) == list(range(100))
    assert saved[0][0].axes[0].get_title() == "Fig. 2: DoS attacks without disturbance (seed 0)"
