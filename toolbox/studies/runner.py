"""Running a study: chunks on a backend, the results store, tables and figures.

Running a study writes ``table.md``, ``table.tex``, ``table.csv`` (mean and 95 %
interval of every metric per scenario, grid point and controller), ``runs.csv``
(one row per realization) and figures: without a grid, output/input/error of the
first seed per scenario; with a one-key grid, each metric against the swept value
with interval bands; with a two-key grid, heat maps
(:mod:`toolbox.studies.sweep_figures`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ParameterError, StoreError
from ..metrics import summarize
from ..progress import Progress, progress_mode
from ..simulate import simulate
from .backends import run_tasks
from .batching import ChunkGroup, chunk_rows, group_chunks, run_group
from .folders import output_folder
from .study import Chunk, Study
from .tables import interval_table, write_tables

__all__ = ["StudyOutput", "run_chunk", "run_study"]

log = logging.getLogger(__name__)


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


def run_chunk(chunk: Chunk) -> pd.DataFrame:
    """Simulate every controller of a chunk on its seed block; one row per controller and seed.

    A pure function of the chunk: the same chunk gives the same rows, bit for bit,
    in any process.
    """
    return chunk_rows(chunk, [simulate(chunk.scenario, controller, seeds=chunk.seeds) for controller in chunk.entries])


def _rows_match(frame: pd.DataFrame, chunk: Chunk) -> bool:
    """The stored rows are exactly the chunk's controllers × seeds (× channels), in order."""
    per_run = chunk.rows_per_run
    labels = np.repeat([c.label for c in chunk.entries], len(chunk.seeds) * per_run)
    seeds = np.tile(np.repeat(np.asarray(chunk.seeds, dtype=np.int64), per_run), len(chunk.entries))
    try:
        return (
            np.array_equal(frame["controller"].to_numpy(), labels)
            and np.array_equal(frame["seed"].to_numpy(np.int64), seeds)
            and bool((frame["point"] == chunk.point).all())
            and bool((frame["scenario"] == chunk.scenario_name).all())
        )
    except (KeyError, ValueError, TypeError):
        return False


def run_study(study: Study, out_dir: str | Path | None = None, *, figures: bool = True, backend: str = "serial",
              workers: int | None = None, scheduler=None, store=None, resume: bool = True,
              progress=False, on_chunk: Callable[[Chunk, pd.DataFrame], None] | None = None,
              batch_points: bool = True) -> StudyOutput:
    """Run a study (resuming from its results store) and write tables and figures.

    Parameters
    ----------
    study : Study
    out_dir : path, optional
        Where to write tables and figures; ``None`` writes nothing.
    figures : bool
        Also write figures (see the module docs).
    backend : {"serial", "joblib", "dask"}
        Where the chunks run (:func:`toolbox.studies.backends.run_tasks`).
    workers : int, optional
        Processes for ``joblib`` or a new Dask ``LocalCluster`` (default 2).
    scheduler : str or distributed.Client, optional
        Dask only: an existing cluster.
    store : path or bool, optional
        Root of the results store. ``None`` (default): ``out_dir / "store"`` when
        ``out_dir`` is given, else no store; ``True``: ``out_dir / "store"``;
        ``False``: no store (all in memory). A stored chunk is reused only if the
        study's fingerprint (:mod:`toolbox.fingerprint`) is the same.
    resume : bool
        Reuse the finished chunks of the store (default); ``False`` recomputes them all.
    progress : bool or {"bar", "lines"}, default False
        Show the chunks done: ``True`` a tqdm bar when standard error is a terminal,
        else a plain line per 10 % (:mod:`toolbox.progress`; the command line passes
        ``True`` unless ``--quiet``).
    on_chunk : callable, optional
        Called as ``on_chunk(chunk, rows)`` in this process after each computed chunk
        is stored.
    batch_points : bool
        Run grid points whose scenarios differ only in what the loop takes per
        realization (attack, disturbance) as one batch per controller
        (:mod:`toolbox.studies.batching`; default); ``False`` runs every chunk on its own.
        The rows are the same bit for bit, and the store holds them chunk by chunk either way.

    Returns
    -------
    StudyOutput

    Raises
    ------
    FingerprintError
        With a store: a part of the study (a user's class or function) declares no
        fingerprint; the message says how to declare one, or run with ``store=False``.
    StoreError
        The store is read-only and misses chunks that would have to be written.
    ConfigurationError
        ``out_dir`` is a file or cannot be written (checked before anything runs).
    """
    from .store import ResultStore

    progress_mode(progress)  # a bad value is refused before anything runs
    chunks = study.chunks()
    if out_dir is not None:
        output_folder(out_dir)
    if store is None or store is True:
        if store is True and out_dir is None:
            raise ParameterError("store", store, "a folder, or True/None together with out_dir")
        store = None if out_dir is None else Path(out_dir) / "store"
    rs = None
    if store is not None and store is not False:
        rs = ResultStore(store, study.name, study.config(strict=True), readable=study.config())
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
    if rs is not None and pending and not rs.writable:
        raise StoreError(f"results store {rs.folder}: read-only, and {len(pending)} of its {len(chunks)} chunks are "
                         "missing; give a writable --store, or run without a store")
    log.info("study %s: %d chunks, %d from the store, %d to run on %s", study.name, len(chunks), reused,
             len(pending), backend)
    # A task is a group of chunks (one chunk unless grid points merge); its chunks are stored one by one.
    # Without a grid the figures show the first seed: the task that runs it hands its signals back.
    keep = study.seeds[0] if figures and out_dir is not None and not study.grid else None
    parts = 1 if backend == "serial" else (2 if workers is None else workers)
    groups = group_chunks(study, pending, parts=parts) if batch_points else [ChunkGroup((c,)) for c in pending]
    groups = [dataclasses.replace(g, keep=keep) for g in groups]
    kept: dict = {}
    with Progress(len(chunks), progress, initial=reused, unit="chunk", desc=study.name) as bar:
        results = run_tasks(run_group, groups, backend=backend, workers=workers, scheduler=scheduler)
        with contextlib.closing(results):  # an error here must still stop the workers
            for i, out in results:
                kept.update(out.kept)
                for chunk, frame in zip(groups[i].chunks, out.rows):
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
            files += _study_figures(study, summary, out, kept)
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
        source = values if axis.numeric else labels  # asked once per axis: it looks at every value
        column = [source[p][j] for p in points]
        frame.insert(at + j, axis.key, column)


def _summaries(study: Study, runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    channel = ("channel",) if "channel" in runs.columns else ()  # plants with several channels: a row per channel
    if not study.grid:
        summary = summarize(runs, by=("scenario", "controller", *channel), metrics=study.metrics)
        return summary, interval_table(summary, ("scenario", "controller", *channel), study.metrics)
    summary = summarize(runs, by=("scenario", "point", "controller", *channel), metrics=study.metrics)
    _insert_grid_columns(study, summary, summary["point"].to_numpy())
    keys = ("scenario", *(a.key for a in study.grid), "controller", *channel)
    return summary, interval_table(summary, keys, study.metrics)


def _study_figures(study: Study, summary: pd.DataFrame, out: Path, kept: dict) -> list[Path]:
    if study.grid:
        from .sweep_figures import sweep_figures

        return sweep_figures(summary, study.grid, study.metrics, out)
    from ..plotting import plot_signal_comparison, save_figure

    # Without a grid: the signals of the first seed, as its chunk ran it, or (a chunk read back from
    # the store, which keeps metrics only) simulated again.
    paths = []
    seed = study.seeds[0]
    for sname in study.scenarios:
        scenario, ctrls = study.resolved(sname)
        results = [kept[sname, j] if (sname, j) in kept else simulate(scenario, controller, seeds=[seed])
                   for j, controller in enumerate(ctrls)]
        if not results:
            continue
        for signal, kwargs in (("y", dict(reference=True)), ("u", {}), ("error", {})):
            fig = plot_signal_comparison(results, signal, title=f"{sname}: {signal}", **kwargs)
            paths.append(save_figure(fig, out / f"{sname}_{signal}.png"))
    return paths
