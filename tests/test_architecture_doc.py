"""docs/architecture.md names every module of the package (issue 22 part 6): a module it does not list is one a
new engineer cannot find, and the table is the map."""

from __future__ import annotations

import re

from conftest import ROOT

PKG = ROOT / "src" / "synthloc"


def module_rows() -> list[str]:
    """The rows of the 'Package modules' table (from its heading to the next heading)."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    part = text.split("## Package modules", 1)[1].split("\n## ", 1)[0]
    return [line for line in part.splitlines() if line.startswith("| `")]


def listed(rel: str, rows: list[str]) -> bool:
    """`a/b.py` is listed as `a/b.py` (or `b.py` at the top level), or by its stem in the row of its package
    (`a/` ... `b`)."""
    parts = rel.split("/")
    stem = parts[-1].removesuffix(".py")
    first = [r.split(" | ", 1)[0] for r in rows]
    if any(f"`{rel}`" in f for f in first):
        return True
    if len(parts) > 1:
        pkg = "/".join(parts[:-1]) + "/"
        return any(f"`{pkg}`" in f and re.search(rf"`{re.escape(stem)}`", r) for f, r in zip(first, rows))
    return False


def test_every_module_is_in_the_architecture_table():
    rows = module_rows()
    assert rows, "docs/architecture.md has no 'Package modules' table"
    mods = [
        str(p.relative_to(PKG))
        for p in sorted(PKG.rglob("*.py"))
        if p.name not in ("__init__.py", "__main__.py") and "__pycache__" not in p.parts
    ]
    missing = [m for m in mods if not listed(m, rows)]
    assert not missing, f"docs/architecture.md's module table does not list: {', '.join(missing)}"


def test_the_check_finds_a_module_that_is_not_listed():
    rows = ["| `io/sequence.py` | the sequence |", "| `posenet/` (`inputs`, `data`) | PoseNet |"]
    assert listed("io/sequence.py", rows) and listed("posenet/data.py", rows)
    assert not listed("posenet/stats.py", rows) and not listed("checks.py", rows)
