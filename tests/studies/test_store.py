"""The results store: resumption, integrity checks, configuration keys, a real SIGKILL."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.studies import Study, StudyEntry, load_study, run_study
from toolbox.studies.store import STORE_FORMAT, ResultStore, canonical_json, config_hash


def small_study(seeds=6, steps=150, **kw):
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=steps)
    entries = (StudyEntry(MFAC.paper(), ("short",)), StudyEntry(IMFAPC.paper(), ("short",)))
    kw.setdefault("grid", {"network.attack.arrival_prob": [0.4, 0.8]})
    return Study("small", {"short": base}, entries, tuple(range(seeds)), chunk_seeds=3, **kw)


def test_hash_is_canonical():
    assert canonical_json({"b": [1, 2.5], "a": float("inf")}) == '{"a":Infinity,"b":[1,2.5]}'
    assert config_hash({"a": 1, "b": 2}) == config_hash({"b": 2, "a": 1}) != config_hash({"a": 1, "b": 3})


def test_rerun_reuses_every_chunk_and_gives_the_same_rows(tmp_path):
    study = small_study()
    first = run_study(study, store=tmp_path)
    assert (first.computed, first.reused) == (4, 0)
    files = sorted(p.name for p in (first.store / "chunks").iterdir())
    assert len(files) == 8 and all(n.endswith((".json", ".npz")) for n in files)
    meta = json.loads((first.store / "chunks" / "s00-p0001-b0001.json").read_text())
    assert meta["seeds"] == [3, 4, 5] and meta["rows"] == 6 and meta["config"]["point"] == 1
    assert meta["config"]["scenario"]["network"]["attack"] == {"kind": "BernoulliDoS", "arrival_prob": 0.8}
    assert meta["versions"]["numpy"] and meta["versions"]["python"]
    head = json.loads((first.store / "study.json").read_text())
    assert head["hash"] == config_hash({"store_format": STORE_FORMAT, "toolbox": toolbox.__version__,
                                        "study": study.config(strict=True)})
    assert head["config"] == study.config()
    again = run_study(study, store=tmp_path)
    assert (again.computed, again.reused) == (0, 4)
    pd.testing.assert_frame_equal(again.runs, first.runs, check_exact=True)
    fresh = run_study(study, store=tmp_path, resume=False)
    assert (fresh.computed, fresh.reused) == (4, 0)


def test_changed_configuration_gets_a_new_folder(tmp_path):
    a = run_study(small_study(), store=tmp_path)
    b = run_study(small_study(grid={"network.attack.arrival_prob": [0.4, 0.9]}), store=tmp_path)
    c = run_study(small_study(seeds=3), store=tmp_path)
    assert len({a.store, b.store, c.store}) == 3 and b.computed == 4 and c.computed == 2
    assert run_study(small_study(), store=tmp_path).store == a.store


@pytest.mark.parametrize("damage", ["truncate_data", "flip_byte", "truncate_json", "drop_json", "other_seeds"])
def test_damaged_chunk_is_detected_and_recomputed(tmp_path, damage):
    study = small_study()
    clean = run_study(study, store=tmp_path)
    data = clean.store / "chunks" / "s00-p0001-b0000.npz"
    meta = data.with_suffix(".json")
    if damage == "truncate_data":
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    elif damage == "flip_byte":  # same length, different content: only the checksum sees it
        raw = bytearray(data.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        data.write_bytes(bytes(raw))
    elif damage == "truncate_json":
        meta.write_text(meta.read_text()[:40])
    elif damage == "drop_json":  # a crash between the data file and its commit mark
        meta.unlink()
    else:
        doc = json.loads(meta.read_text())
        doc["seeds"] = [0, 1, 7]
        meta.write_text(json.dumps(doc))
    stale = clean.store / "chunks" / ".s00-p0000-b0000.npz.x1.tmp"  # a write cut short long ago
    stale.write_bytes(b"PK partial")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    young = clean.store / "chunks" / ".s00-p0000-b0001.npz.x2.tmp"  # maybe another writer's
    young.write_bytes(b"PK partial")
    rerun = run_study(study, store=tmp_path)
    assert (rerun.computed, rerun.reused) == (1, 3)
    pd.testing.assert_frame_equal(rerun.runs, clean.runs, check_exact=True)
    assert not stale.exists() and young.exists()  # never read either way
    assert run_study(study, store=tmp_path).computed == 0  # repaired for good


def test_store_load_refuses_wrong_row_count(tmp_path):
    store = ResultStore(tmp_path, "x", {"a": 1})
    frame = pd.DataFrame({"seed": [0, 1], "v": [0.5, 0.25]})
    store.save("c1", frame, config={}, seeds=[0, 1])
    pd.testing.assert_frame_equal(store.load("c1", seeds=[0, 1], rows=2), frame)
    assert store.load("c1", seeds=[0, 1], rows=4) is None
    assert store.finished() == []


STUDY = """
[study]
name = "killed"
seeds = 30
chunk_seeds = 2
metrics = ["rmse"]
[scenarios.paper]
preset = "paper"
[[controllers]]
kind = "IMFAPC"
preset = "paper"
[grid]
"network.attack.arrival_prob" = [0.5, 0.7, 0.9]
"""


#: Runs the CLI (``python -m toolbox run ...``) with an ``on_chunk`` hook: after the 5th stored chunk
#: it creates the signal file and lets the study go on; at the 6th it blocks for good. So the test can
#: kill the study after 5 chunks, while it computes (or has just stored) the 6th, and never after it ended.
KILL_DRIVER = """
import pathlib, sys, threading
import toolbox.studies
signal_file, args = pathlib.Path(sys.argv[1]), sys.argv[2:]
original, seen = toolbox.studies.run_study, []
def hook(chunk, rows):
    seen.append(chunk.id)
    if len(seen) == 5:
        signal_file.write_text(chunk.id)
    elif len(seen) == 6:
        threading.Event().wait()
def run_study(*a, **k):
    return original(*a, on_chunk=hook, **k)
toolbox.studies.run_study = run_study
from toolbox.cli import main
sys.exit(main(args))
"""


def test_sigkill_mid_study_then_rerun_gives_the_uninterrupted_table(tmp_path):
    path = tmp_path / "killed.toml"
    path.write_text(STUDY)
    study = load_study(path)
    total = len(study.chunks())
    out = tmp_path / "out"
    driver, ready = tmp_path / "driver.py", tmp_path / "five-chunks-stored"
    driver.write_text(KILL_DRIVER)
    proc = subprocess.Popen([sys.executable, str(driver), str(ready), "run", str(path), "--out", str(out), "--quiet",
                             "--no-figures"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120  # only a broken run takes this long; it cannot end by itself
        while not ready.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert ready.exists(), "no signal from the study: " + (proc.stderr.read().decode() if proc.poll() else "")
        assert proc.poll() is None, "the study ended before it could be killed: " + proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    left = len(list(out.glob("store/*/chunks/*.json")))
    assert left in (5, 6) and total == 45  # killed while on the 6th chunk of 45
    assert not (out / "table.csv").exists()

    resumed = run_study(study, out, figures=False)
    assert resumed.reused == left and resumed.computed + resumed.reused == total
    uninterrupted = run_study(study, figures=False)
    pd.testing.assert_frame_equal(resumed.runs, uninterrupted.runs, check_exact=True)
    assert not resumed.runs.duplicated(["point", "controller", "seed"]).any()
    assert len(resumed.runs) == 3 * 30
    pd.testing.assert_frame_equal(pd.read_csv(out / "table.csv"),
                                  uninterrupted.summary.reset_index(drop=True), check_exact=False, rtol=1e-12)
