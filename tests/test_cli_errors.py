"""Every malformed study, path and address gives exit 2, one ``error:`` line and no traceback.

The cases: a malformed study file, a bad path or option, a refused scheduler address,
a part without a fingerprint, an incomplete read-only store; Ctrl-C ends the same way,
with exit code 130.
"""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toolbox.cli import main

SCENARIO = '[scenarios.a]\npreset = "paper"\nsteps = 30\n'
CONTROLLER = '[[controllers]]\nkind = "MFAC"\n'
GOOD = '[study]\nseeds = 2\n' + SCENARIO + CONTROLLER

#: name -> (file content, words the error line must hold)
MALFORMED = {
    "binary": (b"\x00\x01\x02\xff\xfe", "not a TOML text file"),
    "latin1": ('[study]\nname = "caf\xe9"\n'.encode("latin-1"), "not UTF-8"),
    "study_is_a_number": ("study = 5\n" + SCENARIO + CONTROLLER, "'study' must be a [study] table"),
    "controllers_as_a_table": (SCENARIO + '[controllers]\nkind = "MFAC"\n', "controllers must be an array of tables"),
    "scenario_preset_list": ('[scenarios.a]\npreset = ["paper"]\n' + CONTROLLER, "unknown scenario preset ['paper']"),
    "controller_preset_list": (SCENARIO + CONTROLLER + 'preset = ["paper"]\n', "unknown preset ['paper']"),
    "kind_list": (SCENARIO + '[[controllers]]\nkind = ["MFAC"]\n', "unknown controller ['MFAC']"),
    "scenario_is_a_number": ("[scenarios]\npaper = 5\n" + CONTROLLER, "scenarios.paper must be a [scenarios.paper]"),
    "no_scenarios_for_a_controller": (SCENARIO + CONTROLLER + "scenarios = []\n", "scenarios = [] runs it on no"),
    "scenarios_a_string": (SCENARIO + CONTROLLER + 'scenarios = "a"\n', "must be a list of scenario names"),
    "metrics_empty": ('[study]\nmetrics = []\n' + SCENARIO + CONTROLLER,
                      "study.metrics: [] names no metric; give at least one of mean_error, "),
    "metrics_a_string": ('[study]\nmetrics = "mae"\n' + SCENARIO + CONTROLLER, "expected a list of metric names"),
    "name_a_number": ("[study]\nname = 5\n" + SCENARIO + CONTROLLER, "name: expected a string"),
    "name_a_path": ('[study]\nname = "/tmp/x"\n' + SCENARIO + CONTROLLER, "study.name"),
    "repeated_seeds": ("[study]\nseeds = [3, 3, 3, 3]\n" + SCENARIO + CONTROLLER, "repeated: [3]"),
    "seeds_zero": ("[study]\nseeds = 0\n" + SCENARIO + CONTROLLER, "seeds"),
    "one_parameter_twice_in_the_grid": (GOOD + '[grid]\n"controller.lam" = [1.0]\n"controller.law.lam" = [2.0]\n',
                                        "name the same parameter"),
    "bad_toml": ("[study\n", "not valid TOML"),
    "unknown_table": (GOOD + "[extra]\nx = 1\n", "unknown table"),
    "bad_value": (GOOD + "lam = -1\n", "lam"),
    "seeds_beyond_memory": ("[study]\nseeds = 1000000000000\n" + SCENARIO + CONTROLLER,
                            "invalid seeds=1000000000000: expected a size that fits in memory: 1000000000000 rows"),
    "steps_beyond_memory": ('[study]\nseeds = 2\n[scenarios.a]\npreset = "paper"\nsteps = 1000000000000\n' + CONTROLLER,
                            "invalid scenarios.a.steps=1000000000000: expected a size that fits in memory: 2 "
                            "realization(s) × 1000000000001 steps"),
}


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error: ")]
    assert "Traceback" not in err and len(errors) == 1, err
    return errors[0]


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_a_malformed_study_file_is_one_error_line(tmp_path, capsys, name):
    content, words = MALFORMED[name]
    path = tmp_path / f"{name}.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 2
    assert words in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("case", ["folder_as_file", "missing_file", "out_is_a_file", "store_is_a_file",
                                  "scheduler_without_dask", "malformed_scheduler", "store_and_no_store"])
def test_a_bad_path_or_option_is_one_error_line(tmp_path, capsys, case):
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    args = {
        "folder_as_file": ["run", str(tmp_path)],
        "missing_file": ["run", str(tmp_path / "missing.toml")],
        "out_is_a_file": ["run", str(good), "--out", str(a_file)],
        "store_is_a_file": ["run", str(good), "--out", str(tmp_path / "o"), "--store", str(a_file)],
        "scheduler_without_dask": ["run", str(good), "--scheduler", "tcp://127.0.0.1:1"],
        "malformed_scheduler": ["run", str(good), "--backend", "dask", "--scheduler", "tcp://no-port-here"],
        "store_and_no_store": ["run", str(good), "--store", str(tmp_path / "s"), "--no-store"],
    }[case]
    if case == "malformed_scheduler":
        pytest.importorskip("distributed")
    assert main([*args, "--quiet", "--no-figures"]) == 2
    line = one_error_line(capsys.readouterr().err)
    if case in ("out_is_a_file", "store_is_a_file"):
        assert "is a file, not a folder" in line
    assert not (tmp_path / "o" / "table.csv").exists()


@pytest.mark.parametrize("how, call", [("file", "sys.exit(3)"), ("name", "sys.exit('no thanks')"),
                                       ("file", "sys.exit()")])
def test_an_imported_module_that_exits_is_one_error_line_and_exit_2(tmp_path, capsys, monkeypatch, how, call):
    module = tmp_path / f"exits_{how}_{abs(hash(call))}.py"
    module.write_text(f"import sys\n{call}\n")
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    monkeypatch.chdir(tmp_path)
    spec = str(module) if how == "file" else module.stem
    assert main(["run", str(good), "--import", spec, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"error: --import {spec}: the module called {call} while being imported")
    assert module.stem not in sys.modules and f"toolbox_plugin_{module.stem}" not in sys.modules


def test_a_seed_count_beyond_memory_on_the_command_line_is_one_error_line(tmp_path, capsys):
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    start = time.perf_counter()
    assert main(["run", str(good), "--seeds", "1000000000000", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert one_error_line(capsys.readouterr().err).startswith(
        "error: invalid seeds=1000000000000: expected a size that fits in memory: 1000000000000 rows")
    assert time.perf_counter() - start < 30  # refused before any seed was made
    assert main(["reproduce", "paper", "--seeds", "1000000000000", "--out", str(tmp_path / "p"), "--quiet"]) == 2
    assert one_error_line(capsys.readouterr().err).startswith(
        "error: invalid seeds=1000000000000: expected a size that fits in memory: 1000000000000 realization(s) × "
        "1001 steps")


@pytest.mark.parametrize("args, line", [
    (["run", "s.toml", "--seeds", "abc"],
     "error: argument --seeds: expected an integer, got 'abc'; see python -m toolbox run --help"),
    (["run", "s.toml", "--steps", "abc"],
     "error: argument --steps: expected an integer, got 'abc'; see python -m toolbox run --help"),
    (["run", "s.toml", "--backend", "nope"],
     "error: argument --backend: invalid choice: 'nope' (choose from 'serial', 'joblib', 'dask'); see python -m "
     "toolbox run --help"),
    (["reproduce", "paper", "--seeds", "1.5"],
     "error: argument --seeds: expected an integer, got '1.5'; see python -m toolbox reproduce paper --help"),
    (["run"], "error: the following arguments are required: FILE.toml; see python -m toolbox run --help"),
    (["frobnicate"], "error: argument command: invalid choice: 'frobnicate' (choose from 'reproduce', 'run'); see "
                     "python -m toolbox --help"),
])
def test_a_malformed_command_line_is_one_error_line_not_the_usage_block(capsys, args, line):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert one_error_line(err) == line and "usage:" not in err and len(err.strip().splitlines()) == 1


def test_reproduce_into_a_file_fails_before_running(tmp_path, capsys):
    target = tmp_path / "table.md"
    target.write_text("x")
    start = time.perf_counter()
    assert main(["reproduce", "paper", "--out", str(target), "--seeds", "2", "--quiet"]) == 2
    assert "is a file, not a folder" in one_error_line(capsys.readouterr().err)
    assert time.perf_counter() - start < 5  # nothing was simulated


def test_a_refused_scheduler_address_fails_in_seconds(tmp_path, capsys):
    pytest.importorskip("distributed")
    with socket.socket() as s:  # a port nothing listens on: bind, read it, close
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    start = time.perf_counter()
    assert main(["run", str(good), "--backend", "dask", "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet",
                 "--out", str(tmp_path / "o")]) == 2
    assert "cannot connect" in one_error_line(capsys.readouterr().err)
    assert time.perf_counter() - start < 10


def test_a_part_without_a_fingerprint_is_an_error_line_and_runs_with_no_store(tmp_path, capsys):
    parts = tmp_path / "parts_nofp.py"
    parts.write_text("import dataclasses, toolbox\nfrom toolbox.plants import HistoryPlant\n\n"
                     "@toolbox.register\n@dataclasses.dataclass(frozen=True)\nclass NoFpPlant(HistoryPlant):\n"
                     "    def step(self, t, y, u):\n        return 0.5 * y[t] + u[t]\n")
    study = tmp_path / "s.toml"
    study.write_text('[study]\nseeds = 1\n[scenarios.a]\nplant = { kind = "NoFpPlant" }\n'
                     'reference = { kind = "Constant", value = 1.0 }\nsteps = 20\n' + CONTROLLER)
    args = ["run", str(study), "--import", str(parts), "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]
    try:
        assert main(args) == 2
        line = one_error_line(capsys.readouterr().err)
        assert "NoFpPlant" in line and "fingerprint" in line and "--no-store" in line
        assert main([*args, "--no-store"]) == 0
        assert "(no store)" in capsys.readouterr().out
    finally:
        from toolbox.registry import unregister

        unregister("plant", "NoFpPlant")


def _readonly(monkeypatch, root: Path):
    """Make the store under ``root`` look read-only to this process (the tests run as root,
    for whom chmod does not forbid writing)."""
    real_access, real_unlink = os.access, Path.unlink

    def access(path, mode, *a, **k):
        if Path(path).resolve().is_relative_to(root.resolve()) and mode & os.W_OK:
            return False
        return real_access(path, mode, *a, **k)

    def unlink(self, *a, **k):
        if self.resolve().is_relative_to(root.resolve()):
            raise PermissionError(13, "Permission denied", str(self))
        return real_unlink(self, *a, **k)

    monkeypatch.setattr(os, "access", access)
    monkeypatch.setattr(Path, "unlink", unlink)


def test_a_complete_read_only_store_with_a_stale_temporary_is_read(tmp_path, capsys, monkeypatch):
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    store = tmp_path / "store"
    assert main(["run", str(good), "--out", str(tmp_path / "o1"), "--store", str(store), "--quiet"]) == 0
    chunks = next(store.glob("*/chunks"))
    stale = chunks / ".s00-p0000-b0000.npz~otherhost~1~x.tmp"
    stale.write_bytes(b"partial")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    capsys.readouterr()
    _readonly(monkeypatch, store)
    assert main(["run", str(good), "--out", str(tmp_path / "o2"), "--store", str(store), "--quiet",
                 "--no-figures"]) == 0
    assert "1 reused" in capsys.readouterr().out and stale.exists()


def test_an_incomplete_read_only_store_is_an_error_line(tmp_path, capsys, monkeypatch):
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    store = tmp_path / "store"
    assert main(["run", str(good), "--out", str(tmp_path / "o1"), "--store", str(store), "--quiet",
                 "--no-figures"]) == 0
    more = tmp_path / "more.toml"
    more.write_text(GOOD.replace("seeds = 2", "seeds = 2\nchunk_seeds = 1"))  # another folder: not there
    capsys.readouterr()
    _readonly(monkeypatch, store)
    assert main(["run", str(more), "--out", str(tmp_path / "o2"), "--store", str(store), "--quiet",
                 "--no-figures"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "read-only" in line and "2 of its 2 chunks are missing" in line


@pytest.mark.skipif(os.name != "posix", reason="signals")
def test_ctrl_c_is_one_error_line_and_exit_130(tmp_path):
    # Scenario a's chunks are short: the first is stored within a second, and the signal follows it. Scenario b's
    # 20 chunks of 100 000 steps take minutes even on a quiet machine, so on a loaded one the study cannot finish
    # before the signal lands (40 seeds of 1000 steps sometimes did: exit 0).
    study = tmp_path / "long.toml"
    study.write_text("[study]\nseeds = 40\nchunk_seeds = 2\n"
                     "[scenarios.a]\npreset = \"paper\"\nsteps = 30\n"
                     "[scenarios.b]\npreset = \"paper\"\nsteps = 100000\n"
                     "[[controllers]]\nkind = \"IMFAPC\"\npreset = \"paper\"\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(out), "--quiet",
                             "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(out.glob("store/*/chunks/*.json")) and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in one_error_line(err)


def test_a_binary_study_file_in_a_real_process_is_one_line(tmp_path):
    path = tmp_path / "b.toml"
    path.write_bytes(b"\x00\xff\xfe")
    proc = subprocess.run([sys.executable, "-m", "toolbox", "run", str(path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "not a TOML text file" in one_error_line(proc.stderr)
