"""Configuration: reading, schema validation with defaults, the cross-key checks, and the config's digest.

The schema (`config/schema/config.schema.yaml`) is the one source of every default; `validate` fills them in.
What the workflow derives from a validated config lives in `synthloc.plan.Plan` (re-exported here).
"""

from __future__ import annotations

import copy
import hashlib
import json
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
        e = errors[0]
        key = ".".join([path, *(str(p) for p in e.absolute_path)])
        raise SynthlocError(f"config key {key}: {e.message}")
    return out


def validate(config: dict, schema_path: Path = SCHEMA) -> dict:
    """Validate `config` in place against the schema (filling defaults) and the cross-key rules; return it."""
    errors = sorted(_validator(_schema(schema_path)).iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        key = ".".join(str(p) for p in e.absolute_path) or "(top level)"
        raise SynthlocError(f"config key {key}: {e.message}")
    Plan(config)  # cross-key checks
    return config


def load(path: str | Path, overlays: tuple = ()) -> dict:
    """Read a YAML config (and overlays, later ones winning key by key) and validate it."""
    cfg: dict = {}
    for p in (path, *overlays):
        try:
            d = yaml.safe_load(Path(p).read_text()) or {}
        except (OSError, yaml.YAMLError) as e:
            raise SynthlocError(f"{p}: cannot read config ({e})") from None
        cfg = _merge(cfg, d)
    return validate(cfg)


def _merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def digest(config: dict) -> str:
    """A short SHA-256 of the (validated) config, for provenance."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]
