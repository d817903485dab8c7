"""Grid points run as one batch: the same rows, bit for bit, as every chunk run on its own;
the groups, the store, resuming and the backends."""

import dataclasses
import math
import warnings

import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC, ConstrainedIMFAPC, ControllerPreset
from toolbox.network import BernoulliDoS, ConstantScaling, GeometricScaling, GilbertElliottDoS, InverseTimeScaling
from toolbox.plants import NoDisturbance, PaperDisturbance
from toolbox.registry import kinds
from toolbox.studies import Study, StudyEntry, run_study
from toolbox.studies.batching import MAX_BATCH, group_chunks, per_realization_key, run_group
from toolbox.studies.store import ResultStore

STEPS = 120
#: Seeds and chunk size: blocks of 4, 4 and 2 seeds, so that blocks of unequal size stack.
SEEDS, CHUNK = tuple(range(10)), 4


def _presets():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper presets' theorem-condition warnings
        return (MFAC.paper(), MFAPC.paper(), QDDMFAPC.paper(), IMFAPC.paper())


def _study(grid, controllers=None, steps=STEPS, seeds=SEEDS, disturbance=True):
    base = dataclasses.replace(toolbox.scenarios.paper(disturbance=disturbance), steps=steps)
    controllers = _presets() if controllers is None else controllers
    return Study("batching", {"paper": base}, tuple(StudyEntry(c, ("paper",)) for c in controllers), seeds,
                 chunk_seeds=CHUNK, grid=grid)


def _same_rows(study, **kwargs):
    per_point = run_study(study, store=False, batch_points=False).runs
    merged = run_study(study, store=False, **kwargs)
    pd.testing.assert_frame_equal(merged.runs, per_point, check_exact=True, check_dtype=True)
    return merged


@pytest.mark.parametrize("grid", [
    {"network.attack.arrival_prob": [0.3, 0.6, 0.9]},
    {"network.attack": [BernoulliDoS(0.5), GilbertElliottDoS()]},
    {"disturbance": [NoDisturbance(), PaperDisturbance(), PaperDisturbance(noise_amplitude=0.5)]},
    {"network.quantizer.step": [0.25, 1.0, 3.0]},
    {"network.quantizer.levels": [2.0, 15.0, math.inf]},
    {"controller.receiver.scaling": [InverseTimeScaling(), ConstantScaling(0.5), GeometricScaling(ratio=0.9)]},
    {"network.attack.arrival_prob": [0.4, 0.8], "network.quantizer.step": [0.5, 2.0]},
], ids=["arrival_prob", "attack_model", "disturbance", "quantizer_step", "quantizer_levels", "scaling", "two_axes"])
def test_merged_points_give_the_rows_of_the_per_point_runs_bit_for_bit(grid):
    study = _study(grid)
    assert len(group_chunks(study, study.chunks())) == 1  # every chunk in one batch
    _same_rows(study)


def test_a_diverging_point_in_a_merged_batch_keeps_its_per_point_rows():
    # A point whose runs leave the bound (and stop) beside points whose runs go on.
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=STEPS, divergence_bound=6.0)
    study = Study("batching", {"paper": base}, tuple(StudyEntry(c, ("paper",)) for c in _presets()), SEEDS,
                  chunk_seeds=CHUNK, grid={"network.attack.arrival_prob": [0.05, 1.0]})
    out = _same_rows(study)
    assert out.runs["diverged"].any() and not out.runs["diverged"].all()


def test_an_optimizer_based_law_runs_per_point_beside_merged_ones():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        constrained = dataclasses.replace(ConstrainedIMFAPC.paper(u_max=2.0), label="constrained")
    study = _study({"network.attack.arrival_prob": [0.5, 0.9]}, controllers=(IMFAPC.paper(), constrained), steps=40,
                   seeds=(0, 1, 2))
    _same_rows(study)
    calls = []
    real = toolbox.studies.batching.simulate

    def spy(scenario, controller, seeds):
        calls.append((controller.label, tuple(seeds)))
        return real(scenario, controller, seeds=seeds)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(toolbox.studies.batching, "simulate", spy)
        run_group(group_chunks(study, study.chunks())[0])
    assert calls == [("constrained", (0, 1, 2))] * 2  # once per point, on the point's own seeds


def test_keys_the_loop_takes_per_realization():
    for key in ("network.attack", "network.attack.arrival_prob", "scenario.network.attack.success_prob",
                "network.packets", "disturbance", "disturbance.noise_amplitude", "network.quantizer.step",
                "network.quantizer.levels"):
        assert per_realization_key(key), key
    assert per_realization_key("controller.receiver.scaling")
    for key in ("controller.lam", "controller.law.rho", "controller.eta", "controller.mu"):
        assert per_realization_key(key), key
    for key in ("network", "network.quantizer", "steps", "reference.amplitude", "controller.eps",
                "controller.N", "controller.law", "controller.receiver", "controller.receiver.compensation",
                "plant.a"):
        assert not per_realization_key(key), key


def test_groups_follow_the_axes_the_loop_cannot_take_per_realization():
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9], "controller.eps": [1e-3, 1e-2]}, steps=20)
    groups = group_chunks(study, study.chunks())
    values = study.point_values()
    assert len(groups) == 2  # one per eps, each holding the three arrival probabilities
    for g in groups:
        assert len({values[c.point][1] for c in g.chunks}) == 1
        assert sorted({values[c.point][0] for c in g.chunks}) == [0.3, 0.6, 0.9]
        assert g.realizations == 3 * len(SEEDS)
    assert sorted(c.id for g in groups for c in g.chunks) == sorted(c.id for c in study.chunks())
    # Only a law's number no law takes per realization swept, or only optimizer-based laws:
    # every chunk on its own.
    eps_only = _study({"controller.eps": [1e-3, 1e-2]}, steps=20)
    assert all(len(g.chunks) == 1 for g in group_chunks(eps_only, eps_only.chunks()))
    lam_only = _study({"controller.lam": [10.0, 20.0]}, steps=20)
    assert [g.realizations for g in group_chunks(lam_only, lam_only.chunks())] == [2 * len(SEEDS)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        constrained = _study({"network.attack.arrival_prob": [0.3, 0.6]}, controllers=(ConstrainedIMFAPC.paper(),),
                             steps=20)
    assert all(len(g.chunks) == 1 for g in group_chunks(constrained, constrained.chunks()))


def test_groups_are_bounded_in_size_and_split_for_parallel_workers():
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]}, steps=20)
    assert [g.realizations for g in group_chunks(study, study.chunks(), max_batch=12)] == [10, 10, 10]
    assert [g.realizations for g in group_chunks(study, study.chunks(), max_batch=1)] == [4, 4, 2] * 3
    assert [g.realizations for g in group_chunks(study, study.chunks(), parts=2)] == [14, 14, 2]
    assert MAX_BATCH >= 250


def test_resume_after_a_partial_store_computes_only_the_missing_chunks(tmp_path):
    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]})
    reference = run_study(study, store=False, batch_points=False).runs
    first = run_study(study, store=tmp_path)
    assert first.computed == 9 and first.reused == 0
    store = ResultStore(tmp_path, study.name, study.config(strict=True))
    assert store.finished() == sorted(c.id for c in study.chunks())  # one file per chunk, merged or not
    lost = [c.id for c in study.chunks()][1::3]
    for chunk_id in lost:
        store.discard(chunk_id)
    seen = []
    again = run_study(study, store=tmp_path, on_chunk=lambda chunk, rows: seen.append(chunk.id))
    assert again.computed == len(lost) and again.reused == 9 - len(lost) and sorted(seen) == sorted(lost)
    pd.testing.assert_frame_equal(again.runs, reference, check_exact=True)
    # The same store serves the per-point path: the chunks' files and fingerprints are unchanged.
    old = run_study(study, store=tmp_path, batch_points=False)
    assert old.reused == 9 and old.computed == 0


def test_joblib_and_dask_give_the_rows_of_the_per_point_runs(tmp_path):
    study = _study({"network.attack.arrival_prob": [0.4, 0.8]}, steps=60)
    assert len(group_chunks(study, study.chunks(), parts=2)) == 2  # each worker gets a merged group
    _same_rows(study, backend="joblib", workers=2)
    _same_rows(study, backend="dask", workers=2)


def test_every_law_declares_whether_its_rows_are_batch_independent():
    # As tests/contracts/test_batch_independence.py finds them: the optimizer-based kinds agree with
    # their batch to a solver tolerance only; every other registered kind is bit for bit.
    optimizer_based = {"NMPC", "ConstrainedIMFAPC", "DeePC"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for kind, preset in kinds("controller").items():
            if not isinstance(preset, ControllerPreset):
                continue
            for variant in preset.variants:
                law = preset.variant(variant).law
                assert law.batch_independent is (kind not in optimizer_based), (kind, variant)


def test_run_loop_with_given_draws_equals_simulate():
    scenario = dataclasses.replace(toolbox.scenarios.paper(disturbance=True), steps=80)
    controller = _presets()[3]
    seeds = np.array([3, 5, 8])
    from toolbox.progress import Progress
    from toolbox.simulate import run_loop

    h = scenario.network.arrivals(seeds, scenario.steps)
    d = scenario.disturbance.realize(seeds, scenario.steps)
    with Progress(scenario.steps, False, desc="", unit="step") as bar:
        given = run_loop(scenario, controller, seeds, bar, arrivals=h, disturbance=d)
    alone = toolbox.simulate(scenario, controller, seeds=seeds)
    pd.testing.assert_frame_equal(given.metrics(), alone.metrics(), check_exact=True)
    np.testing.assert_array_equal(given.y, alone.y)


def test_the_figures_of_a_study_without_grid_use_the_first_seed_as_its_chunk_ran_it(tmp_path):
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=60)
    study = Study("figures", {"paper": base}, tuple(StudyEntry(c, ("paper",)) for c in _presets()[2:]), (4, 5, 6),
                  chunk_seeds=2)
    calls = []
    real = toolbox.studies.runner.simulate

    def spy(scenario, controller, seeds):
        calls.append(tuple(seeds))
        return real(scenario, controller, seeds=seeds)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(toolbox.studies.runner, "simulate", spy)
        out = run_study(study, tmp_path / "a")
        assert calls == []  # the chunk of seed 4 handed its signals back
        again = run_study(study, tmp_path / "a")  # every chunk from the store: seed 4 simulated again
        assert again.reused == 2 and calls == [(4,), (4,)]
    assert sorted(p.name for p in out.files if p.suffix == ".png") == ["paper_error.png", "paper_u.png",
                                                                        "paper_y.png"]
    kept = run_group(dataclasses.replace(group_chunks(study, study.chunks())[0], keep=4)).kept
    alone = toolbox.simulate(base, study.entries[1].controller, seeds=[4])
    np.testing.assert_array_equal(kept["paper", 1].y, alone.y)
    np.testing.assert_array_equal(kept["paper", 1].u, alone.u)


def test_long_runs_merge_fewer_points():
    from toolbox.simulate import run_bytes
    from toolbox.studies import batching

    study = _study({"network.attack.arrival_prob": [0.3, 0.6, 0.9]}, steps=20)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(batching, "MAX_GROUP_BYTES", 9 * run_bytes(20, 1, 5))
        assert [g.realizations for g in group_chunks(study, study.chunks())] == [8, 6, 6, 8, 2]


def test_merged_points_on_a_plant_with_channels_give_the_per_point_rows():
    from channel_parts import Integral, mimo_scenario

    from toolbox.network import Receiver

    class ElementwiseIntegral(Integral):
        batch_independent = True

    entries = (StudyEntry(toolbox.controllers.Controller(ElementwiseIntegral(), receiver=Receiver.imfapc()), ("m",)),
               StudyEntry(toolbox.controllers.Controller(ElementwiseIntegral(k=0.2), receiver=Receiver.naive(),
                                                         label="naive"), ("m",)))
    grid = {"network.attack.arrival_prob": [0.4, 0.8], "network.quantizer.step": [(0.25, 0.5), (0.1, 1.0)],
            "network.packets": ["joint", "independent"],
            "controller.receiver.scaling": [InverseTimeScaling(), ConstantScaling(0.5)]}
    study = Study("mimo", {"m": mimo_scenario()}, entries, (0, 1, 2), chunk_seeds=2, grid=grid,
                  bounds={"u_min": -1.0, "u_max": 1.0})
    assert len(group_chunks(study, study.chunks())) == 1
    _same_rows(study)


def test_seed_blocks_of_a_scenario_without_randomness_are_run_once():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controllers = (MFAC.paper(), dataclasses.replace(ConstrainedIMFAPC.paper(u_max=2.0), label="constrained"))
    ideal = dataclasses.replace(toolbox.scenarios.paper(), network=toolbox.network.Network.ideal(), steps=40)
    attacked = dataclasses.replace(toolbox.scenarios.paper(), steps=40)
    study = Study("ideal", {"ideal": ideal, "attacked": attacked}, tuple(StudyEntry(c, ("ideal", "attacked"))
                                                                        for c in controllers),
                  tuple(range(7)), chunk_seeds=3)  # blocks of 3, 3 and 1 seeds
    groups = group_chunks(study, study.chunks())
    assert [(len(g.chunks), g.replicas) for g in groups] == [(2, True), (1, False), (1, False), (1, False),
                                                             (1, False)]
    calls = []
    real = toolbox.studies.batching.simulate

    def spy(scenario, controller, seeds):
        calls.append((scenario.network.attack == ideal.network.attack, tuple(seeds)))
        return real(scenario, controller, seeds=seeds)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(toolbox.studies.batching, "simulate", spy)
        merged = run_study(study, store=False).runs
    assert sorted(seeds for ideal_run, seeds in calls if ideal_run) == [(0, 1, 2)] * 2 + [(6,)] * 2
    per_point = run_study(study, store=False, batch_points=False).runs
    pd.testing.assert_frame_equal(merged, per_point, check_exact=True, check_dtype=True)


@pytest.mark.parametrize("grid", [
    {"controller.lam": [5.0, 18.0, 40.0]},
    {"controller.rho": [0.3, 0.7, 1.0]},
    {"controller.eta": [0.2, 0.6, 1.0]},
    {"controller.mu": [0.5, 1.0, 3.0]},
    {"controller.lam": [10.0, 30.0], "network.attack.arrival_prob": [0.4, 0.8]},
], ids=["lam", "rho", "eta", "mu", "lam_and_arrival_prob"])
def test_merged_points_over_a_law_s_numbers_give_the_per_point_rows_bit_for_bit(grid):
    """The MFAC family's single-channel runs take eta, mu, lam and rho per realization: a
    grid over them runs as one batch with each chunk's rows exactly its own run's, for
    the four paper laws, IMFAPC with Nu = 3 (lam in the solve of (22)) and the robust
    variant (the stale-data step)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controllers = (*_presets(), dataclasses.replace(IMFAPC.paper(Nu=3), label="IMFAPC Nu=3"),
                       dataclasses.replace(IMFAPC.robust(), label="robust"))
    study = _study(grid, controllers=controllers, steps=80)
    assert len(group_chunks(study, study.chunks())) == 1
    out = _same_rows(study)
    assert out.runs.groupby("point")["mae"].mean().nunique() == len(study.point_values())  # the points differ


def test_a_law_that_takes_no_number_per_realization_runs_per_point_in_a_merged_group():
    """PFDL-MFAC (batch independent, no realization fields) and the constrained step beside
    IMFAPC on a grid over lam: each of them per chunk, IMFAPC merged; the same rows."""
    from toolbox.controllers import PFDLMFAC

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controllers = (IMFAPC.paper(), PFDLMFAC.paper(), ConstrainedIMFAPC.paper(u_max=2.0))
    study = _study({"controller.lam": [10.0, 20.0]}, controllers=controllers, steps=40, seeds=(0, 1, 2))
    _same_rows(study)
    calls = []
    real = toolbox.studies.batching.simulate

    def spy(scenario, controller, seeds):
        calls.append(controller.name)
        return real(scenario, controller, seeds=seeds)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(toolbox.studies.batching, "simulate", spy)
        run_group(group_chunks(study, study.chunks())[0])
    assert calls == ["PFDLMFAC", "PFDLMFAC", "ConstrainedIMFAPC", "ConstrainedIMFAPC"]


def test_every_law_s_realization_fields_are_its_numbers_and_its_runs_are_batch_independent():
    for name, law in kinds("law").items():
        fields = getattr(law, "realization_fields", ())
        if fields:
            assert law.batch_independent is True, name
            assert set(fields) <= {f.name for f in dataclasses.fields(law)}, name


def test_a_run_refuses_realization_values_it_cannot_take():
    from toolbox.controllers.classic.pid import PIDLaw
    from toolbox.controllers.mfac.compact import MFACLaw
    from toolbox.errors import ParameterError

    run = MFACLaw().start(3, 10)
    with pytest.raises(ParameterError, match="one of eta, mu, lam, rho"):
        run.take_realization_values({"eps": np.ones(3)})
    with pytest.raises(ParameterError, match=r"\(3,\): one per realization"):
        run.take_realization_values({"lam": np.ones(4)})
    with pytest.raises(ParameterError, match="several channels"):
        MFACLaw().start(3, 10, ny=2, nu=2).take_realization_values({"lam": np.ones(3)})
    with pytest.raises(ParameterError, match="takes no law number per realization"):
        PIDLaw(kp=1.0).start(3, 10).take_realization_values({"kp": np.ones(3)})
    run.take_realization_values({})  # nothing to take: the law's own numbers
