"""Every keyword of every configuration class is documented (python-control's habit)."""

import dataclasses
import inspect

import pytest

from toolbox.config import registry


def _documented(cls, name):
    return any(name in (inspect.getdoc(k) or "") for k in cls.__mro__ if k is not object)


@pytest.mark.parametrize("name, cls", sorted(registry().items()))
def test_every_parameter_is_documented(name, cls):
    missing = [f.name for f in dataclasses.fields(cls) if f.init and not _documented(cls, f.name)]
    assert not missing, f"{name}: undocumented parameters {missing}"
