import re
import subprocess
import sys

import pandas as pd
import pytest

from toolbox.cli import main
from toolbox.studies.paper import reproduce

#: "Mean tracking error" as printed in the paper's Tables 1 and 2 (typed from the paper).
PRINTED = {"table1": {"IMFAPC": 0.0002, "QDDMFAPC": 0.0025}, "table2": {"IMFAPC": 0.0004, "QDDMFAPC": 0.0016}}


def _markdown_rows(text):
    lines = [line for line in text.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    return {cells[0]: dict(zip(header, cells)) for cells in
            ([c.strip() for c in line.strip("|").split("|")] for line in lines[2:])}


def test_reproduce_writes_both_tables_and_figures_2_to_10(tmp_path):
    out = reproduce(out_dir=tmp_path, seeds=3)
    for name in ("table1", "table2"):
        for ext in ("md", "csv", "tex"):
            assert (tmp_path / f"{name}.{ext}").is_file()
        csv = pd.read_csv(tmp_path / f"{name}.csv").set_index("controller")
        assert set(csv.index) == {"IMFAPC", "QDDMFAPC", "MFAC (ideal network)", "MFAPC (ideal network)"}
        assert (csv["runs"] == 3).all()
        # the paper's figure sits beside ours: its own column, the printed value, only on the paper's rows ...
        paper = csv["paper_mean_tracking_error"]
        assert paper[["IMFAPC", "QDDMFAPC"]].to_dict() == PRINTED[name]
        assert paper[["MFAC (ideal network)", "MFAPC (ideal network)"]].isna().all()
        # ... and ours is what these runs measured (the mean over seeds of the signed mean error), not it
        runs = out.runs[out.runs["table"] == name]
        ours = runs.groupby("controller")["mean_error"].mean()
        pd.testing.assert_series_equal(csv["mean_error_mean"].sort_index(), ours.sort_index(), check_names=False,
                                       rtol=1e-12)
        assert not (csv.loc[["IMFAPC", "QDDMFAPC"], "mean_error_mean"] == paper[["IMFAPC", "QDDMFAPC"]]).any()
        # the printed table shows both in the same row
        rows = _markdown_rows(out.tables[name])
        for controller, value in PRINTED[name].items():
            assert rows[controller]["paper: mean tracking error †"] == f"{value:g}"
            mean, half = rows[controller]["mean_error"].split(" ± ")
            decimals = len(mean.partition(".")[2])
            assert len(half.partition(".")[2]) == decimals  # the same decimals for a mean and its interval
            assert abs(float(mean) - ours[controller]) <= 0.5 * 10.0 ** -decimals
        assert rows["MFAC (ideal network)"]["paper: mean tracking error †"] == ""
        # ... and the printed table says that the paper's column is another metric
        assert "† The paper's printed figure for its 'mean tracking error'" in out.tables[name]
    for k in range(2, 11):
        assert (tmp_path / f"fig{k:02d}.png").stat().st_size > 10_000
    assert len(out.runs) == 2 * 4 * 3


def test_cli_reproduce_prints_the_tables(tmp_path, capsys):
    assert main(["reproduce", "paper", "--out", str(tmp_path), "--seeds", "2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "table1" in printed and "table2" in printed and "| IMFAPC |" in printed


def test_cli_run_study_file(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        '[study]\nname = "s"\nseeds = 2\n[scenarios.short]\npreset = "paper"\nsteps = 120\n'
        '[[controllers]]\nkind = "IMFAPC"\npreset = "paper"\nlabel = "mine"\n'
    )
    proc = subprocess.run([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "| short | mine |" in proc.stdout
    table = pd.read_csv(tmp_path / "o" / "table.csv")
    assert list(table["controller"]) == ["mine"]
    assert (tmp_path / "o" / "short_y.png").is_file()


def test_cli_reports_bad_input_with_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nseeds = 2\n[scenarios.a]\npreset = "paper"\n[[controllers]]\nkind = "IMFAPC"\nlam = -1\n')
    assert main(["run", str(bad)]) == 2
    assert "lam" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert main(["reproduce", "paper", "--seeds", "0", "--out", str(tmp_path)]) == 2


_TWELVE_CHUNKS = ('[study]\nname = "s"\nseeds = 12\nchunk_seeds = 1\n[scenarios.short]\npreset = "paper"\nsteps = 40\n'
                  '[[controllers]]\nkind = "MFAC"\npreset = "paper"\n')


def _progress_lines(text):
    return [line for line in text.splitlines() if re.match(r"s: +\d+ % \(", line)]


def test_cli_progress_to_a_file_is_a_plain_line_per_tenth(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(_TWELVE_CHUNKS)
    err = tmp_path / "stderr.txt"
    with open(err, "w") as stderr:  # a file, not a terminal: no carriage-return updates
        proc = subprocess.run([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "o"),
                               "--no-store", "--no-figures"], stdout=subprocess.PIPE, stderr=stderr, text=True,
                              timeout=120)
    assert proc.returncode == 0, err.read_text()
    text = err.read_text()
    assert "\r" not in text
    lines = _progress_lines(text)
    assert 9 <= len(lines) <= 11, text
    assert lines[-1].startswith("s: 100 % (12/12 chunks")
    quiet = subprocess.run([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "q"),
                            "--no-store", "--no-figures", "--quiet"], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and not _progress_lines(quiet.stderr)


def test_cli_progress_on_a_terminal_is_a_tqdm_bar(tmp_path):
    pty = pytest.importorskip("pty")
    import os

    study = tmp_path / "s.toml"
    study.write_text(_TWELVE_CHUNKS)
    import fcntl
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a new pty is 0 columns wide
    proc = subprocess.Popen([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(tmp_path / "o"),
                             "--no-store", "--no-figures"], stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # the terminal closed with the process (EIO on Linux)
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    assert proc.wait(timeout=120) == 0
    text = b"".join(chunks).decode(errors="replace")
    assert "\r" in text and "12/12" in text  # tqdm redraws in place
    assert not _progress_lines(text.replace("\r", "\n"))  # and writes no plain lines


def test_an_old_parameter_name_in_a_study_file_runs_and_says_so_once(tmp_path, capsys):
    study = tmp_path / "old.toml"
    study.write_text('[study]\nseeds = 2\n[scenarios.a]\npreset = "paper"\nsteps = 30\n'
                     'network.attack = { kind = "BernoulliDoS", success_prob = 0.4 }\n[[controllers]]\nkind = "MFAC"\n'
                     '[grid]\n"network.attack.success_prob" = [0.3, 0.6]\n')
    assert main(["run", str(study), "--out", str(tmp_path / "o"), "--no-figures", "--no-store"]) == 0
    captured = capsys.readouterr()
    # One line each, once (not once per grid point); in a process of its own they end with "({study})"
    # (tests/controllers/test_warnings.py), here with this test's line, the first frame outside the toolbox.
    warned = [line.rsplit(" (", 1)[0] for line in captured.err.splitlines() if line.startswith("warning:")]
    assert warned == [
        "warning: BernoulliDoS: 'success_prob' is the old name of 'arrival_prob' (the probability that a packet "
        "arrives, h_bar); use arrival_prob",
        "warning: grid key 'network.attack.success_prob': 'success_prob' is the old name of BernoulliDoS's "
        "'arrival_prob'; use arrival_prob",
    ]
    runs = pd.read_csv(tmp_path / "o" / "runs.csv")
    assert "network.attack.success_prob" in runs.columns  # an old file's columns keep its key
    assert main(["run", str(study), "--out", str(tmp_path / "q"), "--no-figures", "--no-store", "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err


def _parsers(parser):
    """Every parser of the command line, the sub-commands' included."""
    import argparse

    found = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found += _parsers(sub)
    return found


def test_every_argument_of_every_command_has_plain_help():
    from toolbox.cli import _parser

    for parser in _parsers(_parser()):
        for action in parser._actions:
            assert action.help, f"{parser.prog}: {action.dest} has no help"
        text = parser.format_help()
        assert "``" not in text and ":func:" not in text and ":class:" not in text, parser.prog


def test_reproduce_paper_help_says_what_it_writes(capsys):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "paper", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for name in ("table1.md", "table2.tex", "runs.csv", "fig02.png", "fig10.png", "--seeds K"):
        assert name in text, name
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    assert "fig02.png" not in capsys.readouterr().out  # the parent's help is the parent's
