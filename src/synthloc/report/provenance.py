"""Report section 8: provenance (git commit, config digest, device, precision, seeds, package versions, wall times).

The precision line (`precision_used`) reports what the networks' forward passes ran in (`synthloc.precision`),
read from the stages' records: each Siamese net's timing.json, the descriptors' meta.yaml and each PoseNet
input's metrics.json; a stage that did not record it shows "not recorded".

The wall-time table reads Snakemake's benchmark TSVs and groups rules by stage (`STAGE_OF_RULE`; a test keeps it
complete against workflow/rules/).
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata as md
import logging
import os
import platform
import subprocess
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from .common import Doc, Inputs, md_table, nth, read_json, read_yaml

log = logging.getLogger("synthloc.report")

STAGE_OF_RULE = {
    "make_scene": "scenes",
    "fuse_scene": "fusion",
    "plan_trajectory": "trajectories",
    "render_sequence": "render",
    "import_dataset": "datasets",
    "compute_overlap": "overlap",
    "check_overlap_accuracy": "overlap",
    "choose_revisit_gap": "revisit gap",
    "encode_frames": "shards",
    "build_shards": "shards",
    "train_siamese": "siamese",
    "validate_siamese": "siamese",
    "train_bow": "descriptors",
    "extract_descriptors": "descriptors",
    "fit_joint_model": "joint",
    "summarise_joint": "joint",
    "fit_joint_per_sequence": "joint",
    "evaluate_place_recognition": "evaluate",
    "plan_posenet_extrapolation": "posenet",
    "encode_posenet": "posenet",
    "train_posenet": "posenet",
    "evaluate_posenet": "posenet",
    "score_posenet_set": "posenet",
    "summarise_posenet": "posenet",
    "import_scan": "scan",
    "relocalise_scan": "scan",
    "finetune_scan_net": "scan",
    "plot_scan": "scan",
    "preview_sequences": "report",
    "plot_descriptor_distances": "report",
    "write_report": "report",
}
PACKAGES = (
    "numpy",
    "scipy",
    "pandas",
    "statsmodels",
    "scikit-learn",
    "matplotlib",
    "torch",
    "snakemake",
    "trimesh",
    "embreex",
    "scikit-image",
    "opencv-python-headless",
    "pillow",
    "pyarrow",
    "pyyaml",
)


# -- provenance ----------------------------------------------------------------------------------------------------
def git_info(root: str | Path) -> dict:
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return {"commit": "unknown (not a git checkout)", "dirty": None}
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip() != ""
        return {"commit": head.stdout.strip(), "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown (git not available)", "dirty": None}


def package_versions(names: Sequence[str] = PACKAGES) -> dict:
    out = {"python": platform.python_version()}
    for n in ("synthloc", *names):
        try:
            out[n] = md.version(n)
        except md.PackageNotFoundError:
            out[n] = "not installed"
    return out


def device_info(config: dict) -> str:
    want = config["device"]
    try:
        import torch
    except ImportError:
        return f"{want} (torch not importable in the report's environment)"
    if torch.cuda.is_available():
        name = torch.cuda.get_device_name(0)
        return f"{want} -> cuda ({name})" if want in ("auto", "cuda") or want.startswith("cuda") else want
    return f"{want} -> cpu ({os.cpu_count()} cores, {platform.processor() or platform.machine()})"


def wall_times(bench_dir: str | Path) -> pd.DataFrame:
    """Per rule: jobs, total and longest wall seconds from Snakemake's benchmark TSVs (column `s`)."""
    rows = []
    root = Path(bench_dir)
    if not root.exists():
        return pd.DataFrame(columns=["stage", "rule", "jobs", "total_s", "max_s"])
    for f in sorted(root.rglob("*.tsv")):
        rule = f.relative_to(root).parts[0]
        try:
            t = pd.read_csv(f, sep="\t")
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
            log.warning("%s: unreadable benchmark file, skipped", f)
            continue
        if "s" not in t or t.empty:
            continue
        rows.append((rule, float(t["s"].mean())))
    if not rows:
        return pd.DataFrame(columns=["stage", "rule", "jobs", "total_s", "max_s"])
    df = pd.DataFrame(rows, columns=["rule", "s"])
    g = df.groupby("rule", sort=False)["s"].agg(jobs="size", total_s="sum", max_s="max").reset_index()
    g.insert(0, "stage", [STAGE_OF_RULE.get(r, r) for r in g["rule"]])
    order = list(dict.fromkeys(STAGE_OF_RULE.values()))
    g["_o"] = [order.index(s) if s in order else 99 for s in g["stage"]]
    return g.sort_values(["_o", "rule"]).drop(columns="_o").reset_index(drop=True)


def _grouped(used: dict, everyone: str | None = None) -> str:
    """{"depth": "bf16", "rgb": "bf16"} -> "depth, rgb: bf16" (or just "bf16" when `everyone` is given and all
    agree); several policies are listed one by one."""
    by: dict[str, list[str]] = {}
    for who, label in used.items():
        by.setdefault(label, []).append(who)
    if everyone is not None and len(by) == 1:
        return next(iter(by))
    return "; ".join(f"{', '.join(who)}: {label}" for label, who in by.items())


def precision_used(inp: Inputs, config: dict) -> str | None:
    """One line on the precision the networks ran in (Siamese training, descriptors, PoseNet training and
    inference) and the config keys that chose it, or None when no network ran."""
    parts = []
    nets = {
        net: read_json(nth(inp.siamese_timings, k)).get("precision", "not recorded") for k, net in enumerate(inp.nets)
    }
    if nets:
        sc = config["siamese"]
        parts.append(
            f"Siamese training {_grouped(nets)} (`siamese.precision: {sc['precision']}`, "
            f"`channels_last: {sc['channels_last']}`)"
        )
    desc = {}
    for path in inp.meta:
        for m, info in (read_yaml(path).get("methods") or {}).items():
            if isinstance(info, dict) and "modality" in info:  # the Siamese nets' descriptors
                desc.setdefault(m, info.get("precision", "not recorded"))
    if desc:
        parts.append(f"descriptors {_grouped(desc)}")
    train, infer = {}, {}
    for table in inp.posenet_tables:  # each room's input folders: <input>/<test set>/metrics.json, whose "input"
        room = Path(table).parent  # names the input
        for path in sorted(room.glob("*/*/metrics.json")):
            m = read_json(path)
            rec, kind = m.get("precision"), m.get("input")
            if m.get("method") == "PoseNet" and kind and isinstance(rec, dict):
                train.setdefault(kind, rec.get("training", "not recorded"))
                infer.setdefault(kind, rec.get("inference", "not recorded"))
    if train:
        pc = config["posenet"]
        parts.append(
            f"PoseNet training {_grouped(train, 'all inputs')}, inference {_grouped(infer, 'all inputs')} "
            f"(`posenet.precision: {pc['precision']}`, `channels_last: {pc['channels_last']}`)"
        )
    if not parts:
        return None
    why = sorted({read_json(p).get("precision_reason") for p in inp.siamese_timings} - {None})
    return "; ".join(parts) + (f"; why (Siamese): {'; '.join(why)}" if why else "")


def section_provenance(
    doc: Doc, config: dict, digest: str, root: str, bench_dir: str, seeds: dict, precision: str | None = None
) -> None:
    """Section 8; `precision`: the `precision_used` line (left out when None)."""
    doc.h(2, "8. Provenance")
    g = git_info(root)
    dirty = {True: " (with uncommitted changes)", False: "", None: ""}[g["dirty"]]
    doc.add(
        f"- git commit: `{g['commit']}`{dirty}",
        f"- config digest: `{digest}` (synthloc.config.digest of the validated config)",
        f"- written: {_dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')} on "
        f"{platform.node() or 'unknown host'} ({platform.system()} {platform.release()})",
        f"- device: {device_info(config)}",
        *([f"- precision (`synthloc.precision`): {precision}"] if precision else []),
        f"- seeds: master seed {config['seed']}; " + "; ".join(f"{k}: {v}" for k, v in seeds.items()),
        "",
    )
    v = package_versions()
    doc.add("Package versions:", "")
    doc.add(*md_table(pd.DataFrame([{"package": k, "version": x} for k, x in v.items()])))
    wt = wall_times(bench_dir)
    doc.add("", f"Wall time per rule (from `{doc.rel(bench_dir)}/`; jobs of one rule may have run in parallel):", "")
    if wt.empty:
        doc.add("(no benchmark files found)")
    else:
        total = pd.DataFrame(
            [
                {
                    "stage": "all",
                    "rule": "(sum)",
                    "jobs": int(wt["jobs"].sum()),
                    "total_s": wt["total_s"].sum(),
                    "max_s": wt["max_s"].max(),
                }
            ]
        )
        doc.add(*md_table(pd.concat([wt, total], ignore_index=True), nd=1))


def seeds_used(config: dict) -> dict:
    return {
        "scenes": "stable_seed(seed, 'scene', name) unless set per scene",
        "joint bootstrap b": "stable_seed(seed, 'joint', 'bootstrap', b)",
        "best-F1 interval": "stable_seed(seed, 'eval', 'bootstrap', sequence, method)",
    }
