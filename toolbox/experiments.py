"""Studies: scenarios × controllers × seeds, from Python or a TOML file.

A study file (see ``comparisons/``)::

    [study]
    name = "model_based"          # used for output file names
    description = "..."
    seeds = 20                    # K -> seeds 0 ... K-1, or an explicit list

    [scenarios.attacked]          # one table per named scenario
    preset = "paper"              # see toolbox.scenarios.from_mapping

    [[controllers]]               # one table per controller
    kind = "IMFAPC"
    preset = "paper"              # optional; other keys are the class's keywords
    label = "IMFAPC"              # optional display name (default: the class label)
    scenarios = ["attacked"]      # optional subset (default: every scenario)

Running it writes ``table.md``, ``table.tex``, ``table.csv`` (summary: mean and
95 % interval of every metric per scenario and controller), ``runs.csv`` (one row
per realization) and per-scenario figures to the output folder.
"""

from __future__ import annotations

import dataclasses
import logging
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

from .config import controller_from_mapping
from .controllers.base import Controller
from .errors import ConfigurationError
from .metrics import METRICS, summarize
from .random import normalize_seeds
from .report import interval_table, plot_signal_comparison, save_figure, write_tables
from .scenario import Scenario
from .scenarios import from_mapping as scenario_from_mapping
from .simulate import simulate

__all__ = ["StudyEntry", "Study", "StudyOutput", "load_study", "run_study"]

log = logging.getLogger(__name__)

_STUDY_KEYS = {"name", "description", "seeds", "metrics"}
_TOP_KEYS = {"study", "scenarios", "controllers"}


@dataclasses.dataclass(frozen=True)
class StudyEntry:
    """One controller of a study, with its display label and the scenarios it runs on."""

    controller: Controller
    label: str
    scenarios: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Study:
    """A comparison: every entry on each of its scenarios, for every seed."""

    name: str
    scenarios: Mapping[str, Scenario]
    entries: tuple[StudyEntry, ...]
    seeds: tuple[int, ...]
    description: str = ""
    metrics: tuple[str, ...] = tuple(METRICS)

    def __post_init__(self):
        if not self.scenarios:
            raise ConfigurationError("study: no scenarios")
        if not self.entries:
            raise ConfigurationError("study: no controllers")
        for entry in self.entries:
            for s in entry.scenarios:
                if s not in self.scenarios:
                    raise ConfigurationError(
                        f"controller {entry.label!r}: unknown scenario {s!r}; allowed: {', '.join(self.scenarios)}"
                    )
        unknown = [m for m in self.metrics if m not in METRICS]
        if unknown:
            raise ConfigurationError(f"study.metrics: unknown {unknown}; allowed: {', '.join(METRICS)}")


@dataclasses.dataclass
class StudyOutput:
    """What a study produced: per-run metrics, the summary, and the files written."""

    runs: pd.DataFrame
    summary: pd.DataFrame
    display: pd.DataFrame
    files: list[Path]


def study_from_mapping(doc: Mapping[str, Any], where: str = "study file") -> Study:
    """Build a :class:`Study` from a parsed TOML document (see the module docs)."""
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ConfigurationError(f"{where}: unknown table(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    head = dict(doc.get("study", {}))
    bad = set(head) - _STUDY_KEYS
    if bad:
        raise ConfigurationError(f"{where} [study]: unknown key(s) {sorted(bad)}; allowed: {sorted(_STUDY_KEYS)}")
    seeds = head.get("seeds", 10)
    seeds = range(seeds) if isinstance(seeds, int) and not isinstance(seeds, bool) else seeds
    seeds = tuple(int(s) for s in normalize_seeds(seeds))
    scen_tables = doc.get("scenarios", {})
    if not isinstance(scen_tables, Mapping) or not scen_tables:
        raise ConfigurationError(f"{where}: needs at least one [scenarios.NAME] table")
    scenarios = {name: scenario_from_mapping(table, where=f"scenarios.{name}") for name, table in scen_tables.items()}
    entries = []
    for i, table in enumerate(doc.get("controllers", [])):
        table = dict(table)
        label = table.pop("label", None)
        names = tuple(table.pop("scenarios", tuple(scenarios)))
        ctrl = controller_from_mapping(table, where=f"controllers[{i}]")
        entries.append(StudyEntry(ctrl, label or ctrl.name, names))
    return Study(
        name=str(head.get("name", "study")),
        scenarios=scenarios,
        entries=tuple(entries),
        seeds=seeds,
        description=str(head.get("description", "")),
        metrics=tuple(head.get("metrics", METRICS)),
    )


def load_study(path) -> Study:
    """Read a study TOML file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None
    head = doc.get("study", {})
    if isinstance(head, dict):
        head.setdefault("name", path.stem)
    return study_from_mapping(doc, where=str(path))


def run_study(study: Study, out_dir=None, *, figures: bool = True) -> StudyOutput:
    """Run every entry on its scenarios for all seeds and write tables (and figures).

    Parameters
    ----------
    study : Study
    out_dir : path, optional
        Where to write; ``None`` writes nothing.
    figures : bool
        Also write, per scenario, output/input/error figures of the first seed.
    """
    frames, by_scenario = [], {}
    for sname, scenario in study.scenarios.items():
        for entry in study.entries:
            if sname not in entry.scenarios:
                continue
            log.info("study %s: %s on %s, %d seeds", study.name, entry.label, sname, len(study.seeds))
            res = simulate(scenario, entry.controller, seeds=study.seeds)
            res.controller = entry.label
            table = res.metrics()
            table.insert(0, "scenario", sname)
            frames.append(table)
            by_scenario.setdefault(sname, []).append(res)
    runs = pd.concat(frames, ignore_index=True)
    summary = summarize(runs, by=("scenario", "controller"), metrics=study.metrics)
    display = interval_table(summary, ("scenario", "controller"), study.metrics)
    files: list[Path] = []
    if out_dir is not None:
        out = Path(out_dir)
        caption = f"{study.name}: mean ± 95 % interval over {len(study.seeds)} seeds"
        files += write_tables(summary, display, out, "table", caption=caption).values()
        runs_path = out / "runs.csv"
        runs.to_csv(runs_path, index=False)
        files.append(runs_path)
        if figures:
            files += _study_figures(by_scenario, out)
    return StudyOutput(runs, summary, display, files)


def _study_figures(by_scenario: Mapping[str, Sequence], out: Path) -> list[Path]:
    paths = []
    for sname, results in by_scenario.items():
        for signal, kwargs in (("y", dict(reference=True, ylabel="output y")), ("u", {}),
                               ("error", dict(ylabel="tracking error e = y* - y"))):
            fig = plot_signal_comparison(results, signal, title=f"{sname}: {signal}", **kwargs)
            paths.append(save_figure(fig, out / f"{sname}_{signal}.png"))
    return paths
