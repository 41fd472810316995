"""Configuration: reading, schema validation with defaults, the cross-key checks, and the config's digest.

The schema (`config/schema/config.schema.yaml`) is the one source of every default; `validate` fills them in.
What the workflow derives from a validated config lives in `synthloc.plan.Plan` (re-exported here).
"""

from __future__ import annotations

import copy
import hashlib
import json
import sys
from pathlib import Path

import yaml

from .plan import Plan
from .schema import SCHEMA, _schema, _validator, block_schema, complete, explain  # noqa: F401  (re-exported)
from .siamese.settings import Settings
from .utils import SynthlocError


def validate(config: dict, schema_path: Path = SCHEMA, sources: list[tuple[str, dict]] | None = None) -> dict:
    """Validate `config` in place against the schema (filling defaults) and the cross-key rules; return it.

    `sources` are the (name, mapping) pairs the config was merged from, lowest precedence first (the embedded
    config.yaml, each --configfile, --config): an error then names the one that set the offending key.
    """
    errors = sorted(_validator(_schema(schema_path)).iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        raise SynthlocError(explain(errors[0], sources=sources))
    Plan(config)  # cross-key checks
    Settings.from_config({k: v for k, v in (config.get("siamese") or {}).items()})  # siamese.init vs backbone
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
