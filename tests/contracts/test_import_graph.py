"""The package's imports run one way: no module imports, at any depth of its code, a
module that imports it back, and the core never reaches up into ``toolbox.studies``.

Function-level imports count: a lazy import is still a dependency, and a circle through
one is a circle a reader has to untangle. The graph is read from the source (``ast``),
so the test needs no import side effects.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from paths import ROOT

PACKAGE = ROOT / "toolbox"
#: Modules above the studies layer, allowed to import it: the package's lazy
#: ``toolbox.studies`` / ``toolbox.compare`` attributes and the command line.
ABOVE_STUDIES = {"toolbox", "toolbox.cli", "toolbox.__main__"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The toolbox modules ``path`` imports (a ``from X import name`` of a submodule counts as it)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found |= {f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules}
    return {m for m in found if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    return {_module_name(p): _imports(p, modules) for p in paths}


def _is_package_init(graph, importer, imported):
    # A package's __init__ importing its own submodules (and a submodule importing its
    # parent package's name) is how a package is put together, not a layer crossing.
    return imported.startswith(importer + ".") or importer.startswith(imported + ".")


def test_no_module_imports_a_module_that_imports_it_back():
    graph = _graph()
    edges = {m: {n for n in deps if not _is_package_init(graph, m, n)} for m, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(edges[m]):
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)


def test_the_core_never_imports_the_studies_layer():
    graph = _graph()
    offenders = sorted((m, n) for m, deps in graph.items() for n in deps
                       if (n == "toolbox.studies" or n.startswith("toolbox.studies."))
                       and not m.startswith("toolbox.studies") and m not in ABOVE_STUDIES)
    assert offenders == []


def test_the_graph_sees_the_imports_it_checks():
    # A reader that found nothing would pass both tests above.
    graph = _graph()
    assert "toolbox.controllers.mfac.qp_batch" in graph["toolbox.controllers.mfac.qp"]
    assert "toolbox.controllers.solvers" in graph["toolbox.controllers.mfac.qp_batch"]
    assert "toolbox.plotting" in graph["toolbox.results"]
