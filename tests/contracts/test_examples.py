"""The runnable examples run, and a user's parts in a study file go through --import."""

import runpy
import sys
import warnings

import pandas as pd
import pytest
from paths import ROOT

from toolbox.cli import main
from toolbox.errors import ConfigurationError
from toolbox.plugins import import_plugin

EXAMPLES = ROOT / "examples"
SCRIPTS = ["python_control_plant.py", "custom_controller.py", "custom_attack.py", "tuning_mfac.py"]


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_script_runs(name, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", [name, "--seeds", "3"] if name == "tuning_mfac.py" else [name])
    monkeypatch.syspath_prepend(str(EXAMPLES))  # as `python examples/NAME.py` does: my_parts.py beside it
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the examples use the paper's mu, which warns
        try:
            runpy.run_path(str(EXAMPLES / name), run_name="__main__")
        except SystemExit as exc:
            assert exc.code == 0
    assert "MAE" in capsys.readouterr().out


def test_study_with_a_users_plant_controller_and_attack_runs_through_import(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(EXAMPLES / "my_study.toml"), "--import", str(EXAMPLES / "my_parts.py"),
                 "--out", str(out), "--quiet", "--no-figures", "--seeds", "2", "--steps", "120"])
    assert code == 0, capsys.readouterr().err
    runs = pd.read_csv(out / "runs.csv")
    assert set(runs["controller"]) == {"IMFAPC", "PI"} and set(runs["scenario"]) == {"tank", "lti"}
    assert len(runs) == 2 * 2 * 2 and runs["mae"].notna().all()


def test_without_the_import_the_users_kinds_are_unknown_in_their_slot(tmp_path, capsys):
    # A fresh name the registry has never seen: the message lists that slot's kinds only.
    path = tmp_path / "s.toml"
    path.write_text('[scenarios.a]\npreset = "paper"\nnetwork.attack = { kind = "NoSuchDoS" }\n'
                    '[[controllers]]\nkind = "IMFAPC"\n')
    assert main(["run", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown attack model 'NoSuchDoS'" in err and "BernoulliDoS" in err
    assert "PaperPlant" not in err and "IMFAPC" not in err


def test_importing_the_same_file_twice_gives_the_same_module():
    first = import_plugin(str(EXAMPLES / "my_parts.py"))
    assert import_plugin(str(EXAMPLES / "my_parts.py")) is first


def test_import_errors_are_configuration_errors(tmp_path):
    with pytest.raises(ConfigurationError, match="no such module"):
        import_plugin("no_such_module_anywhere")
    bad = tmp_path / "bad.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ConfigurationError, match="RuntimeError: boom"):
        import_plugin(str(bad))
    with pytest.raises(ConfigurationError, match="no such file"):
        import_plugin(str(tmp_path / "missing.py"))
