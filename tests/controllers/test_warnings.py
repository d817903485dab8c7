"""TheoremConditionWarning: once per configuration, at the user's line (not at mfapc.py)."""

import subprocess
import sys
import textwrap

from paths import ROOT

SCRIPT = textwrap.dedent("""
    from toolbox.controllers import IMFAPC
    for _ in range(3):
        IMFAPC.paper()
    IMFAPC.paper(mu=2e-4)
    IMFAPC.paper()
    IMFAPC.paper(mu=1.0)
""")


def test_theorem_warning_once_per_configuration_at_the_users_line(tmp_path):
    script = tmp_path / "user_script.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "TheoremConditionWarning" in line]
    assert len(lines) == 2, proc.stderr
    assert lines[0].startswith(f"{script}:4: ") and "mu=0.0001" in lines[0]
    assert lines[1].startswith(f"{script}:5: ") and "mu=0.0002" in lines[1]
    assert "mfapc.py" not in proc.stderr



def test_the_warning_from_a_command_line_script(tmp_path):
    # `python -c`: __main__ has no source file and a loader that cannot give one; the warning is shown at
    # <string>:N like warnings.warn's, not an ImportError from the source-line lookup.
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "TheoremConditionWarning" in line]
    assert [line.split(": ")[0] for line in lines] == ["<string>:4", "<string>:5"], proc.stderr

def test_a_users_filter_still_wins(tmp_path):
    script = tmp_path / "always.py"
    script.write_text("import warnings\nwarnings.simplefilter('always')\n" + SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.stderr.count("TheoremConditionWarning") == 5


def test_a_study_file_with_a_grid_warns_once_on_the_command_line(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nseeds = 1\n[scenarios.a]\npreset = "paper"\nsteps = 20\n'
                     '[[controllers]]\nkind = "IMFAPC"\npreset = "paper"\n'
                     '[grid]\n"network.attack.arrival_prob" = [0.2, 0.5, 0.8]\n"controller.rho" = [0.5, 1.0]\n')
    proc = subprocess.run([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "o"),
                           "--no-figures", "--no-store"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "Theorem 2" in warned[0], proc.stderr
    # Made by the toolbox alone while it read the file: attributed to the file, not to a frame of runpy.
    assert warned[0].endswith(f"(the run proceeds) ({study})") and "<frozen" not in proc.stderr


def test_a_warning_from_python_m_is_never_placed_at_a_frozen_frame(tmp_path):
    # `python -m user_module`: the user's module is found; below it runpy's frozen frames are skipped.
    (tmp_path / "user_module.py").write_text(SCRIPT)
    # The module runs as __main__ with its own loader, which refused the source lookup (an ImportError).
    proc = subprocess.run([sys.executable, "-m", "user_module"], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "TheoremConditionWarning" in line]
    assert [line.split(": ")[0].rsplit("/", 1)[-1] for line in lines] == ["user_module.py:4", "user_module.py:5"]
    assert "<frozen" not in proc.stderr


def test_an_old_parameter_name_in_a_study_file_is_a_warning_line_attributed_to_the_file(tmp_path):
    # Two scenarios use the old name: one line all the same. Without a frame outside the
    # toolbox the warning has no module registry, so only the shared one keeps it to one.
    study = tmp_path / "old.toml"
    scenario = ('preset = "paper"\nsteps = 20\n'
                'network.attack = { kind = "BernoulliDoS", success_prob = 0.4 }\n')
    study.write_text('[study]\nseeds = 1\n[scenarios.a]\n' + scenario + '[scenarios.b]\n' + scenario
                     + '[[controllers]]\nkind = "MFAC"\n')
    proc = subprocess.run([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "o"),
                           "--no-figures", "--no-store"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if line.startswith("warning:")]
    assert warned == ["warning: BernoulliDoS: 'success_prob' is the old name of 'arrival_prob' (the probability "
                      f"that a packet arrives, h_bar); use arrival_prob ({study})"], proc.stderr
