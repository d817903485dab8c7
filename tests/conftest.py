import dataclasses
import os

import pytest
from hypothesis import settings

import toolbox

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
