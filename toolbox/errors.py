"""Exceptions and warnings raised by the toolbox.

Every configuration object validates itself on construction and raises
:class:`ParameterError` naming the parameter, the value it got and the range it
allows, so a bad study fails before any simulation starts.
"""

from __future__ import annotations

import importlib.machinery
import os
import pickle
import sys
import warnings

__all__ = [
    "ToolboxError",
    "ParameterError",
    "ConfigurationError",
    "FingerprintError",
    "ResultsFileError",
    "StoreError",
    "SolverError",
    "ContractError",
    "TheoremConditionWarning",
    "DeprecatedNameWarning",
    "warn_caller",
]

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


class ToolboxError(Exception):
    """Base class of every error the toolbox raises on purpose."""


class ParameterError(ToolboxError, ValueError):
    """A parameter is outside its allowed range.

    Parameters
    ----------
    name : str
        The parameter's name as the user spells it (dotted for nested fields).
    value : object
        The offending value.
    allowed : str
        A human-readable description of what is allowed.
    """

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid {name}={value!r}: expected {allowed}")

    def __reduce__(self):
        # The default pickling calls cls(*self.args) with the one message argument, which
        # fails for this three-argument __init__: a worker process's error would then reach
        # the caller as a broken process pool. A value that cannot be pickled travels as its repr.
        value = self.value
        try:
            pickle.dumps(value)
        except Exception:
            value = _Repr(repr(value))
        return type(self), (self.name, value, self.allowed)


class _Repr(str):
    """A value shown by its repr (an unpicklable value after crossing a process boundary)."""

    def __repr__(self) -> str:
        return str(self)


class ConfigurationError(ToolboxError, ValueError):
    """A configuration file or mapping is malformed (unknown key, wrong kind, ...)."""


class FingerprintError(ConfigurationError):
    """A configuration holds something the results store cannot tell apart by content
    (a callable or a user's class without a declared fingerprint)."""


class ResultsFileError(ToolboxError, ValueError):
    """A results file cannot be read: missing, not an archive, truncated, foreign, of a
    newer format, or with arrays of the wrong shape."""


class StoreError(ToolboxError):
    """The results store cannot be created, written or repaired (its folder is read-only,
    or a path in it is not a folder)."""


class SolverError(ToolboxError, RuntimeError):
    """An optimizer could not be built or called at all (not a per-step failure,
    which is recorded in the results instead)."""


class ContractError(ToolboxError, TypeError):
    """A plant or a control law breaks the per-step contract
    (:func:`toolbox.check_plant`, :func:`toolbox.check_law`).

    Attributes
    ----------
    violations : list of str
        Every breach found, one sentence each.
    """

    def __init__(self, part: str, violations: list[str]):
        self.part = part
        self.violations = list(violations)
        lines = "\n".join(f"  - {v}" for v in self.violations)
        super().__init__(f"{part} breaks the contract in {len(self.violations)} place(s):\n{lines}")

    def __reduce__(self):
        return type(self), (self.part, self.violations)


class TheoremConditionWarning(UserWarning):
    """The parameters break a sufficient condition of a convergence theorem.

    Raised, for instance, when Theorem 2's condition mu > eta**2 / 16 fails: the
    simulation still runs, but the paper's boundedness guarantee does not apply.
    Shown once per configuration (its message names the parameters), at the user's
    line that made it; a filter of the user's own (``-W``, ``warnings.simplefilter``)
    takes precedence.
    """


class DeprecatedNameWarning(DeprecationWarning):
    """A parameter was given by its old name (``BernoulliDoS(success_prob=...)``).

    The old name still works, with the same meaning, and will be removed; the message
    names the new one. As for every DeprecationWarning, Python shows it for code run
    as ``__main__`` (a script) and hides it elsewhere; the command line shows it.
    """


# Once per message, i.e. per configuration: a grid of 50 points or a loop over seeds that
# builds the same law again says it once. Appended, so that every filter a user sets wins.
warnings.filterwarnings("once", category=TheoremConditionWarning, append=True)


#: The warnings registry shared by every ``warn_caller(..., once=True)``: with the "once"
#: action Python keeps one registry per module of the warning's location, so the same
#: configuration made from two places (a user's line, ``dataclasses.replace`` in a grid)
#: would warn twice.
_ONCE_REGISTRY: dict = {}

#: Loaders that cannot give a module's source (the source-line lookup must not ask them).
_NO_SOURCE_LOADERS = (importlib.machinery.BuiltinImporter, importlib.machinery.FrozenImporter)


def warn_caller(message: str, category: type[Warning], *, once: bool = False) -> None:
    """Warn at the first frame outside the toolbox: the user's line that made the object.

    Frames of Python's frozen modules (``runpy``, the import system) are skipped too.
    With ``once=True`` the warning shares one registry wherever it is raised from, so
    under the "once" action (the default for :class:`TheoremConditionWarning`) it is
    shown once per message, i.e. per configuration. Without a frame outside the
    toolbox (the command line) it is attributed to ``sys``, as :func:`warnings.warn`
    does past the top of the stack.
    """
    frame = sys._getframe(1)
    while frame is not None and _internal(frame.f_code):
        frame = frame.f_back
    if frame is None:
        filename, lineno, module_globals = "sys", 1, None
    else:
        filename, lineno, module_globals = frame.f_code.co_filename, frame.f_lineno, frame.f_globals
    if once:
        registry = _ONCE_REGISTRY
    elif module_globals is not None:
        registry = module_globals.setdefault("__warningregistry__", {})
    else:
        registry = None
    # The module's name, as warnings.warn gives it: filters by module (Python's own
    # "default::DeprecationWarning:__main__") match the user's module, not its file name.
    # Never module=None: C's warn_explicit then shows nothing, whatever the filters say.
    named = module_globals.get("__name__") if module_globals is not None else None
    module = {"module": named} if isinstance(named, str) else {}
    if module_globals is not None and _source_lookup_fails(module_globals):
        module_globals = None  # the source line is then read from the file by its name
    warnings.warn_explicit(message, category, filename, lineno, registry=registry, module_globals=module_globals,
                           **module)


def _source_lookup_fails(module_globals: dict) -> bool:
    """Whether the warning machinery's source-line lookup through the module's loader
    would raise ImportError instead of finding the line."""
    loader = module_globals.get("__loader__")
    # ``python -c``: __main__'s loader is BuiltinImporter, which has no source.
    if loader in _NO_SOURCE_LOADERS:
        return True
    # ``python -m module``: __main__'s loader is the module's own, which refuses the name "__main__".
    name = getattr(loader, "name", None)
    return isinstance(name, str) and name != module_globals.get("__name__")


def _internal(code) -> bool:
    # The toolbox's own frames, the __init__ that dataclasses generates (file "<string>"), and Python's
    # frozen modules (runpy under ``python -m toolbox``, the import system): never the user's line.
    if code.co_filename == "<string>" and code.co_name == "__init__":
        return True
    if code.co_filename.startswith("<frozen "):
        return True
    return os.path.abspath(code.co_filename).startswith(_PACKAGE_DIR + os.sep)
