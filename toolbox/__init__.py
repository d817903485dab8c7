"""Data-driven (MFAC family) and model-based control of networked systems.

Quick start::

    import toolbox
    from toolbox.controllers import IMFAPC

    res = toolbox.simulate(toolbox.scenarios.paper(), IMFAPC.paper(), seeds=range(100))
    res.metrics().describe()

The core (scenarios, the network, controllers, simulation and results) loads with
``import toolbox``; studies (:mod:`toolbox.studies`) and the heavy libraries
(CasADi, cvxpy, python-control, matplotlib, scipy.stats) load when first used.
"""

from . import controllers, network, plants, scenarios
from ._version import __version__
from .controllers import Controller
from .errors import (
    ConfigurationError,
    ContractError,
    FingerprintError,
    ParameterError,
    ResultsFileError,
    TheoremConditionWarning,
)
from .registry import register
from .results import Results
from .scenarios import Scenario
from .simulate import simulate

__all__ = [
    "simulate",
    "Results",
    "Scenario",
    "Controller",
    "register",
    "check_plant",
    "check_law",
    "scenarios",
    "controllers",
    "network",
    "plants",
    "studies",
    "compare",
    "ParameterError",
    "ConfigurationError",
    "FingerprintError",
    "ResultsFileError",
    "ContractError",
    "TheoremConditionWarning",
    "__version__",
]


def __getattr__(name: str):
    # Studies pull in the store, the backends and the figures: loaded on first use.
    if name == "studies":
        import importlib

        return importlib.import_module(".studies", __name__)
    if name in ("check_plant", "check_law"):  # the contract checks: loaded when a user runs one
        from . import checks

        return getattr(checks, name)
    if name == "compare":  # a paired comparison of controllers (toolbox.studies.compare)
        from .studies.compare import compare

        return compare
    raise AttributeError(f"module 'toolbox' has no attribute {name!r}")
