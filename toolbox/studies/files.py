"""Study files: a study as TOML (see ``comparisons/``)::

    [study]
    name = "attack_rate"          # used for output file names
    description = "..."
    seeds = 20                    # K -> seeds 0 ... K-1, or an explicit list of distinct seeds
    chunk_seeds = 25              # optional: seeds per chunk (default 25)
    metrics = ["mae", "rmse"]     # optional: table/figure metrics (default: all)
    bounds = { u_min = -4.0, u_max = 4.0, du_max = 1.0 }   # optional: input-constraint metrics

    [scenarios.attacked]          # one table block per named scenario
    preset = "paper"              # see toolbox.scenarios.from_mapping

    [[controllers]]               # one table per controller
    kind = "IMFAPC"
    preset = "paper"              # optional; other keys are the law's keywords and receiver
    label = "IMFAPC"              # optional display name (default: the preset's name)
    scenarios = ["attacked"]      # optional subset (default: every scenario)

    [grid]                        # optional: every combination of these values
    "network.attack.arrival_prob" = [0.1, 0.5, 0.9]
    "controller.receiver.scaling" = [
        { kind = "InverseTimeScaling", label = "1/t" },
        { kind = "ConstantScaling", value = 0.5 },
    ]

Grid keys are dotted names of a parameter of the scenario (``network.quantizer.step``,
``steps``, ``disturbance``; a leading ``scenario.`` is allowed) or, after
``controller.``, of every controller of the study (``controller.lam``,
``controller.receiver.scaling``). Values are numbers, strings, or tables with a
``kind`` (built with :func:`toolbox.serialization.from_dict`; an optional ``label`` names
them in tables). Each grid point is made with nested :func:`dataclasses.replace`, so
the classes validate it: a key that names no parameter, an empty grid or a value out
of range fails when the study is built, before anything runs.

``kind`` in ``[[controllers]]`` names a controller preset or a registered control law;
every other ``kind`` is looked up in the registry slot of its table
(:mod:`toolbox.registry`), so a user's own parts, registered in a module given to
``python -m toolbox run --import MODULE``, are named the same way. Nothing in a file
imports or executes code.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..controllers.presets import controller_from_mapping
from ..errors import ConfigurationError
from ..metrics import METRICS
from ..random import normalize_seeds
from ..scenarios import from_mapping as scenario_from_mapping
from ..serialization import value_from_data
from .grid import GridAxis, flatten_grid
from .study import BOUND_METRICS, Study, StudyEntry

__all__ = ["study_from_mapping", "load_study"]

_STUDY_KEYS = {"name", "description", "seeds", "metrics", "chunk_seeds", "bounds"}
_TOP_KEYS = {"study", "scenarios", "controllers", "grid"}


def study_from_mapping(doc: Mapping[str, Any], where: str = "study file") -> Study:
    """Build a :class:`Study` from a parsed TOML document (see the module docs).

    Raises
    ------
    ConfigurationError
        A table or key that is unknown or of the wrong type (``study = 5``,
        ``[controllers]`` as a table instead of ``[[controllers]]``, ...), naming it.
    ParameterError
        A value out of its range.
    """
    if not isinstance(doc, Mapping):
        raise ConfigurationError(f"{where}: expected a TOML document of tables, got {type(doc).__name__}")
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ConfigurationError(f"{where}: unknown table(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    head = doc.get("study", {})
    if not isinstance(head, Mapping):
        raise ConfigurationError(f"{where}: 'study' must be a [study] table, got {head!r}")
    head = dict(head)
    bad = set(head) - _STUDY_KEYS
    if bad:
        raise ConfigurationError(f"{where} [study]: unknown key(s) {sorted(bad)}; allowed: {sorted(_STUDY_KEYS)}")
    for key in ("name", "description"):
        if key in head and not isinstance(head[key], str):
            raise ConfigurationError(f"{where} [study] {key}: expected a string, got {head[key]!r}")
    seeds = head.get("seeds", 10)
    if not isinstance(seeds, int):  # a count is checked by the Study, before its seeds are made
        seeds = tuple(int(s) for s in normalize_seeds(seeds))
    scen_tables = doc.get("scenarios", {})
    if not isinstance(scen_tables, Mapping) or not scen_tables:
        raise ConfigurationError(f"{where}: needs at least one [scenarios.NAME] table")
    for name, table in scen_tables.items():
        if not isinstance(table, Mapping):
            raise ConfigurationError(f"{where}: scenarios.{name} must be a [scenarios.{name}] table, got {table!r}")
    scenarios = {name: scenario_from_mapping(table, where=f"scenarios.{name}") for name, table in scen_tables.items()}
    tables = doc.get("controllers", [])
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise ConfigurationError(f"{where}: controllers must be an array of tables, one [[controllers]] per "
                                 f"controller, got {tables!r}")
    entries = []
    for i, table in enumerate(tables):
        table = dict(table)
        names = table.pop("scenarios", tuple(scenarios))
        if not isinstance(names, (list, tuple)):
            raise ConfigurationError(f"{where}: controllers[{i}].scenarios must be a list of scenario names, "
                                     f"got {names!r}")
        entries.append(StudyEntry(controller_from_mapping(table, where=f"controllers[{i}]"), tuple(names)))
    grid = ()
    if "grid" in doc:
        table = doc["grid"]
        if not isinstance(table, Mapping) or not table:
            raise ConfigurationError(f"{where} [grid]: empty; give at least one 'dotted.key = [values]'")
        grid = tuple(GridAxis.from_data(k, v) for k, v in flatten_grid(table).items())
    return Study(
        name=str(head.get("name", "study")),
        scenarios=scenarios,
        entries=tuple(entries),
        seeds=seeds,
        description=str(head.get("description", "")),
        metrics=head.get("metrics", tuple(METRICS) + (tuple(BOUND_METRICS) if head.get("bounds") else ())),
        grid=grid,
        chunk_seeds=head.get("chunk_seeds", 25),
        bounds=_bounds_from_data(head.get("bounds", {}), where),
    )


def _bounds_from_data(table: Any, where: str) -> dict:
    if not isinstance(table, Mapping):
        raise ConfigurationError(f"{where} [study] bounds: expected a table like {{ u_min = -4.0, u_max = 4.0 }}")
    return {k: value_from_data(v, f"study.bounds.{k}") for k, v in table.items()}


def load_study(path: str | Path) -> Study:
    """Read a study TOML file (the study's name defaults to the file's stem)."""
    path = Path(path)
    doc = read_toml(path)
    head = doc.setdefault("study", {})  # a file without a [study] table is named after the file too
    if isinstance(head, dict):
        head.setdefault("name", path.stem)
    return study_from_mapping(doc, where=str(path))


def read_toml(path: Path) -> dict:
    """Parse a TOML file, turning every way it can fail into a ConfigurationError naming the file."""
    if path.is_dir():
        raise ConfigurationError(f"{path}: is a folder, not a study file")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise ConfigurationError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigurationError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"{path}: not a TOML text file (not UTF-8 at byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None
