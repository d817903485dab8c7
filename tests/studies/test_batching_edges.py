"""Grid points run as one batch, at the edges the per-point comparisons of test_batching.py do not
reach (toolbox/studies/batching.py): the kept seed of a merged group (not the first seed of its
chunk, not the first chunk of its batch) is that seed's own run, bit for bit, with its records
(seeds, bits per channel, divergence); a chunk's rows from its controllers' results are the rows
its group gives.

Bit for bit: the law declares itself batch independent (its rows do not depend on the batch),
so the kept realization cut from the stacked batch equals the run of that seed alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from channel_parts import Integral, TwoFirstOrder, mimo_scenario

import toolbox
from toolbox.network import BernoulliDoS, Network, Receiver
from toolbox.plants import ChannelDisturbance, NoDisturbance, PaperDisturbance
from toolbox.studies import Study, StudyEntry, run_study
from toolbox.studies.batching import ChunkGroup, chunk_rows, group_chunks, run_group


@dataclasses.dataclass(frozen=True)
class ElementwiseIntegral(Integral):
    batch_independent = True


@dataclasses.dataclass(frozen=True)
class HalfSecondPair(TwoFirstOrder):
    """The pair sampled every 0.5 s: the kept results carry the plant's sample time."""

    @property
    def sample_time(self):
        return 0.5


def _study(scenario=None, **kw):
    entries = (StudyEntry(toolbox.controllers.Controller(ElementwiseIntegral(), receiver=Receiver.imfapc()), ("m",)),
               StudyEntry(toolbox.controllers.Controller(ElementwiseIntegral(k=0.2), receiver=Receiver.naive(),
                                                         label="naive"), ("m",)))
    scenario = dataclasses.replace(mimo_scenario() if scenario is None else scenario, steps=30)
    return Study("edges", {"m": scenario}, entries, (0, 1, 2), chunk_seeds=3, **kw)


def test_the_kept_seed_of_a_merged_group_is_that_seeds_own_run():
    scenario = dataclasses.replace(mimo_scenario(), plant=HalfSecondPair())
    study = _study(grid={"network.attack.arrival_prob": [0.4, 0.8]}, scenario=scenario)
    (group,) = group_chunks(study, study.chunks())
    assert len(group.chunks) == 2  # seeds 0 1 2 of point 0, then of point 1: seed 2 is batch row 5
    kept = run_group(dataclasses.replace(group, keep=2)).kept
    last = group.chunks[1]  # the chunks share the scenario name: the last one holding the seed is kept
    for j, entry in enumerate(study.entries):
        alone = toolbox.simulate(last.scenario, entry.controller, seeds=[2])
        got = kept["m", j]
        np.testing.assert_array_equal(got.y, alone.y)
        np.testing.assert_array_equal(got.u, alone.u)
        np.testing.assert_array_equal(got.seeds, [2])
        assert got.metadata["seeds"] == [2]
        np.testing.assert_array_equal(got.bits, alone.bits)
        assert alone.channel_bits is not None
        np.testing.assert_array_equal(got.channel_bits, alone.channel_bits)
        np.testing.assert_array_equal(got.diverged_at, alone.diverged_at)
        assert got.dt == alone.dt == 0.5
        assert got.y.base is None or got.y.base.shape == got.y.shape  # a copy: not a view of the batch


def test_a_chunks_rows_from_its_results_are_the_rows_its_group_gives():
    study = _study(bounds={"u_min": -1.0, "u_max": 1.0})
    chunk = study.chunks()[0]
    results = [toolbox.simulate(chunk.scenario, entry, seeds=chunk.seeds) for entry in chunk.entries]
    rows = chunk_rows(chunk, results)
    pd.testing.assert_frame_equal(rows, run_group(ChunkGroup((chunk,))).rows[0], check_exact=True)
    assert list(rows.columns[:2]) == ["scenario", "point"] and len(rows) == chunk.rows
    assert (rows["scenario"] == "m").all() and (rows["point"] == chunk.point).all()


def _merged_equals_per_point(study):
    assert len(group_chunks(study, study.chunks())) == 1  # the points merged into one batch
    per_point = run_study(study, store=False, batch_points=False).runs
    merged = run_study(study, store=False).runs
    pd.testing.assert_frame_equal(merged, per_point, check_exact=True, check_dtype=True)


def test_merged_points_with_a_disturbance_per_output_channel():
    # Each point's disturbance is drawn per channel (one stream each), as its own run draws it.
    disturbance = ChannelDisturbance((PaperDisturbance(), PaperDisturbance(noise_amplitude=0.5)))
    study = _study(grid={"network.attack.arrival_prob": [0.4, 0.8]}, scenario=mimo_scenario(disturbance=disturbance))
    _merged_equals_per_point(study)


def test_merged_points_without_a_quantizer():
    scenario = dataclasses.replace(mimo_scenario(), network=Network(BernoulliDoS(0.6), None, packets="independent"))
    study = _study(grid={"network.attack.arrival_prob": [0.4, 0.8]}, scenario=scenario)
    _merged_equals_per_point(study)


def test_the_kept_seed_of_replicated_seed_blocks_is_its_own_run():
    # No attack, no noise: the blocks of seeds (0, 1) and (2, 3) draw the same inputs and are run once.
    scenario = dataclasses.replace(mimo_scenario(), network=Network.ideal())
    study = _study(scenario=scenario)
    study = dataclasses.replace(study, seeds=(0, 1, 2, 3), chunk_seeds=2)
    (group,) = group_chunks(study, study.chunks())
    assert group.replicas and len(group.chunks) == 2
    kept = run_group(dataclasses.replace(group, keep=1)).kept
    for j, entry in enumerate(study.entries):
        alone = toolbox.simulate(group.chunks[0].scenario, entry.controller, seeds=[1])
        np.testing.assert_array_equal(kept["m", j].y, alone.y)
        np.testing.assert_array_equal(kept["m", j].seeds, [1])


def _blocks(scenario, controller):
    return Study("blocks", {"s": scenario}, (StudyEntry(controller, ("s",)),), (0, 1, 2, 3), chunk_seeds=2)


@pytest.mark.parametrize("case", ["attack", "noise"])
def test_seed_blocks_whose_draws_agree_only_at_the_start_are_not_replicas(case):
    # Blocks (0, 1) and (2, 3): their arrivals (packets through at 95 %) or their noise (from t = 6 on)
    # are the same at t = 0 and 1, and not later: each block is run with its own draws.
    base = dataclasses.replace(toolbox.scenarios.paper(disturbance=False), steps=30)
    if case == "attack":
        scenario = dataclasses.replace(base, network=Network(BernoulliDoS(0.95)))
    else:
        scenario = dataclasses.replace(base, network=Network.ideal(),
                                       disturbance=PaperDisturbance(noise_start=5, noise_amplitude=0.5))
    seeds = np.arange(4)
    h = scenario.network.arrivals(seeds, 30, 1)
    d = scenario.disturbance.realize(seeds, 30, 1)
    assert np.array_equal(h[:2, :2], h[2:, :2]) and np.array_equal(d[:2, :2], d[2:, :2])
    assert not (np.array_equal(h[:2], h[2:]) and np.array_equal(d[:2], d[2:]))
    study = _blocks(scenario, toolbox.controllers.Controller(ElementwiseIntegral()))
    groups = group_chunks(study, study.chunks())
    assert [(len(g.chunks), g.replicas) for g in groups] == [(1, False), (1, False)]


def test_seed_blocks_of_a_plant_with_a_disturbance_per_channel_are_grouped_by_their_draws():
    noisy = PaperDisturbance(noise_start=5, noise_amplitude=0.5)
    scenario = dataclasses.replace(mimo_scenario(disturbance=ChannelDisturbance((noisy, noisy))),
                                   network=Network.ideal(), steps=30)
    study = _blocks(scenario, toolbox.controllers.Controller(ElementwiseIntegral()))
    assert len(group_chunks(study, study.chunks())) == 2  # the noise differs from block to block
    calm = _blocks(dataclasses.replace(scenario, disturbance=ChannelDisturbance((NoDisturbance(), NoDisturbance()))),
                   study.entries[0].controller)
    (group,) = group_chunks(calm, calm.chunks())
    assert group.replicas


def test_seed_blocks_whose_arrivals_agree_on_one_channel_only_are_not_replicas():
    # Independent packets per channel at 90 %: over 5 steps blocks (0, 1) and (2, 3) lose the same
    # packets of channel 0, not of channel 1.
    network = Network(BernoulliDoS(0.9), None, packets="independent")
    scenario = dataclasses.replace(mimo_scenario(), network=network, steps=5)
    h = network.arrivals(np.arange(4), 5, 2)
    assert np.array_equal(h[:2, :, 0], h[2:, :, 0]) and not np.array_equal(h[:2, :, 1], h[2:, :, 1])
    study = _blocks(scenario, toolbox.controllers.Controller(ElementwiseIntegral()))
    assert [g.replicas for g in group_chunks(study, study.chunks())] == [False, False]
