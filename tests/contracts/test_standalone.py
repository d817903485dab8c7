"""The project stands alone: no file in it cites a document outside the repository.

The equations and the readings live in docs/theory.md and docs/reproducing.md; code,
docs, studies, tests and the CLI help cite those, never a file outside the repository.
"""

import re

import pytest
from paths import ROOT

SKIP_DIRS = {".git", ".venv", "venv", "build", "dist", "_build", "results", "__pycache__", ".pytest_cache",
             ".hypothesis", ".ruff_cache", "fixtures"}
SUFFIXES = {".py", ".md", ".toml", ".cff", ".txt", ".cfg", ".ini", ".yml", ".yaml", ""}
# Spelled in parts so that this file does not match itself.
OUTSIDE = re.compile("|".join([r"\bSP" + r"EC\b", r"\bDES" + r"IGN\.md\b", r"\.\./sha" + r"red\b",
                               r"\bsha" + r"red/", r"/wo" + r"rk/"]))


def _files():
    for path in ROOT.rglob("*"):
        rel = path.relative_to(ROOT)
        if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel.parts):
            continue
        if path.is_file() and path.suffix in SUFFIXES and path.stat().st_size < 2_000_000:
            yield path


def test_there_are_files_to_check():
    names = {p.relative_to(ROOT).as_posix() for p in _files()}
    assert {"README.md", "docs/theory.md", "toolbox/cli.py", ".ci/run"} <= names


@pytest.mark.parametrize("path", sorted(_files()), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_file_cites_a_document_outside_the_repository(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    hits = [f"{i}: {line.strip()}" for i, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert not hits, hits


def test_the_command_line_help_cites_the_paper_not_a_file(capsys):
    from toolbox.cli import main

    for args in (["--help"], ["reproduce", "--help"], ["run", "--help"]):
        with pytest.raises(SystemExit):
            main(args)
        assert not OUTSIDE.search(capsys.readouterr().out)
