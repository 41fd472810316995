"""Command-line options read from the config schema, so that every stage's options have the workflow's defaults.

`add_block(parser, "overlap")` adds one option per key of a config block (`--eps`, `--max-depth`, ...) whose type,
choices, help and shown default come from `config/schema/config.schema.yaml`; nothing here repeats a default.
Options left out stay unset, and `read_block(args, "overlap")` fills them from the schema (`schema.complete`),
validating the given ones: an out-of-range value is a one-line error naming the option and its config key.
Values the schema types as lists, mappings or nullable numbers are read as YAML (`--recall-at "[1, 5]"`,
`--block-s null`, `--camera fr1`).
"""

from __future__ import annotations

import argparse
import os

import yaml

from ..schema import block_schema, complete
from ..utils import SynthlocError

SCALARS = {"integer": int, "number": float, "string": str}


def _dest(block: str, key: str, prefix: str) -> str:
    """The argparse destination of a block key: unique across blocks and prefixes."""
    return f"{block.replace('.', '_').replace('[]', '')}__{prefix.replace('-', '_')}{key}"


def _flag(key: str, prefix: str) -> str:
    """The option of a block key: `--<prefix><key with dashes>`."""
    return f"--{prefix}{key.replace('_', '-')}"


def _yaml_value(text: str):
    """A YAML scalar, list or mapping given on the command line."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise argparse.ArgumentTypeError(f"not a YAML value: {text!r} ({str(e).splitlines()[0]})") from None


def _nullable(cast):
    """A converter for a schema type [T, "null"]: `null` (or `none`) is None, anything else `cast`."""

    def convert(text: str):
        if text.lower() in ("null", "none"):
            return None
        try:
            return cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {cast.__name__} or null, got {text!r}") from None

    convert.__name__ = f"{cast.__name__} or null"
    return convert


def _scalar_type(kind):
    """The converter of a schema type (a name or a [T, "null"] list), or None when the value is read as YAML."""
    if isinstance(kind, str):
        return SCALARS.get(kind)
    if isinstance(kind, list) and len(kind) == 2 and "null" in kind:
        other = next(k for k in kind if k != "null")
        return _nullable(SCALARS[other]) if other in SCALARS else None
    return None


def schema_default(path: str):
    """The schema's default of a top-level scalar key (`seed`, `device`)."""
    return block_schema(path).get("default")


def _help(sub: dict, default, extra: str = "", own: bool = False) -> str:
    """A key's help: its schema description and the default (the schema's, or the command's `own`)."""
    text = " ".join(str(sub.get("description", "")).split()).replace("%", "%%")
    shown = "none" if default is None else (default if not isinstance(default, str) else default)
    if own:
        return f"{text}{extra} (default here: {shown}; the config key's default is {sub.get('default')})".strip()
    return f"{text}{extra} (default: {shown})".strip()


def add_block(
    parser: argparse.ArgumentParser,
    block: str,
    keys: list[str] | None = None,
    prefix: str = "",
    title: str | None = None,
    defaults: dict | None = None,
) -> None:
    """Add `--<prefix><key>` for each key of the config block `block` (all keys, or `keys` in that order).

    `defaults`: the command's own default of a key where it must differ from the workflow's (the schema's), e.g.
    `import` keeps every frame of a user's folder (stride 1) while a `datasets:` entry's stride is 10; its help
    shows both. Such a value counts as given (validated like one)."""
    defaults = defaults or {}
    props = block_schema(block).get("properties") or {}
    unknown = sorted((set(keys or []) | set(defaults)) - set(props))
    if unknown:
        raise SynthlocError(f"config schema: block {block!r} has no key {', '.join(unknown)}")
    group = parser.add_argument_group(title or f"{block} settings (config block `{block.removesuffix('[]')}`)")
    for key in keys or sorted(props):
        sub = props[key]
        dest, flag, default = _dest(block, key, prefix), _flag(key, prefix), sub.get("default")
        kind = sub.get("type")
        if key in defaults:
            group.add_argument(
                flag,
                dest=dest,
                type=_scalar_type(kind) or _yaml_value,
                metavar=key.upper(),
                default=defaults[key],
                help=_help(sub, defaults[key], own=True),
            )
            continue
        if "enum" in sub and kind in (None, "string"):
            group.add_argument(
                flag, dest=dest, choices=sub["enum"], default=argparse.SUPPRESS, help=_help(sub, default)
            )
        elif kind == "boolean":
            group.add_argument(
                flag,
                dest=dest,
                action=argparse.BooleanOptionalAction,
                default=argparse.SUPPRESS,
                help=_help(sub, default),
            )
        elif _scalar_type(kind) is not None:
            group.add_argument(
                flag,
                dest=dest,
                type=_scalar_type(kind),
                metavar=key.upper(),
                default=argparse.SUPPRESS,
                help=_help(sub, default),
            )
        else:
            group.add_argument(
                flag,
                dest=dest,
                type=_yaml_value,
                metavar=key.upper(),
                default=argparse.SUPPRESS,
                help=_help(sub, default, " [YAML value]"),
            )


def given(args: argparse.Namespace, block: str, prefix: str = "") -> dict:
    """The keys of `block` given on the command line (without the schema's defaults)."""
    head = _dest(block, "", prefix)
    return {k[len(head) :]: v for k, v in vars(args).items() if k.startswith(head)}


def read_block(args: argparse.Namespace, block: str, prefix: str = "", base: dict | None = None) -> dict:
    """The config block `block`: `base` with the options given on top, the schema's defaults filled in, validated.

    An invalid value is a `SynthlocError` naming the option (`--eps`) and its config key (`overlap.eps`)."""
    values = {**(base or {}), **given(args, block, prefix)}
    try:
        return complete(values, block)
    except SynthlocError as e:
        msg = str(e)
        name = block.removesuffix("[]")
        for key in sorted(values, key=len, reverse=True):
            ck = f"config key {name}.{key}"
            if ck in msg:
                msg = msg.replace(ck, f"{_flag(key, prefix)} (config key {name}.{key})", 1)
                break
        raise SynthlocError(msg) from None


def add_common(parser: argparse.ArgumentParser, device: bool = False, seed: bool = False) -> None:
    """--threads (and --device, --seed with the schema's defaults) for a stage's subcommand."""
    g = parser.add_argument_group("run settings")
    g.add_argument(
        "--threads",
        type=int,
        default=os.cpu_count() or 1,
        help="worker threads (default: the machine's cores, %(default)s)",
    )
    if device:
        g.add_argument(
            "--device",
            default=schema_default("device"),
            help="torch device: auto, cpu, cuda[:N] (default: %(default)s)",
        )
    if seed:
        g.add_argument(
            "--seed",
            type=int,
            default=schema_default("seed"),
            help="master seed of every random choice (default: %(default)s)",
        )
