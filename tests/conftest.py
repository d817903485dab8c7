import dataclasses
import os

import pytest
from hypothesis import settings

import toolbox

# A test's subprocesses (a script in a temporary folder, a driver) import this checkout's toolbox, not the one an
# editable install of another checkout would give them.
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ["PYTHONPATH"] = os.pathsep.join([_ROOT, *filter(None, [os.environ.get("PYTHONPATH")])])

# Tests write no example database into the working tree; under CI the examples are
# derandomized so that a run can be repeated exactly.
settings.register_profile("toolbox", database=None, derandomize=bool(os.environ.get("CI")))
settings.load_profile("toolbox")


@pytest.fixture
def paper_scenario():
    return toolbox.scenarios.paper()


@pytest.fixture
def short_paper():
    """The paper scenario cut to 300 steps (fast closed-loop tests)."""
    return dataclasses.replace(toolbox.scenarios.paper(), steps=300)


@pytest.fixture
def solves_reported_inaccurate(monkeypatch):
    """``patch(module)``: the module's cvxpy solves (``solve_problem``) report ``optimal_inaccurate``
    with the solution they found."""

    def patch(module):
        real = module.solve_problem

        def inaccurate(problem, solver, options):
            status, *rest = real(problem, solver, options)
            return ("optimal_inaccurate", *rest)

        monkeypatch.setattr(module, "solve_problem", inaccurate)

    return patch
