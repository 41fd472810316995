"""config/README.md's tables against the schema, the one source of defaults: every key exists, every default agrees."""

import inspect
import re
from pathlib import Path

import yaml

from synthloc import config
from synthloc.io import datasets

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "config" / "README.md"
# default cells that describe a default instead of giving a value (the schema has none for these keys)
DESCRIPTIVE = re.compile(
    r"^(\(?required\)?$|—|-$|estimated|grey|from |`|lamps |the |first |per format|its |derived)", re.I
)


def deref(schema: dict, node: dict) -> dict:
    """A subschema with its `$ref` followed; the node's own keys (a `default` beside the `$ref`) win."""
    while "$ref" in node:
        own = {k: v for k, v in node.items() if k != "$ref"}
        node = {**schema["definitions"][node["$ref"].rsplit("/", 1)[1]], **own}
    return node


def schema_node(schema: dict, path: list[str]) -> dict | None:
    """The subschema at a dotted key path (`[]` steps into array items), or None."""
    node = schema
    for part in path:
        node = deref(schema, node)
        node = node.get("items") if part == "[]" else (node.get("properties") or {}).get(part)
        if node is None:
            return None
    return deref(schema, node)


def readme_rows(text: str):
    """(line number, context prefix, key cell, default cell) of every table row under a `| key | default` header.

    The context is the config block a table documents: the last heading or bold line naming a key in backticks
    (`### \\`siamese\\``, `**\\`scenes[]\\`**`); keys in the table may also be written in full (`render.noise.x`).
    """
    prefix, in_table = "", False
    for n, line in enumerate(text.splitlines(), 1):
        m = re.match(r"^(?:#+ |\*\*)`([a-z_\[\]]+)`", line)
        if m:
            prefix = m.group(1).replace("[]", ".[]")
        elif line.startswith("## "):
            prefix = ""
        if line.startswith("| key | default"):
            in_table = True
            continue
        if not line.startswith("|"):
            in_table = False
            continue
        if in_table and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            yield n, prefix, cells[0], cells[1]


def keys_of(cell: str) -> list[str]:
    """`a.b`, `c` -> ["a.b", "a.c"]: later names share the first one's parent (`render.noise.baseline`, `subpixel`)."""
    names = re.findall(r"`([^`]+)`", cell)
    out = []
    for k, name in enumerate(names):
        name = name.lstrip(".")
        if k and "." in names[0] and "." not in name:
            name = names[0].rsplit(".", 1)[0] + "." + name
        out.append(name)
    return out


def resolve(schema: dict, prefix: str, key: str) -> tuple[str, dict | None]:
    for full in (f"{prefix}.{key}" if prefix else key, key):
        node = schema_node(schema, [p for p in full.replace("[]", ".[]").split(".") if p])
        if node is not None:
            return full, node
    return key, None


def values_of(cell: str, n: int) -> list | None:
    """The default cell as n YAML values, or None when it describes instead of giving a value."""
    cell = re.sub(r"\s*\([^)]*\)$", "", cell).strip()  # "3000 (1200)": the parenthesis is config.yaml's value
    if not cell or DESCRIPTIVE.match(cell):
        return None
    try:
        vals = yaml.safe_load(f"[{cell}]") if n > 1 else [yaml.safe_load(cell)]
    except yaml.YAMLError:
        return None
    return vals if len(vals) == n else None


def same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return float(a) == float(b)
    if isinstance(a, str) and isinstance(b, bool):  # YAML 1.1 reads a bare `on` in the README as true
        return a.lower() in (("on", "yes", "true") if b else ("off", "no", "false"))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b or str(a) == str(b)


def reader_defaults() -> dict[str, list]:
    """option -> its defaults in the dataset readers' signatures: format-specific options (`undistort`, `tolerance`)
    have no schema default (another format's entry must not get them); their reader is their one source."""
    out: dict[str, list] = {}
    for fmt in datasets.FORMATS:
        for name, p in inspect.signature(datasets._reader(fmt)).parameters.items():
            if p.default is not inspect.Parameter.empty and p.default is not None:
                out.setdefault(name, []).append(p.default)
    return out


def check(text: str, schema: dict) -> tuple[list[str], int]:
    """Problems found, and the number of defaults compared."""
    readers = reader_defaults()
    problems, compared = [], 0
    for n, prefix, key_cell, default_cell in readme_rows(text):
        keys = keys_of(key_cell)
        nodes = [resolve(schema, prefix, k) for k in keys]
        for full, node in nodes:
            if node is None:
                problems.append(f"README line {n}: key {full!r} (under {prefix or 'top level'!r}) is not in the schema")
        vals = values_of(default_cell, len(keys))
        if vals is None or any(node is None for _, node in nodes):
            continue
        for (full, node), v in zip(nodes, vals):
            if "default" not in node and full.startswith("datasets.[].") and full.rsplit(".", 1)[1] in readers:
                compared += 1
                if not any(same(d, v) for d in readers[full.rsplit(".", 1)[1]]):
                    problems.append(
                        f"README line {n}: {full} documents default {v!r}, its readers have "
                        f"{readers[full.rsplit('.', 1)[1]]!r}"
                    )
                continue
            if "default" not in node:
                if v not in (None, "null", {}, []):
                    problems.append(f"README line {n}: {full} documents default {v!r}, the schema has none")
                continue
            compared += 1
            if not same(node["default"], v):
                problems.append(f"README line {n}: {full} documents default {v!r}, the schema says {node['default']!r}")
    return problems, compared


def test_every_documented_key_and_default_matches_the_schema():
    schema = yaml.safe_load(config.SCHEMA.read_text())
    problems, compared = check(README.read_text(), schema)
    assert not problems, "\n".join(problems)
    assert compared >= 80, f"only {compared} defaults compared: the README parser lost its tables"


def test_the_check_catches_a_wrong_default_and_an_unknown_key():
    schema = yaml.safe_load(config.SCHEMA.read_text())
    text = (
        "### `overlap`\n\n| key | default | meaning |\n|---|---|---|\n| `eps` | 0.5 | radius |\n"
        "| `stride`, `max_depth` | 4, 8.0 | x |\n| `epss` | 1 | typo |\n"
    )
    problems, compared = check(text, schema)
    assert compared == 3
    assert any("overlap.eps documents default 0.5" in p for p in problems)
    assert any("'epss'" in p for p in problems) and len(problems) == 2
