"""The package's shape: imports go one way between the layers, no module imports itself back
through a cycle, and ``pyproject.toml`` lists every package folder.

The import graph is read statically from every module's ``import`` statements (function-level
imports included), so a cycle that only shows when some function runs is caught too.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
#: package -> folder (pyproject's package-dir)
FOLDERS = {"quadsim": "quadsim", "quadsim.components": "components", "quadsim.fmus": "fmus",
           "quadsim.orchestrator": "orchestrator", "quadsim.analysis": "analysis",
           "quadsim.ssp": "ssp"}
#: folders without __init__.py that ship as (data) packages
DATA_PACKAGES = {"quadsim.components.native", "quadsim.orchestrator.application.data"}
#: layer -> the layers it must not import (components <- fmus <- orchestrator <- analysis)
FORBIDDEN = {
    "quadsim.components": ("quadsim.fmus", "quadsim.orchestrator", "quadsim.analysis",
                           "quadsim.app"),
    "quadsim.fmus": ("quadsim.orchestrator", "quadsim.analysis", "quadsim.app"),
    "quadsim.orchestrator": ("quadsim.analysis",),
}


#: the orchestrator's own layers, lowest first: each imports only those before it
ORCHESTRATOR_LAYERS = ("base", "ssp", "cosim", "application", "studies", "cli")
#: public names kept above their layer (a thin re-export): module -> the layer it stands in
ALIASES = {"quadsim.orchestrator.batch": "application"}
#: what the generic SSP code may import of the project besides the orchestrator's base
SSP_MAY_IMPORT = ("quadsim.orchestrator.base", "quadsim.orchestrator.ssp", "quadsim.fmus._units",
                  "quadsim.fmus.variables")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in FOLDERS.items():
        for f in sorted((ROOT / folder).rglob("*.py")):
            rel = f.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = f
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                head = base[:len(base) - node.level + 1]
                mod = ".".join(head + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: _imports(name, path, known) for name, path in mods.items()}


def test_layers_import_one_way(graph) -> None:
    bad = [f"{m} imports {t}" for m, targets in graph.items() for t in targets
           for layer, forbidden in FORBIDDEN.items()
           if m.startswith(layer) and t.startswith(forbidden)]
    assert bad == []


def _orchestrator_layer(module: str) -> int | None:
    """Rank of ``module`` in :data:`ORCHESTRATOR_LAYERS` (None outside them, or for the
    ``quadsim.orchestrator`` package itself)."""
    if module in ALIASES:
        return ORCHESTRATOR_LAYERS.index(ALIASES[module])
    parts = module.split(".")
    if parts[:2] != ["quadsim", "orchestrator"] or len(parts) < 3:
        return None
    assert parts[2] in ORCHESTRATOR_LAYERS, f"{module}: not in a layer of the orchestrator"
    return ORCHESTRATOR_LAYERS.index(parts[2])


def test_orchestrator_layers_import_one_way(graph) -> None:
    """base <- ssp <- cosim <- application <- studies <- cli: no module imports a layer above
    its own (a sibling in its own layer is fine)."""
    bad = []
    for m, targets in graph.items():
        rank = _orchestrator_layer(m)
        if rank is None:
            continue
        for t in targets:
            other = _orchestrator_layer(t)
            if other is not None and other > rank:
                bad.append(f"{m} imports {t}")
    assert bad == []


def test_every_orchestrator_module_is_in_a_layer(graph) -> None:
    loose = [m for m in graph if m.startswith("quadsim.orchestrator.")
             and m.split(".")[2] not in ORCHESTRATOR_LAYERS and m not in ALIASES]
    assert loose == []


def test_base_imports_no_fmus(graph) -> None:
    """Importing the master must not load the FMU build code."""
    bad = [f"{m} imports {t}" for m, targets in graph.items()
           if m.startswith("quadsim.orchestrator.base") for t in targets
           if t.startswith("quadsim.fmus")]
    assert bad == []


def test_generic_ssp_code_imports_no_models(graph) -> None:
    """orchestrator/ssp reads and writes any system: none of the project's models or FMUs
    (the unit table of the FMUs is the one exception: SSV units convert with it)."""
    bad = [f"{m} imports {t}" for m, targets in graph.items()
           if m.startswith("quadsim.orchestrator.ssp") for t in targets
           if t.startswith("quadsim.") and not t.startswith(SSP_MAY_IMPORT)]
    assert bad == []


def test_no_import_cycle(graph) -> None:
    # Tarjan's strongly connected components; a package importing its own submodules (its
    # __init__ re-exporting them) is not a cycle unless a submodule imports the package back
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(10000)

    def edges(m: str) -> set[str]:
        # importing a.b.c runs a/__init__ and a.b/__init__ first: not an edge back from a.b.c
        return {t for t in graph[m] if not m.startswith(t + ".")}

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in graph:
        if m not in index:
            visit(m)
    assert cycles == []


def test_pyproject_lists_every_package() -> None:
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-dir"] == FOLDERS
    found = set()
    for pkg, folder in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([pkg, *rel.parts]))
    # data-only folders shipped as packages (no __init__.py): the C twins' sources
    found |= DATA_PACKAGES
    assert sorted(conf["packages"]) == sorted(found)
    for pkg in DATA_PACKAGES:
        assert pkg in conf["package-data"], pkg


def test_public_batch_name_is_the_application_module() -> None:
    # quadsim.orchestrator.batch.run_batch stays the name users import (README, examples)
    from quadsim.orchestrator import batch
    from quadsim.orchestrator.application import batch as application_batch

    assert batch.run_batch is application_batch.run_batch
    assert batch.__all__ == application_batch.__all__
