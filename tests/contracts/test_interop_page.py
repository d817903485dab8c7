"""The examples of the interoperability page run as printed (its python blocks, in order, in one namespace)."""

import re
import warnings

import matplotlib
import pytest
from paths import ROOT

pytest.importorskip("xarray")
pytest.importorskip("scipy.io")  # the page writes a netCDF file


def _blocks():
    text = (ROOT / "docs" / "interop.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    # A sketch with elided parts ("...") shows a shape, not a program.
    return [b for b in blocks if not any(line.strip() == "..." for line in b.splitlines())]


def test_the_interop_page_runs(tmp_path, monkeypatch, capsys):
    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)  # the page writes imfapc.nc
    blocks = _blocks()
    assert len(blocks) >= 6
    namespace = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper's mu warns (Theorem 2)
        for block in blocks:
            exec(compile(block, "docs/interop.md", "exec"), namespace)
    assert (tmp_path / "imfapc.nc").is_file()
    assert "IMFAPC: 100 %" in capsys.readouterr().err  # progress=True, stderr not a terminal: lines
    matplotlib.pyplot.close("all")
