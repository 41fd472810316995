"""Configuration: reading, schema validation with defaults, the cross-key checks, and the config's digest.

The schema (`config/schema/config.schema.yaml`) is the one source of every default; `validate` fills them in.
What the workflow derives from a validated config lives in `synthloc.plan.Plan` (re-exported here).
"""

from __future__ import annotations

import copy
import hashlib
import json
import sys
from functools import lru_cache
from pathlib import Path

import yaml

from .plan import ROLES, Plan, SeqKey  # noqa: F401  (re-exported: config.Plan is the plan's old home)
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


def validate(config: dict, schema_path: Path = SCHEMA, sources: list[tuple[str, dict]] | None = None) -> dict:
    """Validate `config` in place against the schema (filling defaults) and the cross-key rules; return it.

    `sources` are the (name, mapping) pairs the config was merged from, lowest precedence first (the embedded
    config.yaml, each --configfile, --config): an error then names the one that set the offending key.
    """
    errors = sorted(_validator(_schema(schema_path)).iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        raise SynthlocError(explain(errors[0], sources=sources))
    Plan(config)  # cross-key checks
    return config


def read_file(path: str | Path) -> dict:
    """A YAML config file as a mapping, with an error naming the file and line (plain YAML only: no tags)."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise SynthlocError(f"{path}: cannot read config ({e.strerror})") from None
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        what = getattr(e, "problem", None) or str(e).splitlines()[0]
        if "could not determine a constructor" in str(e):
            what = f"{what.strip()}: YAML tags (!! or !) are not allowed in a config, only plain values"
        raise SynthlocError(f"{path}{where}: not a valid YAML config ({what})") from None
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise SynthlocError(f"{path}: a config file must be a mapping of keys, got a {type(d).__name__}")
    return d


def load(path: str | Path, overlays: tuple = ()) -> dict:
    """Read a YAML config (and overlays, later ones winning key by key) and validate it."""
    cfg: dict = {}
    sources = []
    for p in (path, *overlays):
        d = read_file(p)
        sources.append((str(p), d))
        cfg = _merge(cfg, d)
    return validate(cfg, sources=sources)


def workflow_sources(default: str | Path, settings) -> list[tuple[str, dict]]:
    """The sources of a Snakemake run's config, lowest precedence first: the embedded default (unless
    --replace-workflow-config), each --configfile, then --config (`settings` is `workflow.config_settings`)."""
    out = [] if getattr(settings, "replace_workflow_config", False) else [(str(default), read_file(default))]
    out += [(str(f), read_file(f)) for f in getattr(settings, "configfiles", ())]
    if getattr(settings, "config", None):
        out.append(("--config", dict(settings.config)))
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


def main(argv: list[str] | None = None) -> int:
    """`python -m synthloc.config check [FILE ...]`: validate the embedded config with the overlays given."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m synthloc.config", description=main.__doc__)
    ap.add_argument("command", choices=["check"])
    ap.add_argument("overlays", nargs="*", help="overlay configs, later ones winning key by key (as --configfile)")
    ap.add_argument("--base", default=str(SCHEMA.parents[1] / "config.yaml"), help="the embedded default config")
    args = ap.parse_args(argv)
    try:
        cfg = load(args.base, tuple(args.overlays))
    except SynthlocError as e:
        print(f"synthloc: invalid configuration: {e}", file=sys.stderr)
        return 1
    print(f"valid: {args.base} + {len(args.overlays)} overlay(s); config digest {digest(cfg)}")
    return 0


def _merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def digest(config: dict) -> str:
    """A short SHA-256 of the (validated) config, for provenance."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


if __name__ == "__main__":
    sys.exit(main())
