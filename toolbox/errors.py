"""Exceptions and warnings raised by the toolbox.

Every configuration object validates itself on construction and raises
:class:`ParameterError` naming the parameter, the value it got and the range it
allows, so a bad study fails before any simulation starts.
"""

from __future__ import annotations

__all__ = [
    "ToolboxError",
    "ParameterError",
    "ConfigurationError",
    "SolverError",
    "TheoremConditionWarning",
]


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


class ConfigurationError(ToolboxError, ValueError):
    """A configuration file or mapping is malformed (unknown key, wrong kind, ...)."""


class SolverError(ToolboxError, RuntimeError):
    """An optimizer could not be built or called at all (not a per-step failure,
    which is recorded in the results instead)."""


class TheoremConditionWarning(UserWarning):
    """The parameters break a sufficient condition of a convergence theorem.

    Raised, for instance, when Theorem 2's condition mu > eta**2 / 16 fails: the
    simulation still runs, but the paper's boundedness guarantee does not apply.
    """
