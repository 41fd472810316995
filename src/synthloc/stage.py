"""One stage, one entry: every workflow rule runs `main(conf, inputs, outputs, threads)` of one module.

`STAGES` names that module for each rule. `conf` is the rule's wildcards and params (without `code`, the code
hash), `inputs` and `outputs` its named files, as Snakemake gives them or as `Files` does for a caller without
Snakemake. So a rule's script is the same two lines everywhere (`synthloc.smk.stage`), the `synthloc stage` CLI
reaches every rule through the same entry, and what an entry reads (`entry_names`, found in its source) is what
the rule must provide (a test compares them with the rule files).
"""

from __future__ import annotations

import ast
import importlib
import inspect
from collections.abc import Mapping

from .utils import SynthlocError

STAGES = {  # rule -> the module whose `main` runs it
    "make_scene": "synthloc.scenes.make",
    "fuse_scene": "synthloc.fusion.stage",
    "plan_trajectory": "synthloc.trajectories",
    "render_sequence": "synthloc.render",
    "import_dataset": "synthloc.io.datasets",
    "compute_overlap": "synthloc.overlap",
    "check_overlap_accuracy": "synthloc.overlap_accuracy",
    "choose_revisit_gap": "synthloc.revisit_gap",
    "encode_frames": "synthloc.encode_frames",
    "build_shards": "synthloc.shards",
    "train_siamese": "synthloc.siamese.stage",
    "validate_siamese": "synthloc.validate_siamese",
    "train_bow": "synthloc.bow",
    "extract_descriptors": "synthloc.descriptors",
    "fit_joint_model": "synthloc.joint",
    "summarise_joint": "synthloc.joint.summary",
    "fit_joint_per_sequence": "synthloc.joint.per_sequence",
    "evaluate_place_recognition": "synthloc.evaluate",
    "plan_posenet_extrapolation": "synthloc.posenet.extrapolation",
    "encode_posenet": "synthloc.posenet.data",
    "train_posenet": "synthloc.posenet.training",
    "evaluate_posenet": "synthloc.posenet.evaluation",
    "score_posenet_set": "synthloc.posenet.score",
    "summarise_posenet": "synthloc.posenet.summary",
    "import_scan": "synthloc.scan.source",
    "relocalise_scan": "synthloc.scan.run",
    "finetune_scan_net": "synthloc.scan.finetune",
    "plot_scan": "synthloc.scan.figures",
    "preview_sequences": "synthloc.previews",
    "plot_descriptor_distances": "synthloc.distance_figures",
    "write_report": "synthloc.report",
}
NOT_CONF = ("code",)  # params that only make Snakemake rerun a rule


class Files(dict):
    """Named files as a stage entry reads them: `files.name`, `files["name"]`, `files.get("name")`, `keys()` (what
    Snakemake's input and output objects offer), from a plain mapping of name -> path or list of paths."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise SynthlocError(f"stage: no file named {name!r} (given: {', '.join(self) or 'none'})") from None


def module_of(rule: str) -> str:
    if rule not in STAGES:
        raise SynthlocError(f"stage: no rule {rule!r} (rules: {', '.join(sorted(STAGES))})")
    return STAGES[rule]


def entry(rule: str):
    """The `main` of the rule's module (imported)."""
    fn = getattr(importlib.import_module(module_of(rule)), "main", None)
    if fn is None:
        raise SynthlocError(f"stage: {module_of(rule)} has no main (the entry of rule {rule})")
    return fn


def conf_of(wildcards: Mapping, params: Mapping) -> dict:
    """A rule's `conf`: its wildcards and params (without `code`); a param may not shadow a wildcard."""
    w = dict(wildcards.items()) if hasattr(wildcards, "items") else dict(wildcards)
    p = {k: v for k, v in (params.items() if hasattr(params, "items") else dict(params).items()) if k not in NOT_CONF}
    clash = sorted(set(w) & set(p))
    if clash:
        raise SynthlocError(f"stage: params {clash} shadow wildcards of the same names")
    return {**w, **p}


def run(rule: str, conf: Mapping, inputs, outputs, threads: int = 1):
    """Run the rule's entry: `main(conf, inputs, outputs, threads)`."""
    inputs = inputs if not isinstance(inputs, dict) or isinstance(inputs, Files) else Files(inputs)
    outputs = outputs if not isinstance(outputs, dict) or isinstance(outputs, Files) else Files(outputs)
    return entry(rule)(dict(conf), inputs, outputs, int(threads))


def entry_names(rule: str) -> dict[str, set[str]]:
    """The names the rule's entry reads, found in its source: {"inputs": ..., "outputs": ..., "conf": ...} from
    `inputs.x`, `inputs["x"]`, `inputs.get("x")`, `"x" in inputs.keys()` (and the same for outputs and conf), also
    inside a package function the entry hands `conf`, `inputs` or `outputs` to (a helper shared by several entries,
    e.g. `joint.bootstrap_settings`), under that function's own parameter names."""
    roles = {"inputs": set(), "outputs": set(), "conf": set()}
    _read_names(entry(rule), {r: r for r in roles}, roles, set())
    return roles


def _callee(fn, node):
    """The package function a call node names (`f(...)` or `module.f(...)` as `fn`'s module sees them), or None."""
    g = fn.__globals__
    target = None
    if isinstance(node.func, ast.Name):
        target = g.get(node.func.id)
    elif isinstance(node.func, ast.Attribute) and isinstance(node.func.value, ast.Name):
        target = getattr(g.get(node.func.value.id), node.func.attr, None)
    if inspect.isfunction(target) and (target.__module__ or "").startswith("synthloc"):
        return target
    return None


def _read_names(fn, names: dict[str, str], roles: dict[str, set[str]], seen: set) -> None:
    """Add to `roles` what `fn` reads through its parameters `names` (parameter -> role), following helpers."""
    if fn in seen:
        return
    seen.add(fn)
    tree = ast.parse(inspect.getsource(fn).lstrip())

    def role(node) -> str | None:
        return names.get(node.id) if isinstance(node, ast.Name) else None

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and role(node.value) and node.attr not in ("get", "keys", "items"):
            roles[role(node.value)].add(node.attr)
        elif isinstance(node, ast.Subscript) and role(node.value):
            if isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str):
                roles[role(node.value)].add(node.slice.value)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and role(node.func.value):
            if node.func.attr == "get" and node.args and isinstance(node.args[0], ast.Constant):
                roles[role(node.func.value)].add(node.args[0].value)
        elif isinstance(node, ast.Compare) and isinstance(node.left, ast.Constant) and isinstance(node.left.value, str):
            for comp in node.comparators:
                if isinstance(comp, ast.Call) and isinstance(comp.func, ast.Attribute) and role(comp.func.value):
                    roles[role(comp.func.value)].add(node.left.value)
        if isinstance(node, ast.Call) and any(role(a) for a in node.args):
            callee = _callee(fn, node)
            if callee is not None:
                params = list(inspect.signature(callee).parameters)
                passed = {params[k]: role(a) for k, a in enumerate(node.args) if role(a) and k < len(params)}
                _read_names(callee, passed, roles, seen)
