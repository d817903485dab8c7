"""Plain-data form of configuration objects: ``to_dict`` and ``from_dict``.

Every configuration class (plants, references, disturbances, attack models,
quantizers, scaling schedules, receivers, networks, scenarios, controllers)
maps to a mapping ``{"kind": ClassName, field: value, ...}`` and back. The
mapping is what TOML study files and result metadata hold; reading one never
executes code: ``kind`` is looked up in a fixed registry, unknown keys are an
error naming the key and the allowed ones, and the class validates the values.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import Any, Mapping

import numpy as np

from .errors import ConfigurationError

__all__ = ["to_dict", "from_dict", "value_from_data", "controller_from_mapping", "register", "registry"]

_REGISTRY: dict[str, type] = {}
_BUILTINS_LOADED = False


def register(cls: type) -> type:
    """Make a configuration dataclass readable by :func:`from_dict` (usable as a decorator)."""
    _REGISTRY[cls.__name__] = cls
    return cls


def registry() -> dict[str, type]:
    """The registered classes by name (loading the built-in ones on first use)."""
    _register_builtins()
    return dict(_REGISTRY)


def to_dict(obj: Any) -> Any:
    """Convert a configuration object (recursively) to plain data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {"kind": type(obj).__name__}
        for f in dataclasses.fields(obj):
            if f.init:
                out[f.name] = to_dict(getattr(obj, f.name))
        return out
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, np.generic):
        return obj.item()
    if callable(obj):  # e.g. a user model function: recorded by name, never executed on load
        return f"<callable {getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', type(obj).__name__)}>"
    return obj


def from_dict(data: Mapping[str, Any], *, where: str = "config") -> Any:
    """Build a configuration object from a mapping made by :func:`to_dict` (or a TOML table).

    Parameters
    ----------
    data : mapping
        Must hold ``kind``; every other key must be a field of that class.
    where : str
        Dotted location used in error messages (e.g. ``"scenario.plant"``).
    """
    reg = registry()
    if not isinstance(data, Mapping):
        raise ConfigurationError(f"{where}: expected a table with a 'kind' key, got {data!r}")
    kind = data.get("kind")
    if kind not in reg:
        raise ConfigurationError(f"{where}.kind: unknown kind {kind!r}; allowed: {', '.join(sorted(reg))}")
    cls = reg[kind]
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in data.items():
        if key == "kind":
            continue
        if key not in fields:
            raise ConfigurationError(
                f"{where}: unknown key {key!r} for {kind}; allowed: {', '.join(sorted(fields)) or '(none)'}"
            )
        kwargs[key] = value_from_data(value, f"{where}.{key}")
    return cls(**kwargs)


def value_from_data(value, where: str = "value"):
    """Turn one TOML value into a configuration value: a table with ``kind`` is built
    with :func:`from_dict`, lists become tuples, ``"inf"``/``"-inf"`` become floats."""
    if isinstance(value, Mapping) and "kind" in value:
        return from_dict(value, where=where)
    if isinstance(value, list):
        return tuple(value_from_data(v, f"{where}[{i}]") for i, v in enumerate(value))
    if isinstance(value, str) and value in ("inf", "-inf"):
        return math.inf if value == "inf" else -math.inf
    return value


def _register_builtins() -> None:
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    from . import coding, disturbances, network, plants, receivers, references, scenario
    from . import controllers

    modules = (plants, references, disturbances, network, coding, receivers, scenario, controllers)
    for module in modules:
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if isinstance(obj, type) and dataclasses.is_dataclass(obj) and not inspect.isabstract(obj):
                _REGISTRY.setdefault(name, obj)
    _BUILTINS_LOADED = True


def controller_from_mapping(data: Mapping[str, Any], *, where: str = "controller"):
    """Build a controller from a TOML-style table.

    ``kind`` names the controller class; ``preset`` (optional) names one of the
    class's presets (listed in its ``presets`` class attribute, e.g. ``"paper"``);
    every other key is a keyword of the class or preset, with nested tables (a
    ``receiver``) built by :func:`from_dict`. Example::

        [[controllers]]
        kind = "IMFAPC"
        preset = "paper"
        lam = 10.0
        receiver = { kind = "Receiver", compensation = "zero", coding = "encoder" }
    """
    from .controllers import Controller

    reg = registry()
    data = dict(data)
    kind = data.pop("kind", None)
    cls = reg.get(kind)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        names = sorted(n for n, c in reg.items() if issubclass(c, Controller))
        raise ConfigurationError(f"{where}.kind: unknown controller {kind!r}; allowed: {', '.join(names)}")
    preset = data.pop("preset", None)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            raise ConfigurationError(f"{where}: unknown key {key!r} for {kind}; allowed: {', '.join(sorted(fields))}")
    kwargs = {k: value_from_data(v, f"{where}.{k}") for k, v in data.items()}
    if preset is None:
        return cls(**kwargs)
    presets = getattr(cls, "presets", ())
    if preset not in presets:
        raise ConfigurationError(f"{where}.preset: unknown preset {preset!r} for {kind}; allowed: {', '.join(presets)}")
    return getattr(cls, preset)(**kwargs)
