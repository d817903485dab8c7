"""The study model: scenarios × controllers × a parameter grid × seeds, split into chunks.

Work is split into chunks: one scenario at one grid point for one block of
``chunk_seeds`` seeds, every controller of that scenario simulated on the whole
block at once (the data-driven laws are vectorized over it). A chunk is a pure
function of its configuration and seeds, so it gives the same rows on every
backend (:mod:`toolbox.studies.backends`), and finished chunks are kept in a results
store (:mod:`toolbox.studies.store`) from which a rerun after a crash resumes.

With ``bounds`` every controller is also measured against those input bounds (the
study's, not the controller's, so unconstrained rows show what ignoring them costs):
``time_at_bound``, ``violations``, ``max_violation`` (:func:`toolbox.metrics.constraint_metrics`)
and ``fallbacks`` (steps at which an optimizer-based controller — NMPC, the QP step —
applied anything but its solution as it was, read from the shared ``fallback`` record
of :mod:`toolbox.controllers.solvers`; NaN for controllers without an optimizer).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..controllers.base import Controller
from ..errors import ConfigurationError, ParameterError
from ..fingerprint import fingerprint_data
from ..metrics import CONSTRAINT_METRICS, METRICS, constraint_metrics, per_input_bounds, rows_per_run
from ..random import normalize_seeds
from ..scenarios import Scenario
from ..serialization import to_dict
from ..simulate import check_run_size
from ..validation import check_int, check_memory, set_field
from .grid import GridAxis, check_distinct_parameters, replace_path

__all__ = ["StudyEntry", "Chunk", "Study", "BOUND_METRICS", "BOUND_KEYS"]

#: Keys of a study's ``bounds``.
BOUND_KEYS = ("u_min", "u_max", "du_max", "tol")
#: Columns added to every row when a study has ``bounds``.
BOUND_METRICS = {**CONSTRAINT_METRICS,
                 "fallbacks": "steps at which an optimizer-based controller applied a fallback (NaN: no optimizer)"}
#: Bytes a row of the runs table takes while a study is assembled, per column: the
#: chunks' frames, the concatenated table and its copy in the summaries (a lower bound).
_ROW_BYTES_PER_COLUMN = 3 * 8
#: Bytes per seed of the study's own seeds (a tuple of Python ints and its array).
_SEED_BYTES = 8 + 32 + 8
_CONTROLLER_PREFIX = "controller."
_SCENARIO_PREFIX = "scenario."


def _check_name(name: Any) -> None:
    """A study's name names files and folders: a plain name, never a path."""
    if not isinstance(name, str) or not name.strip():
        raise ConfigurationError(f"study.name: expected a non-empty string, got {name!r}")
    if any(c in name for c in "/\\\0") or name in (".", "..") or name != name.strip():
        raise ConfigurationError(
            f"study.name: {name!r} is not a plain name (no '/', '\\', surrounding spaces, '.' or '..'); the output "
            "folder is chosen with --out (run_study's out_dir), never by the name"
        )


@dataclasses.dataclass(frozen=True)
class StudyEntry:
    """One controller of a study and the scenarios it runs on.

    Parameters
    ----------
    controller : Controller
        Its ``label`` names the rows (labels must be distinct within a study).
    scenarios : tuple of str
        Names of the study's scenarios it runs on.
    """

    controller: Controller
    scenarios: tuple[str, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.controller, Controller):
            raise ConfigurationError(f"study entry: expected a Controller, got {type(self.controller).__name__}")
        names = self.scenarios
        if isinstance(names, str) or not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
            raise ConfigurationError(f"controller {self.label!r}: scenarios must be a list of scenario names, "
                                     f"got {names!r}")
        if not names:
            raise ConfigurationError(f"controller {self.label!r}: scenarios = [] runs it on no scenario; name at "
                                     "least one (or leave the key out for every scenario)")
        set_field(self, "scenarios", tuple(names))

    @property
    def label(self) -> str:
        """The controller's label."""
        return self.controller.label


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
    entries : tuple of Controller
        The controllers (with the point's values applied), in study order.
    seeds : tuple of int
    bounds : tuple of (str, float)
        The study's input bounds (empty: no constraint metrics).
    """

    id: str
    scenario_name: str
    point: int
    scenario: Scenario
    entries: tuple[Controller, ...]
    seeds: tuple[int, ...]
    bounds: tuple[tuple[str, float], ...] = ()

    @property
    def rows_per_run(self) -> int:
        """Rows per controller and seed: 1, or one per channel and one for all on a plant
        with several (:func:`toolbox.metrics.rows_per_run`)."""
        return rows_per_run(self.scenario.plant.ny, self.scenario.plant.nu)

    @property
    def rows(self) -> int:
        """Rows the chunk yields: one per controller and seed (and channel)."""
        return len(self.entries) * len(self.seeds) * self.rows_per_run

    def config(self) -> dict[str, Any]:
        """The chunk's configuration as plain data (kept beside its file in the store)."""
        return {
            "scenario_name": self.scenario_name,
            "point": self.point,
            "scenario": to_dict(self.scenario),
            "controllers": [to_dict(c) for c in self.entries],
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
        Metrics shown in tables and figures, at least one (every metric is computed and kept).
    grid : tuple of GridAxis, or mapping of key to values
        Swept parameters; the study runs every combination (empty: no sweep).
    chunk_seeds : int
        Seeds per chunk (the unit of work, of storage and of resumption).
    bounds : mapping, optional
        Input bounds ``u_min``, ``u_max``, ``du_max`` (and tolerance ``tol``) to measure
        every controller against (adds :data:`BOUND_METRICS` to the rows): a number for
        every input, or one per input (a plant whose inputs have different ranges).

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

    def __post_init__(self) -> None:
        _check_name(self.name)
        if not isinstance(self.description, str):
            raise ConfigurationError(f"study.description: expected a string, got {self.description!r}")
        if not isinstance(self.scenarios, Mapping) or not all(isinstance(k, str) for k in self.scenarios):
            raise ConfigurationError(f"study: scenarios must map names to scenarios, got {self.scenarios!r}")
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
        bad = sorted(set(bounds) - set(BOUND_KEYS))
        if bad:
            raise ConfigurationError(f"study.bounds: unknown key(s) {bad}; allowed: {', '.join(BOUND_KEYS)}")
        # a bound is a number or one per input (validated element by element: ParameterError)
        bounds = {k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in bounds.items()}
        widths = {len(v) for k, v in bounds.items() if k != "tol" and isinstance(v, tuple)}
        if len(widths) > 1:
            raise ParameterError("bounds", bounds, "numbers, or sequences of one length (one value per input)")
        for each in per_input_bounds(bounds, widths.pop() if widths else 1):
            constraint_metrics(np.zeros((1, 2)), **each)
        set_field(self, "bounds", bounds)
        allowed = list(METRICS) + (list(BOUND_METRICS) if bounds else [])
        if isinstance(self.metrics, str) or not isinstance(self.metrics, (list, tuple)):
            raise ConfigurationError(f"study.metrics: expected a list of metric names, got {self.metrics!r}")
        set_field(self, "metrics", tuple(self.metrics))
        if not self.metrics:  # tables and figures without a metric
            raise ConfigurationError(f"study.metrics: [] names no metric; give at least one of {', '.join(allowed)} "
                                     "(or leave the key out for all)")
        unknown = [m for m in self.metrics if m not in allowed]
        if unknown:
            raise ConfigurationError(f"study.metrics: unknown {unknown}; allowed: {', '.join(allowed)}")
        set_field(self, "chunk_seeds", check_int("chunk_seeds", self.chunk_seeds, low=1))
        grid = self.grid
        if isinstance(grid, Mapping):
            grid = tuple(GridAxis(k, v) for k, v in grid.items())
        grid = tuple(grid)
        if not all(isinstance(a, GridAxis) for a in grid):
            raise ConfigurationError(f"study.grid: expected GridAxis objects or a mapping, got {grid!r}")
        check_distinct_parameters([a.key for a in grid])
        set_field(self, "grid", grid)
        count = self.seeds
        if isinstance(count, (int, np.integer)) and not isinstance(count, bool) and count >= 1:
            self._check_table_size(int(count))  # before the seeds are made (a count can be huge)
        set_field(self, "seeds", tuple(int(s) for s in normalize_seeds(self.seeds)))
        self._check_table_size(len(self.seeds))
        set_field(self, "_points", self._resolve())
        self._check_chunk_sizes()

    # -- sizes, checked before anything is allocated for them
    def _check_table_size(self, seeds: int) -> None:
        """Refuse a study whose runs table would not fit in memory (naming ``seeds``)."""
        points = int(np.prod([len(a.values) for a in self.grid], dtype=float)) if self.grid else 1
        per_point = sum(len(e.scenarios) for e in self.entries)
        rows = seeds * points * per_point
        columns = 4 + len(self.grid) + len(METRICS) + (len(BOUND_METRICS) if self.bounds else 0)
        check_memory("seeds", seeds, rows * columns * _ROW_BYTES_PER_COLUMN + seeds * _SEED_BYTES,
                     f"{rows} rows ({seeds} seeds × {points} grid point(s) × {per_point} controller-scenario "
                     f"pair(s)) of {columns} columns", "seeds (or the grid)")

    def _check_chunk_sizes(self) -> None:
        """Refuse a chunk whose simulations would not fit in memory (naming the steps or ``chunk_seeds``)."""
        batch = min(self.chunk_seeds, len(self.seeds))
        for (sname, _), (scenario, ctrls) in self._points.items():
            if not ctrls:  # a scenario no controller runs on allocates nothing
                continue
            horizon = max(c.horizon for c in ctrls)
            check_run_size(scenario.steps, batch, horizon, steps_name=f"scenarios.{sname}.steps",
                           seeds_name="chunk_seeds")

    # -- grid points, resolved once so that every error comes before any run
    def _resolve(self) -> dict:
        points = {}
        for p, combo in enumerate(self.point_values()):
            for sname, scenario in self.scenarios.items():
                ctrls = [e.controller for e in self.entries if sname in e.scenarios]
                for axis, value in zip(self.grid, combo):
                    if axis.key.startswith(_CONTROLLER_PREFIX):
                        parts = axis.key[len(_CONTROLLER_PREFIX):].split(".")
                        ctrls = [replace_path(c, parts, value, axis.key, f"controller {c.label!r}") for c in ctrls]
                    else:
                        key = axis.key[len(_SCENARIO_PREFIX):] if axis.key.startswith(_SCENARIO_PREFIX) else axis.key
                        scenario = replace_path(scenario, key.split("."), value, axis.key, f"scenario {sname!r}")
                points[sname, p] = (scenario, tuple(ctrls))
        return points

    def point_values(self) -> list[tuple]:
        """The grid points as tuples of values (one per axis); ``[()]`` without a grid."""
        return list(itertools.product(*(a.values for a in self.grid)))

    def point_labels(self) -> list[tuple[str, ...]]:
        """The grid points as tuples of labels, in the order of :meth:`point_values`."""
        return list(itertools.product(*(a.labels for a in self.grid)))

    def resolved(self, scenario: str, point: int = 0) -> tuple[Scenario, tuple[Controller, ...]]:
        """The scenario and the controllers of one grid point."""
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

    def config(self, *, strict: bool = False) -> dict[str, Any]:
        """Everything that determines the study's rows, as plain data.

        ``strict=True`` gives the fingerprint form the results store hashes
        (:func:`toolbox.fingerprint.fingerprint_data`): it raises
        :class:`~toolbox.errors.FingerprintError` for a part it cannot tell apart by content.
        """
        data = fingerprint_data if strict else (lambda obj, where: to_dict(obj))
        return {
            "scenarios": {name: data(s, f"scenarios.{name}") for name, s in self.scenarios.items()},
            "entries": [{"controller": data(e.controller, f"controllers[{i}] ({e.label})"),
                         "scenarios": list(e.scenarios)} for i, e in enumerate(self.entries)],
            "grid": [{"key": a.key, "values": data(list(a.values), f"grid.{a.key}"), "labels": list(a.labels)}
                     for a in self.grid],
            "seeds": list(self.seeds),
            "chunk_seeds": self.chunk_seeds,
            **({"bounds": dict(self.bounds)} if self.bounds else {}),
        }
