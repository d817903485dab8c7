"""Results files: writing one whole or not at all (:meth:`toolbox.Results.save`), and
reading one (:meth:`toolbox.Results.load`) with every check named.

A file is read only if it is an ``.npz`` archive whose JSON header says it is a
toolbox results file of a format this toolbox knows, and whose arrays have the
shapes the header declares. Anything else raises
:class:`~toolbox.errors.ResultsFileError` naming the file and what is wrong, instead
of an error from deep inside numpy, zipfile or json (or a later one in ``metrics()``).
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .errors import ParameterError, ResultsFileError

__all__ = ["read_results", "write_results"]

_NOT_READABLE = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError)


def read_results(path: Path, newest: int, shared: tuple[str, ...]
                 ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict, np.ndarray | None]:
    """``(signals, seeds, bits, diverged_at, header, channel_bits)`` of a results file, checked
    (``channel_bits`` is ``None`` for a single-output run).

    Parameters
    ----------
    path : Path
    newest : int
        The newest format this toolbox reads.
    shared : tuple of str
        Signals stored with one value per step, shape ``(T + 1,)``.
    """
    if not path.exists():
        raise ResultsFileError(f"{path}: no such file")
    if path.is_dir():
        raise ResultsFileError(f"{path}: is a folder, not a results file")
    try:
        with np.load(path, allow_pickle=False) as f:
            names = set(f.files)
            if "metadata" not in names:
                raise ResultsFileError(f"{path}: not a toolbox results file (an .npz archive without its header)")
            header = _header(path, f["metadata"], newest)
            missing = [k for k in ("seeds", "bits", "diverged_at") if k not in names]
            missing += [f"signal__{k}" for k in header["signals"] if f"signal__{k}" not in names]
            if missing:
                raise ResultsFileError(f"{path}: incomplete: no array {', '.join(missing)}")
            seeds, bits, diverged_at = f["seeds"], f["bits"], f["diverged_at"]
            signals = {k: f[f"signal__{k}"] for k in header["signals"]}
            channel_bits = f["channel_bits"] if "channel_bits" in names else None
    except ResultsFileError:
        raise
    except _NOT_READABLE as exc:
        raise ResultsFileError(f"{path}: not a readable .npz results file (truncated or damaged?): "
                               f"{type(exc).__name__}: {exc}") from None
    _check_shapes(path, header, seeds, bits, diverged_at, signals, shared)
    if channel_bits is not None and channel_bits.shape != (seeds.size, *signals["y"].shape[2:3]):
        raise ResultsFileError(f"{path}: channel_bits has shape {channel_bits.shape}, expected "
                               f"({seeds.size}, {signals['y'].shape[2] if signals['y'].ndim == 3 else 1})")
    return signals, seeds, bits, diverged_at, header, channel_bits


def _header(path: Path, raw, newest: int) -> dict:
    try:
        header = json.loads(str(raw))
    except ValueError as exc:
        raise ResultsFileError(f"{path}: the header is not JSON ({exc})") from None
    if not isinstance(header, dict) or not {"controller", "metadata", "signals"} <= set(header):
        raise ResultsFileError(f"{path}: not a toolbox results file (its header lacks controller, metadata, signals)")
    version = header.get("format", 1)  # files of the first layout carry no format number
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ResultsFileError(f"{path}: unknown results format {version!r}")
    if version > newest:
        raise ResultsFileError(f"{path}: results format {version} is newer than this toolbox reads ({newest}); "
                               "read it with a newer toolbox")
    if not isinstance(header["signals"], list) or not all(isinstance(k, str) for k in header["signals"]):
        raise ResultsFileError(f"{path}: the header's signal list is malformed")
    if not isinstance(header["metadata"], dict):
        raise ResultsFileError(f"{path}: the header's metadata is not a table")
    return header


def _check_shapes(path, header, seeds, bits, diverged_at, signals, shared) -> None:
    if seeds.ndim != 1 or seeds.size == 0:
        raise ResultsFileError(f"{path}: seeds have shape {seeds.shape}, expected (B,) with B >= 1")
    b = seeds.size
    n = header.get("steps", None)
    n = n + 1 if isinstance(n, int) else (signals["y"].shape[1] if "y" in signals and signals["y"].ndim > 1
                                          else None)
    if header.get("realizations", b) != b:
        raise ResultsFileError(f"{path}: {b} seeds, but the header says {header['realizations']} realizations")
    for name, arr in (("bits", bits), ("diverged_at", diverged_at)):
        if arr.shape != (b,):
            raise ResultsFileError(f"{path}: {name} has shape {arr.shape}, expected ({b},)")
    for name, arr in signals.items():
        # a signal of several channels (or a matrix estimate) has axes after these
        expected = (n,) if name in shared else (b, n)
        if arr.shape[: len(expected)] != expected:
            raise ResultsFileError(f"{path}: signal {name!r} has shape {arr.shape}, expected {expected} "
                                   f"({b} realizations of {n - 1 if n else '?'} steps) before any channel axes")
    for name in ("y", "u"):
        if name not in signals:
            raise ResultsFileError(f"{path}: incomplete: no signal {name!r}")


def write_results(path, header: dict, *, overwrite: bool = False, **arrays: np.ndarray) -> Path:
    """Write ``arrays`` and the JSON ``header`` as one ``.npz`` file, atomically.

    ``".npz"`` is appended to a name without it. The archive goes to a temporary file
    beside ``path`` and replaces it in one rename, so a reader never sees half a file.
    An existing file is replaced only with ``overwrite=True``. Returns the path written.

    Raises
    ------
    ResultsFileError
        The path is a folder, its folder cannot be made, or the file exists and
        ``overwrite`` is False (naming the file and the keyword).
    """
    if not isinstance(overwrite, bool):
        raise ParameterError("overwrite", overwrite, "True or False")
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if path.is_dir():
        raise ResultsFileError(f"{path}: is a folder; give a file name")
    if not overwrite and path.exists():
        raise ResultsFileError(f"{path}: exists; pass overwrite=True to replace it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultsFileError(f"{path}: cannot create its folder ({exc.strerror or exc})") from None
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, metadata=np.array(json.dumps(header)), **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
