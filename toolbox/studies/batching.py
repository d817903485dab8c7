"""Grid points of a study advanced as one batch, stored and resumed chunk by chunk.

A study's chunk is one scenario at one grid point for one block of seeds
(:class:`~toolbox.studies.study.Chunk`). Grid points whose scenarios differ only in
what the simulation loop takes per realization — the attack model and the packets
(each point's arrival flags), the disturbance (each point's own draws), the
quantizer's step and top level (:class:`~toolbox.network.RealizationQuantizer`), the
receiver's scaling schedule (a column of ``upsilon(t)`` per realization) — can
run in one :func:`~toolbox.simulate.run_loop` call: every chunk's arrivals and
disturbance are drawn for its own seed block with its own scenario, as its own run
would draw them, stacked along the batch axis, and the loop's results are cut back
into the chunks' rows. A seed then appears once per point of the batch, which
:func:`toolbox.simulate` refuses (a repeated seed is one realization counted twice);
here each copy is another scenario's realization of it.

Only a law that declares :attr:`Law.batch_independent
<toolbox.controllers.Law.batch_independent>` is run this way: its rows are the same
bit for bit whatever else is in its batch, so a merged chunk's rows are its per-point
rows exactly. An optimizer-based law (NMPC, DeePC, the constrained QP step) solves
its batch as one problem, to a tolerance met for the stack, so it keeps running per
chunk inside a merged group.

The seed blocks of a scenario that draws nothing per seed (no attack, no noise: every
block's arrivals and disturbance are the same, bit for bit, which is checked on the
draws themselves) are run once: the loop's inputs are the same, plants and laws are
started without seeds, so every block of the same size gives the same rows but for the
seed column, whatever the law (``ChunkGroup.replicas``). A plant or law that drew
random numbers of its own would have to be handed its streams by the loop and its
draws compared too.

Grid axes over a law's numbers (``controller.lam``) merge too, for the numbers a law
takes per realization (:attr:`Law.realization_fields
<toolbox.controllers.Law.realization_fields>`: ``eta``, ``mu``, ``lam`` and ``rho`` of the
MFAC family's single-channel runs): the loop hands each realization its chunk's value
(:meth:`LawRun.take_realization_values <toolbox.controllers.LawRun.take_realization_values>`),
every operation on it elementwise, so the rows are the per-point rows bit for bit. A
controller whose laws differ in anything else (a number it does not take so, a plant
with several channels) runs per chunk inside the merged group, as an optimizer does.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..controllers.base import Controller
from ..metrics import channel_constraint_metrics, constraint_metrics, fallback_counts
from ..network.quantizer import RealizationQuantizer
from ..progress import Progress
from ..registry import kinds
from ..results import Results
from ..simulate import run_bytes, run_loop, simulate
from .grid import parameter_path
from .study import Chunk, Study

__all__ = ["PER_REALIZATION", "MAX_BATCH", "MAX_GROUP_BYTES", "ChunkGroup", "GroupOutput", "per_realization_key",
           "group_chunks", "run_group", "chunk_rows", "controller_rows"]

#: Parameters the loop takes per realization (as :func:`~toolbox.studies.grid.parameter_path`
#: spells them, a key naming one of them or a part of one): grid points that differ only
#: there run as one batch. A law's numbers that some registered law takes per realization
#: (:attr:`~toolbox.controllers.Law.realization_fields`) are too (:func:`per_realization_key`).
PER_REALIZATION = (
    ("scenario", "network", "attack"),
    ("scenario", "network", "packets"),
    ("scenario", "disturbance"),
    ("scenario", "network", "quantizer", "step"),
    ("scenario", "network", "quantizer", "levels"),
    ("controller", "receiver", "scaling"),
)
#: Largest batch a merged group runs (realizations): beyond a few hundred the loop's
#: per-step cost is spread thin already.
MAX_BATCH = 1000
#: Largest arrays a merged group allocates (:func:`~toolbox.simulate.run_bytes`): long runs
#: merge fewer points, so that a group never needs much more memory than one chunk.
MAX_GROUP_BYTES = 2**28


def per_realization_key(key: str) -> bool:
    """True if the grid key names a parameter the loop takes per realization (:data:`PER_REALIZATION`,
    or a law's number some registered law takes so)."""
    path = parameter_path(key)
    if len(path) == 3 and path[:2] == ("controller", "law"):
        return path[2] in _law_realization_fields()
    return any(path[: len(p)] == p for p in PER_REALIZATION)


def _law_realization_fields() -> set[str]:
    """The law numbers any registered law takes per realization."""
    return {name for entry in kinds("law").values() for name in getattr(entry, "realization_fields", ())}


@dataclasses.dataclass(frozen=True)
class ChunkGroup:
    """Chunks run together: one task of a backend.

    Attributes
    ----------
    chunks : tuple of Chunk
        Same scenario name and controllers, scenarios that differ only in
        :data:`PER_REALIZATION` (a single chunk runs as :func:`~toolbox.studies.run_chunk`).
    keep : int, optional
        A seed whose signals the task returns too, from the chunks that hold it (a study
        without a grid plots its first seed: so it is not simulated again, alone).
    replicas : bool
        The chunks are one scenario at one grid point whose seed blocks, of one size,
        draw the same arrivals and disturbance bit for bit (a scenario without
        randomness: no attack, no noise): the loop's inputs are then the same, so the
        first chunk is run and the others' rows are its rows with their own seeds, for
        every law (an optimizer's stacked solve included: same problem, same batch).
    """

    chunks: tuple[Chunk, ...]
    keep: int | None = None
    replicas: bool = False

    @property
    def realizations(self) -> int:
        """Realizations of one controller's batch: the seeds of every chunk."""
        return sum(len(c.seeds) for c in self.chunks)


def group_chunks(study: Study, chunks: Sequence[Chunk], *, max_batch: int = MAX_BATCH,
                 parts: int = 1) -> list[ChunkGroup]:
    """The chunks in groups that may run as one batch, in the order of their first chunk.

    Chunks group when they belong to the same scenario and their grid points agree on
    every axis outside :data:`PER_REALIZATION` (so their controllers are the same and
    their scenarios differ only per realization), and at least one of their
    controllers is batch independent; other chunks group when they are one scenario at
    one grid point with blocks of one size that draw the same inputs
    (``replicas``). A merged group holds at most ``max_batch``
    realizations (fewer when their arrays would pass :data:`MAX_GROUP_BYTES`; at least
    one chunk), and the chunks of one key are spread over at least ``parts`` groups
    when there are as many (so that ``parts`` workers each get one).

    Parameters
    ----------
    study : Study
    chunks : sequence of Chunk
        Chunks of ``study`` (the ones to compute).
    max_batch : int
        Largest number of realizations in a group.
    parts : int
        Least number of groups per key, for parallel backends.
    """
    merged = [per_realization_key(a.key) for a in study.grid]
    labels = study.point_labels()
    keyed: dict[tuple, list[Chunk]] = {}
    same: dict[tuple, list[Chunk]] = {}
    for c in chunks:
        if not any(merged) or not any(_batch_independent(e) for e in c.entries):
            same.setdefault((c.scenario_name, c.point, len(c.seeds), _draws_digest(c)), []).append(c)
            continue
        fixed = (*(label for label, m in zip(labels[c.point], merged) if not m),
                 c.scenario.network.quantizer is None)  # a quantizer or none: two codings
        keyed.setdefault((c.scenario_name, fixed), []).append(c)
    groups = []
    for members in keyed.values():
        total = sum(len(c.seeds) for c in members)
        scenario = members[0].scenario
        width = max(scenario.plant.ny, scenario.plant.nu)
        fits = MAX_GROUP_BYTES // run_bytes(scenario.steps, width, max(e.horizon for e in members[0].entries))
        limit = max(1, min(max_batch, fits, math.ceil(total / max(parts, 1))))
        current: list[Chunk] = []
        size = 0
        for c in members:
            if current and size + len(c.seeds) > limit:
                groups.append(ChunkGroup(tuple(current)))
                current, size = [], 0
            current.append(c)
            size += len(c.seeds)
        groups.append(ChunkGroup(tuple(current)))
    groups += [ChunkGroup(tuple(members), replicas=len(members) > 1) for members in same.values()]
    first = {c.id: i for i, c in enumerate(chunks)}
    return sorted(groups, key=lambda g: first[g.chunks[0].id])


def _batch_independent(controller: Controller) -> bool:
    return getattr(controller.law, "batch_independent", False) is True


@dataclasses.dataclass
class GroupOutput:
    """What :func:`run_group` returns.

    Attributes
    ----------
    rows : list of DataFrame
        Each chunk's rows, in the group's order.
    kept : dict
        ``(scenario name, controller index) -> Results`` of the group's ``keep`` seed alone.
    """

    rows: list[pd.DataFrame]
    kept: dict[tuple[str, int], Results]


def run_group(group: ChunkGroup) -> GroupOutput:
    """The rows of every chunk of a group, in its order: each chunk's rows exactly as
    :func:`~toolbox.studies.run_chunk` gives them.

    A pure function of the group, like ``run_chunk`` of a chunk: the backends run it.
    """
    chunks = group.chunks
    if group.replicas:
        out = run_group(ChunkGroup(chunks[:1], group.keep))
        return GroupOutput([out.rows[0], *(_with_seeds(out.rows[0], c) for c in chunks[1:])], out.kept)
    frames: list[list[pd.DataFrame]] = [[] for _ in chunks]
    kept = {}
    draws = None
    for j, controller in enumerate(chunks[0].entries):
        law_values = _law_values(chunks, j) if len(chunks) > 1 and _batch_independent(controller) else None
        if law_values is None:
            for i, c in enumerate(chunks):
                res = simulate(c.scenario, c.entries[j], seeds=c.seeds)
                frames[i].append(controller_rows(c, res))
                if group.keep in c.seeds:
                    kept[c.scenario_name, j] = _cut(res, _position(c, group.keep))
            continue
        if draws is None:  # drawn once: every controller meets the same realizations
            draws = _draws(chunks)
        seeds, arrivals, disturbance, quantizer = draws
        with Progress(chunks[0].scenario.steps, False, desc=controller.name, unit="step") as bar:
            res = run_loop(chunks[0].scenario, controller, seeds, bar, arrivals=arrivals, disturbance=disturbance,
                           quantizer=quantizer, upsilon=_upsilon(chunks, j),
                           runs=tuple(len(c.seeds) for c in chunks), law_values=law_values)
        # The metrics are row by row, so the batch's table cut by chunk is each chunk's own table.
        table = controller_rows(chunks[0], res)
        per_run, start = chunks[0].rows_per_run, 0
        for i, c in enumerate(chunks):
            stop = start + len(c.seeds)
            frames[i].append(table.iloc[start * per_run:stop * per_run].reset_index(drop=True))
            if group.keep in c.seeds:
                kept[c.scenario_name, j] = _cut(res, _position(c, group.keep, start))
            start = stop
    return GroupOutput([_chunk_table(c, f) for c, f in zip(chunks, frames)], kept)


def _draws_digest(chunk: Chunk) -> str:
    """SHA-256 of the arrivals and disturbance a chunk's run draws (its loop's only inputs
    that depend on the seeds: plants and laws are started without them)."""
    seeds = np.asarray(chunk.seeds, dtype=np.int64)
    scenario = chunk.scenario
    h = scenario.network.arrivals(seeds, scenario.steps, scenario.plant.ny)
    d = scenario.disturbance.realize(seeds, scenario.steps, scenario.plant.ny)
    return hashlib.sha256(repr((h.shape, d.shape, d.dtype.str)).encode() + h.tobytes() + d.tobytes()).hexdigest()


def _with_seeds(rows: pd.DataFrame, chunk: Chunk) -> pd.DataFrame:
    """Another chunk's rows given ``chunk``'s seeds (the rows are controller by controller,
    seed by seed, channel by channel)."""
    out = rows.copy()
    seeds = np.repeat(np.asarray(chunk.seeds, dtype=np.int64), chunk.rows_per_run)
    out["seed"] = np.tile(seeds, len(chunk.entries)).astype(rows["seed"].dtype)
    return out


def _position(chunk: Chunk, seed: int, start: int = 0) -> slice:
    """The batch row of ``seed`` of ``chunk``, whose rows start at ``start``."""
    i = start + chunk.seeds.index(seed)
    return slice(i, i + 1)


def _draws(chunks: Sequence[Chunk]):
    """The seeds, arrival flags and disturbances of every chunk (each drawn with its own
    scenario for its own seeds, as its own run draws them), stacked along the batch, and
    the quantizer of the stack (``None``: the first chunk's, the same for all)."""
    steps, ny = chunks[0].scenario.steps, chunks[0].scenario.plant.ny
    seeds = [np.asarray(c.seeds, dtype=np.int64) for c in chunks]
    arrivals = [c.scenario.network.arrivals(s, steps, ny) for c, s in zip(chunks, seeds)]
    disturbance = [c.scenario.disturbance.realize(s, steps, ny) for c, s in zip(chunks, seeds)]
    quantizers = [c.scenario.network.quantizer for c in chunks]
    quantizer = None
    if any(q != quantizers[0] for q in quantizers):  # grouped: all are UniformQuantizers
        quantizer = RealizationQuantizer(quantizers, [len(s) for s in seeds], ny)
    return np.concatenate(seeds), np.concatenate(arrivals), np.concatenate(disturbance), quantizer


def _upsilon(chunks: Sequence[Chunk], j: int) -> np.ndarray | None:
    """The scaling of controller ``j``'s receiver, a column per realization (time first), or
    ``None`` if every chunk's is the same."""
    schedules = [c.entries[j].receiver.scaling for c in chunks]
    if all(s == schedules[0] for s in schedules):
        return None
    steps = chunks[0].scenario.steps
    return np.concatenate([np.broadcast_to(s.values(steps)[:, None], (steps + 1, len(c.seeds)))
                           for s, c in zip(schedules, chunks)], axis=1)


def _law_values(chunks: Sequence[Chunk], j: int) -> dict[str, np.ndarray] | None:
    """Controller ``j``'s law numbers per realization of the stack (``{}`` if every chunk's
    law is the same), or ``None`` if its laws differ where its run cannot take one value
    per realization (then each chunk runs on its own)."""
    laws = [c.entries[j].law for c in chunks]
    first = laws[0]
    if any(type(law) is not type(first) for law in laws):
        return None
    fields = [f.name for f in dataclasses.fields(first)]
    differing = [name for name in fields if any(not _equal(getattr(law, name), getattr(first, name)) for law in laws)]
    if not differing:
        return {}
    plant = chunks[0].scenario.plant
    if (plant.ny, plant.nu) != (1, 1) or not set(differing) <= set(type(first).realization_fields):
        return None
    values = {}
    for name in differing:
        numbers = [np.asarray(getattr(law, name), dtype=float).reshape(-1) for law in laws]
        if any(n.size != 1 for n in numbers):
            return None
        values[name] = np.concatenate([np.full(len(c.seeds), n[0]) for c, n in zip(chunks, numbers)])
    return values


def _equal(a, b) -> bool:
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # arrays compare elementwise
        return bool(np.array_equal(a, b))


def _cut(res: Results, rows: slice) -> Results:
    """The realizations ``rows`` of a batch's results, as copies (which do not keep the
    batch's arrays alive)."""
    signals = {name: arr if name == "y_star" else arr[rows].copy() for name, arr in res.signals.items()}
    channel_bits = None if res.channel_bits is None else res.channel_bits[rows]
    seeds = res.seeds[rows]
    metadata = {**res.metadata, "seeds": [int(s) for s in seeds]}
    return Results(res.controller, seeds, signals, res.bits[rows], res.diverged_at[rows], metadata, dt=res.dt,
                   channel_bits=channel_bits)


def chunk_rows(chunk: Chunk, results: Sequence[Results]) -> pd.DataFrame:
    """A chunk's rows from its controllers' results (in the chunk's order): the metrics,
    the constraint metrics against the study's bounds, the scenario and point columns."""
    return _chunk_table(chunk, [controller_rows(chunk, res) for res in results])


def controller_rows(chunk: Chunk, res: Results) -> pd.DataFrame:
    """One controller's rows: its metrics and the constraint metrics against the chunk's bounds."""
    per_run = chunk.rows_per_run
    frame = res.metrics()
    if chunk.bounds:
        if per_run == 1:
            found = constraint_metrics(res.u, **dict(chunk.bounds))
        else:  # a row per channel and one for all, as the metrics
            u = res.u if res.u.ndim == 3 else res.u[..., None]
            found = {k: v.reshape(-1) for k, v in channel_constraint_metrics(u, per_run - 1,
                                                                              **dict(chunk.bounds)).items()}
        for name, values in found.items():
            frame[name] = values
        frame["fallbacks"] = np.repeat(fallback_counts(res), per_run)
    return frame


def _chunk_table(chunk: Chunk, frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    table = pd.concat(frames, ignore_index=True)
    table.insert(0, "point", np.int64(chunk.point))
    table.insert(0, "scenario", chunk.scenario_name)
    return table
