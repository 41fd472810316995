"""The synthloc package's internal imports: no cycle, no stale name, at most nine layers of stages, and a code
hash that follows them.

The graph is `synthloc.imports.import_graph` (read from source with `ast`, lazy imports included: a lazy import still
makes a circle). A package's `__init__` is the node `pkg`, so `pkg` re-exporting its submodules is fine as long as no
submodule imports `pkg` back: such an edge closes a cycle through `pkg` and is reported.

Layers are counted by stage, as a new engineer reads the package: each top-level module and each subpackage is one
unit (`contracts`, a folder of independent file contracts, counts file by file); a unit stands one layer above the
highest unit it imports. At most nine layers, and no cycle among units (a subpackage importing a module that
imports the subpackage back would hide one).
"""

from __future__ import annotations

import pytest

from synthloc.imports import closure, import_graph, imports_of, layers, longest_chain, source_hash, unit_graph
from synthloc.utils import SynthlocError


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


# -- layers by stage ------------------------------------------------------------------------------------------------
MAX_LAYERS = 9
SPLIT = ("contracts",)


def test_layer_count_on_a_planted_package():
    g = {
        "p.a": ["p.b.x"],
        "p.b.x": ["p.b.y"],
        "p.b.y": ["p.c"],
        "p.c": [],
        "p.k.one": ["p.c"],
        "p.k.two": ["p.a"],
    }
    units = unit_graph(g, split=("k",))
    lay = layers(units)
    assert lay == {"p.a": 3, "p.b": 2, "p.c": 1, "p.k.one": 2, "p.k.two": 4}
    assert longest_chain(units, lay) == ["p.k.two", "p.a", "p.b", "p.c"]
    g["p.c"] = ["p.b.x"]  # a module below the folder importing the folder back: a cycle among units
    with pytest.raises(SynthlocError, match="cycle"):
        layers(unit_graph(g))
    g["p.c"] = []
    # a imports k.one, k.two imports a: no module cycle, but a cycle between a and the folder k read as one unit
    with pytest.raises(SynthlocError, match="cycle"):
        layers(unit_graph({**g, "p.a": ["p.b.x", "p.k.one"], "p.k.one": ["p.k.two"]}, split=()))


def test_the_package_has_at_most_nine_layers_of_stages(graph):
    units = unit_graph(graph, split=SPLIT)
    lay = layers(units)
    chain = longest_chain(units, lay)
    assert max(lay.values()) <= MAX_LAYERS, (
        f"{max(lay.values())} layers of imports (at most {MAX_LAYERS}): " + " -> ".join(chain)
    )


# -- the code hash --------------------------------------------------------------------------------------------------
def test_code_hash_covers_what_a_module_imports_lazily_or_not(tmp_path):
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "stage.py").write_text("from .sub import leaf\n")
    (pkg / "sub" / "leaf.py").write_text("def f():\n    from ..deep import g\n    return g\n")
    (pkg / "deep.py").write_text("g = 1\n")
    (pkg / "other.py").write_text("x = 1\n")
    h = lambda *m: source_hash(*m, root=pkg, name="toy")  # noqa: E731
    assert closure(["stage"], pkg, "toy") == ["toy.deep", "toy.stage", "toy.sub.leaf"]
    assert closure(["sub"], pkg, "toy") == ["toy.deep", "toy.sub", "toy.sub.leaf"]  # a folder: all it holds
    assert closure(["sub.__init__"], pkg, "toy") == ["toy.sub"]  # its __init__ alone
    a = h("stage")
    assert a == h("stage") and len(a) == 16
    (pkg / "other.py").write_text("x = 2\n")  # not imported: same hash
    assert h("stage") == a
    (pkg / "deep.py").write_text("g = 2\n")  # imported lazily, two steps away: a new hash
    assert h("stage") != a
    with pytest.raises(SynthlocError, match="no module toy.nothing"):
        h("nothing")


def test_the_workflow_code_hash_names_real_modules():
    assert len(source_hash("geometry")) == 16
    assert source_hash("geometry") != source_hash("render")
    with pytest.raises(SynthlocError):
        source_hash("no_such_module")


# -- stages in pipeline order ---------------------------------------------------------------------------------------
# Each stage unit in the order the workflow runs them (a companion module, e.g. a stage's figures, just before its
# stage); every other unit is the foundation the stages stand on (readers, contracts, settings, plan, CLI).
STAGE_ORDER = [
    "scenes", "fusion", "trajectories", "render", "overlap", "overlap_accuracy", "revisit_gap", "encode_frames",
    "pair_sampling", "shards", "siamese", "validate_siamese", "bow", "descriptors", "joint", "eval_figures",
    "evaluate", "previews", "distance_figures", "posenet", "scan", "report", "study_tables", "study",
]  # fmt: skip
FOUNDATION = [
    "__main__", "blockboot", "cli", "config", "contracts", "contracts.descriptors", "contracts.frames",
    "contracts.joint_models", "contracts.overlap", "contracts.posenet", "contracts.revisit_gap", "contracts.shards",
    "depth_noise", "encodings", "folder_lock", "geometry", "hha_files", "imports", "interrupt", "io", "irradiance",
    "manifest", "metrics", "nets", "pairs", "plan", "plan_posenet", "plan_scan", "precision", "protocols", "roles",
    "schema", "smk", "stage", "utils",
]  # fmt: skip


def later_imports(units: dict[str, set[str]], order: list[str]) -> list[str]:
    """Edges from a stage to a stage that runs after it ("a -> b")."""
    pos = {u: k for k, u in enumerate(order)}
    return sorted(f"{a} -> {b}" for a, deps in units.items() for b in deps if a in pos and b in pos and pos[b] > pos[a])


def test_the_order_check_finds_a_planted_import_of_a_later_stage():
    units = {"p.overlap": {"p.utils"}, "p.shards": {"p.overlap"}, "p.evaluate": {"p.shards"}}
    assert later_imports(units, ["p.overlap", "p.shards", "p.evaluate"]) == []
    units["p.overlap"].add("p.evaluate")
    assert later_imports(units, ["p.overlap", "p.shards", "p.evaluate"]) == ["p.overlap -> p.evaluate"]


def test_no_stage_imports_a_later_stage(graph):
    units = {u.removeprefix("synthloc."): {d.removeprefix("synthloc.") for d in ds} for u, ds in
             unit_graph(graph, split=SPLIT).items()}  # fmt: skip
    unplaced = sorted(set(units) - set(STAGE_ORDER) - set(FOUNDATION))
    assert not unplaced, f"place these modules in STAGE_ORDER or FOUNDATION: {unplaced}"
    assert not later_imports(units, STAGE_ORDER), "a stage imports a later one: " + ", ".join(
        later_imports(units, STAGE_ORDER)
    )
