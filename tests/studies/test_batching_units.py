"""Grid points as one batch, in small pieces: short runs (30 steps, a few seeds) of the
merges ``test_batching.py`` checks on longer ones, and the helpers of
:mod:`toolbox.studies.batching` called directly.

A merged group's rows must be each chunk's own rows (``run_chunk``) bit for bit, whatever
was merged (the attack, the disturbance, the quantizer, the scaling, a law's numbers);
the grouping must follow the axes the loop takes per realization, the batch limit and
the workers; the helpers must keep seeds, rows and columns in their order.
"""

import dataclasses
import math
import warnings

import numpy as np
import pandas as pd
import pytest
from channel_parts import Integral, mimo_scenario

import toolbox
import toolbox.studies.batching as batching
from toolbox.controllers import IMFAPC, MFAC, MFAPC, ConstrainedIMFAPC
from toolbox.network import ConstantScaling, InverseTimeScaling, Receiver
from toolbox.plants import NoDisturbance, PaperDisturbance
from toolbox.studies import Study, StudyEntry
from toolbox.studies.batching import controller_rows, group_chunks, run_group
from toolbox.studies.runner import run_chunk

pytestmark = pytest.mark.filterwarnings("ignore::toolbox.errors.TheoremConditionWarning")


def _controllers():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return (MFAC.paper(), IMFAPC.paper())


def _study(grid, controllers=None, seeds=(0, 1, 2), chunk=2, steps=30, disturbance=True, **kw):
    base = dataclasses.replace(toolbox.scenarios.paper(disturbance=disturbance), steps=steps)
    controllers = _controllers() if controllers is None else controllers
    return Study("units", {"p": base}, tuple(StudyEntry(c, ("p",)) for c in controllers), seeds, chunk_seeds=chunk,
                 grid=grid, **kw)


def _same_as_per_chunk(study, groups=1):
    found = group_chunks(study, study.chunks())
    assert len(found) == groups
    for group in found:
        out = run_group(group)
        assert len(out.rows) == len(group.chunks)
        for chunk, rows in zip(group.chunks, out.rows):
            pd.testing.assert_frame_equal(rows, run_chunk(chunk), check_exact=True, check_dtype=True)
    return found


@pytest.mark.parametrize("grid", [
    {"network.attack.arrival_prob": [0.3, 0.9]},
    {"disturbance": [NoDisturbance(), PaperDisturbance(sin_start=5, noise_amplitude=0.5, noise_start=3)]},
    {"network.quantizer.step": [0.25, 2.0]},
    {"network.quantizer.levels": [3.0, math.inf]},
    {"controller.receiver.scaling": [InverseTimeScaling(), ConstantScaling(0.5)]},
    {"controller.lam": [2.0, 30.0]},
    {"controller.eta": [0.5, 1.0], "network.attack.arrival_prob": [0.4, 0.8]},
], ids=["arrival_prob", "disturbance", "quantizer_step", "quantizer_levels", "scaling", "lam", "eta_and_h"])
def test_a_short_merged_batch_gives_each_chunk_its_own_rows(grid):
    """Each merge, on 30 steps and blocks of 2 and 1 seeds: every chunk's rows from the
    batch equal its own run's, bit for bit, in one group."""
    _same_as_per_chunk(_study(grid))


def test_a_merged_batch_with_bounds_gives_each_chunk_its_constraint_rows():
    """With the study's bounds, the constraint metrics and fallbacks of the batch rows are
    each chunk's own."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.9]}, bounds={"u_min": -0.5, "u_max": 0.5, "du_max": 0.1})
    _same_as_per_chunk(study)


def test_an_optimizer_based_law_runs_per_chunk_inside_the_merged_group():
    """A law that is not batch independent (the constrained QP step) runs each chunk on its
    own beside the merged laws; every row is still the chunk's own."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controllers = (MFAC.paper(), ConstrainedIMFAPC.paper())
    _same_as_per_chunk(_study({"network.attack.arrival_prob": [0.3, 0.9]}, controllers=controllers, steps=15))


def test_laws_that_differ_in_a_number_they_cannot_take_per_realization_run_per_chunk():
    """A law's number outside its realization fields (MFAPC's ``N``) keeps that law per
    chunk in a merged group; a grid over an MFAC number merges."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controllers = (MFAPC.paper(),)
    _same_as_per_chunk(_study({"controller.N": [2, 3], "network.attack.arrival_prob": [0.3, 0.9]},
                              controllers=controllers), groups=2)


# -- the law numbers per realization --------------------------------------------------------------------------------

def _chunks(grid, **kw):
    study = _study(grid, **kw)
    return study.chunks()


def test_law_values_give_each_realization_its_chunk_s_number():
    """The numbers that differ are one per realization (each chunk's value repeated over
    its seeds); laws that agree give an empty mapping."""
    chunks = _chunks({"controller.lam": [2.0, 30.0]})  # blocks (0, 1), (2,), (0, 1), (2,)
    values = batching._law_values(chunks, 0)
    assert list(values) == ["lam"]
    np.testing.assert_array_equal(values["lam"], [2.0, 2.0, 2.0, 30.0, 30.0, 30.0])
    assert values["lam"].dtype == np.float64
    assert batching._law_values(_chunks({"network.attack.arrival_prob": [0.3, 0.9]}), 1) == {}
    two = batching._law_values(_chunks({"controller.lam": [2.0, 30.0], "controller.eta": [0.5, 1.0]}), 0)
    assert sorted(two) == ["eta", "lam"]
    np.testing.assert_array_equal(two["eta"], [0.5] * 3 + [1.0] * 3 + [0.5] * 3 + [1.0] * 3)


def test_law_values_refuse_laws_of_other_types_or_numbers_not_taken_per_realization():
    """Laws of different types, a differing field outside ``realization_fields``, or a
    differing number that is not a single number give None (each chunk then runs alone)."""
    chunks = _chunks({"controller.lam": [2.0, 30.0]})
    other = dataclasses.replace(chunks[2], entries=(IMFAPC.paper(), chunks[2].entries[1]))
    assert batching._law_values([chunks[0], other], 0) is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mfapc = _chunks({"controller.N": [2, 3]}, controllers=(MFAPC.paper(),))
    assert batching._law_values(mfapc, 0) is None

    @dataclasses.dataclass(frozen=True)
    class Vector(toolbox.controllers.MFACLaw):
        realization_fields = ("lam",)

    a = dataclasses.replace(chunks[0], entries=(dataclasses.replace(chunks[0].entries[0], law=Vector()),))
    b = dataclasses.replace(chunks[1], entries=(dataclasses.replace(chunks[1].entries[0], law=Vector()),))
    object.__setattr__(b.entries[0].law, "lam", np.array([1.0, 2.0]))
    assert batching._law_values([a, b], 0) is None
    object.__setattr__(b.entries[0].law, "lam", np.array([5.0]))
    np.testing.assert_array_equal(batching._law_values([a, b], 0)["lam"], [a.entries[0].law.lam] * 2 + [5.0])


def test_values_are_equal_elementwise_when_they_are_arrays():
    """Numbers compare as numbers; arrays compare as a whole (``array_equal``)."""
    assert batching._equal(1.0, 1) and not batching._equal(1.0, 2.0)
    assert batching._equal(np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    assert not batching._equal(np.array([1.0, 2.0]), np.array([1.0, 3.0]))
    assert not batching._equal(np.array([1.0, 2.0]), np.array([1.0]))


# -- grouping -----------------------------------------------------------------------------------------------------

def test_groups_follow_the_fixed_axes_and_keep_the_chunk_order():
    """Chunks merge across the per-realization axis only; a fixed axis (``steps``) splits
    them; groups are ordered by their first chunk."""
    study = _study({"steps": [20, 30], "network.attack.arrival_prob": [0.3, 0.9]})
    groups = group_chunks(study, study.chunks())
    assert [[c.point for c in g.chunks] for g in groups] == [[0, 0, 1, 1], [2, 2, 3, 3]]
    assert all(not g.replicas and g.keep is None for g in groups)
    assert [g.realizations for g in groups] == [6, 6]
    pending = study.chunks()[::-1]
    firsts = [g.chunks[0].id for g in group_chunks(study, pending)]
    assert firsts == [pending[0].id, pending[4].id]


def test_groups_hold_at_most_max_batch_realizations_and_at_least_one_chunk():
    """A group is closed before a chunk would take it past ``max_batch``; a chunk larger than
    the limit still makes a group of its own."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]}, seeds=tuple(range(4)), chunk=2)
    sizes = lambda groups: [[len(c.seeds) for c in g.chunks] for g in groups]  # noqa: E731
    assert sizes(group_chunks(study, study.chunks(), max_batch=4)) == [[2, 2], [2, 2], [2, 2]]
    assert sizes(group_chunks(study, study.chunks(), max_batch=5)) == [[2, 2], [2, 2], [2, 2]]
    assert sizes(group_chunks(study, study.chunks(), max_batch=6)) == [[2, 2, 2], [2, 2, 2]]
    assert sizes(group_chunks(study, study.chunks(), max_batch=1)) == [[2]] * 6
    assert sizes(group_chunks(study, study.chunks())) == [[2] * 6]


def test_groups_are_split_for_the_workers():
    """With ``parts`` workers the chunks of one key go into at least that many groups (of
    about equal realizations), never more groups than chunks."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]}, seeds=tuple(range(4)), chunk=2)
    count = lambda parts: len(group_chunks(study, study.chunks(), parts=parts))  # noqa: E731
    assert [count(p) for p in (0, 1, 2, 3, 4, 6, 12)] == [1, 1, 2, 3, 6, 6, 6]


def test_long_runs_merge_fewer_points(monkeypatch):
    """The memory bound: a group holds as many realizations as ``MAX_GROUP_BYTES`` over one
    realization's bytes (the plant's widest side, the longest horizon)."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]}, seeds=tuple(range(4)), chunk=2)
    one = batching.run_bytes(30, 1, 5)
    monkeypatch.setattr(batching, "MAX_GROUP_BYTES", 4 * one)
    assert [len(g.chunks) for g in group_chunks(study, study.chunks())] == [2, 2, 2]
    monkeypatch.setattr(batching, "MAX_GROUP_BYTES", 4 * one - 1)
    assert [len(g.chunks) for g in group_chunks(study, study.chunks())] == [1] * 6
    asked = []
    monkeypatch.setattr(batching, "run_bytes", lambda *a: asked.append(a) or 1)
    group_chunks(study, study.chunks())
    assert asked == [(30, 1, 5)]


def test_chunks_without_a_merged_axis_group_by_point_and_draws():
    """Without a per-realization axis, or without a batch-independent controller, chunks
    group only as replicas: one point, blocks of one size drawing the same inputs."""
    study = _study({"steps": [20, 30]}, seeds=(0, 1, 2, 3), chunk=2)
    groups = group_chunks(study, study.chunks())
    assert [len(g.chunks) for g in groups] == [1, 1, 1, 1] and not any(g.replicas for g in groups)
    calm = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper(disturbance=False)), steps=30)
    still = Study("still", {"p": calm}, tuple(StudyEntry(c, ("p",)) for c in _controllers()), (0, 1, 2, 3, 4),
                  chunk_seeds=2, grid={"steps": [20, 30]})
    groups = group_chunks(still, still.chunks())
    assert [[len(c.seeds) for c in g.chunks] for g in groups] == [[2, 2], [1], [2, 2], [1]]
    assert [g.replicas for g in groups] == [True, False, True, False]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        qp = _study({"network.attack.arrival_prob": [0.3, 0.9]}, controllers=(ConstrainedIMFAPC.paper(),))
    assert [len(g.chunks) for g in group_chunks(qp, qp.chunks())] == [1, 1, 1, 1]


def test_replicated_blocks_give_the_first_block_s_rows_with_their_own_seeds():
    """Replicas run the first block and give every other block its rows with the block's
    own seeds, in its dtype; the result equals each block's own run."""
    calm = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper(disturbance=False)), steps=30)
    still = Study("still", {"p": calm}, tuple(StudyEntry(c, ("p",)) for c in _controllers()), (3, 1, 4, 5),
                  chunk_seeds=2)
    (group,) = group_chunks(still, still.chunks())
    assert group.replicas
    out = run_group(group)
    for chunk, rows in zip(group.chunks, out.rows):
        pd.testing.assert_frame_equal(rows, run_chunk(chunk), check_exact=True, check_dtype=True)
    assert list(out.rows[1]["seed"]) == [4, 5, 4, 5]


def test_with_seeds_gives_each_controller_s_rows_the_chunk_s_seeds():
    """Another block's rows get this chunk's seeds, seed by seed for every controller, in
    the rows' own dtype; the rows given are not changed."""
    chunk = dataclasses.replace(_chunks({"network.attack.arrival_prob": [0.3]})[0], seeds=(7, 9))
    rows = pd.DataFrame({"seed": np.zeros(4, dtype=np.int32), "controller": ["a", "a", "b", "b"]})
    out = batching._with_seeds(rows, chunk)
    assert list(out["seed"]) == [7, 9, 7, 9] and out["seed"].dtype == np.int32
    assert list(out["controller"]) == ["a", "a", "b", "b"] and list(rows["seed"]) == [0, 0, 0, 0]


# -- rows and tables ----------------------------------------------------------------------------------------------

def test_a_chunk_table_starts_with_scenario_and_point():
    """The chunk's table is its controllers' rows in order, led by the scenario name and
    the point (as int64)."""
    chunk = _chunks({"network.attack.arrival_prob": [0.3, 0.9]})[3]
    a, b = pd.DataFrame({"seed": [2], "mae": [1.0]}), pd.DataFrame({"seed": [2], "mae": [2.0]})
    table = batching._chunk_table(chunk, [a, b])
    assert list(table.columns) == ["scenario", "point", "seed", "mae"]
    assert list(table["scenario"]) == ["p", "p"] and list(table["point"]) == [1, 1]
    assert table["point"].dtype == np.int64 and list(table["mae"]) == [1.0, 2.0]
    assert list(table.index) == [0, 1]


def test_controller_rows_add_the_constraint_metrics_only_with_bounds():
    """Without bounds, the metrics alone; with bounds, the constraint metrics of the run's
    inputs against them and the fallback count, one per row."""
    from toolbox.metrics import constraint_metrics

    chunk = _study({}, seeds=(0, 1), bounds={"u_max": 0.2, "du_max": 0.05}).chunks()[0]
    res = toolbox.simulate(chunk.scenario, chunk.entries[0], seeds=chunk.seeds)
    rows = controller_rows(chunk, res)
    expected = constraint_metrics(res.u, u_max=0.2, du_max=0.05)
    for name, values in expected.items():
        np.testing.assert_array_equal(rows[name], values)
    assert rows["fallbacks"].isna().all() and len(rows) == 2
    plain = _study({}, seeds=(0, 1)).chunks()[0]
    bare = controller_rows(plain, res)
    assert not set(expected) & set(bare.columns) and "fallbacks" not in bare.columns
    pd.testing.assert_frame_equal(bare, res.metrics())


def test_a_position_is_the_seed_s_row_after_the_chunks_before_it():
    """The kept seed's batch row is its index in its chunk plus the rows before the chunk."""
    chunk = _chunks({"network.attack.arrival_prob": [0.3]})[0]
    assert batching._position(chunk, 1) == slice(1, 2)
    assert batching._position(chunk, 0, 4) == slice(4, 5)


# -- the kept seed and several channels -------------------------------------------------------------------------------

def test_the_kept_seed_of_a_single_channel_batch_is_its_own_run():
    """The kept realization cut from a merged batch is that seed's own run: every signal
    (the reference, shared by all realizations, whole), the bits, the controller's name,
    no per-channel bits on a single channel, its seed in the metadata."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.9]})
    (group,) = group_chunks(study, study.chunks())
    kept = run_group(dataclasses.replace(group, keep=2)).kept
    last = [c for c in group.chunks if 2 in c.seeds][-1]
    for j, entry in enumerate(study.entries):
        alone = toolbox.simulate(last.scenario, entry.controller, seeds=[2])
        got = kept["p", j]
        assert got.controller == alone.controller and got.channel_bits is None
        assert sorted(got.signals) == sorted(alone.signals)
        for name, value in alone.signals.items():
            np.testing.assert_array_equal(got.signals[name], value)
        np.testing.assert_array_equal(got.bits, alone.bits)
        assert list(got.seeds) == [2] and got.metadata["seeds"] == [2]


@dataclasses.dataclass(frozen=True)
class _ElementwiseIntegral(Integral):
    batch_independent = True


def test_merged_quantizer_steps_on_a_plant_with_channels_give_each_chunk_its_rows():
    """A quantizer-step axis on a two-channel plant merges into one batch whose stacked
    quantizer has a step per channel; each chunk's rows are its own run's."""
    scenario = dataclasses.replace(mimo_scenario(), steps=30)
    entries = (StudyEntry(toolbox.controllers.Controller(_ElementwiseIntegral(), receiver=Receiver.imfapc()), ("m",)),)
    study = Study("mimo", {"m": scenario}, entries, (0, 1, 2), chunk_seeds=2,
                  grid={"network.quantizer.step": [(0.25, 0.5), (1.0, 2.0)]})
    _same_as_per_chunk(study)


def test_a_short_disturbance_acts_within_the_run():
    """The disturbance of the merged-disturbance case acts within its 30 steps (noise and
    sine both), so that the merge is tested on numbers that differ."""
    d = PaperDisturbance(sin_start=5, noise_amplitude=0.5, noise_start=3).realize(np.array([0, 1]), 30, 1)
    assert np.all(d[:, :4] == 0) and np.all(d[:, 6:] != 0)


def test_a_merged_batch_shows_no_progress(capsys):
    """A task's batch runs without a progress display of its own (the study's bar counts
    chunks): nothing is written to standard error."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.9]})
    (group,) = group_chunks(study, study.chunks())
    run_group(group)
    assert capsys.readouterr().err == ""


def test_controller_rows_on_a_plant_with_channels_measure_each_input_against_the_bounds():
    """With several channels the constraint metrics are one row per channel and one for all,
    each against the study's bounds; the fallbacks repeat per row."""
    from toolbox.metrics import channel_constraint_metrics

    scenario = dataclasses.replace(mimo_scenario(), steps=30)
    controller = toolbox.controllers.Controller(_ElementwiseIntegral(), receiver=Receiver.imfapc())
    study = Study("mimo", {"m": scenario}, (StudyEntry(controller, ("m",)),), (0, 1), chunk_seeds=2,
                  bounds={"u_max": 0.5, "du_max": 0.1})
    chunk = study.chunks()[0]
    res = toolbox.simulate(chunk.scenario, controller, seeds=chunk.seeds)
    rows = controller_rows(chunk, res)
    expected = channel_constraint_metrics(res.u, chunk.rows_per_run - 1, u_max=0.5, du_max=0.1)
    assert len(rows) == 2 * chunk.rows_per_run
    for name, values in expected.items():
        np.testing.assert_array_equal(rows[name], values.reshape(-1))
    assert rows["violations"].sum() > 0  # the bounds are met and broken: a check that can fail
    assert rows["fallbacks"].isna().all()


def test_a_merged_axis_with_one_chunk_makes_one_group():
    """A key with a single chunk (one value, one block) is a group of its own."""
    study = _study({"network.attack.arrival_prob": [0.5]}, seeds=(0, 1), chunk=2)
    groups = group_chunks(study, study.chunks())
    assert [len(g.chunks) for g in groups] == [1] and not groups[0].replicas


def test_a_batch_limit_of_one_realization_runs_each_one_seed_chunk_alone():
    """With one seed per chunk and ``max_batch=1`` every chunk is a group of its own."""
    study = _study({"network.attack.arrival_prob": [0.3, 0.9]}, seeds=(0, 1, 2), chunk=1)
    assert [len(g.chunks) for g in group_chunks(study, study.chunks(), max_batch=1)] == [1] * 6
    assert [len(g.chunks) for g in group_chunks(study, study.chunks(), max_batch=2)] == [2, 2, 2]


def test_controller_rows_count_an_optimizer_s_fallbacks():
    """With bounds, an optimizer-based controller's fallbacks are counted per run (numbers,
    not NaN)."""
    from toolbox.metrics import fallback_counts

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        qp = ConstrainedIMFAPC.paper()
    chunk = _study({}, controllers=(qp,), seeds=(0, 1), steps=10, bounds={"u_max": 0.2}).chunks()[0]
    res = toolbox.simulate(chunk.scenario, qp, seeds=chunk.seeds)
    rows = controller_rows(chunk, res)
    np.testing.assert_array_equal(rows["fallbacks"], fallback_counts(res))
    assert not rows["fallbacks"].isna().any()
