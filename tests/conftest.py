import dataclasses

import pytest
from hypothesis import settings

import toolbox

# Tests write nothing outside tmp_path: no example database in the working tree.
settings.register_profile("toolbox", database=None)
settings.load_profile("toolbox")


@pytest.fixture
def paper_scenario():
    return toolbox.scenarios.paper()


@pytest.fixture
def short_paper():
    """The paper scenario cut to 300 steps (fast closed-loop tests)."""
    return dataclasses.replace(toolbox.scenarios.paper(), steps=300)
