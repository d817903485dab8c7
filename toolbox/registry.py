"""The one registry of the parts a study file may name, by slot.

A configuration file never imports or executes code: every ``kind = "..."`` it
holds is looked up here, in the *slot* the table fills (an attack model for
``network.attack``, a plant for ``plant``, ...). The toolbox's own parts register
themselves when their modules are imported; a user's parts do the same with the
one decorator :func:`register`, in a module that ``python -m toolbox run FILE.toml
--import MODULE`` imports before it reads the file (see the *Extending* page of the
docs)::

    import toolbox
    from toolbox.network import AttackModel

    @toolbox.register
    @dataclasses.dataclass(frozen=True)
    class BurstDoS(AttackModel):
        ...

The slot of a class comes from its base class (each base declares
``registry_slot``); a plain function registers in the ``"function"`` slot (model
functions of an NMPC, for instance). Names are unique within a slot: registering
another object under a taken name is an error, never a silent replacement.

A part that is not the toolbox's own also *declares a fingerprint*: a short string
(``fingerprint="tank-v2"``) that the author changes whenever the part's code changes
what it computes. The results store keys stored results by it (with the part's
module and parameters), so an edited plugin never gets the results of its old code;
a part without one is refused by the store (:mod:`toolbox.fingerprint`). A class or
function that is not registered declares it as a ``__fingerprint__`` attribute.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from typing import Any, TypeVar

from .errors import ConfigurationError

__all__ = ["SLOTS", "register", "unregister", "kinds", "lookup", "lookup_any", "resolve_function", "name_of",
           "declared_fingerprint",
           "import_hint"]

#: The slots and the noun used for their entries in messages.
SLOTS: dict[str, str] = {
    "plant": "plant",
    "reference": "reference",
    "disturbance": "disturbance",
    "attack": "attack model",
    "quantizer": "quantizer",
    "scaling": "scaling schedule",
    "receiver": "receiver",
    "network": "network",
    "scenario": "scenario",
    "scenario_preset": "scenario preset",
    "law": "control law",
    "controller": "controller",
    "model": "prediction model",
    "system": "python-control system",
    "data": "offline data set",
    "function": "function",
}

#: Packages whose import registers the toolbox's own parts.
_BUILTIN_PACKAGES = ("toolbox.network", "toolbox.plants", "toolbox.scenarios",
                     "toolbox.controllers")

_ENTRIES: dict[str, dict[str, Any]] = {slot: {} for slot in SLOTS}
_FINGERPRINTS: dict[str, dict[str, str]] = {slot: {} for slot in SLOTS}
#: Field names that the plain-data form of a part uses itself.
RESERVED_KEYS = ("kind", "module", "fingerprint")
_builtins_loaded = False

T = TypeVar("T")


def register(obj: T | None = None, *, slot: str | None = None, name: str | None = None,
             fingerprint: str | None = None) -> T | Callable[[T], T]:
    """Register a part so that configuration files can name it (usable as a decorator).

    Parameters
    ----------
    obj : class, preset or function
        A configuration dataclass (a plant, attack model, control law, ...), a
        controller preset, or a function.
    slot : str, optional
        One of :data:`SLOTS`; default: the ``registry_slot`` its base class declares
        (``"function"`` for a plain function).
    name : str, optional
        The ``kind`` files use; default: the class's or function's ``__name__`` (a
        preset's ``name``).
    fingerprint : str, optional
        A version of what the part computes, changed by its author whenever its code
        changes its results (``"tank-v2"``). The results store needs one for every
        part that is not the toolbox's own (see :mod:`toolbox.fingerprint`); default:
        the part's ``__fingerprint__`` attribute, if any.

    Returns
    -------
    The object itself (or, without ``obj``, a decorator).

    Raises
    ------
    ConfigurationError
        The slot is unknown or cannot be told, the name is taken in that slot by
        another object, the fingerprint is not a non-empty string, or a dataclass has
        a field named like a key of the plain-data form (``kind``, ``module``,
        ``fingerprint``).
    """
    if fingerprint is not None:
        _check_fingerprint(fingerprint, "register: fingerprint")

    def add(target: T) -> T:
        where = slot if slot is not None else _slot_of(target)
        if where not in SLOTS:
            raise ConfigurationError(f"register: unknown slot {where!r}; allowed: {', '.join(SLOTS)}")
        key = name if name is not None else _default_name(target)
        if not isinstance(key, str) or not key:
            raise ConfigurationError(f"register: a name must be a non-empty string, got {key!r}")
        taken = _ENTRIES[where].get(key)
        if taken is not None and taken is not target:
            raise ConfigurationError(
                f"register: the {SLOTS[where]} kind {key!r} is taken by {_describe(taken)}; "
                f"register {_describe(target)} under another name (name=...)"
            )
        clash = [f.name for f in dataclasses.fields(target) if f.name in RESERVED_KEYS] \
            if isinstance(target, type) and dataclasses.is_dataclass(target) else []
        if clash:
            raise ConfigurationError(
                f"register: {_describe(target)} has a field named {clash[0]!r}, a key of the plain-data form "
                f"({', '.join(RESERVED_KEYS)}); rename the field"
            )
        old = _FINGERPRINTS[where].get(key)
        if taken is target and fingerprint is not None and old is not None and old != fingerprint:
            raise ConfigurationError(
                f"register: {_describe(target)} is registered with fingerprint {old!r} already; got {fingerprint!r}"
            )
        _ENTRIES[where][key] = target
        if fingerprint is not None:
            _FINGERPRINTS[where][key] = fingerprint
        return target

    return add if obj is None else add(obj)


def unregister(slot: str, name: str) -> None:
    """Remove a registered entry (for tests and interactive sessions)."""
    _ENTRIES.get(slot, {}).pop(name, None)
    _FINGERPRINTS.get(slot, {}).pop(name, None)


def kinds(slot: str) -> dict[str, Any]:
    """The entries of one slot by name (a copy)."""
    _load_builtins()
    if slot not in SLOTS:
        raise ConfigurationError(f"unknown slot {slot!r}; allowed: {', '.join(SLOTS)}")
    return dict(_ENTRIES[slot])


def lookup(slot: str, kind: object, where: str) -> Any:
    """The entry named ``kind`` in ``slot``.

    Raises
    ------
    ConfigurationError
        Naming ``where``, the unknown kind and the kinds of that slot only.
    """
    entries = kinds(slot)
    if isinstance(kind, str) and kind in entries:
        return entries[kind]
    noun = SLOTS[slot]
    allowed = ", ".join(sorted(entries)) or "(none registered)"
    raise ConfigurationError(f"{where}.kind: unknown {noun} {kind!r}; allowed {noun}s: {allowed}{import_hint(kind)}")


def resolve_function(where: str, value: Any) -> Callable[..., Any]:
    """``value`` if it is callable, the function registered under it if it is a name.

    Raises
    ------
    ParameterError
        Neither a callable nor a string.
    ConfigurationError
        A name no function is registered under (the message lists the registered ones).
    """
    from .errors import ParameterError

    if isinstance(value, str):
        value = lookup("function", value, where)
    if not callable(value):
        raise ParameterError(where, value, "a callable (or the name of a registered function)")
    return value


def lookup_any(kind: object, where: str) -> Any:
    """The entry named ``kind`` in whichever slot holds it (for tables of unknown role)."""
    _load_builtins()
    found = [entries[kind] for entries in _ENTRIES.values() if isinstance(kind, str) and kind in entries]
    if found:
        return found[0]
    allowed = sorted({k for entries in _ENTRIES.values() for k in entries})
    raise ConfigurationError(f"{where}.kind: unknown kind {kind!r}; allowed: {', '.join(allowed)}{import_hint(kind)}")


def import_hint(kind: object) -> str:
    """The end of an unknown-kind message for a name registered nowhere (a part of the
    user's own module that was not imported); empty for a name of another slot."""
    _load_builtins()
    if not isinstance(kind, str) or any(kind in entries for entries in _ENTRIES.values()):
        return ""  # not a name, or a name of another slot: the kinds listed are the answer
    return (f" ({kind!r} is no toolbox name: if a module of yours registers it, import that module first, "
            "with --import MODULE on the command line)")


def name_of(obj: Any) -> str | None:
    """The registered name of a class or function, or ``None`` if it is not registered."""
    _load_builtins()
    for entries in _ENTRIES.values():
        for key, value in entries.items():
            if value is obj:
                return key
    return None


def declared_fingerprint(obj: Any) -> str | None:
    """The fingerprint a part declares: given to :func:`register`, else its own
    ``__fingerprint__`` attribute (a class's own, not one inherited from a base class),
    else ``None``.

    Raises
    ------
    ConfigurationError
        The declared value is not a non-empty string.
    """
    _load_builtins()
    for slot, entries in _ENTRIES.items():
        for key, value in entries.items():
            if value is obj and key in _FINGERPRINTS[slot]:
                return _FINGERPRINTS[slot][key]
    if isinstance(obj, type):
        value = obj.__dict__.get("__fingerprint__")
    else:
        value = getattr(obj, "__fingerprint__", None)
    if value is None:
        return None
    return _check_fingerprint(value, f"{_describe(obj)}.__fingerprint__")


def _check_fingerprint(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigurationError(f"{where}: a fingerprint must be a non-empty string, got {value!r}")
    return value


def _slot_of(obj: Any) -> str:
    slot = getattr(obj, "registry_slot", None)
    if isinstance(slot, str):
        return slot
    if callable(obj) and not isinstance(obj, type):
        return "function"
    raise ConfigurationError(
        f"register: cannot tell the slot of {_describe(obj)}; derive it from a toolbox base class "
        f"(Plant, AttackModel, Law, ...) or pass slot= one of {', '.join(SLOTS)}"
    )


def _default_name(obj: Any) -> str:
    return getattr(obj, "name", None) if not hasattr(obj, "__name__") else obj.__name__


def _describe(obj: Any) -> str:
    module = getattr(obj, "__module__", None) or type(obj).__module__
    qualname = getattr(obj, "__qualname__", None) or getattr(obj, "name", None) or type(obj).__qualname__
    return f"{module}.{qualname}"


def _load_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        for package in _BUILTIN_PACKAGES:
            importlib.import_module(package)
