"""The results store's parts one by one, and the output folders: no study runs here.

Each test writes or damages a chunk by hand and checks what the store says and does with
it: the file names, the side file's fields, every reason a chunk is not trusted (as
logged), every message. The process runs as root on CI machines, where ``os.access``
grants everything, so a read-only store is a patched ``os.access``.
"""

import hashlib
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import toolbox.studies.store as store_module
from toolbox._version import __version__
from toolbox.errors import ConfigurationError, ParameterError, StoreError
from toolbox.results import package_versions
from toolbox.studies.folders import output_folder
from toolbox.studies.store import (
    STORE_FORMAT,
    ResultStore,
    _atomic_write,
    _writer_gone,
    canonical_json,
    config_hash,
    decode_frame,
    encode_frame,
)

HOST = store_module._HOST


def _frame(seeds=(0, 1)):
    return pd.DataFrame({"controller": ["a"] * len(seeds), "seed": list(seeds), "mae": [0.5 + s for s in seeds]})


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_the_configuration_hash_is_the_sha256_of_the_canonical_text():
    """The hash is SHA-256 of the sorted, compact JSON text, in hex."""
    data = {"b": [1, 2.5], "a": {"z": None}}
    assert config_hash(data) == hashlib.sha256(canonical_json(data).encode("utf-8")).hexdigest()


def test_an_atomic_write_goes_through_a_named_temporary_in_the_same_folder(tmp_path, monkeypatch):
    """The payload reaches the file by ``os.replace`` of a flushed temporary named after the
    file, this host and this process; a failed replace removes the temporary and raises."""
    seen = []
    real_replace, real_fsync = os.replace, os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: seen.append(("fsync", fd)) or real_fsync(fd))
    monkeypatch.setattr(os, "replace", lambda a, b: seen.append(("replace", Path(a), Path(b))) or real_replace(a, b))
    target = tmp_path / "x.json"
    _atomic_write(target, b"payload")
    assert target.read_bytes() == b"payload"
    assert [s[0] for s in seen] == ["fsync", "replace"]
    tmp = seen[1][1]
    assert tmp.parent == tmp_path and seen[1][2] == target
    assert tmp.name.startswith(f".x.json~{HOST}~{os.getpid()}~") and tmp.name.endswith(".tmp")
    assert store_module._TMP_OWNER.search(tmp.name)["pid"] == str(os.getpid())

    def fail(a, b):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="No space"):
        _atomic_write(tmp_path / "y.json", b"other")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]  # no temporary, no y.json


def test_a_writer_is_gone_only_if_it_was_on_this_host_and_its_process_is_dead(tmp_path, monkeypatch):
    """Only a temporary whose name gives this host and a process that does not exist is a
    gone writer's; a name of another form, another host, a live process or a process of
    another user (the kill check refused) is not; nor anything on a non-POSIX system."""
    dead = _dead_pid()
    assert _writer_gone(tmp_path / f".c.npz~{HOST}~{dead}~ab.tmp")
    assert not _writer_gone(tmp_path / f".c.npz~{HOST}~{os.getpid()}~ab.tmp")
    assert not _writer_gone(tmp_path / f".c.npz~other-host~{dead}~ab.tmp")
    assert not _writer_gone(tmp_path / f".c.npz~{HOST}~x{dead}~ab.tmp")
    assert not _writer_gone(tmp_path / ".c.npz.tmp")

    def refused(pid, sig):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "kill", refused)
    assert not _writer_gone(tmp_path / f".c.npz~{HOST}~{dead}~ab.tmp")
    monkeypatch.undo()
    monkeypatch.setattr(store_module.os, "name", "nt")
    assert not _writer_gone(tmp_path / f".c.npz~{HOST}~{dead}~ab.tmp")


def test_a_frame_round_trips_with_its_column_order_and_types():
    """Integers, booleans, floats and strings come back as the same values and kinds, the
    columns in their order."""
    frame = pd.DataFrame({"z": [3, 1], "flag": [True, False], "name": ["x", "yy"], "v": [1.5, np.inf]})
    back = decode_frame(encode_frame(frame))
    assert list(back.columns) == ["z", "flag", "name", "v"]
    assert back["z"].dtype.kind == "i" and back["flag"].dtype.kind == "b" and back["v"].dtype.kind == "f"
    assert list(back["name"]) == ["x", "yy"] and list(back["z"]) == [3, 1] and list(back["v"]) == [1.5, np.inf]
    with np.load(__import__("io").BytesIO(encode_frame(frame)), allow_pickle=False) as f:
        assert sorted(f.files) == ["c0", "c1", "c2", "c3", "columns"]
        assert f["c2"].dtype.kind == "U"


@pytest.mark.parametrize(
    "frame, message",
    [
        (pd.DataFrame({0: [1]}), "invalid frame column=0: expected a column named by a string"),
        (pd.DataFrame({"a": ["x", 1]}), "invalid frame column 'a'=dtype('O'): expected numbers, booleans or strings"),
        (pd.DataFrame({"a": [1 + 2j]}),
         "invalid frame column 'a'=dtype('complex128'): expected numbers, booleans or strings"),
    ],
)
def test_a_frame_the_store_cannot_hold_is_refused_naming_the_column(frame, message):
    """Columns not named by strings, and columns of anything but numbers, booleans or
    strings (no pickles), are refused with the whole message."""
    with pytest.raises(ParameterError) as info:
        encode_frame(frame)
    assert str(info.value) == message


def test_the_store_folder_is_named_by_the_study_and_its_hash(tmp_path):
    """The folder is the name (anything but letters, digits, ``-_.`` replaced by ``_``) and
    the first 16 hex digits of the hash of store format, toolbox version and fingerprint;
    ``study.json`` holds them, the readable form and the package versions."""
    config = {"seeds": [0, 1], "x": 1.5}
    store = ResultStore(tmp_path, "a/b c.d-e_f", config, readable={"shown": True})
    key = config_hash({"store_format": STORE_FORMAT, "toolbox": __version__, "study": config})
    assert store.key == key and store.config == config
    assert store.folder == tmp_path / f"a_b_c.d-e_f-{key[:16]}" and store.chunks == store.folder / "chunks"
    assert store.chunks.is_dir() and store.writable
    doc = json.loads((store.folder / "study.json").read_text(encoding="utf-8"))
    assert doc == {"format": STORE_FORMAT, "hash": key, "toolbox": __version__, "fingerprint": config,
                   "config": {"shown": True}, "versions": package_versions()}
    assert store.versions == package_versions()
    plain = ResultStore(tmp_path / "other", "s", config)
    assert json.loads((plain.folder / "study.json").read_text(encoding="utf-8"))["config"] == config


def test_an_existing_study_file_is_kept_and_a_read_only_store_writes_none(tmp_path, monkeypatch):
    """Opening a store again leaves its ``study.json`` as it is; a store that cannot be
    written is opened without writing one."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    head = store.folder / "study.json"
    head.write_text("kept", encoding="utf-8")
    ResultStore(tmp_path, "s", {"a": 1})
    assert head.read_text(encoding="utf-8") == "kept"
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    ro = ResultStore(tmp_path, "s", {"a": 2})
    assert not ro.writable and ro.chunks.is_dir() and not (ro.folder / "study.json").exists()


def test_a_store_is_writable_only_with_write_and_search_permission(tmp_path, monkeypatch):
    """``writable`` asks for write and search (execute) permission on the chunks folder."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    asked = []
    monkeypatch.setattr(os, "access", lambda path, mode: asked.append((Path(path), mode)) or True)
    assert store.writable
    assert asked == [(store.chunks, os.W_OK | os.X_OK)]


@pytest.mark.parametrize("name", ["", 5, None])
def test_a_store_needs_a_name(tmp_path, name):
    """The name is a non-empty string, else a ParameterError naming ``name``."""
    with pytest.raises(ParameterError) as info:
        ResultStore(tmp_path, name, {})
    assert str(info.value) == f"invalid name={name!r}: expected a non-empty string"


def test_a_store_root_that_is_a_file_or_cannot_be_created_is_refused(tmp_path):
    """A root that is a file, or one below a file, is a StoreError naming it."""
    root = tmp_path / "file"
    root.write_text("x")
    with pytest.raises(StoreError) as info:
        ResultStore(root, "s", {})
    assert str(info.value) == f"results store {root}: is a file, not a folder"
    below = root / "sub"
    with pytest.raises(StoreError) as info:
        ResultStore(below, "s", {})
    key = config_hash({"store_format": STORE_FORMAT, "toolbox": __version__, "study": {}})
    folder = below / f"s-{key[:16]}"
    assert str(info.value) == f"results store {below}: cannot create {folder} (Not a directory)"


def test_temporaries_are_removed_when_old_or_of_a_gone_writer(tmp_path, monkeypatch, caplog):
    """Opening a store removes temporaries older than ten minutes (whatever their writer)
    and those of a gone writer, in the chunks folder and the store folder, and keeps young
    ones it cannot tell are abandoned; a removal that fails is logged, not raised."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    old = store.chunks / ".c1.npz~far-host~1~a.tmp"
    young = store.chunks / ".c2.npz~far-host~1~a.tmp"
    old_head = store.folder / ".study.json~far-host~1~a.tmp"
    barely = store.chunks / ".c3.npz~far-host~1~a.tmp"
    for p in (old, young, old_head, barely):
        p.write_bytes(b"partial")
    now = os.path.getmtime(young)
    os.utime(old, (now - 601, now - 601))
    os.utime(old_head, (now - 601, now - 601))
    os.utime(barely, (now - 590, now - 590))
    ResultStore(tmp_path, "s", {"a": 1})
    assert not old.exists() and not old_head.exists() and young.exists() and barely.exists()
    # a shorter age limit: older than it is removed, younger kept
    store._remove_temporaries(min_age=5.0)
    assert young.exists() and not barely.exists()
    os.utime(young, (now - 6, now - 6))
    store._remove_temporaries(min_age=5.0)
    assert not young.exists()

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied")

    stuck = store.chunks / ".c4.npz~far-host~1~a.tmp"
    stuck.write_bytes(b"partial")
    os.utime(stuck, (now - 700, now - 700))
    monkeypatch.setattr(Path, "unlink", refuse)
    with caplog.at_level(logging.DEBUG, logger="toolbox.studies.store"):
        store._remove_temporaries()
    monkeypatch.undo()
    assert stuck.exists()
    assert [r.getMessage() for r in caplog.records] == [
        f"store {store.folder.name}: left {stuck.name} ([Errno 13] Permission denied)"]


def test_a_saved_chunk_has_its_data_and_a_side_file_that_vouches_for_it(tmp_path):
    """``save`` writes ``<id>.npz`` and beside it ``<id>.json`` with the format, the store's
    hash, the chunk, its configuration, seeds (as ints), row count, the data's SHA-256, the
    versions and a UTC time; ``finished`` lists the chunks with a side file, sorted."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    path = store.save("c2", _frame(), config={"point": 3}, seeds=np.array([0, 1]))
    store.save("c1", _frame(), config={}, seeds=[0, 1])
    assert path == store.chunks / "c2.npz" and path.is_file()
    meta = json.loads((store.chunks / "c2.json").read_text(encoding="utf-8"))
    created = meta.pop("created")
    assert meta == {"format": STORE_FORMAT, "study_hash": store.key, "chunk": "c2", "config": {"point": 3},
                    "seeds": [0, 1], "rows": 2, "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                    "versions": store.versions}
    assert created.endswith("+00:00") and len(created) == len("2026-01-01T00:00:00+00:00")
    assert store.finished() == ["c1", "c2"]
    pd.testing.assert_frame_equal(store.load("c2", seeds=[0, 1], rows=2), decode_frame(path.read_bytes()))


def test_a_chunk_that_cannot_be_written_is_a_store_error(tmp_path, monkeypatch):
    """A failed write, or an old side file that cannot be removed first, is a StoreError
    naming the store folder and the chunk."""
    store = ResultStore(tmp_path, "s", {"a": 1})

    def full(path, payload):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store_module, "_atomic_write", full)
    with pytest.raises(StoreError) as info:
        store.save("c1", _frame(), config={}, seeds=[0, 1])
    assert str(info.value) == f"results store {store.folder}: cannot write chunk c1 (No space left on device)"
    monkeypatch.undo()

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "unlink", refuse)
    with pytest.raises(StoreError) as info:
        store.save("c1", _frame(), config={}, seeds=[0, 1])
    assert str(info.value) == f"results store {store.folder}: cannot write chunk c1 (Permission denied)"
    with pytest.raises(StoreError) as info:
        store.discard("c1")
    assert str(info.value) == f"results store {store.folder}: cannot remove the damaged chunk c1 (Permission denied)"


def test_discarding_a_chunk_removes_the_side_file_first(tmp_path, monkeypatch):
    """The side file goes before the data file, so a discard cut short never leaves a
    mark vouching for a missing file; a chunk with no files is discarded silently."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    store.save("c1", _frame(), config={}, seeds=[0, 1])
    order = []
    real = Path.unlink

    def unlink(self, missing_ok=False):
        order.append(self.name)
        real(self, missing_ok)

    monkeypatch.setattr(Path, "unlink", unlink)
    store.discard("c1")
    store.discard("never")
    assert order == ["c1.json", "c1.npz", "never.json", "never.npz"]
    assert not (store.chunks / "c1.npz").exists()


def _damaged(store, how):
    store.save("c1", _frame(), config={}, seeds=[0, 1])
    data, meta = store.chunks / "c1.npz", store.chunks / "c1.json"
    doc = json.loads(meta.read_text(encoding="utf-8"))
    if how == "no side file":
        meta.unlink()
    elif how == "not json":
        meta.write_text("{", encoding="utf-8")
    elif how == "not utf-8":
        meta.write_bytes(b"\xff\xfe")
    elif how == "a list":
        meta.write_text("[1]", encoding="utf-8")
    elif how == "no data":
        data.unlink()
    elif how == "other bytes":
        payload = bytearray(data.read_bytes())
        payload[-1] ^= 0xFF
        data.write_bytes(bytes(payload))
    elif how == "not npz":
        data.write_bytes(b"PK\x03\x04 cut short")
        meta.write_text(json.dumps(dict(doc, sha256=hashlib.sha256(b"PK\x03\x04 cut short").hexdigest())),
                        encoding="utf-8")
    elif how == "rows":
        payload = encode_frame(_frame((0, 1, 1)))
        data.write_bytes(payload)
        meta.write_text(json.dumps(dict(doc, sha256=hashlib.sha256(payload).hexdigest())), encoding="utf-8")
    elif how == "seeds":
        payload = encode_frame(_frame((0, 5)))
        data.write_bytes(payload)
        meta.write_text(json.dumps(dict(doc, sha256=hashlib.sha256(payload).hexdigest())), encoding="utf-8")
    else:  # a side file field changed
        meta.write_text(json.dumps(dict(doc, **how)), encoding="utf-8")


@pytest.mark.parametrize(
    "how, reason",
    [
        ("no side file", "no commit mark (written only in part)"),
        ("not json",
         "unreadable side file: Expecting property name enclosed in double quotes: line 1 column 2 (char 1)"),
        ("not utf-8", "unreadable side file: 'utf-8' codec can't decode byte 0xff in position 0: invalid start byte"),
        ("a list", "side file field 'format' is not 2"),
        ({"format": 1}, "side file field 'format' is not 2"),
        ({"study_hash": "0"}, "side file field 'study_hash' is not {key!r}"),
        ({"chunk": "c2"}, "side file field 'chunk' is not 'c1'"),
        ({"seeds": [0, 2]}, "side file field 'seeds' is not [0, 1]"),
        ({"rows": 3}, "side file field 'rows' is not 2"),
        ("no data", "data file missing"),
        ("other bytes", "checksum mismatch"),
        ("not npz", "data file unreadable: File is not a zip file"),
        ("rows", "3 rows, expected 2"),
        ("seeds", "rows with seeds outside the chunk"),
    ],
)
def test_a_chunk_that_is_not_intact_is_logged_discarded_and_not_read(tmp_path, caplog, how, reason):
    """Each check of a stored chunk, failed on its own: ``load`` returns None, logs the
    chunk and the reason, and deletes both files so the chunk is recomputed."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    _damaged(store, how)
    with caplog.at_level(logging.WARNING, logger="toolbox.studies.store"):
        assert store.load("c1", seeds=np.array([0, 1]), rows=2) is None
    expected = reason.format(key=store.key)
    assert [r.getMessage() for r in caplog.records] == [
        f"store {store.folder.name}: chunk c1 is not intact ({expected}); recomputing it"]
    assert not (store.chunks / "c1.npz").exists() and not (store.chunks / "c1.json").exists()


def test_a_chunk_without_seed_column_and_a_missing_chunk(tmp_path, caplog):
    """A chunk is read back without a ``seed`` column (nothing to check against the seeds);
    a chunk with neither file is simply missing: None, nothing logged."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    frame = pd.DataFrame({"mae": [0.5, 1.5]})
    store.save("c1", frame, config={}, seeds=[7, 8])
    pd.testing.assert_frame_equal(store.load("c1", seeds=[7, 8], rows=2), frame)
    with caplog.at_level(logging.WARNING, logger="toolbox.studies.store"):
        assert store.load("c9", seeds=[0], rows=1) is None
    assert caplog.records == []
    # a data file without its side file is a chunk written in part
    (store.chunks / "c1.json").unlink()
    assert store.load("c1", seeds=[7, 8], rows=2) is None and not (store.chunks / "c1.npz").exists()


def test_an_output_folder_is_created_and_returned_as_a_path(tmp_path):
    """A missing folder is created with its parents; an existing one is accepted."""
    out = output_folder(str(tmp_path / "a" / "b"))
    assert out == tmp_path / "a" / "b" and isinstance(out, Path) and out.is_dir()
    assert output_folder(out) == out


def test_an_output_folder_that_is_a_file_or_below_one_or_read_only_is_refused(tmp_path, monkeypatch):
    """Each refusal names the folder as the caller calls it (``what``): a file, a folder
    that cannot be created (with the system's reason), one that cannot be written; a
    read-only folder is accepted when only reading is asked."""
    afile = tmp_path / "f"
    afile.write_text("x")
    with pytest.raises(ConfigurationError) as info:
        output_folder(afile, "--out")
    assert str(info.value) == f"--out {afile}: is a file, not a folder"
    with pytest.raises(ConfigurationError) as info:
        output_folder(afile / "sub")
    assert str(info.value) == f"output folder {afile / 'sub'}: cannot create it (Not a directory)"
    asked = []
    monkeypatch.setattr(os, "access", lambda path, mode: asked.append(mode) or False)
    with pytest.raises(ConfigurationError) as info:
        output_folder(tmp_path, "--store")
    assert str(info.value) == f"--store {tmp_path}: not writable"
    assert asked == [os.W_OK | os.X_OK]
    assert output_folder(tmp_path, writable=False) == tmp_path


def test_an_output_folder_error_without_a_system_reason_shows_the_error(tmp_path, monkeypatch):
    """An OSError without ``strerror`` is shown as it prints."""

    def fail(self, parents=False, exist_ok=False):
        raise OSError("quota")

    monkeypatch.setattr(Path, "mkdir", fail)
    with pytest.raises(ConfigurationError) as info:
        output_folder(tmp_path / "x")
    assert str(info.value) == f"output folder {tmp_path / 'x'}: cannot create it (quota)"


def test_the_liveness_check_sends_no_signal(tmp_path, monkeypatch):
    """A writer's process is only asked whether it exists (signal 0), never sent a signal."""
    sent = []
    monkeypatch.setattr(os, "kill", lambda pid, sig: sent.append((pid, sig)))
    assert not _writer_gone(tmp_path / f".c.npz~{HOST}~12345~ab.tmp")
    assert sent == [(12345, 0)]


def test_a_temporary_exactly_ten_minutes_old_is_kept(tmp_path, monkeypatch):
    """Only a temporary older than the age limit is removed: one exactly that old is kept."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    tmp = store.chunks / ".c1.npz~far-host~1~a.tmp"
    tmp.write_bytes(b"partial")
    os.utime(tmp, (1_000_000_000, 1_000_000_000))
    monkeypatch.setattr(store_module.time, "time", lambda: 1_000_000_600.0)
    store._remove_temporaries()
    assert tmp.exists()
    monkeypatch.setattr(store_module.time, "time", lambda: 1_000_000_600.5)
    store._remove_temporaries()
    assert not tmp.exists()


def test_a_data_file_with_pickles_is_not_read():
    """An archive holding an object array (a pickle) is refused, never unpickled."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, columns=np.asarray(["a"]), c0=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ValueError, match="allow_pickle"):
        decode_frame(buffer.getvalue())


def test_a_side_file_that_cannot_be_written_names_the_chunk(tmp_path, monkeypatch):
    """A failed write of the side file (after the data file) names the chunk too."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    real = store_module._atomic_write

    def json_fails(path, payload):
        if path.suffix == ".json":
            raise OSError(28, "No space left on device")
        real(path, payload)

    monkeypatch.setattr(store_module, "_atomic_write", json_fails)
    with pytest.raises(StoreError) as info:
        store.save("c7", _frame(), config={}, seeds=[0, 1])
    assert str(info.value) == f"results store {store.folder}: cannot write chunk c7 (No space left on device)"


def test_side_files_are_indented_one_space_per_level(tmp_path):
    """``study.json`` and the chunks' side files are JSON with one key per line, indented by
    one space (readable, and diffable line by line)."""
    store = ResultStore(tmp_path, "s", {"a": 1})
    store.save("c1", _frame(), config={"p": 1}, seeds=[0, 1])
    for path in (store.folder / "study.json", store.chunks / "c1.json"):
        text = path.read_text(encoding="utf-8")
        assert text == json.dumps(json.loads(text), indent=1)


def test_a_write_that_fails_after_its_rename_raises_its_own_error(tmp_path, monkeypatch):
    """If the rename fails after the temporary is gone, the clean-up does not hide the
    error behind a missing-file one."""
    real = os.replace

    def late(a, b):
        real(a, b)
        raise OSError("late failure")

    monkeypatch.setattr(os, "replace", late)
    with pytest.raises(OSError) as info:
        _atomic_write(tmp_path / "x.json", b"payload")
    assert str(info.value) == "late failure"


def test_a_study_file_that_cannot_be_written_is_named(tmp_path, monkeypatch):
    """A store whose ``study.json`` cannot be written is a StoreError naming that file."""

    def full(path, payload):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store_module, "_atomic_write", full)
    with pytest.raises(StoreError) as info:
        ResultStore(tmp_path, "s", {"a": 1})
    folder = next(tmp_path.iterdir())
    assert str(info.value) == f"results store {folder}: cannot write study.json (No space left on device)"
