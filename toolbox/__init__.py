"""Data-driven (MFAC family) and model-based control of networked systems.

Quick start::

    import toolbox
    from toolbox.controllers import IMFAPC

    res = toolbox.simulate(toolbox.scenarios.paper(), IMFAPC.paper(), seeds=range(100))
    res.metrics().describe()
"""

from importlib import metadata as _metadata

from . import controllers, network, scenarios
from .errors import ConfigurationError, ParameterError, TheoremConditionWarning
from .results import Results
from .scenario import Scenario
from .simulate import simulate

try:
    __version__ = _metadata.version("toolbox")
except _metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "simulate",
    "Results",
    "Scenario",
    "scenarios",
    "controllers",
    "network",
    "ParameterError",
    "ConfigurationError",
    "TheoremConditionWarning",
]
