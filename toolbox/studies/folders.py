"""Output folders, checked before any work starts.

A study or the paper's reproduction runs for minutes; a folder that turns out to be
a file, or not writable, must fail before the first simulation, not at the first write.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigurationError

__all__ = ["output_folder"]


def output_folder(path, what: str = "output folder", writable: bool = True) -> Path:
    """``path`` as a folder that exists (created if missing) and can be written.

    Parameters
    ----------
    path : path
    what : str
        How messages name it (``"--out"``, ``"--store"``).
    writable : bool
        Also require that it can be written (a complete results store may be read-only).

    Raises
    ------
    ConfigurationError
        ``path`` (or a parent of it) is a file, cannot be created, or cannot be written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"{what} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"{what} {path}: cannot create it ({exc.strerror or exc})") from None
    if writable and not os.access(path, os.W_OK | os.X_OK):
        raise ConfigurationError(f"{what} {path}: not writable")
    return path
