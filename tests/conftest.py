import dataclasses

import pytest

import toolbox


@pytest.fixture
def paper_scenario():
    return toolbox.scenarios.paper()


@pytest.fixture
def short_paper():
    """The paper scenario cut to 300 steps (fast closed-loop tests)."""
    return dataclasses.replace(toolbox.scenarios.paper(), steps=300)
