"""The package's own import graph, read from its source with `ast` (nothing is imported), and what uses it: the
code hash that makes Snakemake rerun a rule when any module its job runs changes, and the layering of stages.

Every `import synthloc.x`, `from synthloc.x import n`, `from .x import n` and `from .. import n` anywhere in a file,
function-level (lazy) imports included, is an edge to the module it names: a lazy import is code the job may run.
`from pkg import name` is an edge to `pkg.name` when that is a module, else to `pkg` (its `__init__`). Importing
`pkg.sub` is an edge to `pkg.sub` only (Python runs `pkg/__init__` first, but counting that would make every
re-exporting `__init__` a cycle). Names under the package that resolve to no module come back prefixed with '?',
so a stale import (a renamed module) is caught by the tests rather than hashed as nothing.

The walk uses `pkgutil.iter_modules` folder by folder rather than `pkgutil.walk_packages`, which imports every
subpackage to recurse into it (torch for some), and whichever synthloc comes first on sys.path.
"""

from __future__ import annotations

import ast
import hashlib
import pkgutil
from functools import lru_cache
from pathlib import Path

from .utils import SynthlocError

ROOT = Path(__file__).resolve().parent


def package_modules(root: Path = ROOT, name: str = "synthloc") -> dict[str, tuple[Path, bool]]:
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
    """The modules of `known` that `module`'s source imports (sorted, without itself), stale names prefixed '?'."""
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


def import_graph(root: Path = ROOT, name: str = "synthloc") -> dict[str, list[str]]:
    """{module: the package modules it imports} for every module of the package at `root`."""
    mods = package_modules(root, name)
    known = set(mods)
    return {m: imports_of(m, pkg, path.read_text(), known, name) for m, (path, pkg) in sorted(mods.items())}


@lru_cache(maxsize=4)
def _graph(root: Path, name: str) -> tuple[dict[str, list[str]], dict[str, tuple[Path, bool]]]:
    return import_graph(root, name), package_modules(root, name)


def closure(modules, root: Path = ROOT, name: str = "synthloc") -> list[str]:
    """The named modules (relative names: "render", "io.tum_folder"; a subpackage stands for every module in it,
    "pkg.__init__" for its `__init__` alone) and every package module they import, directly or through others, lazy
    imports included; sorted."""
    graph, mods = _graph(Path(root), name)
    todo = []
    for rel in modules:
        full = f"{name}.{rel}"
        if rel.endswith(".__init__"):
            pkg = full.removesuffix(".__init__")
            inside = [pkg] if mods.get(pkg, (None, False))[1] else []
        else:
            inside = [m for m in mods if m == full or m.startswith(full + ".")]
        if not inside:
            raise SynthlocError(f"source_hash: no module {full} ({Path(root).joinpath(*rel.split('.'))}.py)")
        todo += inside
    seen: set[str] = set()
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += [d for d in graph.get(m, ()) if not d.startswith("?")]
    return sorted(seen)


def source_hash(*modules: str, root: Path = ROOT, name: str = "synthloc") -> str:
    """SHA-256 (first 16 hex digits) of the source files of the named modules and of everything they import.

    Snakemake does not rerun a rule when a module its script imports changes; putting this hash into the rule's
    params makes it do so. Hashing the import closure rather than a hand-kept list means a rule cannot forget a
    module its job runs (a moved constant, a new helper): editing any of them reruns the rule, and nothing else.
    """
    mods = package_modules(Path(root), name)
    h = hashlib.sha256()
    for m in closure(modules, root, name):
        path = mods[m][0]
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def unit_of(module: str, split: tuple[str, ...] = ()) -> str:
    """The unit a module belongs to when the package is read by stage: its top-level module or subpackage
    (`synthloc.scan.views` -> `synthloc.scan`), except inside the subpackages of `split`, whose modules stand alone
    (a folder of independent files such as `contracts`)."""
    parts = module.split(".")
    if len(parts) > 2 and parts[1] in split:
        return ".".join(parts[:3])
    return ".".join(parts[:2])


def unit_graph(graph: dict[str, list[str]], split: tuple[str, ...] = ()) -> dict[str, set[str]]:
    """The import graph between units (`unit_of`); the package's own `__init__` is left out."""
    out: dict[str, set[str]] = {}
    for m, deps in graph.items():
        a = unit_of(m, split)
        if "." not in a:
            continue
        out.setdefault(a, set())
        for d in deps:
            b = unit_of(d.lstrip("?"), split)
            if b != a and "." in b:
                out[a].add(b)
    return out


def layers(units: dict[str, set[str]]) -> dict[str, int]:
    """Each unit's layer: 1 for a unit that imports none, else one more than the highest unit it imports (a unit
    stands above all it imports). Raises SynthlocError naming a cycle among units."""
    layer: dict[str, int] = {}
    for start in sorted(units):
        stack = [(start, iter(sorted(units[start])))]
        path = {start}
        while stack:
            u, it = stack[-1]
            d = next((d for d in it if d in units and d not in layer), None)
            if d is not None:
                if d in path:
                    chain = [s for s, _ in stack]
                    raise SynthlocError("import cycle among units: " + " -> ".join(chain[chain.index(d) :] + [d]))
                stack.append((d, iter(sorted(units[d]))))
                path.add(d)
                continue
            stack.pop()
            path.discard(u)
            layer[u] = 1 + max((layer[d] for d in units[u] if d in units), default=0)
    return layer


def longest_chain(units: dict[str, set[str]], layer: dict[str, int]) -> list[str]:
    """One chain of imports through every layer, from the highest unit down."""
    u = max(sorted(layer), key=lambda k: layer[k])
    chain = [u]
    while layer[u] > 1:
        u = next(d for d in sorted(units[u]) if layer.get(d) == layer[u] - 1)
        chain.append(u)
    return chain
