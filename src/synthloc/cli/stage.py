"""`synthloc stage RULE`: any rule of the workflow on your own files, through the entry the workflow itself runs.

Every rule's script calls `main(conf, inputs, outputs, threads)` of its module (`synthloc.stage.STAGES`); this
command calls the same function, so a stage run here writes what the rule writes. The names an entry reads are
found in its source (`stage.entry_names`) and shown by `synthloc stage RULE --describe`; they are the rule's input,
output, wildcard and param names in workflow/rules/. A conf name that is a key of the config (`seed`, `checks`,
`eval`, `siamese`, ...) comes from `--config FILE...` when given, else from the schema's defaults; the rest (the
sequence lists and wildcards the workflow plans) are given with `--set NAME=YAML`.

    synthloc stage --list
    synthloc stage compute_overlap --describe
    synthloc stage compute_overlap --input seq=my_tum_folder --output overlap=o/overlap.npy \\
        --output pairs=o/pairs.parquet --output plot=o/overlap.png --set dataset=mine --set sequence=s1 \\
        --set method=fast --set stride=4 --set max_depth=8 --set eps=0.075 --set voxel_fraction=0.5
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

import yaml

from ..utils import SynthlocError, check_writable


def _pair(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name, value


def register(sub) -> None:
    p = sub.add_parser(
        "stage",
        help="any workflow rule on your own files (the entry its script runs)",
        description=__doc__.split("\n\n")[0],
        epilog="\n\n".join(__doc__.split("\n\n")[1:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("rule", nargs="?", help="the rule (see --list)")
    p.add_argument("--list", action="store_true", help="list the rules and the modules that run them")
    p.add_argument("--describe", action="store_true", help="show what the rule's entry reads, and exit")
    p.add_argument("--input", "-i", action="append", type=_pair, default=[], metavar="NAME=PATH[,PATH...]")
    p.add_argument("--output", "-o", action="append", type=_pair, default=[], metavar="NAME=PATH[,PATH...]")
    p.add_argument("--set", action="append", type=_pair, default=[], metavar="NAME=YAML", help="a conf value")
    p.add_argument(
        "--config",
        type=Path,
        nargs="+",
        metavar="FILE",
        help="config YAMLs merged in order and validated, as the workflow's (config/config.yaml, then overlays): conf "
        "names that are config keys come from them",
    )
    p.add_argument("--threads", type=int, default=1)
    p.set_defaults(run=run, out=None)


def _paths(value: str):
    parts = [v for v in value.split(",") if v]
    return parts[0] if len(parts) == 1 else parts


def config_values(paths: list[Path] | None) -> dict:
    """The config's top-level keys with the schema's defaults filled: from `paths` merged (validated), else the
    schema's defaults."""
    from .. import config as slconfig
    from ..schema import SCHEMA, _schema, complete

    if paths:
        return slconfig.load(paths[0], tuple(paths[1:]))
    out = {}
    for key, node in (_schema(SCHEMA).get("properties") or {}).items():
        if "default" in node:
            out[key] = node["default"]
        elif node.get("type") == "object":
            try:
                out[key] = complete({}, key)
            except SynthlocError:  # a block with required keys has no default as a whole
                pass
    return out


def describe(rule: str) -> str:
    from .. import stage

    names = stage.entry_names(rule)
    fn = stage.entry(rule)
    doc = inspect.getdoc(fn) or ""
    known = config_values(None)
    lines = [f"rule {rule}: {stage.STAGES[rule]}.main", "", doc, ""]
    for role in ("inputs", "outputs", "conf"):
        shown = []
        for n in sorted(names[role]):
            shown.append(f"{n} (default from the config)" if role == "conf" and n in known else n)
        lines.append(f"{role}: {', '.join(shown) or '-'}")
    return "\n".join(lines)


def run(args) -> None:
    from .. import stage

    if args.list:
        width = max(map(len, stage.STAGES))
        print("\n".join(f"{r:<{width}}  {m}" for r, m in sorted(stage.STAGES.items())))
        return
    if not args.rule:
        raise SynthlocError("stage: name a rule (synthloc stage --list shows them)")
    stage.module_of(args.rule)
    if args.describe:
        print(describe(args.rule))
        return
    names = stage.entry_names(args.rule)
    inputs = {k: _paths(v) for k, v in args.input}
    outputs = {k: _paths(v) for k, v in args.output}
    given = {}
    for k, v in args.set:
        try:
            given[k] = yaml.safe_load(v)
        except yaml.YAMLError as e:
            raise SynthlocError(f"stage: --set {k}: not a YAML value ({str(e).splitlines()[0]})") from None
    known = config_values(args.config)
    conf = {k: known[k] for k in names["conf"] if k in known} | given
    for role, have in (("inputs", inputs), ("outputs", outputs), ("conf", conf)):
        unknown = sorted(set(have) - names[role])
        if unknown:
            raise SynthlocError(f"stage {args.rule}: {role} {unknown} are not read by its entry (see --describe)")
    missing = sorted((names["outputs"] - set(outputs)) | (names["conf"] - set(conf)))
    if missing:
        raise SynthlocError(f"stage {args.rule}: give {', '.join(missing)} (see --describe)")
    for paths in outputs.values():
        for p in [paths] if isinstance(paths, str) else paths:
            check_writable(Path(p).parent)  # before any work: the folder (or the ancestor it is made in)
            Path(p).parent.mkdir(parents=True, exist_ok=True)
    stage.run(args.rule, conf, stage.Files(inputs), stage.Files(outputs), args.threads)
