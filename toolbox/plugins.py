"""Importing a user's module of parts before a study file is read (``--import MODULE``).

The module registers its plants, attack models, control laws, presets or model
functions with :func:`toolbox.register` when it is imported; the study file then
names them by ``kind``. The file itself never imports anything.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from .errors import ConfigurationError

__all__ = ["import_plugin", "imported_plugins", "load_plugins"]

_IMPORTED: list[tuple[str, str | None]] = []


def imported_plugins() -> tuple[tuple[str, str | None], ...]:
    """The modules imported with :func:`import_plugin` in this process, in order, as
    ``(module name, file or None)``: what a worker process imports, under the same
    names, before it runs a task that may hold their parts (:func:`load_plugins`)."""
    return tuple(_IMPORTED)


def load_plugins(plugins) -> None:
    """Import ``(module name, file)`` pairs from :func:`imported_plugins` under the same
    module names (in a worker process, so that pickled parts resolve to the same classes)."""
    for name, file in plugins:
        if name in sys.modules:
            continue
        if file is None:
            import_plugin(name)
        else:
            _import_file(Path(file), name)


def import_plugin(spec: str) -> ModuleType:
    """Import ``spec``: a module name (found on ``sys.path`` or in the current folder) or
    the path of a ``.py`` file. A file imported already (under any module name) is not
    imported again: its module is returned.

    Raises
    ------
    ConfigurationError
        The module cannot be found, importing it raised (the message says what), or it
        called ``sys.exit`` while being imported.
    """
    if not isinstance(spec, str) or not spec:
        raise ConfigurationError(f"--import: expected a module name or a .py file, got {spec!r}")
    try:
        if spec.endswith(".py") or os.sep in spec:
            module = _import_file(Path(spec))
            key = (module.__name__, str(Path(spec).resolve()))
        else:
            if os.getcwd() not in sys.path and "" not in sys.path:
                sys.path.insert(0, os.getcwd())  # as `python -m` does: the current folder's modules
            module = importlib.import_module(spec)
            key = (module.__name__, getattr(module, "__file__", None))
        if key not in _IMPORTED:
            _IMPORTED.append(key)
        return module
    except ConfigurationError:
        raise
    except ModuleNotFoundError as exc:
        raise ConfigurationError(f"--import {spec}: no such module ({exc})") from None
    except SystemExit as exc:  # a script's exit call, run by the import: not the toolbox's exit status
        call = "sys.exit()" if exc.code is None else f"sys.exit({exc.code!r})"
        raise ConfigurationError(f"--import {spec}: the module called {call} while being imported (a module of "
                                 "parts registers them and returns; guard a script's code with "
                                 "if __name__ == '__main__':)") from None
    except Exception as exc:  # the user's module failed while importing: say what it raised
        raise ConfigurationError(f"--import {spec}: importing it raised {type(exc).__name__}: {exc}") from None


def _import_file(path: Path, name: str | None = None) -> ModuleType:
    path = path.resolve()
    if not path.is_file():
        raise ConfigurationError(f"--import {path}: no such file")
    for loaded in list(sys.modules.values()):  # imported already, under any name: its parts are registered
        file = getattr(loaded, "__file__", None)
        if file and Path(file).resolve() == path:
            return loaded
    name = name or f"toolbox_plugin_{path.stem}"
    module_spec = importlib.util.spec_from_file_location(name, path)
    if module_spec is None or module_spec.loader is None:
        raise ConfigurationError(f"--import {path}: not an importable Python file")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
