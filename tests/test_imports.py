"""The synthloc package's internal imports form no cycle (and name modules that exist).

Every module under src/synthloc is parsed with `ast` (nothing is imported): each `import synthloc.x`,
`from synthloc.x import n`, `from .x import n` and `from .. import n` anywhere in the file, function-level (lazy)
imports included, since a lazy import still makes a circle, is an edge to the module it names. `from pkg import
name` is an edge to `pkg.name` when that is a module, else to `pkg` (its `__init__`). A package's `__init__` is the
node `pkg`, so `pkg` re-exporting its submodules is fine as long as no submodule imports `pkg` back: such an edge
closes a cycle through `pkg` and is reported. Importing `pkg.sub` is an edge to `pkg.sub` only (Python runs
`pkg/__init__` first, but counting that would make every re-exporting `__init__` a cycle).

The walk uses `pkgutil.iter_modules` folder by folder rather than `pkgutil.walk_packages`, which imports every
subpackage to recurse into it, i.e. torch for some, and whichever synthloc comes first on sys.path (the editable
install may be another checkout than this one).
"""

from __future__ import annotations

import ast
import pkgutil
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "synthloc"


# -- the graph ----------------------------------------------------------------------------------------------------
def package_modules(root: Path = SRC, name: str = "synthloc") -> dict[str, tuple[Path, bool]]:
    """{module name: (file, is_package)} of the package at `root` and everything below it."""
    out = {name: (root / "__init__.py", True)}
    for info in pkgutil.iter_modules([str(root)]):
        full = f"{name}.{info.name}"
        if info.ispkg:
            out.update(package_modules(root / info.name, full))
        else:
            out[full] = (root / f"{info.name}.py", False)
    return out


def imports_of(module: str, is_package: bool, source: str, known: set[str], top: str = "synthloc") -> list[str]:
    """The modules of `known` that `module`'s source imports (sorted, without itself); names under `top` that
    resolve to no known module come back prefixed with '?', so a stale import (a renamed module) is caught too."""
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()

    def add(target: str) -> None:
        if target == top or target.startswith(top + "."):
            found.add(target if target in known else f"?{target}")

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                if node.level - 1 >= len(parts):
                    found.add(f"?{'.' * node.level}{node.module or ''} (beyond the top package)")
                    continue
                base = ".".join(parts[: len(parts) - (node.level - 1)])
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                add(sub if sub in known else target)
    found.discard(module)
    return sorted(found)


def import_graph(root: Path = SRC, name: str = "synthloc") -> dict[str, list[str]]:
    mods = package_modules(root, name)
    known = set(mods)
    return {m: imports_of(m, pkg, path.read_text(), known, name) for m, (path, pkg) in sorted(mods.items())}


# -- the cycle finder ---------------------------------------------------------------------------------------------
def cycles(graph: dict[str, list[str]]) -> list[list[str]]:
    """One shortest cycle [a, b, ..., a] in each strongly connected component that has one, sorted; [] when the
    graph is acyclic. Edges to nodes outside `graph` are ignored."""
    return sorted(_cycle_in(graph, set(c)) for c in components(graph))


def components(graph: dict[str, list[str]]) -> list[list[str]]:
    """The strongly connected components that hold a cycle (more than one node, or a self-loop), each sorted
    (Tarjan's algorithm, iterative, so deep graphs do not hit the recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next((w for w in it if w in graph), None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in graph[v]:
                    comps.append(sorted(comp))
    return sorted(comps)


def _cycle_in(graph: dict[str, list[str]], comp: set[str]) -> list[str]:
    """A shortest cycle through the smallest node of a strongly connected component (breadth-first)."""
    start = min(comp)
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [start, *reversed(path[:-1]), start] if v != start else [start, start]
                if w in comp and w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle in component {sorted(comp)}")  # unreachable for a real component


# -- the finder on planted graphs ---------------------------------------------------------------------------------
def test_cycle_finder_reports_a_planted_cycle():
    g = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": [], "e": ["a"], "f": ["f"]}
    assert cycles(g) == [["a", "b", "c", "a"], ["f", "f"]]
    assert components(g) == [["a", "b", "c"], ["f"]]
    g = {"x": ["y", "z"], "y": ["x"], "z": ["y"]}  # two cycles through x: the shorter one
    assert cycles(g) == [["x", "y", "x"]] and components(g) == [["x", "y", "z"]]


def test_cycle_finder_accepts_an_acyclic_graph():
    # a diamond, a package re-exporting its submodules, and an edge to a node outside the graph
    g = {"pkg": ["pkg.a", "pkg.b"], "pkg.a": ["pkg.b", "util"], "pkg.b": ["util"], "util": ["numpy"]}
    assert cycles(g) == []


def test_a_submodule_importing_its_package_back_is_a_cycle():
    known = {"pkg", "pkg.data", "pkg.config", "pkg.training"}
    init = "from . import data\nfrom .config import INPUTS\n"
    data = "from . import INPUTS\nfrom .config import rooms\n"  # INPUTS is a name of pkg/__init__, not a module
    training = "from . import data\nimport pkg.config\nfrom pkg import nothing_module\n"
    g = {
        "pkg": imports_of("pkg", True, init, known, "pkg"),
        "pkg.data": imports_of("pkg.data", False, data, known, "pkg"),
        "pkg.config": [],
        "pkg.training": imports_of("pkg.training", False, training, known, "pkg"),
    }
    assert g["pkg"] == ["pkg.config", "pkg.data"]
    assert g["pkg.data"] == ["pkg", "pkg.config"]
    assert g["pkg.training"] == ["pkg", "pkg.config", "pkg.data"]
    assert cycles(g) == [["pkg", "pkg.data", "pkg"]]  # training -> pkg is no cycle: pkg does not import training
    g["pkg.data"] = imports_of("pkg.data", False, "from .config import INPUTS, rooms\n", known, "pkg")
    g["pkg.training"] = imports_of("pkg.training", False, "from . import data, config\n", known, "pkg")
    assert cycles(g) == []


def test_relative_and_lazy_imports_resolve_to_modules():
    known = {"top", "top.io", "top.io.datasets", "top.io.icl", "top.utils"}
    src = (
        "from ..utils import SynthlocError\n"
        "def readers():\n    from . import icl\n    return icl\n"
        "from .gone import x\n"
    )
    assert imports_of("top.io.datasets", False, src, known, "top") == ["?top.io.gone", "top.io.icl", "top.utils"]
    assert imports_of("top.io", True, "from .datasets import read\nimport numpy\n", known, "top") == ["top.io.datasets"]


# -- the package ----------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def graph() -> dict[str, list[str]]:
    return import_graph()


def test_the_walk_finds_the_package(graph):
    assert {"synthloc", "synthloc.io", "synthloc.io.datasets", "synthloc.posenet.data", "synthloc.utils"} <= set(graph)
    assert "synthloc.io.icl" in graph["synthloc.io.datasets"]  # a function-level import (the reader dispatch)


def test_every_internal_import_names_an_existing_module(graph):
    stale = {m: [t for t in ts if t.startswith("?")] for m, ts in graph.items()}
    assert not {m: ts for m, ts in stale.items() if ts}, "imports of synthloc modules that do not exist"


def test_the_package_has_no_import_cycle(graph):
    found = components(graph)
    assert not found, "import cycles:\n" + "\n".join(
        f"  {' -> '.join(_cycle_in(graph, set(c)))}   (one circle of imports among: {', '.join(c)})" for c in found
    )
