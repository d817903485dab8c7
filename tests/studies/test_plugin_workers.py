"""A study on a user's parts (``--import FILE.py``) runs on the process backends too.

The workers must import the same modules before they unpickle a chunk: one holding a
class of a module imported from a file is otherwise unreadable to them, and joblib
reports BrokenProcessPool. The serial backend runs in this process and cannot show it.
"""

import sys
from pathlib import Path

import pandas as pd
import pytest
from paths import ROOT

from toolbox.cli import main

EXAMPLES = ROOT / "examples"


def test_a_study_on_imported_parts_runs_on_joblib_with_the_rows_of_serial(tmp_path, capsys, monkeypatch):
    parts = (EXAMPLES / "my_parts.py").resolve()
    loaded = [m for m in list(sys.modules.values()) if getattr(m, "__file__", None)]
    if not any(Path(m.__file__).resolve() == parts for m in loaded):
        # As the examples do: `import my_parts` from their folder before --import names the file, so the
        # module's name is not the one --import would give it; the workers must use the same name.
        monkeypatch.syspath_prepend(str(EXAMPLES))
        __import__("my_parts")
    monkeypatch.setattr(sys, "path", [p for p in sys.path if Path(p or ".").resolve() != EXAMPLES.resolve()])
    pytest.importorskip("joblib")
    common = ["run", str(EXAMPLES / "my_study.toml"), "--import", str(EXAMPLES / "my_parts.py"), "--quiet",
              "--no-figures", "--seeds", "2", "--steps", "60", "--no-store"]
    assert main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert main([*common, "--out", str(tmp_path / "joblib"), "--backend", "joblib", "--workers", "2"]) == 0, \
        capsys.readouterr().err
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "joblib" / "runs.csv"),
                                  pd.read_csv(tmp_path / "serial" / "runs.csv"))
