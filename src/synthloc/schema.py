"""The config schema (`config/schema/config.schema.yaml`): the one source of every default, and readable errors.

`complete(block, "render")` fills what a (possibly partial) config block leaves out with the schema's defaults and
validates it; code that takes one block reads its settings through it, so no dataclass or `.get(key, default)`
repeats a default. `explain` turns a schema error into one line: the key, the value, what was expected and
which file set it. This module imports nothing of the package but `utils`, so every stage can use it.
"""

from __future__ import annotations

import copy
from functools import lru_cache
from pathlib import Path

import yaml

from .utils import SynthlocError

SCHEMA = Path(__file__).resolve().parents[2] / "config" / "schema" / "config.schema.yaml"


def _validator(schema: dict):
    """A draft 2020-12 validator that fills in defaults (as snakemake.utils.validate does)."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    validate_props = base.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if "default" in sub and prop not in instance:
                    instance[prop] = copy.deepcopy(sub["default"])
        yield from validate_props(validator, properties, instance, schema)

    return jsonschema.validators.extend(base, {"properties": set_defaults})(schema)


@lru_cache(maxsize=4)
def _schema(schema_path: Path = SCHEMA) -> dict:
    return yaml.safe_load(Path(schema_path).read_text())


def block_schema(path: str, schema_path: Path = SCHEMA) -> dict:
    """The subschema of the config block at a dotted key path ("trajectory", "render.noise", "scenes[]" for one
    entry of a list), with the schema's definitions so that its `$ref`s resolve."""
    root = _schema(schema_path)
    node = root
    for part in path.split("."):
        items = part.endswith("[]")
        node = (node.get("properties") or {}).get(part.removesuffix("[]"))
        if node is not None and items:
            node = node.get("items")
        if node is None:
            raise SynthlocError(f"config schema: no block {path!r}")
    return {**node, "definitions": root.get("definitions", {})}


def complete(block: dict | None, path: str) -> dict:
    """A config block (possibly partial, e.g. a test's or a bench's) with the schema's defaults filled in, validated.

    This is how code that takes one block reads its settings: the schema stays the one source of defaults,
    so no dataclass or `.get(key, default)` repeats them. Errors name the key (`trajectory.height`).
    """
    out = copy.deepcopy(block) if block is not None else {}
    errors = sorted(_validator(block_schema(path)).iter_errors(out), key=lambda e: list(e.absolute_path))
    if errors:
        raise SynthlocError(explain(errors[0], prefix=path.removesuffix("[]").split(".")))
    return out


# -- readable errors ------------------------------------------------------------------------------------------
def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _expected(e) -> str:
    """What the schema wanted, in words."""
    v, val = e.validator, e.validator_value
    words = {
        "type": lambda: f"a value of type {' or '.join(val) if isinstance(val, list) else val}",
        "enum": lambda: "one of " + ", ".join(map(repr, val)),
        "const": lambda: repr(val),
        "minimum": lambda: f"a number >= {val}",
        "maximum": lambda: f"a number <= {val}",
        "exclusiveMinimum": lambda: f"a number > {val}",
        "exclusiveMaximum": lambda: f"a number < {val}",
        "minItems": lambda: f"a list of at least {val} items",
        "maxItems": lambda: f"a list of at most {val} items",
        "pattern": lambda: f"a string matching {val}",
        "minLength": lambda: f"a string of at least {val} characters",
    }
    if v in words:
        return words[v]()
    if v in ("oneOf", "anyOf"):
        forms = [s.get("description") or s.get("type") or s.get("enum") for s in val]
        return "one of the forms: " + "; ".join(map(str, forms))
    return e.message


def _source_of(path: list, sources: list[tuple[str, dict]] | None) -> str | None:
    """The highest-precedence source that sets `path` (or the longest prefix of it)."""
    best, depth = None, -1
    for name, d in sources or []:
        node, n = d, 0
        for part in path:
            if isinstance(node, dict) and part in node:
                node, n = node[part], n + 1
            elif isinstance(node, list) and isinstance(part, int) and part < len(node):
                node, n = node[part], n + 1
            else:
                break
        if n > 0 and n >= depth:
            best, depth = name, n
    return best


def explain(e, sources: list[tuple[str, dict]] | None = None, prefix: list | None = None) -> str:
    """One line for a schema error: the key path, the value found, what was expected, and which file set it."""
    path = [*(prefix or []), *e.absolute_path]
    key = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in path).replace(".[", "[") or "(top level)"
    if e.validator == "additionalProperties":
        known = sorted(e.schema.get("properties") or {})
        extra = sorted(set(e.instance) - set(known)) if isinstance(e.instance, dict) else []
        where = f"config key {key}" if path else "config"
        msg = f"{where}: unknown key {', '.join(map(repr, extra))} (known: {', '.join(known)})"
        path = [*path, extra[0]] if extra else path
    elif e.validator == "required":
        msg = f"config key {key}: {e.message}"
    else:
        msg = f"config key {key}: got {_short(e.instance)}, expected {_expected(e)}"
    src = _source_of([p for p in path if p not in (prefix or [])], sources)
    return msg + (f" (set in {src})" if src else "")
