"""The Study model's own checks: sizes refused before anything is allocated, metrics."""

import dataclasses

import pytest

import toolbox
import toolbox.validation
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.metrics import METRICS
from toolbox.studies import Study, StudyEntry, load_study
from toolbox.studies.study import BOUND_METRICS


@pytest.fixture
def short():
    return dataclasses.replace(toolbox.scenarios.paper(), steps=30)


def study(scenario, **kw):
    entries = (StudyEntry(MFAC.paper(), ("a",)), StudyEntry(IMFAPC.paper(), ("a",)))
    return Study(**({"name": "s", "scenarios": {"a": scenario}, "entries": entries, "seeds": 2} | kw))


def test_a_seed_count_whose_table_would_not_fit_is_refused_before_the_seeds_are_made(short):
    with pytest.raises(ParameterError) as err:
        study(short, seeds=10**12)
    assert err.value.name == "seeds" and err.value.value == 10**12
    assert str(err.value).startswith(
        "invalid seeds=1000000000000: expected a size that fits in memory: 2000000000000 rows (1000000000000 seeds "
        "× 1 grid point(s) × 2 controller-scenario pair(s)) of ")
    assert "more than this machine's" in str(err.value) and str(err.value).endswith("; lower seeds (or the grid)")


def test_a_horizon_whose_chunk_would_not_fit_names_the_scenario_and_chunk_seeds(short):
    with pytest.raises(ParameterError) as err:
        study(dataclasses.replace(short, steps=10**12))
    assert err.value.name == "scenarios.a.steps" and err.value.value == 10**12
    assert "2 realization(s) × 1000000000001 steps (99 bytes per realization and step) would take at least" in \
        str(err.value)
    assert str(err.value).endswith("; lower scenarios.a.steps or chunk_seeds")


def test_the_chunk_size_is_the_chunk_seeds_not_every_seed(short, monkeypatch):
    # 1 MiB: 30 steps × 25 seeds fit (75 kB), 30 steps × 500 seeds (1.5 MiB) do not.
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: 2**20)
    assert len(study(short, seeds=500, chunk_seeds=25).chunks()) == 20
    with pytest.raises(ParameterError) as err:
        study(short, seeds=500, chunk_seeds=500)
    assert err.value.name == "chunk_seeds" and err.value.value == 500
    assert str(err.value).endswith("; lower scenarios.a.steps or chunk_seeds")


def test_no_metric_is_refused_listing_the_metrics_the_study_has(short, tmp_path):
    with pytest.raises(ConfigurationError) as err:
        study(short, metrics=[])
    assert str(err.value) == (f"study.metrics: [] names no metric; give at least one of {', '.join(METRICS)} "
                              "(or leave the key out for all)")
    with pytest.raises(ConfigurationError, match="fallbacks"):  # with bounds, the bound metrics too
        study(short, metrics=(), bounds={"u_max": 5.0})
    path = tmp_path / "s.toml"
    path.write_text('[study]\nmetrics = []\n[scenarios.a]\npreset = "paper"\nsteps = 30\n[[controllers]]\n'
                    'kind = "MFAC"\n')
    with pytest.raises(ConfigurationError, match=r"^study.metrics: \[\] names no metric; give at least one of mean"):
        load_study(path)
    assert set(BOUND_METRICS) <= set(study(short, bounds={"u_max": 5.0}, metrics=tuple(BOUND_METRICS)).metrics)

