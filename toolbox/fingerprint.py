"""Fingerprints: everything that determines a result, as plain data, and its hash.

A stored result (a chunk in the results store, a results file) is reused or trusted
only when its fingerprint equals that of the configuration asking for it. The
fingerprint covers:

* plain data (numbers, strings, booleans) by value, sequences and tables element by
  element;
* numpy arrays by every element (floats by their exact ``repr``);
* python-control systems by content: an LTI system by its matrices and ``dt``, a
  ``NonlinearIOSystem`` by its update and output functions, parameter values,
  ``dt`` and dimensions;
* the toolbox's own classes and functions by name and parameters, and the toolbox's
  version;
* a user's class or function by its module, its name and the fingerprint it
  *declares* (``toolbox.register(..., fingerprint="v1")`` or a ``__fingerprint__``
  attribute): a string its author changes whenever the code changes what it
  computes. Without one, :func:`fingerprint_data` raises
  :class:`~toolbox.errors.FingerprintError` saying how to declare it (the results
  store then refuses the study; running without a store still works).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from ._version import __version__
from .serialization import _to_data

__all__ = ["canonical_json", "digest", "fingerprint_data", "fingerprint"]


def canonical_json(data: Any) -> str:
    """A deterministic JSON text of plain data: sorted keys, no whitespace.

    Floats use Python's shortest round-trip repr (``inf`` as ``Infinity``), so equal
    data give equal texts and different floats different ones.
    """
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def digest(data: Any) -> str:
    """SHA-256 (hex) of :func:`canonical_json` of ``data``."""
    return hashlib.sha256(canonical_json(data).encode("utf-8")).hexdigest()


def fingerprint_data(obj: Any, where: str = "config") -> Any:
    """The plain data that determines ``obj``'s results (see the module docs).

    Parameters
    ----------
    obj : object
        A configuration object (scenario, controller, ...), or plain containers of them.
    where : str
        The dotted name of ``obj`` used in error messages.

    Raises
    ------
    FingerprintError
        ``obj`` holds a callable or a user's class without a declared fingerprint, or
        a value that is not data; the message names its place and how to fix it.
    """
    return _to_data(obj, True, where)


def fingerprint(obj: Any, where: str = "config") -> str:
    """SHA-256 (hex) of :func:`fingerprint_data` of ``obj`` together with the toolbox's version."""
    return digest({"toolbox": __version__, "data": fingerprint_data(obj, where)})
