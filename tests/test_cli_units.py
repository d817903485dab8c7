"""The command line and its ``--import`` in-process, piece by piece (toolbox/cli.py,
toolbox/plugins.py): importing a user's module by name or file (once, under which name,
what a worker is told to import) and every refusal with its whole message; the command
line's checks, its one ``error:`` line per bad input and its exit codes, the warning and
error lines it prints, the version, and what ``run`` and ``reproduce`` hand to the study
functions (those replaced by stand-ins that record their arguments: no study is run); and
the package's names that load on first use (toolbox/__init__.py).
"""

from __future__ import annotations

import logging
import os
import sys
import types
import warnings
from pathlib import Path

import pandas as pd
import pytest

import toolbox.plugins as plugins
from toolbox import cli
from toolbox.cli import main
from toolbox.errors import ConfigurationError, DeprecatedNameWarning, ParameterError, ToolboxError
from toolbox.plugins import import_plugin, imported_plugins, load_plugins


@pytest.fixture
def isolated(monkeypatch, tmp_path):
    """A fresh list of imported plugins, this test's own sys.path, the temporary folder as
    the current one, and every module imported during the test removed afterwards."""
    monkeypatch.setattr(plugins, "_IMPORTED", [])
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", os.getcwd())])
    monkeypatch.chdir(tmp_path)
    before = set(sys.modules)
    yield tmp_path
    for name in set(sys.modules) - before:
        del sys.modules[name]


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _refusal(spec) -> str:
    with pytest.raises(ConfigurationError) as err:
        import_plugin(spec)
    return str(err.value)


# ------------------------------------------------------------------------------- --import

def test_a_module_name_is_imported_from_the_current_folder_and_recorded_once(isolated):
    """As ``python -m`` does: the current folder is searched; importing it twice records it
    once, with its file."""
    path = _write(isolated, "tank_parts.py", "VALUE = 3\n")
    module = import_plugin("tank_parts")
    assert module.VALUE == 3 and module.__name__ == "tank_parts"
    assert sys.path[0] == str(isolated)
    assert import_plugin("tank_parts") is module
    assert imported_plugins() == (("tank_parts", str(path)),)


def test_the_current_folder_is_not_added_again_when_it_is_searched_already(isolated, monkeypatch):
    """An empty entry of sys.path is the current folder already."""
    monkeypatch.setattr(sys, "path", ["", *sys.path])
    _write(isolated, "tank_here.py", "VALUE = 1\n")
    paths = list(sys.path)
    assert import_plugin("tank_here").VALUE == 1
    assert sys.path == paths


def test_a_file_is_imported_once_under_the_plugin_name_of_its_stem(isolated):
    """A ``.py`` path gets the module name ``toolbox_plugin_<stem>``; the same file again, by
    another spelling of its path, is the same module and recorded once, resolved."""
    path = _write(isolated, "valve.py", "VALUE = 5\n")
    module = import_plugin(str(path))
    assert module.__name__ == "toolbox_plugin_valve" and sys.modules["toolbox_plugin_valve"] is module
    assert import_plugin("./valve.py") is module
    assert imported_plugins() == (("toolbox_plugin_valve", str(path.resolve())),)


def test_a_file_imported_under_another_name_is_not_imported_again(isolated, monkeypatch):
    """A file already imported as a module of its own name (``import valve2``) is that
    module: its parts are registered once."""
    path = _write(isolated, "valve2.py", "import itertools\nCOUNT = next(itertools.count())\n")
    monkeypatch.syspath_prepend(str(isolated))
    first = __import__("valve2")
    assert import_plugin(str(path)) is first
    assert imported_plugins() == (("valve2", str(path.resolve())),)


def test_import_refusals_get_their_whole_message(isolated):
    """An empty or non-string spec, an unknown module, a missing file, a file that is no
    Python module, an import that raises, and an import that exits."""
    assert _refusal("") == "--import: expected a module name or a .py file, got ''"
    assert _refusal(None) == "--import: expected a module name or a .py file, got None"
    assert _refusal("no_such_tank_module") == (
        "--import no_such_tank_module: no such module (No module named 'no_such_tank_module')")
    assert _refusal(str(isolated / "missing.py")) == f"--import {isolated / 'missing.py'}: no such file"
    text = _write(isolated, "notes.txt", "VALUE = 1\n")
    assert _refusal(str(text)) == f"--import {text}: not an importable Python file"
    _write(isolated, "broken.py", "raise ValueError('no tank here')\n")
    assert _refusal("broken.py") == "--import broken.py: importing it raised ValueError: no tank here"
    assert "toolbox_plugin_broken" not in sys.modules
    _write(isolated, "quits.py", "import sys\nsys.exit(3)\n")
    assert _refusal("quits.py") == (
        "--import quits.py: the module called sys.exit(3) while being imported (a module of parts registers them "
        "and returns; guard a script's code with if __name__ == '__main__':)")
    _write(isolated, "stops.py", "import sys\nsys.exit()\n")
    assert _refusal("stops.py").startswith("--import stops.py: the module called sys.exit() while being imported")
    _write(isolated, "says.py", "import sys\nsys.exit('bye')\n")
    assert _refusal("says.py").startswith("--import says.py: the module called sys.exit('bye') while")
    assert imported_plugins() == ()


def test_a_module_that_fails_to_import_a_module_says_which(isolated):
    """A missing dependency of the user's module is reported as the module it names."""
    _write(isolated, "needs.py", "import no_such_dependency_x\n")
    assert _refusal("needs") == "--import needs: no such module (No module named 'no_such_dependency_x')"


def test_load_plugins_imports_under_the_same_names_and_skips_what_is_loaded(isolated):
    """What a worker does with :func:`imported_plugins`: a file under its recorded name, a
    module by name, nothing for a name imported already."""
    path = _write(isolated, "pump.py", "VALUE = 7\n")
    _write(isolated, "gauge.py", "VALUE = 8\n")
    sys.path.insert(0, str(isolated))
    load_plugins([("worker_pump", str(path)), ("gauge", None)])
    assert sys.modules["worker_pump"].VALUE == 7 and sys.modules["gauge"].VALUE == 8
    assert imported_plugins() == (("gauge", str(isolated / "gauge.py")),)
    stand_in = types.ModuleType("worker_pump")
    sys.modules["worker_pump"] = stand_in
    _write(isolated, "valve9.py", "VALUE = 9\n")
    load_plugins([("worker_pump", str(path)), ("valve9", None)])
    assert sys.modules["worker_pump"] is stand_in and sys.modules["valve9"].VALUE == 9


def test_a_bare_file_name_is_a_file_and_a_built_in_module_has_no_file(isolated):
    """``pump_b.py`` without a folder is still the file (not module ``py`` of a package
    ``pump_b``); a module without a file, such as ``sys``, is recorded with None."""
    _write(isolated, "pump_b.py", "VALUE = 2\n")
    assert import_plugin("pump_b.py").__name__ == "toolbox_plugin_pump_b"
    assert import_plugin("sys") is sys
    assert imported_plugins() == (("toolbox_plugin_pump_b", str((isolated / "pump_b.py").resolve())), ("sys", None))


# --------------------------------------------------------------------------- command line

class Recorder:
    """A stand-in for a study function: records its arguments, returns ``result``."""

    def __init__(self, result=None):
        self.calls = []
        self.result = result

    def __call__(self, *args, **kw):
        self.calls.append((args, kw))
        return self.result


STUDY = '''[study]
name = "tiny"
seeds = 3
[scenarios.a]
preset = "paper"
steps = 40
[[controllers]]
kind = "MFAC"
preset = "paper"
'''


@pytest.fixture
def stand_ins(monkeypatch):
    """``run_study`` and ``reproduce`` replaced by recorders."""
    import toolbox.studies
    import toolbox.studies.paper

    output = types.SimpleNamespace(display=pd.DataFrame({"controller": ["MFAC"], "MAE": ["1.0 ± 0.1"]}),
                                   computed=2, reused=1, store=None)
    run = Recorder(output)
    reproduce = Recorder(types.SimpleNamespace(tables={"Table 1": "T1 text", "Table 2": "T2 text"}))
    monkeypatch.setattr(toolbox.studies, "run_study", run)
    monkeypatch.setattr(toolbox.studies.paper, "reproduce", reproduce)
    return types.SimpleNamespace(run=run, reproduce=reproduce, output=output)


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    return err.removesuffix("\n")


def test_run_hands_the_file_and_the_options_to_run_study(tmp_path, capsys, stand_ins):
    """The study as loaded, the output folder, and every option as run_study names it;
    the table, the chunk counts, the folder and the time ``main`` took are printed."""
    import time

    study = _write(tmp_path, "tiny.toml", STUDY)
    out = tmp_path / "o"
    start = time.perf_counter()
    assert main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    elapsed = time.perf_counter() - start
    (args, kw), = stand_ins.run.calls
    assert args[0].name == "tiny" and len(args[0].seeds) == 3 and args[1] == out and out.is_dir()
    assert kw == dict(figures=True, backend="serial", workers=None, scheduler=None, store=None, resume=True,
                      progress=False)
    printed = capsys.readouterr().out
    assert printed.startswith("\ntiny: mean ± 95 % interval over 3 seeds\n\n| controller | MAE |\n|---|---|\n"
                              "| MFAC | 1.0 ± 0.1 |\n\nchunks: 2 computed, 1 reused (no store)\n")
    assert printed.splitlines()[-1].startswith(f"wrote {out}/ in ") and printed.endswith(" s\n")
    assert 0.0 <= float(printed.splitlines()[-1].split(" in ")[1].removesuffix(" s")) <= elapsed + 0.05


def test_run_passes_each_option_on(tmp_path, capsys, stand_ins, monkeypatch):
    """``--no-figures``, ``--backend``, ``--workers``, ``--store``, ``--no-resume``; the
    store a run used is printed."""
    study = _write(tmp_path, "tiny.toml", STUDY)
    store = tmp_path / "store"
    stand_ins.output.store = store
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--no-figures", "--backend", "joblib",
                 "--workers", "3", "--store", str(store), "--no-resume", "--quiet"]) == 0
    (_, kw), = stand_ins.run.calls
    assert kw == dict(figures=False, backend="joblib", workers=3, scheduler=None, store=store, resume=False,
                      progress=False)
    assert store.is_dir()
    assert f"chunks: 2 computed, 1 reused from {store}\n" in capsys.readouterr().out
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--no-store"]) == 0
    assert stand_ins.run.calls[-1][1]["store"] is False and stand_ins.run.calls[-1][1]["progress"] is True


def test_run_goes_to_results_and_the_studys_name_by_default(tmp_path, capsys, stand_ins, monkeypatch):
    """Without ``--out``: ``results/<study name>`` under the current folder."""
    monkeypatch.chdir(tmp_path)
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--quiet"]) == 0
    assert stand_ins.run.calls[0][0][1] == Path("results") / "tiny" and (tmp_path / "results" / "tiny").is_dir()
    assert capsys.readouterr().out.splitlines()[-1].startswith("wrote results/tiny/ in ")


def test_seeds_and_steps_override_the_files(tmp_path, stand_ins):
    """``--seeds K``: seeds 0 ... K-1; ``--steps T``: every scenario's horizon, its first
    step kept inside it."""
    study = _write(tmp_path, "tiny.toml", STUDY.replace("steps = 40", "steps = 40\nfirst_step = 10"))
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--seeds", "2", "--steps", "8", "--quiet"]) == 0
    loaded = stand_ins.run.calls[0][0][0]
    assert tuple(loaded.seeds) == (0, 1)
    assert (loaded.scenarios["a"].steps, loaded.scenarios["a"].first_step) == (8, 8)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--steps", "20", "--quiet"]) == 0
    loaded = stand_ins.run.calls[1][0][0]
    assert (loaded.scenarios["a"].steps, loaded.scenarios["a"].first_step, len(loaded.seeds)) == (20, 10, 3)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--seeds", "1", "--steps", "2", "--quiet"]) == 0
    loaded = stand_ins.run.calls[2][0][0]
    assert (tuple(loaded.seeds), loaded.scenarios["a"].steps) == ((0,), 2)


@pytest.mark.parametrize("options, line", [
    (["--seeds", "0"], "error: --seeds must be >= 1, got 0"),
    (["--steps", "1"], "error: --steps must be >= 2, got 1"),
    (["--scheduler", "tcp://127.0.0.1:1"], "error: --scheduler needs --backend dask"),
    (["--store", "s", "--no-store"], "error: --store and --no-store exclude each other"),
    (["--seeds", "x"], "error: argument --seeds: expected an integer, got 'x'; see python -m toolbox run --help"),
    (["--backend", "mpi"], "error: argument --backend: invalid choice: 'mpi' (choose from 'serial', 'joblib', "
                           "'dask'); see python -m toolbox run --help"),
])
def test_run_refusals_are_one_error_line_and_exit_2(tmp_path, capsys, stand_ins, options, line):
    """Each refused before any study runs."""
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet", *options]) == 2
    assert _error_line(capsys) == line
    assert stand_ins.run.calls == []


def test_an_output_folder_that_is_a_file_is_named_as_the_option(tmp_path, capsys, stand_ins):
    """``--out`` of either command, and ``--store``, refused naming the option and the path."""
    target = _write(tmp_path, "taken", "")
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["reproduce", "paper", "--out", str(target), "--quiet"]) == 2
    assert _error_line(capsys) == f"error: --out {target}: is a file, not a folder"
    assert main(["run", str(study), "--out", str(target), "--quiet"]) == 2
    assert _error_line(capsys) == f"error: --out {target}: is a file, not a folder"
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--store", str(target), "--quiet"]) == 2
    assert _error_line(capsys) == f"error: --store {target}: is a file, not a folder"
    assert stand_ins.run.calls == [] and stand_ins.reproduce.calls == []


def test_a_dask_scheduler_address_is_checked_before_the_file_is_run(tmp_path, capsys, stand_ins):
    """With ``--backend dask``, a malformed ``--scheduler`` is refused naming the address."""
    pytest.importorskip("distributed")
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--backend", "dask", "--scheduler",
                 "tcp://no-port-here", "--quiet"]) == 2
    assert _error_line(capsys).startswith("error: scheduler 'tcp://no-port-here': not a scheduler address like "
                                          "tcp://host:8786 (")
    assert stand_ins.run.calls == []


def test_a_dask_scheduler_is_checked_and_handed_on(tmp_path, stand_ins, monkeypatch):
    """With ``--backend dask``, ``--scheduler`` is checked (here by a recorder in place of
    the connection test) and handed to run_study."""
    import toolbox.studies.backends

    checked = Recorder()
    monkeypatch.setattr(toolbox.studies.backends, "check_scheduler", checked)
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--backend", "dask", "--scheduler",
                 "tcp://scheduler:8786", "--quiet"]) == 0
    assert checked.calls == [(("tcp://scheduler:8786",), {})]
    (_, kw), = stand_ins.run.calls
    assert (kw["backend"], kw["scheduler"]) == ("dask", "tcp://scheduler:8786")


def test_reproduce_hands_its_options_on_and_prints_the_tables(tmp_path, capsys, stand_ins):
    """The output folder, the seed count and the figures' seed; each table under its name."""
    out = tmp_path / "paper"
    assert main(["reproduce", "paper", "--out", str(out), "--seeds", "4", "--seed", "2", "--quiet"]) == 0
    assert stand_ins.reproduce.calls == [((), dict(out_dir=out, seeds=4, figure_seed=2))] and out.is_dir()
    printed = capsys.readouterr().out
    assert printed.startswith("\nTable 1\n\nT1 text\n\nTable 2\n\nT2 text\nwrote ")
    assert main(["reproduce", "paper", "--quiet"]) == 0
    assert stand_ins.reproduce.calls[1][1] == dict(out_dir=Path("results/paper"), seeds=100, figure_seed=0)


@pytest.mark.parametrize("options, line", [
    (["--seeds", "0"], "error: --seeds must be >= 1, got 0"),
    (["--seed", "-1"], "error: --seed must be >= 0, got -1"),
])
def test_reproduce_refusals_are_one_error_line(tmp_path, capsys, stand_ins, options, line):
    """Refused before anything is written."""
    assert main(["reproduce", "paper", "--out", str(tmp_path / "p"), *options]) == 2
    assert _error_line(capsys) == line and stand_ins.reproduce.calls == [] and not (tmp_path / "p").exists()


def test_the_smallest_seed_counts_and_the_first_seed_are_accepted(tmp_path, stand_ins):
    """``--seeds 1`` and ``--seed 0`` are in range."""
    assert main(["reproduce", "paper", "--out", str(tmp_path / "p"), "--seeds", "1", "--seed", "0", "--quiet"]) == 0
    assert stand_ins.reproduce.calls[0][1]["seeds"] == 1


#: The whole ``--help`` of each command at 100 columns, as a user reads it.
HELP = {
    '': '''\
usage: python -m toolbox [-h] [--version] {reproduce,run} ...

Reproduce the paper's Section 4, or run a study file of your own.

  python -m toolbox reproduce paper [--out DIR] [--seeds K]
  python -m toolbox run FILE.toml [--out DIR] [--seeds K] [--steps T] [--import MODULE]

Exit codes: 0 done; 2 a bad input (one "error:" line naming it); 130 interrupted
(Ctrl-C; finished chunks stay in the results store, and the same command resumes).

positional arguments:
  {reproduce,run}  what to do (COMMAND --help for each)
    reproduce      reproduce a published experiment (reproduce paper --help: what it writes)
    run            run a study file (comparisons/*/*.toml, or your own)

options:
  -h, --help       show this help message and exit
  --version        print the version and exit
''',
    'reproduce': '''\
usage: python -m toolbox reproduce [-h] {paper} ...

Reproduce a published experiment.

positional arguments:
  {paper}     the experiment
    paper     the paper's Section 4: Tables 1-2 and Figures 2-10

options:
  -h, --help  show this help message and exit
''',
    'reproduce paper': '''\
usage: python -m toolbox reproduce paper [-h] [--out DIR] [--seeds K] [--seed S] [--quiet] [-v]

The paper's Section 4 (Liu, Zhu, Wang, Wang, Symmetry 17(3):471, 2025): both scenarios,
without and with disturbance, each with IMFAPC and QDDMFAPC on the attacked, quantized
network and MFAC and MFAPC on an ideal network, over K seeds.

Writes to --out:
  table1.md, table1.csv, table1.tex   Table 1 (no disturbance): mean and 95 % interval
                                       of every metric, the paper's own figure beside ours
  table2.md, table2.csv, table2.tex   Table 2 (with disturbance), likewise
  runs.csv                             one row per controller, table and seed
  fig02.png ... fig10.png              the paper's Figures 2-10, from the realization
                                       with seed --seed
and prints both tables.

options:
  -h, --help     show this help message and exit
  --out DIR      output folder (default results/paper)
  --seeds K      Monte Carlo realizations: seeds 0 ... K-1 (default 100)
  --seed S       seed of the realization drawn in the figures (default 0)
  --quiet        no progress or log output
  -v, --verbose  log progress
''',
    'run': '''\
usage: python -m toolbox run [-h] [--import MODULE] [--seeds K] [--steps T] [--out DIR]
                             [--no-figures] [--backend {serial,joblib,dask}] [--workers N]
                             [--scheduler ADDRESS] [--store DIR] [--no-store] [--no-resume]
                             [--quiet] [-v]
                             FILE.toml

Run a study file: scenarios x controllers x seeds (x a parameter grid), in chunks kept
in a results store, so an interrupted study resumes where it stopped.

Writes to --out: table.md, table.csv, table.tex (mean and 95 % interval per scenario and
controller), runs.csv (one row per realization), and figures (unless --no-figures).

positional arguments:
  FILE.toml             the study file: its scenarios, controllers, seeds and grid (see
                        comparisons/)

options:
  -h, --help            show this help message and exit
  --import MODULE       import a module (name or .py file) that registers your own parts first;
                        repeatable
  --seeds K             run seeds 0 ... K-1 instead of the file's seeds
  --steps T             set every scenario's horizon to T steps
  --out DIR             output folder (default results/<study name>)
  --no-figures          write tables only
  --backend {serial,joblib,dask}
                        where the chunks run (default serial)
  --workers N           processes for joblib or a new Dask LocalCluster (default 2)
  --scheduler ADDRESS   Dask scheduler of a running cluster (default: start a LocalCluster)
  --store DIR           results store root (default <out>/store); finished chunks are reused
  --no-store            keep nothing between runs (needed for parts that declare no fingerprint)
  --no-resume           recompute every chunk instead of reusing the finished ones
  --quiet               no progress or log output
  -v, --verbose         log progress
''',
}


@pytest.mark.parametrize("command", list(HELP))
def test_the_help_of_every_command_is_the_text_a_user_reads(command, capsys, monkeypatch):
    """Every option's help, metavar, default and choices as printed by ``--help``
    (at a fixed width, so that the wrapping is the same everywhere)."""
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit) as done:
        main([*command.split(), "--help"])
    assert done.value.code == 0
    assert capsys.readouterr().out == HELP[command]


def test_a_malformed_command_is_one_error_line_naming_the_help(capsys):
    """argparse's own usage block is replaced by one line ending in where the help is."""
    assert main(["frobnicate"]) == 2
    assert _error_line(capsys) == ("error: argument command: invalid choice: 'frobnicate' (choose from 'reproduce', "
                                   "'run'); see python -m toolbox --help")
    assert main([]) == 2
    assert _error_line(capsys) == ("error: the following arguments are required: command; see python -m toolbox "
                                   "--help")
    assert main(["reproduce"]) == 2
    assert _error_line(capsys) == ("error: the following arguments are required: target; see python -m toolbox "
                                   "reproduce --help")


def test_the_version_names_the_distribution(capsys):
    """``--version`` prints the version line and exits 0."""
    from toolbox._version import DISTRIBUTION, __version__

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"toolbox {__version__} (distribution {DISTRIBUTION})\n"


def test_an_interruption_is_exit_130_with_one_line(tmp_path, capsys, monkeypatch):
    """Ctrl-C while a study runs: the line says the finished chunks are kept."""
    import toolbox.studies

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(toolbox.studies, "run_study", interrupted)
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 130
    assert _error_line(capsys) == ("error: interrupted (finished chunks are kept in the results store: the same "
                                   "command resumes)")


@pytest.mark.parametrize("exc, line", [
    (ParameterError("lam", -1.0, "> 0"), "error: invalid lam=-1.0: expected > 0"),
    (ToolboxError("first line\nsecond line"), "error: first line second line"),
    (ToolboxError(), "error: ToolboxError"),
    (ToolboxError("two  spaces\n\tand a tab"), "error: two  spaces \tand a tab"),
    (FileNotFoundError(2, "No such file or directory", "/x/y.toml"), "error: /x/y.toml: No such file or directory"),
    (PermissionError(13, "Permission denied"), "error: Permission denied"),
    (OSError("disk on fire"), "error: disk on fire"),
])
def test_an_error_of_the_toolbox_or_the_system_is_one_line(tmp_path, capsys, monkeypatch, exc, line):
    """A toolbox error's message on one line (its type's name if it has none); an operating
    system error as its file and reason, or its reason."""
    import toolbox.studies

    def fails(*args, **kw):
        raise exc

    monkeypatch.setattr(toolbox.studies, "run_study", fails)
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert _error_line(capsys) == line


def test_warnings_are_one_line_each_naming_their_place_or_the_study_file(tmp_path, capsys, monkeypatch):
    """A warning with a line of the user's gives that file and line; one the toolbox raises
    with no user line gives the study file; an old parameter name is shown though Python
    hides a DeprecationWarning outside ``__main__``; ``--quiet`` shows none. The standard
    warning display is back afterwards."""
    import toolbox.studies

    shown = warnings.showwarning

    def warns(*args, **kw):
        warnings.warn_explicit("from the user's file", UserWarning, "/home/u/parts.py", 12)
        warnings.warn_explicit("from the toolbox", UserWarning, "sys", 1)
        warnings.warn_explicit("frozen", UserWarning, "<frozen runpy>", 3)
        warnings.warn_explicit("made", UserWarning, "<string>", 1)
        warnings.warn_explicit("old name", DeprecatedNameWarning, "sys", 1, module="toolbox.x")
        return types.SimpleNamespace(display=pd.DataFrame({"a": [1]}), computed=0, reused=0, store=None)

    monkeypatch.setattr(toolbox.studies, "run_study", warns)
    study = _write(tmp_path, "tiny.toml", STUDY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert main(["run", str(study), "--out", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "warning: from the user's file (/home/u/parts.py:12)",
        f"warning: from the toolbox ({study})",
        f"warning: frozen ({study})",
        f"warning: made ({study})",
        f"warning: old name ({study})",
    ]
    assert warnings.showwarning is shown and cli._source is None
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_a_users_filter_still_hides_other_warnings(tmp_path, capsys, monkeypatch):
    """The command line shows an old parameter name's warning, and nothing a filter of the
    user's hides."""
    import toolbox.studies

    def warns(*args, **kw):
        warnings.warn_explicit("hidden", UserWarning, "/home/u/parts.py", 3)
        warnings.warn_explicit("old name", DeprecatedNameWarning, "/home/u/parts.py", 4)
        return types.SimpleNamespace(display=pd.DataFrame({"a": [1]}), computed=0, reused=0, store=None)

    monkeypatch.setattr(toolbox.studies, "run_study", warns)
    study = _write(tmp_path, "tiny.toml", STUDY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["run", str(study), "--out", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().err == "warning: old name (/home/u/parts.py:4)\n"


def test_a_warning_outside_a_study_file_names_no_file(capsys):
    """Without a study file (``reproduce``), a warning of the toolbox's alone has no place."""
    cli._show_warning("w", UserWarning, "sys", 1)
    cli._show_warning("to a file", UserWarning, "/a.py", 2, file=sys.stdout)
    captured = capsys.readouterr()
    assert captured.err == "warning: w\n" and captured.out == "warning: to a file (/a.py:2)\n"


def test_verbose_logs_progress_and_the_default_logs_warnings_only(tmp_path, stand_ins, monkeypatch):
    """``-v`` sets the root logger to INFO; without it, WARNING."""
    levels = []
    monkeypatch.setattr(logging, "basicConfig", lambda **kw: levels.append((kw["level"], kw["format"])))
    study = _write(tmp_path, "tiny.toml", STUDY)
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "-v"]) == 0
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert levels == [(logging.INFO, "%(levelname)s %(message)s"), (logging.WARNING, "%(levelname)s %(message)s")]


def test_imports_come_before_the_file_is_read(tmp_path, capsys, stand_ins, isolated):
    """A part registered by an ``--import`` module can be named in the file; without the
    import the same file is an error line."""
    _write(isolated, "tiny_parts.py", "import dataclasses\nimport toolbox\nfrom toolbox.plants import HistoryPlant\n"
                                      "@toolbox.register(fingerprint='t1')\n@dataclasses.dataclass(frozen=True)\n"
                                      "class TinyPlant(HistoryPlant):\n    def step(self, t, y, u):\n"
                                      "        return u[t]\n")
    study = _write(isolated, "own.toml", STUDY + '[scenarios.a.plant]\nkind = "TinyPlant"\n')
    try:
        assert main(["run", str(study), "--out", str(isolated / "o"), "--quiet", "--import", "tiny_parts"]) == 0
        assert type(stand_ins.run.calls[0][0][0].scenarios["a"].plant).__name__ == "TinyPlant"
    finally:
        from toolbox.registry import unregister

        unregister("plant", "TinyPlant")
    assert main(["run", str(study), "--out", str(isolated / "o"), "--quiet"]) == 2
    assert "unknown plant 'TinyPlant'" in _error_line(capsys)


# ------------------------------------------------------------------ the package's lazy names

def test_the_packages_lazy_names_are_the_modules_and_functions_they_stand_for():
    """``toolbox.studies``, ``toolbox.check_plant`` / ``check_law`` and ``toolbox.compare``
    load on first use (asked of the module's ``__getattr__`` directly: once loaded, the
    import system sets ``toolbox.studies`` itself); any other name is an AttributeError
    worded as Python's own."""
    import toolbox
    import toolbox.checks
    import toolbox.studies.compare

    assert toolbox.__getattr__("studies") is sys.modules["toolbox.studies"]
    assert toolbox.__getattr__("check_plant") is toolbox.checks.check_plant
    assert toolbox.__getattr__("check_law") is toolbox.checks.check_law
    assert toolbox.__getattr__("compare") is sys.modules["toolbox.studies.compare"].compare
    with pytest.raises(AttributeError) as err:
        toolbox.__getattr__("check_plants")
    assert str(err.value) == "module 'toolbox' has no attribute 'check_plants'"
    with pytest.raises(AttributeError, match="^module 'toolbox' has no attribute 'Studies'$"):
        toolbox.Studies  # noqa: B018 - the lookup is the test
