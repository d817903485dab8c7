"""Studies: scenarios × controllers × a parameter grid × seeds, from Python or TOML.

A study file (see ``comparisons/``)::

    [study]
    name = "attack_rate"          # used for output file names
    description = "..."
    seeds = 20                    # K -> seeds 0 ... K-1, or an explicit list
    chunk_seeds = 25              # optional: seeds per chunk (default 25)
    metrics = ["mae", "rmse"]     # optional: table/figure metrics (default: all)
    bounds = { u_min = -4.0, u_max = 4.0, du_max = 1.0 }   # optional: input-constraint metrics

    [scenarios.attacked]          # one table block per named scenario
    preset = "paper"              # see toolbox.scenarios.from_mapping

    [[controllers]]               # one table per controller
    kind = "IMFAPC"
    preset = "paper"              # optional; other keys are the class's keywords
    label = "IMFAPC"              # optional display name (default: the class label)
    scenarios = ["attacked"]      # optional subset (default: every scenario)

    [grid]                        # optional: every combination of these values
    "network.attack.success_prob" = [0.1, 0.5, 0.9]
    "controller.receiver.scaling" = [
        { kind = "InverseTimeScaling", label = "1/t" },
        { kind = "ConstantScaling", value = 0.5 },
    ]

Grid keys are dotted names of a parameter of the scenario (``network.quantizer.step``,
``steps``, ``disturbance``; a leading ``scenario.`` is allowed) or, after
``controller.``, of every controller of the study (``controller.lam``,
``controller.receiver.scaling``). Values are numbers, strings, or tables with a
``kind`` (built with :func:`toolbox.config.from_dict`; an optional ``label`` names
them in tables). Each grid point is made with nested :func:`dataclasses.replace`, so
the classes validate it: a key that names no parameter, an empty grid or a value out
of range fails when the study is built, before anything runs.

Work is split into chunks: one scenario at one grid point for one block of
``chunk_seeds`` seeds, every controller of that scenario simulated on the whole
block at once (the data-driven laws are vectorized over it). A chunk is a pure
function of its configuration and seeds, so it gives the same rows on every
backend (:mod:`toolbox.backends`), and finished chunks are kept in a results store
(:mod:`toolbox.store`) from which a rerun after a crash resumes.

With ``bounds`` every controller is also measured against those input bounds (the
study's, not the controller's, so unconstrained rows show what ignoring them costs):
``time_at_bound``, ``violations``, ``max_violation``
(:mod:`toolbox.constraint_metrics`) and ``qp_fallbacks`` (steps at which a QP
controller fell back; NaN for controllers without a QP).

Running a study writes ``table.md``, ``table.tex``, ``table.csv`` (mean and 95 %
interval of every metric per scenario, grid point and controller), ``runs.csv``
(one row per realization) and figures: without a grid, output/input/error of the
first seed per scenario; with a one-key grid, each metric against the swept value
with interval bands; with a two-key grid, heat maps (:mod:`toolbox.sweep_plots`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import logging
import numbers
import tomllib
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from .backends import run_tasks
from .config import controller_from_mapping, to_dict, value_from_data
from .controllers.base import Controller
from .constraint_metrics import CONSTRAINT_METRICS, constraint_metrics
from .errors import ConfigurationError, ParameterError
from .metrics import METRICS, summarize
from .random import normalize_seeds
from .report import interval_table, plot_signal_comparison, save_figure, write_tables
from .scenario import Scenario
from .scenarios import from_mapping as scenario_from_mapping
from .simulate import simulate
from .validation import check_int, set_field

__all__ = [
    "GridAxis",
    "StudyEntry",
    "Study",
    "Chunk",
    "StudyOutput",
    "study_from_mapping",
    "load_study",
    "run_chunk",
    "run_study",
]

log = logging.getLogger(__name__)

_STUDY_KEYS = {"name", "description", "seeds", "metrics", "chunk_seeds", "bounds"}
_BOUND_KEYS = ("u_min", "u_max", "du_max", "tol")
#: Columns added to every row when a study has ``bounds``.
BOUND_METRICS = {**CONSTRAINT_METRICS, "qp_fallbacks": "steps at which a QP controller applied a fallback (NaN: no QP)"}
_TOP_KEYS = {"study", "scenarios", "controllers", "grid"}
_CONTROLLER_PREFIX = "controller."
_SCENARIO_PREFIX = "scenario."


# -- the grid -------------------------------------------------------------------------------
def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _label(value) -> str:
    if _is_number(value):
        return format(value, "g")
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        data = to_dict(value)
        kind = data.pop("kind")
        args = ", ".join(f"{k}={format(v, 'g') if _is_number(v) else v}" for k, v in data.items())
        return f"{kind}({args})"
    return str(value)


@dataclasses.dataclass(frozen=True)
class GridAxis:
    """One swept parameter: its dotted key, its values and their display labels.

    Parameters
    ----------
    key : str
        Dotted parameter name (see the module docs).
    values : sequence
        The values, in order; configuration objects are allowed.
    labels : sequence of str, optional
        Display names (default: numbers as ``%g``, objects as ``Kind(field=value)``).
    """

    key: str
    values: tuple
    labels: tuple[str, ...] = ()

    def __post_init__(self):
        if not isinstance(self.key, str) or not self.key or any(not p for p in self.key.split(".")):
            raise ConfigurationError(f"grid: invalid key {self.key!r}; expected a dotted parameter name")
        values = tuple(self.values) if isinstance(self.values, (list, tuple)) else None
        if not values:
            raise ConfigurationError(f"grid key {self.key!r}: needs a non-empty list of values, got {self.values!r}")
        labels = tuple(self.labels) or tuple(_label(v) for v in values)
        if len(labels) != len(values) or len(set(labels)) != len(labels):
            raise ConfigurationError(f"grid key {self.key!r}: labels {labels} must be distinct, one per value")
        set_field(self, "values", values)
        set_field(self, "labels", tuple(str(s) for s in labels))

    @property
    def numeric(self) -> bool:
        """True if every value is a real number (plotted on a numeric axis)."""
        return all(_is_number(v) for v in self.values)

    @classmethod
    def from_data(cls, key: str, values) -> "GridAxis":
        """An axis from TOML data: tables with a ``kind`` (and an optional ``label``) are built."""
        if not isinstance(values, list):
            raise ConfigurationError(f"grid key {key!r}: expected a list of values, got {values!r}")
        built, labels = [], []
        for i, v in enumerate(values):
            label = None
            if isinstance(v, Mapping):
                v = dict(v)
                label = v.pop("label", None)
            value = value_from_data(v, f"grid.{key}[{i}]")
            if isinstance(value, Mapping):
                raise ConfigurationError(f"grid.{key}[{i}]: a table value needs a 'kind' key, got {v!r}")
            built.append(value)
            labels.append(_label(value) if label is None else str(label))
        return cls(key, tuple(built), tuple(labels))


def _flatten_grid(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    # TOML turns unquoted dotted keys into nested tables: undo that.
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and "kind" not in value:
            if not value:
                raise ConfigurationError(f"grid key {name!r}: empty table")
            out.update(_flatten_grid(value, f"{name}."))
        else:
            out[name] = value
    return out


def _replace_path(obj, parts: Sequence[str], value, key: str, where: str):
    """``obj`` with the field at ``parts`` set to ``value`` (nested ``dataclasses.replace``)."""
    name = parts[0]
    fields = {f.name for f in dataclasses.fields(obj) if f.init} if dataclasses.is_dataclass(obj) else set()
    if name not in fields:
        allowed = ", ".join(sorted(fields)) or "(none: it has no parameters)"
        raise ConfigurationError(
            f"grid key {key!r}: {type(obj).__name__} of {where} has no parameter {name!r}; allowed: {allowed}"
        )
    if len(parts) > 1:
        value = _replace_path(getattr(obj, name), parts[1:], value, key, where)
    try:
        return dataclasses.replace(obj, **{name: value})
    except ParameterError as exc:
        pname = key if exc.name in (name, parts[-1]) else f"{key} ({exc.name})"
        raise ParameterError(pname, exc.value, exc.allowed) from None
    except TypeError as exc:
        raise ConfigurationError(f"grid key {key!r} = {value!r}: {exc}") from None


# -- the study ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class StudyEntry:
    """One controller of a study, with its display label and the scenarios it runs on."""

    controller: Controller
    label: str
    scenarios: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Chunk:
    """One unit of work: a scenario at a grid point, every controller, a block of seeds.

    Attributes
    ----------
    id : str
        File stem in the results store, ``s<scenario>-p<point>-b<block>``.
    scenario_name : str
    point : int
        Index of the grid point (0 without a grid).
    scenario : Scenario
        The scenario with the point's values applied.
    entries : tuple of (str, Controller)
        Label and controller (with the point's values applied), in study order.
    seeds : tuple of int
    bounds : tuple of (str, float)
        The study's input bounds (empty: no constraint metrics).
    """

    id: str
    scenario_name: str
    point: int
    scenario: Scenario
    entries: tuple[tuple[str, Controller], ...]
    seeds: tuple[int, ...]
    bounds: tuple[tuple[str, float], ...] = ()

    @property
    def rows(self) -> int:
        """Rows the chunk yields: one per controller and seed."""
        return len(self.entries) * len(self.seeds)

    def config(self) -> dict[str, Any]:
        """The chunk's configuration as plain data (kept beside its file in the store)."""
        return {
            "scenario_name": self.scenario_name,
            "point": self.point,
            "scenario": to_dict(self.scenario),
            "controllers": [{"label": label, "controller": to_dict(c)} for label, c in self.entries],
            **({"bounds": dict(self.bounds)} if self.bounds else {}),
        }


@dataclasses.dataclass(frozen=True)
class Study:
    """A comparison: every entry on each of its scenarios, at every grid point, for every seed.

    Parameters
    ----------
    name : str
    scenarios : mapping of str to Scenario
    entries : tuple of StudyEntry
    seeds : tuple of int
    description : str
    metrics : tuple of str
        Metrics shown in tables and figures (every metric is computed and kept).
    grid : tuple of GridAxis, or mapping of key to values
        Swept parameters; the study runs every combination (empty: no sweep).
    chunk_seeds : int
        Seeds per chunk (the unit of work, of storage and of resumption).
    bounds : mapping, optional
        Input bounds ``u_min``, ``u_max``, ``du_max`` (and tolerance ``tol``) to measure
        every controller against (adds :data:`BOUND_METRICS` to the rows).

    Raises
    ------
    ConfigurationError
        Unknown scenario, metric or grid key, duplicate labels, empty grid values.
    ParameterError
        A grid value outside its parameter's range.
    """

    name: str
    scenarios: Mapping[str, Scenario]
    entries: tuple[StudyEntry, ...]
    seeds: tuple[int, ...]
    description: str = ""
    metrics: tuple[str, ...] = tuple(METRICS)
    grid: tuple[GridAxis, ...] = ()
    chunk_seeds: int = 25
    bounds: Mapping[str, float] = dataclasses.field(default_factory=dict)
    _points: dict = dataclasses.field(init=False, repr=False, compare=False, default=None)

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
        labels = [e.label for e in self.entries]
        dupes = sorted({lb for lb in labels if labels.count(lb) > 1})
        if dupes:
            raise ConfigurationError(f"study: controller labels must be distinct; repeated: {dupes} (set 'label')")
        bounds = dict(self.bounds)
        bad = sorted(set(bounds) - set(_BOUND_KEYS))
        if bad:
            raise ConfigurationError(f"study.bounds: unknown key(s) {bad}; allowed: {', '.join(_BOUND_KEYS)}")
        constraint_metrics(np.zeros((1, 2)), **bounds)  # validates the values (ParameterError)
        set_field(self, "bounds", bounds)
        allowed = list(METRICS) + (list(BOUND_METRICS) if bounds else [])
        unknown = [m for m in self.metrics if m not in allowed]
        if unknown:
            raise ConfigurationError(f"study.metrics: unknown {unknown}; allowed: {', '.join(allowed)}")
        set_field(self, "seeds", tuple(int(s) for s in normalize_seeds(list(self.seeds))))
        set_field(self, "chunk_seeds", check_int("chunk_seeds", self.chunk_seeds, low=1))
        grid = self.grid
        if isinstance(grid, Mapping):
            grid = tuple(GridAxis(k, v) for k, v in grid.items())
        grid = tuple(grid)
        keys = [a.key for a in grid]
        if len(set(keys)) != len(keys) or not all(isinstance(a, GridAxis) for a in grid):
            raise ConfigurationError(f"study.grid: expected distinct GridAxis keys, got {keys}")
        set_field(self, "grid", grid)
        set_field(self, "_points", self._resolve())

    # -- grid points, resolved once so that every error comes before any run
    def _resolve(self) -> dict:
        points = {}
        for p, combo in enumerate(self.point_values()):
            for sname, scenario in self.scenarios.items():
                ctrls = [(e.label, e.controller) for e in self.entries if sname in e.scenarios]
                for axis, value in zip(self.grid, combo):
                    if axis.key.startswith(_CONTROLLER_PREFIX):
                        parts = axis.key[len(_CONTROLLER_PREFIX):].split(".")
                        ctrls = [(lb, _replace_path(c, parts, value, axis.key, f"controller {lb!r}"))
                                 for lb, c in ctrls]
                    else:
                        key = axis.key[len(_SCENARIO_PREFIX):] if axis.key.startswith(_SCENARIO_PREFIX) else axis.key
                        scenario = _replace_path(scenario, key.split("."), value, axis.key, f"scenario {sname!r}")
                points[sname, p] = (scenario, tuple(ctrls))
        return points

    def point_values(self) -> list[tuple]:
        """The grid points as tuples of values (one per axis); ``[()]`` without a grid."""
        return list(itertools.product(*(a.values for a in self.grid)))

    def point_labels(self) -> list[tuple[str, ...]]:
        """The grid points as tuples of labels, in the order of :meth:`point_values`."""
        return list(itertools.product(*(a.labels for a in self.grid)))

    def resolved(self, scenario: str, point: int = 0) -> tuple[Scenario, tuple[tuple[str, Controller], ...]]:
        """The scenario and the (label, controller) pairs of one grid point."""
        return self._points[scenario, point]

    def chunks(self) -> list[Chunk]:
        """Every chunk, ordered by scenario, grid point and seed block."""
        n = self.chunk_seeds
        blocks = [self.seeds[i:i + n] for i in range(0, len(self.seeds), n)]
        out = []
        for si, sname in enumerate(self.scenarios):
            for p in range(len(self.point_values())):
                scenario, ctrls = self._points[sname, p]
                if not ctrls:
                    continue
                for b, block in enumerate(blocks):
                    out.append(Chunk(f"s{si:02d}-p{p:04d}-b{b:04d}", sname, p, scenario, ctrls, block,
                                     tuple(self.bounds.items())))
        return out

    def config(self) -> dict[str, Any]:
        """Everything that determines the study's rows, as plain data (hashed by the store)."""
        return {
            "scenarios": {name: to_dict(s) for name, s in self.scenarios.items()},
            "entries": [{"label": e.label, "controller": to_dict(e.controller), "scenarios": list(e.scenarios)}
                        for e in self.entries],
            "grid": [{"key": a.key, "values": to_dict(list(a.values)), "labels": list(a.labels)} for a in self.grid],
            "seeds": list(self.seeds),
            "chunk_seeds": self.chunk_seeds,
            **({"bounds": dict(self.bounds)} if self.bounds else {}),
        }


@dataclasses.dataclass
class StudyOutput:
    """What a study produced.

    Attributes
    ----------
    runs : DataFrame
        One row per scenario, grid point, controller and seed.
    summary : DataFrame
        Mean and 95 % half-width of every metric per group (numeric).
    display : DataFrame
        The same as ``mean ± ci`` strings.
    files : list of Path
        Files written.
    store : Path or None
        The results store folder used.
    computed, reused : int
        Chunks run now, and chunks read back from the store.
    """

    runs: pd.DataFrame
    summary: pd.DataFrame
    display: pd.DataFrame
    files: list[Path]
    store: Path | None = None
    computed: int = 0
    reused: int = 0


# -- reading study files ----------------------------------------------------------------------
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
    grid = ()
    if "grid" in doc:
        table = doc["grid"]
        if not isinstance(table, Mapping) or not table:
            raise ConfigurationError(f"{where} [grid]: empty; give at least one 'dotted.key = [values]'")
        grid = tuple(GridAxis.from_data(k, v) for k, v in _flatten_grid(table).items())
    return Study(
        name=str(head.get("name", "study")),
        scenarios=scenarios,
        entries=tuple(entries),
        seeds=seeds,
        description=str(head.get("description", "")),
        metrics=tuple(head.get("metrics", list(METRICS) + (list(BOUND_METRICS) if head.get("bounds") else []))),
        grid=grid,
        chunk_seeds=head.get("chunk_seeds", 25),
        bounds=_bounds_from_data(head.get("bounds", {}), where),
    )


def _bounds_from_data(table, where: str) -> dict:
    if not isinstance(table, Mapping):
        raise ConfigurationError(f"{where} [study] bounds: expected a table like {{ u_min = -4.0, u_max = 4.0 }}")
    return {k: value_from_data(v, f"study.bounds.{k}") for k, v in table.items()}


def load_study(path) -> Study:
    """Read a study TOML file (the study's name defaults to the file's stem)."""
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


# -- running ------------------------------------------------------------------------------------
def run_chunk(chunk: Chunk) -> pd.DataFrame:
    """Simulate every controller of a chunk on its seed block; one row per controller and seed.

    A pure function of the chunk: the same chunk gives the same rows, bit for bit,
    in any process.
    """
    frames = []
    for label, controller in chunk.entries:
        res = simulate(chunk.scenario, controller, seeds=chunk.seeds)
        res.controller = label
        frame = res.metrics()
        if chunk.bounds:
            for name, values in constraint_metrics(res.u, **dict(chunk.bounds)).items():
                frame[name] = values
            fallback = res.signals.get("qp_fallback")
            frame["qp_fallbacks"] = (fallback > 0).sum(axis=1).astype(float) if fallback is not None else np.nan
        frames.append(frame)
    table = pd.concat(frames, ignore_index=True)
    table.insert(0, "point", np.int64(chunk.point))
    table.insert(0, "scenario", chunk.scenario_name)
    return table


def _rows_match(frame: pd.DataFrame, chunk: Chunk) -> bool:
    """The stored rows are exactly the chunk's controllers × seeds, in order."""
    labels = np.repeat([lb for lb, _ in chunk.entries], len(chunk.seeds))
    seeds = np.tile(np.asarray(chunk.seeds, dtype=np.int64), len(chunk.entries))
    try:
        return (
            np.array_equal(frame["controller"].to_numpy(), labels)
            and np.array_equal(frame["seed"].to_numpy(np.int64), seeds)
            and bool((frame["point"] == chunk.point).all())
            and bool((frame["scenario"] == chunk.scenario_name).all())
        )
    except (KeyError, ValueError, TypeError):
        return False


def run_study(study: Study, out_dir=None, *, figures: bool = True, backend: str = "serial",
              workers: int | None = None, scheduler=None, store=None, resume: bool = True,
              progress: bool = False, on_chunk: Callable[[Chunk, pd.DataFrame], None] | None = None) -> StudyOutput:
    """Run a study (resuming from its results store) and write tables and figures.

    Parameters
    ----------
    study : Study
    out_dir : path, optional
        Where to write tables and figures; ``None`` writes nothing.
    figures : bool
        Also write figures (see the module docs).
    backend : {"serial", "joblib", "dask"}
        Where the chunks run (:func:`toolbox.backends.run_tasks`).
    workers : int, optional
        Processes for ``joblib`` or a new Dask ``LocalCluster`` (default 2).
    scheduler : str or distributed.Client, optional
        Dask only: an existing cluster.
    store : path or bool, optional
        Root of the results store. ``None`` (default): ``out_dir / "store"`` when
        ``out_dir`` is given, else no store; ``True``: ``out_dir / "store"``;
        ``False``: no store (all in memory).
    resume : bool
        Reuse the finished chunks of the store (default); ``False`` recomputes them all.
    progress : bool
        Show a tqdm progress bar over chunks.
    on_chunk : callable, optional
        Called as ``on_chunk(chunk, rows)`` in this process after each computed chunk
        is stored.

    Returns
    -------
    StudyOutput
    """
    from tqdm.auto import tqdm

    from .store import ResultStore

    chunks = study.chunks()
    if store is None or store is True:
        if store is True and out_dir is None:
            raise ParameterError("store", store, "a folder, or True/None together with out_dir")
        store = None if out_dir is None else Path(out_dir) / "store"
    rs = None if store is None or store is False else ResultStore(store, study.name, study.config())
    done: dict[str, pd.DataFrame] = {}
    if rs is not None:
        for chunk in chunks:
            frame = rs.load(chunk.id, seeds=chunk.seeds, rows=chunk.rows) if resume else None
            if frame is not None and not _rows_match(frame, chunk):
                log.warning("store %s: chunk %s holds other rows; recomputing it", rs.folder.name, chunk.id)
                rs.discard(chunk.id)
                frame = None
            if frame is not None:
                done[chunk.id] = frame
    reused = len(done)
    pending = [c for c in chunks if c.id not in done]
    log.info("study %s: %d chunks, %d from the store, %d to run on %s", study.name, len(chunks), reused,
             len(pending), backend)
    with tqdm(total=len(chunks), initial=reused, disable=not progress, unit="chunk", desc=study.name) as bar:
        results = run_tasks(run_chunk, pending, backend=backend, workers=workers, scheduler=scheduler)
        with contextlib.closing(results):  # an error here must still stop the workers
            for i, frame in results:
                chunk = pending[i]
                if rs is not None:
                    rs.save(chunk.id, frame, config=chunk.config(), seeds=chunk.seeds)
                done[chunk.id] = frame
                bar.update(1)
                if on_chunk is not None:
                    on_chunk(chunk, frame)
    runs = _assemble(study, [done[c.id] for c in chunks])
    summary, display = _summaries(study, runs)
    files: list[Path] = []
    if out_dir is not None:
        out = Path(out_dir)
        caption = f"{study.name}: mean ± 95 % interval over {len(study.seeds)} seeds"
        files += write_tables(summary, display, out, "table", caption=caption).values()
        runs_path = out / "runs.csv"
        runs.to_csv(runs_path, index=False)
        files.append(runs_path)
        if figures:
            files += _study_figures(study, summary, out)
    return StudyOutput(runs, summary, display, files, rs.folder if rs else None, len(pending), reused)


def _assemble(study: Study, frames: list[pd.DataFrame]) -> pd.DataFrame:
    """All rows in a fixed order (scenario, grid point, controller, seed), grid columns added."""
    runs = pd.concat(frames, ignore_index=True)
    s_order = {name: i for i, name in enumerate(study.scenarios)}
    e_order = {e.label: i for i, e in enumerate(study.entries)}
    keys = pd.DataFrame({"s": runs["scenario"].map(s_order), "p": runs["point"], "e": runs["controller"].map(e_order)})
    runs = runs.iloc[np.lexsort((keys["e"], keys["p"], keys["s"]))].reset_index(drop=True)
    if not study.grid:
        return runs.drop(columns="point")
    _insert_grid_columns(study, runs, runs["point"].to_numpy())
    return runs


def _insert_grid_columns(study: Study, frame: pd.DataFrame, points: np.ndarray) -> None:
    values, labels = study.point_values(), study.point_labels()
    at = frame.columns.get_loc("point") + 1
    for j, axis in enumerate(study.grid):
        column = [values[p][j] if axis.numeric else labels[p][j] for p in points]
        frame.insert(at + j, axis.key, column)


def _summaries(study: Study, runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    if not study.grid:
        summary = summarize(runs, by=("scenario", "controller"), metrics=study.metrics)
        return summary, interval_table(summary, ("scenario", "controller"), study.metrics)
    summary = summarize(runs, by=("scenario", "point", "controller"), metrics=study.metrics)
    _insert_grid_columns(study, summary, summary["point"].to_numpy())
    keys = ("scenario", *(a.key for a in study.grid), "controller")
    return summary, interval_table(summary, keys, study.metrics)


def _study_figures(study: Study, summary: pd.DataFrame, out: Path) -> list[Path]:
    if study.grid:
        from .sweep_plots import sweep_figures

        return sweep_figures(summary, study.grid, study.metrics, out)
    # Without a grid: the signals of the first seed, simulated again (the store keeps metrics only).
    paths = []
    seed = study.seeds[0]
    for sname in study.scenarios:
        scenario, ctrls = study.resolved(sname)
        results = []
        for label, controller in ctrls:
            res = simulate(scenario, controller, seeds=[seed])
            res.controller = label
            results.append(res)
        if not results:
            continue
        for signal, kwargs in (("y", dict(reference=True, ylabel="output y")), ("u", {}),
                               ("error", dict(ylabel="tracking error e = y* - y"))):
            fig = plot_signal_comparison(results, signal, title=f"{sname}: {signal}", **kwargs)
            paths.append(save_figure(fig, out / f"{sname}_{signal}.png"))
    return paths
