"""A results store for studies: one folder per configuration, one file per finished chunk.

Layout of a store root::

    <root>/<name>-<hash16>/
        study.json         the fingerprint and its hash, the readable configuration,
                           package versions
        chunks/<id>.npz    the rows of one finished chunk, one array per column (numpy,
                           no pickles: the store needs no package beyond the base install)
        chunks/<id>.json   beside it: chunk configuration, seeds, row count, SHA-256 of
                           the .npz file, package versions

The folder is keyed by the SHA-256 of the study's fingerprint
(:mod:`toolbox.fingerprint`: everything that determines its rows, with the store
format and the toolbox's version), so a changed configuration gets a new folder and
never mixes with old rows. Every file is written atomically (a temporary file in the
same folder, flushed to disk, then :func:`os.replace`), and the JSON side file is
written last: it is the commit mark. A chunk counts as finished only if its side file
parses, names the expected chunk, configuration and seeds, the data file's checksum
matches, and the table reads back with the expected rows. Anything else (a crash
mid-write, a truncated or edited file) is deleted and recomputed, never read as
results. A temporary file left by a writer that is gone (its process id, recorded in
the name, is not alive on this host) or older than ten minutes is removed when the
store is opened. A store that cannot be written is still read: a complete one gives
its rows; a missing chunk is then an error naming the folder.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import io
import json
import logging
import os
import re
import socket
import tempfile
import time
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._version import __version__
from ..errors import ParameterError, StoreError
from ..fingerprint import canonical_json, digest
from ..results import package_versions

__all__ = ["canonical_json", "config_hash", "ResultStore", "STORE_FORMAT"]

log = logging.getLogger(__name__)

#: Bump when the chunk layout changes, so old chunks are not trusted (2: .npz chunks).
STORE_FORMAT = 2
_HOST = re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname()) or "host"
_TMP_OWNER = re.compile(r"~(?P<host>[^~]*)~(?P<pid>\d+)~[^~]*\.tmp$")


def config_hash(data: Any) -> str:
    """SHA-256 (hex) of :func:`canonical_json` of ``data``."""
    return digest(data)


def _atomic_write(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` so that readers see the old file or the whole new one.

    The temporary file's name carries this host and process id, so that a later
    process can tell that its writer is gone.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}~{_HOST}~{os.getpid()}~", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _writer_gone(tmp: Path) -> bool:
    match = _TMP_OWNER.search(tmp.name)
    if match is None or match["host"] != _HOST or os.name != "posix":
        return False
    try:
        os.kill(int(match["pid"]), 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return True
    except OSError:  # exists, under another user
        return False
    return False


def encode_frame(frame: pd.DataFrame) -> bytes:
    """The rows of a chunk as an ``.npz`` archive: one array per column (strings as
    fixed-width unicode), the column names in order. No pickles."""
    arrays, names = {}, []
    for i, (name, column) in enumerate(frame.items()):
        if not isinstance(name, str):
            raise ParameterError("frame column", name, "a column named by a string")
        values = column.to_numpy()
        if values.dtype.kind not in "biuf":
            if not all(isinstance(v, str) for v in values):
                raise ParameterError(f"frame column {name!r}", values.dtype, "numbers, booleans or strings")
            values = np.asarray(values, dtype=str)
        arrays[f"c{i}"] = values
        names.append(name)
    buffer = io.BytesIO()
    np.savez(buffer, columns=np.asarray(names, dtype=str), **arrays)
    return buffer.getvalue()


def decode_frame(payload: bytes) -> pd.DataFrame:
    """The inverse of :func:`encode_frame`."""
    with np.load(io.BytesIO(payload), allow_pickle=False) as f:
        names = [str(n) for n in f["columns"]]
        return pd.DataFrame({name: f[f"c{i}"] for i, name in enumerate(names)})


class ResultStore:
    """The chunk files of one study configuration.

    Parameters
    ----------
    root : path
        Folder holding the stores of many configurations.
    name : str
        Study name (the folder's readable prefix).
    config : mapping
        The study's fingerprint data (:meth:`toolbox.studies.Study.config` with
        ``strict=True``); its hash, with the store format and the toolbox's version,
        names the folder.
    readable : mapping, optional
        The configuration as written in files (kept in ``study.json`` for people).

    Raises
    ------
    StoreError
        The folder can neither be found nor created.
    """

    def __init__(self, root, name: str, config: Mapping[str, Any], readable: Mapping[str, Any] | None = None):
        if not isinstance(name, str) or not name:
            raise ParameterError("name", name, "a non-empty string")
        self.config = dict(config)
        self.key = config_hash({"store_format": STORE_FORMAT, "toolbox": __version__, "study": self.config})
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
        self.folder = Path(root) / f"{safe}-{self.key[:16]}"
        self.chunks = self.folder / "chunks"
        if Path(root).exists() and not Path(root).is_dir():
            raise StoreError(f"results store {root}: is a file, not a folder")
        try:
            self.chunks.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"results store {root}: cannot create {self.folder} ({exc.strerror or exc})") from None
        self._remove_temporaries()
        self.versions = package_versions()
        head = self.folder / "study.json"
        if not head.exists() and self.writable:
            doc = {"format": STORE_FORMAT, "hash": self.key, "toolbox": __version__, "fingerprint": self.config,
                   "config": dict(readable) if readable is not None else self.config, "versions": self.versions}
            self._write(head, json.dumps(doc, indent=1).encode("utf-8"), "study.json")

    @property
    def writable(self) -> bool:
        """True if chunks can be written into this store."""
        return os.access(self.chunks, os.W_OK | os.X_OK)

    def _write(self, path: Path, payload: bytes, what: str) -> None:
        try:
            _atomic_write(path, payload)
        except OSError as exc:
            raise StoreError(f"results store {self.folder}: cannot write {what} ({exc.strerror or exc})") from None

    def _remove_temporaries(self, min_age: float = 600.0) -> None:
        # Left by a process killed mid-write: never complete, never read. One whose writer is
        # alive (or on another host, whose processes cannot be asked) may be being written right
        # now, so only the temporaries of a gone writer, or old ones, are removed.
        now = time.time()
        for tmp in (*self.chunks.glob(".*.tmp"), *self.folder.glob(".*.tmp")):
            try:
                if _writer_gone(tmp) or now - tmp.stat().st_mtime > min_age:
                    tmp.unlink()
            except OSError as exc:  # gone already, or a store we may only read
                log.debug("store %s: left %s (%s)", self.folder.name, tmp.name, exc)

    def _paths(self, chunk_id: str) -> tuple[Path, Path]:
        return self.chunks / f"{chunk_id}.npz", self.chunks / f"{chunk_id}.json"

    def finished(self) -> list[str]:
        """Ids of the chunks that have a commit mark (not yet checked)."""
        return sorted(p.stem for p in self.chunks.glob("*.json"))

    def save(self, chunk_id: str, frame: pd.DataFrame, *, config: Mapping[str, Any], seeds) -> Path:
        """Write one finished chunk: the data file, then its side file.

        Parameters
        ----------
        chunk_id : str
            File stem of the chunk (letters, digits, ``-``, ``_``).
        frame : DataFrame
            The chunk's rows (columns of numbers, booleans or strings).
        config : mapping
            The chunk's own configuration (scenario, grid point, controllers).
        seeds : sequence of int
            The seeds of the chunk's block.

        Raises
        ------
        StoreError
            The store cannot be written.
        """
        data_path, meta_path = self._paths(chunk_id)
        payload = encode_frame(frame)
        meta = {
            "format": STORE_FORMAT,
            "study_hash": self.key,
            "chunk": chunk_id,
            "config": dict(config),
            "seeds": [int(s) for s in seeds],
            "rows": int(len(frame)),
            "sha256": hashlib.sha256(payload).hexdigest(),
            "versions": self.versions,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        }
        try:
            meta_path.unlink(missing_ok=True)  # the old mark must not vouch for the new data
        except OSError as exc:
            raise StoreError(f"results store {self.folder}: cannot write chunk {chunk_id} "
                             f"({exc.strerror or exc})") from None
        self._write(data_path, payload, f"chunk {chunk_id}")
        self._write(meta_path, json.dumps(meta, indent=1).encode("utf-8"), f"chunk {chunk_id}")
        return data_path

    def load(self, chunk_id: str, *, seeds, rows: int) -> pd.DataFrame | None:
        """The rows of a finished chunk, or ``None`` if it is missing or not intact.

        A chunk that exists but fails a check is deleted (and logged), so the
        caller recomputes it.

        Parameters
        ----------
        chunk_id : str
        seeds : sequence of int
            The seeds the chunk must hold (in order).
        rows : int
            The number of rows it must hold.
        """
        data_path, meta_path = self._paths(chunk_id)
        if not meta_path.exists() and not data_path.exists():
            return None
        frame, reason = self._read(chunk_id, data_path, meta_path, [int(s) for s in seeds], rows)
        if frame is None:
            log.warning("store %s: chunk %s is not intact (%s); recomputing it", self.folder.name, chunk_id, reason)
            self.discard(chunk_id)
        return frame

    def discard(self, chunk_id: str) -> None:
        """Delete a chunk's files (the side file first, so it never vouches for a lost file)."""
        for path in reversed(self._paths(chunk_id)):
            try:
                path.unlink(missing_ok=True)
            except OSError as exc:
                raise StoreError(f"results store {self.folder}: cannot remove the damaged chunk {chunk_id} "
                                 f"({exc.strerror or exc})") from None

    def _read(self, chunk_id, data_path, meta_path, seeds, rows):
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None, "no commit mark (written only in part)"
        except (ValueError, UnicodeDecodeError) as exc:
            return None, f"unreadable side file: {exc}"
        expected = {"format": STORE_FORMAT, "study_hash": self.key, "chunk": chunk_id, "seeds": seeds, "rows": rows}
        for key, value in expected.items():
            if not isinstance(meta, dict) or meta.get(key) != value:
                return None, f"side file field {key!r} is not {value!r}"
        try:
            payload = data_path.read_bytes()
        except FileNotFoundError:
            return None, "data file missing"
        if hashlib.sha256(payload).hexdigest() != meta.get("sha256"):
            return None, "checksum mismatch"
        try:
            frame = decode_frame(payload)
        except (zipfile.BadZipFile, zlib.error, EOFError, KeyError, OSError, ValueError) as exc:
            return None, f"data file unreadable: {exc}"
        if len(frame) != rows:
            return None, f"{len(frame)} rows, expected {rows}"
        if "seed" in frame and not np.isin(frame["seed"].to_numpy(), seeds).all():
            return None, "rows with seeds outside the chunk"
        return frame, ""
