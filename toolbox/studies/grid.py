"""The parameter grid of a study: swept dotted keys, their values and labels.

Grid keys are dotted names of a parameter of the scenario (``network.quantizer.step``,
``steps``, ``disturbance``; a leading ``scenario.`` is allowed) or, after
``controller.``, of every controller of the study (``controller.lam`` — a parameter of
the controller's law — or ``controller.receiver.scaling``). Each grid point is made
with nested :func:`dataclasses.replace`, so the classes validate it.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from ..controllers.base import Controller
from ..errors import ConfigurationError, DeprecatedNameWarning, ParameterError, warn_caller
from ..registry import SLOTS, kinds
from ..serialization import to_dict, value_from_data
from ..validation import set_field

__all__ = ["GridAxis", "flatten_grid", "replace_path", "parameter_path", "check_distinct_parameters"]

_CONTROLLER_FIELDS = {f.name for f in dataclasses.fields(Controller)}


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _label(value: Any) -> str:
    if _is_number(value):
        return format(value, "g")
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        data = to_dict(value)
        kind = data.pop("kind")
        data.pop("module", None)  # a user's part: its module and fingerprint are not its parameters
        data.pop("fingerprint", None)
        args = ", ".join(f"{k}={format(v, 'g') if _is_number(v) else v}" for k, v in data.items())
        return f"{kind}({args})"
    return str(value)


@dataclasses.dataclass(frozen=True)
class GridAxis:
    """One swept parameter: its dotted key, its values and their display labels.

    Parameters
    ----------
    key : str
        Dotted parameter name (see the module docs).
    values : sequence
        The values, in order; configuration objects are allowed.
    labels : sequence of str, optional
        Display names (default: numbers as ``%g``, objects as ``Kind(field=value)``).
    """

    key: str
    values: tuple
    labels: tuple[str, ...] = ()

    def __post_init__(self):
        if not isinstance(self.key, str) or not self.key or any(not p for p in self.key.split(".")):
            raise ConfigurationError(f"grid: invalid key {self.key!r}; expected a dotted parameter name")
        values = tuple(self.values) if isinstance(self.values, (list, tuple)) else None
        if not values:
            raise ConfigurationError(f"grid key {self.key!r}: needs a non-empty list of values, got {self.values!r}")
        labels = tuple(self.labels) or tuple(_label(v) for v in values)
        if len(labels) != len(values) or len(set(labels)) != len(labels):
            raise ConfigurationError(f"grid key {self.key!r}: labels {labels} must be distinct, one per value")
        set_field(self, "values", values)
        set_field(self, "labels", tuple(str(s) for s in labels))

    @property
    def numeric(self) -> bool:
        """True if every value is a real number (plotted on a numeric axis)."""
        return all(_is_number(v) for v in self.values)

    @classmethod
    def from_data(cls, key: str, values) -> GridAxis:
        """An axis from TOML data: tables with a ``kind`` (and an optional ``label``) are built."""
        if not isinstance(values, list):
            raise ConfigurationError(f"grid key {key!r}: expected a list of values, got {values!r}")
        built, labels = [], []
        for i, v in enumerate(values):
            label = None
            if isinstance(v, Mapping):
                v = dict(v)
                label = v.pop("label", None)
            value = value_from_data(v, f"grid.{key}[{i}]")
            if isinstance(value, Mapping):
                raise ConfigurationError(f"grid.{key}[{i}]: a table value needs a 'kind' key, got {v!r}")
            built.append(value)
            labels.append(_label(value) if label is None else str(label))
        return cls(key, tuple(built), tuple(labels))


def flatten_grid(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted keys of a TOML ``[grid]`` table (TOML turns unquoted dotted keys into nested
    tables: this undoes it). A key given twice (quoted and unquoted) is an error."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and "kind" not in value:
            if not value:
                raise ConfigurationError(f"grid key {name!r}: empty table")
            inner = flatten_grid(value, f"{name}.")
        else:
            inner = {name: value}
        for k, v in inner.items():
            if k in out:
                raise ConfigurationError(f"grid key {k!r} is given twice (once quoted, once as dotted keys?)")
            out[k] = v
    return out


def parameter_path(key: str, controller_fields=frozenset(_CONTROLLER_FIELDS)) -> tuple[str, ...]:
    """The parameter a grid key names, spelled one way: ``("scenario", ...)`` or
    ``("controller", ...)`` with the law's parameters under ``"law"``
    (``controller.lam`` and ``controller.law.lam`` are the same parameter;
    ``network.x`` and ``scenario.network.x`` too, and a parameter's old name and its
    new one: ``network.attack.success_prob`` and ``network.attack.arrival_prob``)."""
    renamed = _renamed_parameters()
    parts = [renamed.get(p, p) for p in key.split(".")]  # an old name is the parameter of its new one
    if parts[0] == "controller":
        rest = parts[1:]
        if rest and rest[0] not in controller_fields:
            rest = ["law", *rest]
        return ("controller", *rest)
    if parts[0] == "scenario":
        parts = parts[1:]
    return ("scenario", *parts)


def _renamed_parameters() -> dict[str, str]:
    """Old parameter names of every registered class (its ``renamed`` mapping): old -> new."""
    out: dict[str, str] = {}
    for slot in SLOTS:
        for entry in kinds(slot).values():
            out.update(getattr(entry, "renamed", None) or {})
    return out


def check_distinct_parameters(keys: Sequence[str], controller_fields=frozenset(_CONTROLLER_FIELDS)) -> None:
    """Every grid key names its own parameter: no two keys name the same one, and none
    names a part of another's (``network.attack`` with ``network.attack.arrival_prob``),
    since one would silently override the other.

    Raises
    ------
    ConfigurationError
        Naming the two keys.
    """
    paths = [parameter_path(k, controller_fields) for k in keys]
    for i, a in enumerate(paths):
        for j in range(i + 1, len(paths)):
            b = paths[j]
            if a[: len(b)] == b or b[: len(a)] == a:
                what = "name the same parameter" if a == b else "overlap (one sets a part of the other)"
                raise ConfigurationError(f"grid keys {keys[i]!r} and {keys[j]!r} {what}; keep one")


def replace_path(obj: Any, parts: Sequence[str], value: Any, key: str, where: str) -> Any:
    """``obj`` with the field at ``parts`` set to ``value`` (nested ``dataclasses.replace``).

    On a :class:`~toolbox.controllers.Controller`, a name that is not one of its own
    fields (``law``, ``receiver``, ``label``) is a parameter of its law:
    ``controller.lam`` is short for ``controller.law.lam``.
    """
    name = parts[0]
    if isinstance(obj, Controller) and name not in _CONTROLLER_FIELDS:
        parts = ("law", *parts)
        name = "law"
    fields = {f.name for f in dataclasses.fields(obj) if f.init} if dataclasses.is_dataclass(obj) else set()
    renamed = getattr(obj, "renamed", {})
    if name not in fields and name in renamed:  # an old name: the key still works, said once
        warn_caller(f"grid key {key!r}: {name!r} is the old name of {type(obj).__name__}'s {renamed[name]!r}; "
                    f"use {renamed[name]}", DeprecatedNameWarning, once=True)
        name = renamed[name]
    if name not in fields:
        allowed = ", ".join(sorted(fields)) or "(none: it has no parameters)"
        raise ConfigurationError(
            f"grid key {key!r}: {type(obj).__name__} of {where} has no parameter {name!r}; allowed: {allowed}"
        )
    if len(parts) > 1:
        value = replace_path(getattr(obj, name), parts[1:], value, key, where)
    try:
        return dataclasses.replace(obj, **{name: value})
    except ParameterError as exc:
        pname = key if exc.name in (name, parts[-1]) else f"{key} ({exc.name})"
        raise ParameterError(pname, exc.value, exc.allowed) from None
    except TypeError as exc:
        raise ConfigurationError(f"grid key {key!r} = {value!r}: {exc}") from None
