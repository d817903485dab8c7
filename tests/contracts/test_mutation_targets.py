"""The mutation score (``comparisons/benchmarks/mutation_score.py``) knows every module of the package.

A module that is not among its targets is not measured, and nothing says so: each
module is a target with test files that exist, or is listed as having no function
body to mutate (re-exports) with no function in it. The script is read, not run.
"""

from __future__ import annotations

import ast
import importlib.util
import sys

from paths import ROOT

SCRIPT = ROOT / "comparisons" / "benchmarks" / "mutation_score.py"


def _script():
    spec = importlib.util.spec_from_file_location("_mutation_score", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    return module


def test_every_module_is_a_target_or_has_nothing_to_mutate():
    script = _script()
    targets = [t["path"] for t in script.TARGETS.values()]
    assert len(targets) == len(set(targets)), "a module is the target of two entries"
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "toolbox").rglob("*.py")}
    listed = set(targets) | set(script.NOTHING_TO_MUTATE)
    assert sorted(modules - listed) == [], "modules missing from TARGETS"
    assert sorted(listed - modules) == [], "TARGETS names modules that are gone"


def test_the_test_files_of_every_target_exist():
    script = _script()
    for name, target in script.TARGETS.items():
        for node in [*target["tests"], *target.get("deselect", [])]:
            assert (ROOT / node.split("::")[0]).is_file(), (name, node)


def test_the_modules_said_to_have_nothing_to_mutate_have_no_function():
    for path in _script().NOTHING_TO_MUTATE:
        tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
        functions = [n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        assert functions == [], (path, functions)
