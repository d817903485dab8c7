"""Every keyword of every registered configuration class is documented in a numpydoc
``Parameters`` section (python-control's habit): of the class or of a base class. The
API reference (``docs/api/``, one page per part of the package) has every module and
every preset."""

import dataclasses
import importlib.util
import inspect
import pkgutil
import re

import pytest
from numpydoc.docscrape import NumpyDocString
from paths import ROOT

import toolbox
from toolbox.registry import SLOTS, kinds

API = ROOT / "docs" / "api"

#: Modules on no API page, and why.
NOT_ON_A_PAGE = {
    "toolbox.cli": "the command line: its --help and the narrative pages document it",
    "toolbox.results": "its class is documented as toolbox.Results",
    "toolbox.simulate": "shadowed by the function toolbox.simulate, which is documented",
    "toolbox.validation": "internal checks shared by the configuration dataclasses",
}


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


def _automodules() -> dict[str, str]:
    """``{module: page}`` for every ``.. automodule::`` of the API pages."""
    out = {}
    for page in sorted(API.glob("*.md")):
        for name in re.findall(r"^\.\. automodule:: (\S+)$", page.read_text(encoding="utf-8"), re.MULTILINE):
            assert name not in out, f"{name} is on {out[name]} and on {page.name}"
            out[name] = page.name
    return out


def test_every_module_of_the_package_is_on_an_api_page_and_every_page_names_a_module():
    documented = _automodules()
    modules = {m.name for m in pkgutil.walk_packages(toolbox.__path__, "toolbox.")
               if not any(part.startswith("_") for part in m.name.split("."))}
    missing = sorted(modules - documented.keys() - NOT_ON_A_PAGE.keys())
    assert not missing, f"modules on no page of docs/api/: {missing}"
    assert not [m for m in NOT_ON_A_PAGE if m in documented or m not in modules], "NOT_ON_A_PAGE is out of date"
    unknown = sorted(m for m in documented if importlib.util.find_spec(m) is None)
    assert not unknown, f"docs/api/ documents modules that do not exist: {unknown}"


def test_every_api_page_is_in_the_api_index():
    index = (API / "index.md").read_text(encoding="utf-8")
    toctree = index.split("```{toctree}")[1].split("```")[0].split()
    pages = sorted(p.stem for p in API.glob("*.md") if p.name != "index.md")
    assert sorted(set(toctree) & set(pages)) == pages, "a page of docs/api/ is missing from the toctree of its index"


def test_every_preset_is_in_the_api_reference_with_its_law_and_parameter_sets():

    text = (API / "controllers.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines() if line.startswith("| `")}
    for name, preset in kinds("controller").items():
        if isinstance(preset, type):
            continue  # the Controller class itself
        assert name in rows, f"preset {name} missing from docs/api/controllers.md"
        assert preset.law.__name__ in rows[name], name
        for variant in preset.variants:
            assert f"`{variant}`" in rows[name], (name, variant)
