"""Every keyword of every registered configuration class is documented in a numpydoc
``Parameters`` section (python-control's habit): of the class or of a base class."""

import dataclasses
import inspect
import re

import pytest
from numpydoc.docscrape import NumpyDocString
from paths import ROOT

from toolbox.registry import SLOTS, kinds


def _registered_classes():
    out = {}
    for slot in SLOTS:
        for name, entry in kinds(slot).items():
            cls = entry if isinstance(entry, type) else getattr(entry, "law", None)
            if isinstance(cls, type) and dataclasses.is_dataclass(cls):
                out[f"{slot}:{name}"] = cls
    return sorted(out.items())


def documented_parameters(cls) -> set[str]:
    """Names in the numpydoc Parameters sections of ``cls`` and its bases."""
    names = set()
    for klass in cls.__mro__:
        doc = klass.__dict__.get("__doc__")
        if not doc or klass is object:
            continue
        for param in NumpyDocString(inspect.cleandoc(doc))["Parameters"]:
            names.update(n.strip().lstrip("*") for n in re.split(r",\s*", param.name))
    return names


def test_the_parser_reads_names_not_substrings():
    @dataclasses.dataclass
    class Example:
        """Example.

        Parameters
        ----------
        alpha, beta : float
            The q parameter is not one of them.
        """

        alpha: float = 0.0

    assert documented_parameters(Example) == {"alpha", "beta"}


@pytest.mark.parametrize("name, cls", _registered_classes())
def test_every_parameter_is_documented(name, cls):
    documented = documented_parameters(cls)
    missing = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in documented]
    assert not missing, f"{name}: parameters missing from the numpydoc Parameters sections: {missing}"


def test_every_preset_is_in_the_api_reference_with_its_law_and_parameter_sets():

    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines() if line.startswith("| `")}
    for name, preset in kinds("controller").items():
        if isinstance(preset, type):
            continue  # the Controller class itself
        assert name in rows, f"preset {name} missing from docs/api.md"
        assert preset.law.__name__ in rows[name], name
        for variant in preset.variants:
            assert f"`{variant}`" in rows[name], (name, variant)
