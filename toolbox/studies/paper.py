"""The paper's Section 4 in one call: both scenarios, Tables 1–2 and Figures 2–10.

Rows: the paper's two methods (IMFAPC, QDDMFAPC) on the attacked, quantized
network, and MFAC and MFAPC on an ideal network (no attack, no quantizer), which
shows what the network costs. Every controller meets the same attack and
disturbance realization for a given seed. The paper's own figure ("mean
tracking error", not defined in the paper) sits in a column of its own beside our
``mean_error`` (the signed mean of e, our reading), never in place of it.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC
from ..errors import TheoremConditionWarning
from ..metrics import summarize
from ..plotting import legend_outside, new_figure, plot_arrivals, save_figure
from ..results import Results
from ..scenarios import ideal, paper
from ..simulate import check_run_size, simulate
from .folders import output_folder
from .tables import interval_table, to_markdown, write_tables

__all__ = ["PAPER_REPORTED", "ReproduceOutput", "paper_runs", "reproduce"]

log = logging.getLogger(__name__)

#: Tables 1–2 of the paper: "mean tracking error" as printed.
PAPER_REPORTED = {
    "table1": {"IMFAPC": 0.0002, "QDDMFAPC": 0.0025},
    "table2": {"IMFAPC": 0.0004, "QDDMFAPC": 0.0016},
}

#: The paper's own column, marked: it holds another metric than the columns beside it.
_PAPER_COLUMN = "paper: mean tracking error †"
_PAPER_NOTE = ("† The paper's printed figure for its 'mean tracking error', which it does not define: not the same "
               "metric as our columns (mean_error is the signed mean of e = y* - y over the run; mae its mean "
               "absolute value), so the two are not comparable digit for digit.")

_CAPTIONS = {
    "table1": "Table 1 (paper Section 4.1, no disturbance)",
    "table2": "Table 2 (paper Section 4.2, with disturbance)",
}


@dataclasses.dataclass
class ReproduceOutput:
    """Tables (Markdown text by name), summaries (DataFrames by name), per-run metrics,
    the simulation results by table and row, and the files written."""

    tables: dict[str, str]
    summaries: dict[str, pd.DataFrame]
    runs: pd.DataFrame
    results: dict[str, dict[str, object]]
    files: list[Path]


def paper_runs(disturbance: bool, seeds) -> dict[str, Results]:
    """Simulate the four rows of one of the paper's tables; returns ``{label: Results}``."""
    scenario = paper(disturbance=disturbance)
    with warnings.catch_warnings():
        # The paper's mu = 1e-4 < eta^2/16 breaks Theorem 2's condition; reproduce() reports
        # that once in the table notes instead of warning per controller.
        warnings.simplefilter("ignore", TheoremConditionWarning)
        rows = (
            (scenario, IMFAPC.paper()),
            (scenario, QDDMFAPC.paper()),
            (ideal(scenario), MFAC.paper(label="MFAC (ideal network)")),
            (ideal(scenario), MFAPC.paper(label="MFAPC (ideal network)")),
        )
    return {ctrl.label: simulate(scen, ctrl, seeds=seeds) for scen, ctrl in rows}


def reproduce(out_dir="results/paper", seeds: int = 100, figure_seed: int = 0) -> ReproduceOutput:
    """Run both scenarios for ``seeds`` realizations; write tables and figures to ``out_dir``.

    Writes ``table1.md``, ``table1.csv``, ``table1.tex`` (and the same for table2),
    ``runs.csv`` (one row per realization) and ``fig02.png`` ... ``fig10.png``
    drawn from the realization with seed ``figure_seed``.
    """
    out = output_folder(out_dir)  # a file or read-only folder fails now, not after the runs
    check_run_size(paper().steps, int(seeds), seeds_name="seeds")  # before the seeds are made
    seed_list = np.arange(seeds)
    if figure_seed not in seed_list:
        seed_list = np.append(seed_list, figure_seed)
    fig_index = int(np.flatnonzero(seed_list == figure_seed)[0])
    tables, summaries, frames, results, files = {}, {}, [], {}, []
    for name, disturbance in (("table1", False), ("table2", True)):
        log.info("reproduce: %s (%d seeds)", name, seeds)
        runs = paper_runs(disturbance, seed_list)
        results[name] = runs
        table = pd.concat([r.metrics() for r in runs.values()], ignore_index=True)
        table = table[table["seed"] < seeds] if figure_seed >= seeds else table
        table.insert(0, "table", name)
        frames.append(table)
        summary = summarize(table, by=("controller",))
        summary.insert(1, "paper_mean_tracking_error", summary["controller"].map(PAPER_REPORTED[name]))
        display = interval_table(summary, ("controller",), extra=("paper_mean_tracking_error",))
        display = display.rename(columns={"paper_mean_tracking_error": _PAPER_COLUMN})
        display[_PAPER_COLUMN] = display[_PAPER_COLUMN].map(lambda v: "" if pd.isna(v) else f"{v:g}")
        caption = (
            f"{_CAPTIONS[name]}: mean ± 95 % interval over {seeds} seeds. 'mean_error' is the signed mean of "
            "e = y* - y, our reading of the paper's undefined 'mean tracking error', which is shown in its own column. "
            "The paper's mu = 1e-4 breaks Theorem 2's condition mu > eta^2/16."
        )
        files += write_tables(summary, display, out, name, caption=caption, notes=(_PAPER_NOTE,)).values()
        tables[name] = to_markdown(display, notes=(_PAPER_NOTE,))
        summaries[name] = summary
    runs_all = pd.concat(frames, ignore_index=True)
    out.mkdir(parents=True, exist_ok=True)
    runs_all.to_csv(out / "runs.csv", index=False)
    files.append(out / "runs.csv")
    files += paper_figures(results, fig_index, out)
    return ReproduceOutput(tables, summaries, runs_all, results, files)


def paper_figures(results: dict, index: int, out: Path) -> list[Path]:
    """Figures 2–10 of the paper from realization ``index`` of each table's runs."""
    paths = []
    numbers = {"table1": (2, 3, 4, 5), "table2": (7, 8, 9, 10)}
    compared = ("IMFAPC", "QDDMFAPC")
    for name, (f_attack, f_output, f_input, f_error) in numbers.items():
        runs = results[name]
        first = runs["IMFAPC"]
        seed = int(first.seeds[index])
        where = "with disturbance" if name == "table2" else "without disturbance"
        if name == "table2":
            fig, (ax,) = new_figure(1, 2.6)
            ax.plot(first.t, first.d[index], lw=1.0)
            ax.set(xlabel="time step t", ylabel="d(t)", title=f"Fig. 6: disturbance (seed {seed})")
            paths.append(save_figure(fig, out / "fig06.png"))
        fig, (ax,) = new_figure(1, 2.6)
        plot_arrivals(ax, first.t, first.h[index])
        ax.set(xlabel="time step t", title=f"Fig. {f_attack}: DoS attacks {where} (seed {seed})")
        paths.append(save_figure(fig, out / f"fig{f_attack:02d}.png"))

        fig, axes = new_figure(len(compared), 2.8)
        for ax, label in zip(axes, compared):
            r = runs[label]
            ax.plot(r.t, r.y_star[index], "k--", lw=1.0, label="y*")
            ax.plot(r.t, r.y[index], lw=1.0, label="y")
            received = "y_c (hold-last compensation)" if label == "IMFAPC" else "y_DoS = h·y (zero on loss)"
            ax.plot(r.t, r.y_compensated[index], lw=0.8, alpha=0.8, label=received)
            ax.set_ylabel("output y")
            ax.set_title(label, fontsize="medium", loc="left")
            legend_outside(ax)
        fig.suptitle(f"Fig. {f_output}: output tracking {where} (seed {seed})")
        axes[-1].set_xlabel("time step t")
        paths.append(save_figure(fig, out / f"fig{f_output:02d}.png"))

        for number, signal, ylabel in ((f_input, "u", "u(t)"), (f_error, "error", "e(t) = y*(t) - y(t)")):
            fig, (ax,) = new_figure(1, 3.0)
            for label in compared:
                r = runs[label]
                data = r.error if signal == "error" else r.u
                ax.plot(r.t, data[index], lw=0.9, label=label)
            what = "control input" if signal == "u" else "tracking error"
            ax.set(xlabel="time step t", ylabel=ylabel, title=f"Fig. {number}: {what} {where} (seed {seed})")
            legend_outside(ax)
            paths.append(save_figure(fig, out / f"fig{number:02d}.png"))
    return paths
