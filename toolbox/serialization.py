"""Plain-data form of configuration objects: ``to_dict`` and ``from_dict``.

Every configuration class (plants, references, disturbances, attack models,
quantizers, scaling schedules, receivers, networks, scenarios, control laws,
controllers) maps to a mapping ``{"kind": name, field: value, ...}`` and back. The
mapping is what TOML study files and result metadata hold; reading one never
executes code: ``kind`` is looked up in the registry (:mod:`toolbox.registry`), in
the slot the table fills, so an unknown kind lists the kinds of that slot only;
unknown keys are an error naming the key and the allowed ones, and the class
validates the values.

python-control LTI systems are written as their matrices (``kind = "StateSpace"``);
a registered function is written as its registered name. A user's class carries its
``module`` (and declared ``fingerprint``) too; :func:`from_dict` checks that they
match the class registered now. The strict form of the same data, which refuses what
it cannot tell apart by content, is what :mod:`toolbox.fingerprint` hashes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import ConfigurationError, FingerprintError
from .registry import RESERVED_KEYS, declared_fingerprint, lookup, lookup_any, name_of

__all__ = ["to_dict", "from_dict", "value_from_data", "field_slot", "own_class"]


def to_dict(obj: Any) -> Any:
    """Convert a configuration object (recursively) to plain data.

    The toolbox's own classes are written as ``{"kind": name, field: value, ...}``; a
    class from another module (a user's part) also carries its ``module`` and, if it
    declares one, its ``fingerprint``, so that two parts of the same name from
    different modules or versions are told apart. A function is written as its
    registered name, or as ``"<callable module.name>"`` (which no file can name).
    """
    return _to_data(obj, False, "config")


def own_class(cls: type) -> bool:
    """True for a class (or function) defined in the toolbox itself."""
    module = getattr(cls, "__module__", None) or ""
    return module == "toolbox" or module.startswith("toolbox.")


def _to_data(obj: Any, strict: bool, where: str) -> Any:
    """Plain data of ``obj``; ``strict`` (for fingerprints) refuses what it cannot tell
    apart by content instead of writing a placeholder."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        own = own_class(cls)
        out = {"kind": name_of(cls) or (cls.__name__ if own else cls.__qualname__)}
        if not own:
            out["module"] = cls.__module__
            declared = declared_fingerprint(cls)
            if declared is not None:
                out["fingerprint"] = declared
            elif strict:
                raise _refusal(where, f"the class {cls.__module__}.{cls.__qualname__}", "declares no fingerprint")
        for f in dataclasses.fields(obj):
            if f.init:
                if f.name in RESERVED_KEYS and not own:
                    raise ConfigurationError(f"{where}: {cls.__qualname__} has a field named {f.name!r}, a key of "
                                             f"the plain-data form ({', '.join(RESERVED_KEYS)}); rename the field")
                out[f.name] = _to_data(getattr(obj, f.name), strict, f"{where}.{f.name}")
        return out
    if isinstance(obj, np.ndarray):
        data = obj.tolist()  # by content: every element, exactly (floats keep their repr)
        return data if obj.dtype.kind in "biuf" else _to_data(data, strict, where)
    if isinstance(obj, (list, tuple)):
        return [_to_data(v, strict, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, Mapping):
        if strict and not all(isinstance(k, str) for k in obj):
            raise _refusal(where, "a mapping with keys that are not strings", "only string keys are data")
        return {str(k): _to_data(v, strict, f"{where}.{k}") for k, v in obj.items()}
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (str, bool, int, float)):
        return obj
    if type(obj).__module__.split(".")[0] == "control":
        from .plants.control_system import system_to_data

        data = system_to_data(obj, lambda f, w: _to_data(f, strict, f"{where}.{w}"))
        if data is not None:
            return data
        if strict:
            raise _refusal(where, f"the python-control object {type(obj).__qualname__}",
                           "only LTI systems and NonlinearIOSystem are known by content")
    if callable(obj):  # e.g. a user model function: recorded by name, never executed on load
        return _callable_data(obj, strict, where)
    if strict:
        raise _refusal(where, f"a {type(obj).__module__}.{type(obj).__qualname__}", "it is not plain data")
    return f"<object {type(obj).__module__}.{type(obj).__qualname__}>"


def _callable_data(obj: Any, strict: bool, where: str) -> Any:
    registered = name_of(obj)
    module = getattr(obj, "__module__", None) or type(obj).__module__
    qualname = getattr(obj, "__qualname__", None) or type(obj).__qualname__
    if not strict:
        return registered if registered is not None else f"<callable {module}.{qualname}>"
    if isinstance(obj, functools.partial):
        return {"partial": _to_data(obj.func, True, f"{where}.func"), "args": _to_data(obj.args, True, f"{where}.args"),
                "keywords": _to_data(obj.keywords, True, f"{where}.keywords")}
    if own_class(obj):
        return {"callable": f"{module}.{qualname}"}
    declared = declared_fingerprint(obj)
    if declared is None:
        raise _refusal(where, f"the callable {module}.{qualname}", "declares no fingerprint")
    return {"callable": registered if registered is not None else qualname, "module": module, "fingerprint": declared}


def _refusal(where: str, what: str, why: str) -> FingerprintError:
    return FingerprintError(
        f"{where}: the results store cannot tell {what} apart from another one ({why}). Declare a fingerprint that "
        "you change whenever its code changes its results: toolbox.register(..., fingerprint=\"v1\") or a "
        "__fingerprint__ = \"v1\" attribute (see the Extending page of the docs); or run without a store "
        "(store=False; --no-store on the command line)"
    )


def from_dict(data: Mapping[str, Any], *, where: str = "config", slot: str | None = None) -> Any:
    """Build a configuration object from a mapping made by :func:`to_dict` (or a TOML table).

    Parameters
    ----------
    data : mapping
        Must hold ``kind``; every other key must be a field of that class.
    where : str
        Dotted location used in error messages (e.g. ``"scenario.plant"``).
    slot : str, optional
        The registry slot the table fills (``"attack"``, ``"plant"``, ...); the kind is
        looked up there only. Default: any slot.
    """
    if not isinstance(data, Mapping):
        raise ConfigurationError(f"{where}: expected a table with a 'kind' key, got {data!r}")
    kind = data.get("kind")
    entry = lookup(slot, kind, where) if slot is not None else lookup_any(kind, where)
    body = {k: v for k, v in data.items() if k not in RESERVED_KEYS}
    _check_origin(entry, data, where)
    if not isinstance(entry, type):  # a controller preset builds itself from its keywords
        return entry.from_data(body, where=where)
    fields = {f.name: f for f in dataclasses.fields(entry) if f.init} if dataclasses.is_dataclass(entry) else {}
    renamed = getattr(entry, "renamed", {})  # old names the class still takes (and warns about)
    kwargs = {}
    for key, value in body.items():
        if key not in fields and key in renamed:
            kwargs[key] = value_from_data(value, f"{where}.{key}", slot=field_slot(entry, renamed[key]))
            continue
        if key not in fields:
            raise ConfigurationError(
                f"{where}: unknown key {key!r} for {kind}; allowed: {', '.join(sorted(fields)) or '(none)'}"
            )
        kwargs[key] = value_from_data(value, f"{where}.{key}", slot=field_slot(entry, key))
    return entry(**kwargs)


def _check_origin(entry: Any, data: Mapping[str, Any], where: str) -> None:
    """The ``module`` and ``fingerprint`` a mapping names must be those of the registered entry."""
    for key, actual in (("module", getattr(entry, "__module__", None)), ("fingerprint", declared_fingerprint(entry))):
        if key in data and data[key] != actual:
            raise ConfigurationError(
                f"{where}.{key}: the data names {data['kind']!r} with {key} {data[key]!r}, but the registered "
                f"{data['kind']!r} has {key} {actual!r}"
            )


def value_from_data(value: Any, where: str = "value", slot: str | None = None) -> Any:
    """Turn one TOML value into a configuration value: a table with ``kind`` is built
    with :func:`from_dict` (in ``slot`` if given), lists become tuples,
    ``"inf"``/``"-inf"`` become floats."""
    if isinstance(value, Mapping) and "kind" in value:
        return from_dict(value, where=where, slot=slot)
    if isinstance(value, list):
        return tuple(value_from_data(v, f"{where}[{i}]", slot) for i, v in enumerate(value))
    if isinstance(value, str) and value in ("inf", "-inf"):
        return math.inf if value == "inf" else -math.inf
    return value


def field_slot(cls: type, name: str) -> str | None:
    """The registry slot of field ``name`` of a configuration class, or ``None``.

    A class may say it in ``config_slots`` (``{"system": "system"}``); otherwise the
    field's annotation decides: a base class (or a union member) that declares a
    ``registry_slot`` gives that slot.
    """
    declared = getattr(cls, "config_slots", {})
    if name in declared:
        return declared[name]
    return _annotation_slots(cls).get(name)


@functools.cache
def _annotation_slots(cls: type) -> dict[str, str]:
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):  # an annotation that cannot be resolved: no slot known
        return {}
    out = {}
    for name, hint in hints.items():
        union = isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union
        members = typing.get_args(hint) if union else (hint,)
        for member in members:
            slot = getattr(member, "registry_slot", None) if isinstance(member, type) else None
            if isinstance(slot, str):
                out[name] = slot
                break
    return out
