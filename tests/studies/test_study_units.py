"""The study model and study files, piece by piece: no study runs here.

Each test builds a :class:`~toolbox.studies.Study` (or a chunk, or a parsed study file) and
checks what it holds or the whole message of what it refuses. The sizes a study checks
are read from the checks' arguments (the memory checks themselves are tested in
``tests/test_validation.py``).
"""

import dataclasses
import types

import pytest

import toolbox
import toolbox.studies.files as files_module
import toolbox.studies.study as study_module
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.fingerprint import fingerprint_data
from toolbox.metrics import METRICS, rows_per_run
from toolbox.network import BernoulliDoS
from toolbox.serialization import to_dict
from toolbox.studies import GridAxis, Study, StudyEntry, load_study, study_from_mapping
from toolbox.studies.files import read_toml
from toolbox.studies.study import BOUND_METRICS, Chunk

pytestmark = pytest.mark.filterwarnings("ignore::toolbox.errors.TheoremConditionWarning")


@pytest.fixture
def short():
    return dataclasses.replace(toolbox.scenarios.paper(), steps=30)


def _study(scenario, **kw):
    entries = (StudyEntry(MFAC.paper(), ("a",)), StudyEntry(IMFAPC.paper(), ("a",)))
    return Study(**({"name": "s", "scenarios": {"a": scenario}, "entries": entries, "seeds": 2} | kw))


# -- the study's name and entries ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", [5, None, "", "   "])
def test_a_study_name_must_be_a_non_empty_string(short, name):
    """A name that is not a string, or only spaces, is refused with the value."""
    with pytest.raises(ConfigurationError) as info:
        _study(short, name=name)
    assert str(info.value) == f"study.name: expected a non-empty string, got {name!r}"


@pytest.mark.parametrize("name", ["a/b", "a\\b", "a\0b", ".", "..", " a", "a "])
def test_a_study_name_is_a_plain_name_never_a_path(short, name):
    """Separators, NUL, ``.``/``..`` and surrounding spaces are refused saying where the
    output folder is chosen."""
    with pytest.raises(ConfigurationError) as info:
        _study(short, name=name)
    assert str(info.value) == (
        f"study.name: {name!r} is not a plain name (no '/', '\\', surrounding spaces, '.' or '..'); the output "
        "folder is chosen with --out (run_study's out_dir), never by the name")


def test_names_with_dots_and_inner_spaces_are_plain(short):
    """Dots and spaces inside a name are allowed."""
    assert _study(short, name="a.b c").name == "a.b c"


def test_a_study_entry_checks_its_controller_and_scenarios():
    """An entry needs a Controller and a non-empty list of scenario names (a list becomes a
    tuple); each refusal names the controller."""
    entry = StudyEntry(MFAC.paper(label="m"), ["a", "b"])
    assert entry.scenarios == ("a", "b") and type(entry.scenarios) is tuple and entry.label == "m"
    with pytest.raises(ConfigurationError) as info:
        StudyEntry(MFAC.paper().law, ("a",))
    assert str(info.value) == "study entry: expected a Controller, got MFACLaw"
    for names in ("a", ("a", 1), {"a"}):
        with pytest.raises(ConfigurationError) as info:
            StudyEntry(MFAC.paper(label="m"), names)
        assert str(info.value) == f"controller 'm': scenarios must be a list of scenario names, got {names!r}"
    with pytest.raises(ConfigurationError) as info:
        StudyEntry(MFAC.paper(label="m"), [])
    assert str(info.value) == ("controller 'm': scenarios = [] runs it on no scenario; name at least one (or leave "
                               "the key out for every scenario)")


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(description=5), "study.description: expected a string, got 5"),
        (dict(scenarios=[("a", None)]), "study: scenarios must map names to scenarios, got [('a', None)]"),
        (dict(scenarios={1: None}), "study: scenarios must map names to scenarios, got {1: None}"),
        (dict(scenarios={}), "study: no scenarios"),
        (dict(entries=()), "study: no controllers"),
        (dict(entries=(StudyEntry(MFAC.paper(), ("a", "z")),)), "controller 'MFAC': unknown scenario 'z'; allowed: a"),
        (dict(entries=(StudyEntry(MFAC.paper(), ("a",)), StudyEntry(MFAC.paper(), ("a",)),
                       StudyEntry(IMFAPC.paper(label="B"), ("a",)), StudyEntry(IMFAPC.paper(label="B"), ("a",)))),
         "study: controller labels must be distinct; repeated: ['B', 'MFAC'] (set 'label')"),
        (dict(bounds={"u_max": 1.0, "x": 1, "a": 2}), "study.bounds: unknown key(s) ['a', 'x']; allowed: u_min, u_max, "
                                                      "du_max, tol"),
        (dict(metrics="mae"), "study.metrics: expected a list of metric names, got 'mae'"),
        (dict(metrics={"mae"}), "study.metrics: expected a list of metric names, got {'mae'}"),
        (dict(metrics=["mae", "fallbacks", "nope"]),
         f"study.metrics: unknown ['fallbacks', 'nope']; allowed: {', '.join(METRICS)}"),
        (dict(grid=[("controller.lam", (1.0,))]),
         "study.grid: expected GridAxis objects or a mapping, got (('controller.lam', (1.0,)),)"),
        (dict(grid={"controller.lam": [1.0], "controller.law.lam": [2.0]}),
         "grid keys 'controller.lam' and 'controller.law.lam' name the same parameter; keep one"),
    ],
)
def test_a_bad_study_gets_its_whole_message(short, change, message):
    """Each check of a study, failed on its own, with its whole message."""
    if "scenarios" in change and change["scenarios"] == [("a", None)]:
        change = dict(scenarios=[("a", short)])
        message = message.replace("None", repr(short))
    with pytest.raises(ConfigurationError) as info:
        _study(short, **change)
    assert str(info.value) == message


def test_bounds_are_numbers_or_sequences_of_one_length(short):
    """Lists of bounds are kept as tuples; ``tol`` may be a number beside them; sequences of
    two lengths are a ParameterError naming ``bounds``; a bound value out of range is refused."""
    study = _study(short, bounds={"u_min": [-1.0], "u_max": (1.0,), "tol": 0.1})
    assert study.bounds == {"u_min": (-1.0,), "u_max": (1.0,), "tol": 0.1}
    assert set(BOUND_METRICS) <= set(_study(short, bounds={"u_max": 1.0}, metrics=list(BOUND_METRICS)).metrics)
    with pytest.raises(ParameterError) as info:
        _study(short, bounds={"u_min": [-1.0, -2.0], "u_max": [1.0]})
    assert info.value.name == "bounds"
    assert info.value.allowed == "numbers, or sequences of one length (one value per input)"
    assert info.value.value == {"u_min": (-1.0, -2.0), "u_max": (1.0,)}
    with pytest.raises(ParameterError, match="du_max"):
        _study(short, bounds={"du_max": -1.0})
    with pytest.raises(ParameterError, match="du_max"):  # checked per input
        _study(short, bounds={"du_max": [1.0, -1.0]})


def test_a_study_stores_its_parts_in_their_checked_forms(short):
    """Metrics and grid as tuples (a grid mapping as axes), seeds as ints from a count."""
    study = _study(short, metrics=["mae"], grid={"controller.lam": [1.0, 2.0]}, seeds=3, chunk_seeds=2)
    assert study.metrics == ("mae",) and type(study.metrics) is tuple
    assert study.grid == (GridAxis("controller.lam", (1.0, 2.0)),) and type(study.grid) is tuple
    assert study.seeds == (0, 1, 2) and study.chunk_seeds == 2
    axis = GridAxis("steps", (20,))
    assert _study(short, grid=[axis]).grid == (axis,)
    with pytest.raises(ParameterError, match="chunk_seeds"):
        _study(short, chunk_seeds=0)


# -- sizes --------------------------------------------------------------------------------------------------------

def test_the_runs_table_size_counts_rows_columns_and_seeds(short, monkeypatch):
    """The table check is asked with every row (seeds × points × controller-scenario pairs)
    of every column (4, one per axis, the metrics, the bound metrics), 24 bytes each, and
    48 bytes per seed; for a seed count, once before the seeds are made and once after."""
    calls = []
    monkeypatch.setattr(study_module, "check_memory", lambda *a: calls.append(a))
    entries = (StudyEntry(MFAC.paper(), ("a", "b")), StudyEntry(IMFAPC.paper(), ("a",)))
    grid = {"controller.lam": [1.0, 2.0, 3.0], "steps": [20, 30]}
    Study("s", {"a": short, "b": short}, entries, 5, grid=grid, bounds={"u_max": 2.0})
    rows, columns = 5 * 6 * 3, 4 + 2 + len(METRICS) + len(BOUND_METRICS)
    expected = ("seeds", 5, rows * columns * 24 + 5 * 48,
                f"{rows} rows (5 seeds × 6 grid point(s) × 3 controller-scenario pair(s)) of {columns} columns",
                "seeds (or the grid)")
    assert calls == [expected, expected]
    calls.clear()
    Study("s", {"a": short}, entries[1:], (4, 9))
    rows, columns = 2, 4 + len(METRICS)
    assert calls == [("seeds", 2, rows * columns * 24 + 2 * 48,
                      f"{rows} rows (2 seeds × 1 grid point(s) × 1 controller-scenario pair(s)) of {columns} columns",
                      "seeds (or the grid)")]


def test_a_seed_list_or_a_bad_count_is_sized_after_the_seeds_are_made(short, monkeypatch):
    """A seed list, a boolean and a count below 1 are not sized as a count (the seeds'
    own checks decide); a numpy integer count is."""
    import numpy as np

    calls = []
    monkeypatch.setattr(study_module, "check_memory", lambda *a: calls.append(a[1]))
    _study(short, seeds=[3, 4, 5])
    assert calls == [3]
    calls.clear()
    _study(short, seeds=np.int64(2))
    assert calls == [2, 2]
    calls.clear()
    _study(short, seeds=1)
    assert calls == [1, 1]
    for bad in (0, True):
        calls.clear()
        with pytest.raises(ParameterError):
            _study(short, seeds=bad)
        assert calls == []


def test_each_scenario_s_chunk_is_sized_with_its_longest_horizon(short, monkeypatch):
    """The run-size check is asked per scenario and grid point with the scenario's steps,
    the chunk's seeds (at most ``chunk_seeds``) and the longest horizon of its controllers;
    a scenario no controller runs on is not asked."""
    calls = []
    monkeypatch.setattr(study_module, "check_run_size", lambda *a, **k: calls.append((a, k)))
    long = dataclasses.replace(short, steps=40)
    entries = (StudyEntry(MFAC.paper(), ("a", "b")), StudyEntry(IMFAPC.paper(), ("a",)))
    Study("s", {"a": short, "b": long, "c": short}, entries, 7, chunk_seeds=3)
    assert calls == [((30, 3, 5), dict(steps_name="scenarios.a.steps", seeds_name="chunk_seeds")),
                     ((40, 3, 1), dict(steps_name="scenarios.b.steps", seeds_name="chunk_seeds"))]
    calls.clear()
    Study("s", {"a": short}, (StudyEntry(MFAC.paper(), ("a",)),), 2, chunk_seeds=3)
    assert calls == [((30, 2, 1), dict(steps_name="scenarios.a.steps", seeds_name="chunk_seeds"))]


# -- grid points and chunks ---------------------------------------------------------------------------------------

def test_grid_points_apply_scenario_and_controller_keys(short):
    """Every combination of the axes (the first axis slowest) is resolved per scenario: a
    ``scenario.`` key on the scenario, a ``controller.`` key on each of its controllers."""
    entries = (StudyEntry(MFAC.paper(), ("a", "b")), StudyEntry(IMFAPC.paper(), ("b",)))
    study = Study("s", {"a": short, "b": short}, entries, 2,
                  grid={"scenario.network.attack.arrival_prob": [0.2, 0.6], "controller.lam": [3.0, 4.0]})
    assert study.point_values() == [(0.2, 3.0), (0.2, 4.0), (0.6, 3.0), (0.6, 4.0)]
    assert study.point_labels() == [("0.2", "3"), ("0.2", "4"), ("0.6", "3"), ("0.6", "4")]
    scenario, ctrls = study.resolved("b", 2)
    assert scenario.network.attack == BernoulliDoS(0.6) and scenario.steps == 30
    assert [c.label for c in ctrls] == ["MFAC", "IMFAPC"] and [c.law.lam for c in ctrls] == [3.0, 3.0]
    scenario, ctrls = study.resolved("a", 1)
    assert scenario.network.attack == BernoulliDoS(0.2) and [c.label for c in ctrls] == ["MFAC"]
    assert ctrls[0].law.lam == 4.0
    plain = _study(short)
    assert plain.point_values() == [()] and plain.point_labels() == [()]
    assert plain.resolved("a") == (short, (MFAC.paper(), IMFAPC.paper()))


def test_a_bad_grid_value_names_the_scenario_or_the_controller(short):
    """An unknown parameter is refused naming the scenario or controller it was set on."""
    with pytest.raises(ConfigurationError, match="of scenario 'a' has no parameter 'nope'"):
        _study(short, grid={"scenario.nope": [1]})
    with pytest.raises(ConfigurationError, match="of controller 'MFAC' has no parameter 'nope'"):
        _study(short, grid={"controller.nope": [1]})


def test_chunks_are_ordered_by_scenario_point_and_seed_block(short):
    """Chunk ids number the scenario (its place in the study, also when one before it has no
    controller), the grid point and the seed block; the last block holds what is left;
    each chunk carries the point's scenario and controllers and the study's bounds."""
    entries = (StudyEntry(MFAC.paper(), ("b",)),)
    study = Study("s", {"a": short, "b": short}, entries, 5, chunk_seeds=2, grid={"controller.lam": [1.0, 2.0]},
                  bounds={"u_max": 3.0})
    chunks = study.chunks()
    assert [c.id for c in chunks] == ["s01-p0000-b0000", "s01-p0000-b0001", "s01-p0000-b0002",
                                      "s01-p0001-b0000", "s01-p0001-b0001", "s01-p0001-b0002"]
    assert [c.seeds for c in chunks[:3]] == [(0, 1), (2, 3), (4,)]
    assert {c.scenario_name for c in chunks} == {"b"} and [c.point for c in chunks] == [0, 0, 0, 1, 1, 1]
    assert chunks[4].entries == study.resolved("b", 1)[1] and chunks[4].scenario == study.resolved("b", 1)[0]
    assert chunks[0].bounds == (("u_max", 3.0),)
    assert _study(short).chunks()[0].bounds == ()
    many = Study("s", {f"x{i}": short for i in range(11)}, (StudyEntry(MFAC.paper(), ("x10",)),), 1)
    assert [c.id for c in many.chunks()] == ["s10-p0000-b0000"]


def test_a_chunk_counts_its_rows_per_controller_seed_and_channel(short):
    """``rows`` is controllers × seeds × the rows per run of its plant (one per channel and
    one for all on a plant with several)."""
    chunk = _study(short, seeds=3).chunks()[0]
    assert chunk.rows_per_run == 1 and chunk.rows == 2 * 3
    wide = types.SimpleNamespace(plant=types.SimpleNamespace(ny=2, nu=3))
    mimo = Chunk("c", "a", 0, wide, chunk.entries, (0, 1, 2, 3))
    assert mimo.rows_per_run == rows_per_run(2, 3) and mimo.rows_per_run > 1
    assert mimo.rows == 2 * 4 * rows_per_run(2, 3)


def test_a_chunk_s_configuration_is_its_plain_data(short):
    """A chunk's configuration holds its scenario name, point, scenario and controllers as
    plain data, and its bounds only when it has any."""
    chunk = _study(short, grid={"controller.lam": [1.0, 2.0]}).chunks()[1]
    assert chunk.config() == {"scenario_name": "a", "point": 1, "scenario": to_dict(chunk.scenario),
                              "controllers": [to_dict(c) for c in chunk.entries]}
    bounded = _study(short, bounds={"u_min": -1.0, "u_max": 1.0}).chunks()[0]
    assert bounded.config()["bounds"] == {"u_min": -1.0, "u_max": 1.0}


def test_a_study_s_configuration_lists_what_determines_its_rows(short):
    """The configuration names every scenario, entry (controller and scenarios), axis (key,
    values, labels), the seeds and chunk size, and the bounds when there are any; the strict
    form is the fingerprint data of the same parts."""
    entries = (StudyEntry(MFAC.paper(), ("a",)),)
    study = Study("s", {"a": short}, entries, [4, 2], chunk_seeds=7, grid={"controller.lam": [1.0, 2.5]},
                  bounds={"u_max": 2.0})
    assert study.config() == {
        "scenarios": {"a": to_dict(short)},
        "entries": [{"controller": to_dict(MFAC.paper()), "scenarios": ["a"]}],
        "grid": [{"key": "controller.lam", "values": [1.0, 2.5], "labels": ["1", "2.5"]}],
        "seeds": [4, 2], "chunk_seeds": 7, "bounds": {"u_max": 2.0}}
    strict = study.config(strict=True)
    assert strict["scenarios"] == {"a": fingerprint_data(short)}
    assert strict["entries"][0]["controller"] == fingerprint_data(MFAC.paper())
    assert strict["grid"][0]["values"] == fingerprint_data([1.0, 2.5])
    assert "bounds" not in _study(short).config()


def test_a_strict_configuration_names_the_part_it_cannot_fingerprint(short, monkeypatch):
    """The strict form hands each part its place in the study (``scenarios.NAME``,
    ``controllers[i] (label)``, ``grid.KEY``)."""
    seen = []

    def record(obj, where):
        seen.append(where)
        return None

    monkeypatch.setattr(study_module, "fingerprint_data", record)
    entries = (StudyEntry(MFAC.paper(), ("a",)), StudyEntry(IMFAPC.paper(label="I"), ("a",)))
    Study("s", {"a": short}, entries, 1, grid={"controller.lam": [1.0]}).config(strict=True)
    assert seen == ["scenarios.a", "controllers[0] (MFAC)", "controllers[1] (I)", "grid.controller.lam"]


# -- study files --------------------------------------------------------------------------------------------------

SCEN = {"preset": "paper", "steps": 30}
CTRL = [{"kind": "MFAC", "preset": "paper"}]


def _doc(**kw):
    doc = {"study": {"seeds": 2}, "scenarios": {"a": dict(SCEN)}, "controllers": [dict(c) for c in CTRL]}
    doc.update(kw)
    return {k: v for k, v in doc.items() if v is not None}


@pytest.mark.parametrize(
    "doc, message",
    [
        ([1], "study file: expected a TOML document of tables, got list"),
        (_doc(extra={}, other=1), "study file: unknown table(s) ['extra', 'other']; allowed: ['controllers', 'grid', "
                                  "'scenarios', 'study']"),
        (_doc(study=5), "study file: 'study' must be a [study] table, got 5"),
        (_doc(study={"seeds": 2, "x": 1, "a": 2}),
         "study file [study]: unknown key(s) ['a', 'x']; allowed: ['bounds', 'chunk_seeds', 'description', 'metrics', "
         "'name', 'seeds']"),
        (_doc(study={"name": 5}), "study file [study] name: expected a string, got 5"),
        (_doc(study={"description": ["x"]}), "study file [study] description: expected a string, got ['x']"),
        (_doc(scenarios=None), "study file: needs at least one [scenarios.NAME] table"),
        (_doc(scenarios={}), "study file: needs at least one [scenarios.NAME] table"),
        (_doc(scenarios=[SCEN]), "study file: needs at least one [scenarios.NAME] table"),
        (_doc(scenarios={"a": SCEN, "b": 3}), "study file: scenarios.b must be a [scenarios.b] table, got 3"),
        (_doc(controllers={"kind": "MFAC"}), "study file: controllers must be an array of tables, one "
                                             "[[controllers]] per controller, got {'kind': 'MFAC'}"),
        (_doc(controllers=[{"kind": "MFAC"}, 3]), "study file: controllers must be an array of tables, one "
                                                  "[[controllers]] per controller, got [{'kind': 'MFAC'}, 3]"),
        (_doc(controllers=[{"kind": "MFAC"}, {"kind": "IMFAPC", "scenarios": "a"}]),
         "study file: controllers[1].scenarios must be a list of scenario names, got 'a'"),
        (_doc(grid={}), "study file [grid]: empty; give at least one 'dotted.key = [values]'"),
        (_doc(grid=[1]), "study file [grid]: empty; give at least one 'dotted.key = [values]'"),
        (_doc(study={"bounds": 3}),
         "study file [study] bounds: expected a table like { u_min = -4.0, u_max = 4.0 }"),
    ],
)
def test_a_bad_study_document_gets_its_whole_message(doc, message):
    """Each check of a study document, failed on its own, with its whole message."""
    with pytest.raises(ConfigurationError) as info:
        study_from_mapping(doc)
    assert str(info.value) == message


def test_a_study_document_names_where_it_comes_from():
    """The caller's ``where`` starts each message; parts are named by their table."""
    with pytest.raises(ConfigurationError) as info:
        study_from_mapping(_doc(extra={}), where="x.toml")
    assert str(info.value).startswith("x.toml: unknown table(s) ['extra']")
    with pytest.raises(ConfigurationError, match="controllers\\[1\\]"):
        study_from_mapping(_doc(controllers=[{"kind": "MFAC"}, {"kind": "Nope"}]))
    with pytest.raises(ConfigurationError, match="scenarios.b"):
        study_from_mapping(_doc(scenarios={"a": SCEN, "b": {"preset": "nope"}}))


def test_a_minimal_study_document_gets_the_defaults():
    """Without ``[study]`` keys: name ``study``, no description, ten seeds in chunks of 25,
    every metric, no grid, no bounds; every controller on every scenario."""
    study = study_from_mapping({"scenarios": {"a": SCEN, "b": SCEN}, "controllers": CTRL})
    assert (study.name, study.description, study.seeds, study.chunk_seeds) == ("study", "", tuple(range(10)), 25)
    assert study.metrics == tuple(METRICS) and study.grid == () and study.bounds == {}
    assert study.entries[0].scenarios == ("a", "b") and study.entries[0].label == "MFAC"


def test_a_study_document_s_keys_reach_the_study():
    """Name, description, a seed list, chunk size, metrics, bounds (with the bound metrics
    by default), a controller's scenarios and the grid are taken as given."""
    doc = _doc(study={"name": "n", "description": "d", "seeds": [5, 3], "chunk_seeds": 1,
                      "bounds": {"u_min": -2.0, "u_max": [2.0]}},
               scenarios={"a": SCEN, "b": SCEN},
               controllers=[{"kind": "MFAC", "scenarios": ["b"]}, {"kind": "IMFAPC", "preset": "paper"}],
               grid={"controller": {"lam": [1.0, 2.0]}})
    study = study_from_mapping(doc)
    assert (study.name, study.description, study.seeds, study.chunk_seeds) == ("n", "d", (5, 3), 1)
    assert study.bounds == {"u_min": -2.0, "u_max": (2.0,)}
    assert study.metrics == tuple(METRICS) + tuple(BOUND_METRICS)
    assert [e.scenarios for e in study.entries] == [("b",), ("a", "b")]
    assert study.grid == (GridAxis("controller.lam", (1.0, 2.0)),)
    assert study_from_mapping(_doc(study={"metrics": ["mae"], "seeds": 3})).metrics == ("mae",)
    with pytest.raises(ParameterError):  # a seed list is checked as seeds
        study_from_mapping(_doc(study={"seeds": [1, 1]}))


def test_a_study_file_is_named_after_its_file_unless_it_says(tmp_path):
    """``load_study`` names the study by the file's stem unless ``[study] name`` is given,
    and its messages name the file."""
    path = tmp_path / "my_study.toml"
    path.write_text('[scenarios.a]\npreset = "paper"\nsteps = 30\n[[controllers]]\nkind = "MFAC"\n')
    assert load_study(path).name == "my_study"
    path.write_text('[study]\nname = "given"\n[scenarios.a]\npreset = "paper"\nsteps = 30\n'
                    '[[controllers]]\nkind = "MFAC"\n')
    assert load_study(str(path)).name == "given"
    path.write_text("study = 5\n")
    with pytest.raises(ConfigurationError) as info:
        load_study(path)
    assert str(info.value) == f"{path}: 'study' must be a [study] table, got 5"


def test_a_study_file_that_cannot_be_read_names_the_file(tmp_path, monkeypatch):
    """A folder, a missing file, a file that cannot be opened, bytes that are not UTF-8 and
    text that is not TOML are each a ConfigurationError naming the file."""
    with pytest.raises(ConfigurationError) as info:
        read_toml(tmp_path)
    assert str(info.value) == f"{tmp_path}: is a folder, not a study file"
    with pytest.raises(ConfigurationError) as info:
        read_toml(tmp_path / "none.toml")
    assert str(info.value) == f"{tmp_path / 'none.toml'}: no such file"
    afile = tmp_path / "f"
    afile.write_text("x = 1")
    with pytest.raises(ConfigurationError) as info:
        read_toml(afile / "sub.toml")
    assert str(info.value) == f"{afile / 'sub.toml'}: cannot read it (Not a directory)"
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"x = 1\n\xff")
    with pytest.raises(ConfigurationError) as info:
        read_toml(bad)
    assert str(info.value) == f"{bad}: not a TOML text file (not UTF-8 at byte 6)"
    bad.write_text("x = \n")
    with pytest.raises(ConfigurationError) as info:
        read_toml(bad)
    assert str(info.value) == f"{bad}: not valid TOML: Invalid value (at line 1, column 5)"
    assert read_toml(afile) == {"x": 1}

    def fail(*a, **k):
        raise OSError("device gone")

    monkeypatch.setattr(files_module, "open", fail, raising=False)
    with pytest.raises(ConfigurationError) as info:
        read_toml(afile)
    assert str(info.value) == f"{afile}: cannot read it (device gone)"


def test_a_document_without_controllers_is_a_study_without_controllers():
    """No ``[[controllers]]`` at all is the study's own refusal (no controllers), not a
    table of the wrong type."""
    with pytest.raises(ConfigurationError) as info:
        study_from_mapping(_doc(controllers=None))
    assert str(info.value) == "study: no controllers"


def test_a_bad_bound_names_its_key():
    """A bound given as a table that cannot be built is named ``study.bounds.KEY``."""
    with pytest.raises(ConfigurationError, match=r"^study\.bounds\.u_max\.kind: unknown kind 'Nope'"):
        study_from_mapping(_doc(study={"bounds": {"u_max": {"kind": "Nope"}}}))


def test_a_seed_count_is_handed_to_the_study_as_a_count(monkeypatch):
    """A count of seeds is not made into seeds by the file reader (the Study checks the
    table's size first); a list of seeds is normalized there."""
    made = []
    real = files_module.normalize_seeds
    monkeypatch.setattr(files_module, "normalize_seeds", lambda s: made.append(s) or real(s))
    study = study_from_mapping(_doc(study={"seeds": 3}))
    assert made == [] and study.seeds == (0, 1, 2)
    assert study_from_mapping(_doc(study={"seeds": [4, 2]})).seeds == (4, 2) and made == [[4, 2]]


def test_the_plain_configuration_takes_a_part_the_fingerprint_cannot(short):
    """By default the configuration is plain data, which holds a user's part without a
    declared fingerprint; only the strict form refuses it."""
    from toolbox.errors import FingerprintError
    from toolbox.plants import HistoryPlant

    @dataclasses.dataclass(frozen=True)
    class Undeclared(HistoryPlant):
        def step(self, t, y, u):
            return 0.5 * y[t] + u[t]

    study = _study(dataclasses.replace(short, plant=Undeclared()))
    assert study.config()["scenarios"]["a"]["plant"]["kind"].endswith("Undeclared")
    with pytest.raises(FingerprintError):
        study.config(strict=True)


def test_a_scenario_without_controllers_does_not_stop_the_size_checks(short, monkeypatch):
    """A scenario no controller runs on is skipped, and the scenarios after it are still
    checked."""
    calls = []
    monkeypatch.setattr(study_module, "check_run_size", lambda *a, **k: calls.append(k["steps_name"]))
    Study("s", {"c": short, "a": short}, (StudyEntry(MFAC.paper(), ("a",)),), 2)
    assert calls == ["scenarios.a.steps"]


def test_a_name_with_any_letter_is_plain(short):
    """Only the listed characters make a name a path: letters of any case are plain."""
    assert _study(short, name="X-Study").name == "X-Study"


def test_a_grid_too_large_for_an_integer_is_counted_exactly(short, monkeypatch):
    """The grid points are counted in floating point, so a grid of more points than an
    int64 holds (10 axes of 100 values: 1e20) is sized, not wrapped around."""

    class Sized(Exception):
        pass

    seen = []

    def stop(*args):
        seen.append(args[3])
        raise Sized

    monkeypatch.setattr(study_module, "check_memory", stop)
    grid = {f"controller.k{i}": list(range(100)) for i in range(10)}
    with pytest.raises(Sized):
        _study(short, grid=grid, seeds=1)
    assert seen[0].startswith(f"{2 * 10**20} rows (1 seeds × {10**20} grid point(s) × 2 controller-scenario pair(s))")


def test_bounds_one_per_input_are_checked_input_by_input(short):
    """Bounds given per input (two here) are checked with that many inputs; a tolerance
    is one number for all, never counted as a per-input width (a sequence is refused as a
    tolerance, naming ``tol``)."""
    study = _study(short, bounds={"u_min": [-1.0, -2.0], "u_max": [1.0, 2.0], "tol": 0.01})
    assert study.bounds == {"u_min": (-1.0, -2.0), "u_max": (1.0, 2.0), "tol": 0.01}
    with pytest.raises(ParameterError) as info:
        _study(short, bounds={"u_max": (1.0,), "tol": (0.1, 0.2)})
    assert info.value.name == "tol"


def test_an_unknown_scenario_lists_every_scenario_of_the_study(short):
    """The refusal lists the study's scenarios, comma-separated."""
    with pytest.raises(ConfigurationError) as info:
        Study("s", {"a": short, "b": short}, (StudyEntry(MFAC.paper(), ("z",)),), 2)
    assert str(info.value) == "controller 'MFAC': unknown scenario 'z'; allowed: a, b"


def test_chunk_seeds_are_stored_as_the_int_they_were_checked_as(short):
    """A numpy integer is stored as a Python int; a bad value is refused naming ``chunk_seeds``."""
    import numpy as np

    study = _study(short, chunk_seeds=np.int64(2))
    assert study.chunk_seeds == 2 and type(study.chunk_seeds) is int
    with pytest.raises(ParameterError) as info:
        _study(short, chunk_seeds=0)
    assert info.value.name == "chunk_seeds"
