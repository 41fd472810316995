"""One-off ablation studies: run the workflow once per variant of a config and compare each variant with a
reference on the same frames, with the evaluation's own block bootstrap.

A study file (config/study_depth.yaml) names a base config, a reference variant and the variants, each a set of
dotted config keys (`shards.hard_negative_share: 0.0`). `run` builds each variant in its own working folder
(`<workdir>/<variant>`), which starts as a copy of the reference's so that Snakemake reruns only what the changed
keys touch; `table` compares every variant with the reference (or with the variant its `compare_to` names, e.g.
a second seed against the first): the validation AUC of the depth net (trained and at its seeded init) and, per
calibration and evaluation sequence, the revisit-protocol best F1 and AP of the Depth descriptor and of each
joint MM model, as paired differences variant minus that run whose interval comes from one set of moving-block
frame replicates shared by both (the seed and blocks `evaluate` uses); `judge` sets an effect's differences
beside a seed spread's. The table goes to CSV and Markdown with the command, commit and date that made it.

    python -m synthloc.study run config/study_depth.yaml --cores 2 [--only a,b]
    python -m synthloc.study table config/study_depth.yaml --out docs/study_depth
    python -m synthloc.study check config/study_training.yaml   # every variant's config, validated, nothing run

A study file may restrict the compared sequences to some roles (`roles: [calibration]`: a study that chooses a
default must not look at the evaluation sequences).
"""

from __future__ import annotations

import argparse
import copy
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from .contracts import descriptors as descriptor_files
from .contracts import overlap as overlap_file
from .contracts import revisit_gap
from .study_tables import judged, markdown
from .utils import SynthlocError, stable_seed

ROOT = Path(__file__).resolve().parents[2]
COPIED = ("results", "logs", "benchmarks", ".snakemake/metadata", ".snakemake/incomplete")
METRICS = ("best_f1", "average_precision")
ROLES = ("calibration", "evaluation")  # the roles of the sequences a study's table can compare


# -- the study file ----------------------------------------------------------------------------------------------
@dataclass
class Study:
    """A parsed study file: base configs, the reference variant, variants (name -> dotted overrides), targets."""

    path: Path
    base: list[Path]
    workdir: Path
    reference: str
    variants: dict[str, dict]
    descriptions: dict[str, str]
    targets: list[str] = field(default_factory=lambda: ["evaluate_place_recognition"])
    variant_targets: dict[str, list[str]] = field(default_factory=dict)
    compare_to: dict[str, str] = field(default_factory=dict)  # variant -> the variant it is compared with
    judge: list[dict] = field(default_factory=list)  # [{effect, noise}]: an effect's |diff| against a spread's
    notes: Path | None = None  # a hand-written reading, appended to the generated Markdown (it survives a rerun)
    roles: list[str] | None = None  # the sequence roles compared (e.g. [calibration]); None: every role evaluated

    def base_of(self, name: str) -> str:
        """The variant `name`'s differences are taken against (the reference unless it says `compare_to`)."""
        return self.compare_to.get(name, self.reference)

    def folder(self, name: str) -> Path:
        return self.workdir / name


def load_study(path: str | Path) -> Study:
    """Read and check a study file; every error names the file and the key."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read the study file ({e})") from None
    variants = raw.get("variants")
    if not isinstance(variants, dict) or not variants:
        raise SynthlocError(f"{path}: 'variants' must map variant names to {{description, set}}")
    ref = raw.get("reference")
    if ref not in variants:
        raise SynthlocError(f"{path}: reference {ref!r} is not one of the variants {sorted(variants)}")
    sets, notes, vt, against = {}, {}, {}, {}
    for name, v in variants.items():
        if not str(name).replace("_", "").isalnum():
            raise SynthlocError(f"{path}: variant name {name!r} must be letters, digits and underscores")
        v = v or {}
        s = v.get("set", {}) or {}
        if not isinstance(s, dict):
            raise SynthlocError(f"{path}: variants.{name}.set must map dotted config keys to values")
        sets[name], notes[name] = s, str(v.get("description", ""))
        if v.get("targets"):
            vt[name] = [str(t) for t in v["targets"]]
        if v.get("compare_to") is not None:
            against[name] = str(v["compare_to"])
    for name, other in against.items():
        if other not in variants or other == name:
            raise SynthlocError(f"{path}: variants.{name}.compare_to {other!r} must name another variant")
    base = [ROOT / b for b in raw.get("base", ["config/config.yaml"])]
    for b in base:
        if not b.is_file():
            raise SynthlocError(f"{path}: base config {b} does not exist")
    targets = list(raw.get("targets", ["evaluate_place_recognition"]))
    judge = []
    for k, j in enumerate(raw.get("judge", []) or []):
        if not isinstance(j, dict) or j.get("effect") not in variants or j.get("noise") not in variants:
            raise SynthlocError(f"{path}: judge[{k}] must name two variants as {{effect: A, noise: B}}")
        judge.append({"effect": str(j["effect"]), "noise": str(j["noise"])})
    workdir = ROOT / raw.get("workdir", "study/depth")
    reading = ROOT / raw["notes"] if raw.get("notes") else None
    if reading is not None and not reading.is_file():
        raise SynthlocError(f"{path}: notes file {reading} does not exist")
    roles = raw.get("roles")
    if roles is not None and (not isinstance(roles, list) or not all(r in ROLES for r in roles) or not roles):
        raise SynthlocError(f"{path}: roles must be a non-empty list of {', '.join(ROLES)} (got {roles!r})")
    return Study(path, base, workdir, ref, sets, notes, targets, vt, against, judge, reading, roles)


def check_study(study: Study) -> list[str]:
    """Each variant's merged config (base configs + its overlay) validated as a run would validate it, without
    running anything: a mistyped key or a forbidden combination (siamese.init: imagenet on AlexNet) fails here,
    naming the variant, instead of minutes into a study. Returns one line per variant."""
    import tempfile

    from .config import load

    out = []
    with tempfile.TemporaryDirectory(prefix="study_check_") as tmp:
        for name, dotted in study.variants.items():
            overlay = Path(tmp) / f"{name}.yaml"
            overlay.write_text(yaml.safe_dump(nested(dotted), sort_keys=False))
            try:
                cfg = load(study.base[0], (*study.base[1:], overlay))
            except SynthlocError as e:
                raise SynthlocError(f"{study.path}: variant {name!r}: {e}") from None
            s = cfg["siamese"]
            out.append(
                f"{name}: ok (siamese {s['backbone']} init {s['init']}, {s['loss']} loss, {s['iterations']} "
                f"iterations, lr {s['lr']:g}; compared with {study.base_of(name) if name != study.reference else '-'})"
            )
    return out


def nested(dotted: dict) -> dict:
    """{'a.b': 1, 'a.c': 2} -> {'a': {'b': 1, 'c': 2}}: a Snakemake config overlay."""
    out: dict = {}
    for key, value in dotted.items():
        node = out
        *parents, leaf = str(key).split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SynthlocError(f"study: key {key!r} sets inside {p!r}, which another key sets to a value")
        node[leaf] = copy.deepcopy(value)
    return out


# -- running -----------------------------------------------------------------------------------------------------
def seed_folder(src: Path, dst: Path) -> None:
    """Start a variant's folder as a copy of the reference's outputs and Snakemake metadata (mtimes kept), so
    that only jobs whose inputs, params or code the variant changes rerun."""
    for name in COPIED:
        s = src / name
        if s.is_dir():
            shutil.copytree(s, dst / name, symlinks=True, dirs_exist_ok=True, copy_function=shutil.copy2)


def snakemake_command(study: Study, name: str, cores: int, extra: list[str]) -> list[str]:
    folder = study.folder(name)
    overlay = folder / "overlay.yaml"
    return [
        str(Path(sys.executable).with_name("snakemake")),
        "-s",
        str(ROOT / "Snakefile"),
        "--directory",
        str(folder),
        "--cores",
        str(cores),
        *extra,
        *study.variant_targets.get(name, study.targets),
        "--configfile",  # last: it takes every argument after it
        *map(str, study.base),
        str(overlay),
    ]


def run_variant(study: Study, name: str, cores: int, extra: list[str]) -> dict:
    """Build one variant (the reference first when it is missing); return its run record."""
    folder = study.folder(name)
    folder.mkdir(parents=True, exist_ok=True)
    ref = study.folder(study.reference)
    if name != study.reference and not (folder / "results").exists():
        if not (ref / "study_run.json").exists():
            raise SynthlocError(f"study: run the reference {study.reference!r} before {name!r}")
        seed_folder(ref, folder)
    (folder / "overlay.yaml").write_text(yaml.safe_dump(nested(study.variants[name]), sort_keys=True))
    cmd = snakemake_command(study, name, cores, extra)
    prov = provenance()  # the code the run starts from (a commit made while it runs is not its code)
    t0 = time.time()
    with open(folder / "snakemake.log", "w") as logf:
        rc = subprocess.run(cmd, stdout=logf, stderr=subprocess.STDOUT).returncode
    wall = time.time() - t0
    if rc != 0:
        raise SynthlocError(f"study: variant {name!r} failed (exit {rc}); see {folder / 'snakemake.log'}")
    record = {"variant": name, "set": study.variants[name], "wall_s": round(wall, 1), "cores": cores}
    record.update(prov)
    (folder / "study_run.json").write_text(json.dumps(record, indent=1, default=str))
    return record


def provenance() -> dict:
    """The commit (with a -dirty mark) and UTC date a study result comes from."""
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "src", "workflow", "config"],
            capture_output=True,
            text=True,
        )
        commit = rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except OSError:
        commit = "unknown"
    return {"commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


# -- comparing ---------------------------------------------------------------------------------------------------
def val_auc(folder: Path, net: str = "depth") -> dict:
    """Validation AUC of a trained Siamese net: at its seeded init (iteration 0), the last and the best logged."""
    log = folder / "results" / "models" / "siamese" / net / "train_log.csv"
    try:
        t = pd.read_csv(log)
    except (OSError, pd.errors.ParserError) as e:
        raise SynthlocError(f"{log}: cannot read the training log ({e})") from None
    v = t.dropna(subset=["val_auc"])
    return {
        "val_auc_init": float(v["val_auc"].iloc[0]),
        "val_auc_final": float(v["val_auc"].iloc[-1]),
        "val_auc_best": float(v["val_auc"].max()),
    }


def job_seconds(folder: Path) -> float:
    """The sum of every job's wall time in a run's benchmarks/ (a variant's folder holds the reference's files for
    the jobs it did not rerun): what the whole config costs on this machine, one job at a time."""
    total = 0.0
    for f in sorted((folder / "benchmarks").rglob("*.tsv")):
        try:
            total += float(pd.read_csv(f, sep="\t")["s"].sum())
        except (OSError, KeyError, ValueError, pd.errors.ParserError) as e:
            raise SynthlocError(f"{f}: cannot read the benchmark ({e})") from None
    return round(total, 1)


def sequences_of(folder: Path) -> pd.DataFrame:
    """(key, role, kind) of the sequences a run evaluated, from its fscores.csv."""
    f = pd.read_csv(folder / "results" / "eval" / "fscores.csv")
    return f[["key", "role", "kind"]].drop_duplicates().reset_index(drop=True)


def load_run_sequence(folder: Path, key: str, role: str, kind: str):
    from . import evaluate
    from .contracts.joint_models import INTENSITY_METHODS

    d = folder / "results" / descriptor_files.folder(key)
    return evaluate.load_sequence(
        key,
        role,
        kind,
        # Depth and the intensity files a joint model's I term may read (joint.intensity), those the run wrote
        {"Depth": d / descriptor_files.matrix_name("depth")}
        | {m: d / f"{f}.npy" for f, m in INTENSITY_METHODS.items() if (d / f"{f}.npy").exists()},
        str(folder / "results" / overlap_file.relpath(key)),
        str(d / descriptor_files.FRAMES),
    )


def models_of(folder: Path) -> dict:
    from .contracts import joint_models

    p = folder / "results" / joint_models.RELPATH
    return joint_models.read(p)["models"] if p.exists() else {}


def compare_sequence(ref_seq, var_seq, ref_models, var_models, st) -> list[dict]:
    """Paired differences variant minus reference of Depth and each joint MM model on one sequence's revisit
    pairs, on one set of block replicates."""
    from . import evaluate
    from .blockboot import FrameBootstrap
    from .pairs import pair_index
    from .protocols import pair_mask

    if ref_seq.n_frames != var_seq.n_frames or not np.allclose(ref_seq.timestamps, var_seq.timestamps):
        raise SynthlocError(f"{ref_seq.key}: the variant evaluated other frames than the reference")
    n = ref_seq.n_frames
    dt = np.median(np.diff(ref_seq.timestamps)) if n > 1 else 1.0
    boot = FrameBootstrap(
        n,
        max(1, int(round(st.block_s / dt))),
        st.n_bootstrap,
        stable_seed(st.seed, "eval", "blocks", ref_seq.key),
        ci=st.ci,
        min_blocks=st.min_blocks,
    )
    i, j = pair_index(n)
    keep = pair_mask("revisit", i, j, ref_seq.timestamps, st.gap_s)
    pi, pj = i[keep], j[keep]
    labels = ref_seq.overlap[pi, pj] >= st.positive_overlap
    methods = [evaluate.Method("Depth", "distance")]
    methods += [evaluate.Method(f"Joint-MM ({m})", "overlap", m, "MM") for m in ref_models if m in var_models]
    rows = []
    for m in methods:
        est = {}
        for tag, seq, models in (("ref", ref_seq, ref_models), ("var", var_seq, var_models)):
            sc = evaluate.similarity(seq, m, models)[pi, pj]
            est[tag] = boot.pair_metrics(sc, labels, pi, pj, t_grid=evaluate.thresholds(sc, st.thresholds))
        for metric in METRICS:
            d = boot.difference(est["var"][metric], est["ref"][metric])
            rows.append(
                {
                    "key": ref_seq.key,
                    "role": ref_seq.role,
                    "method": m.name,
                    "metric": metric,
                    "reference": est["ref"][metric].point,
                    "variant_value": est["var"][metric].point,
                    "diff": d["diff"],
                    "low": d["low"],
                    "high": d["high"],
                    "excludes_zero": bool(d["excludes_zero"] and np.isfinite(d["low"])),
                    "decided": bool(d["decided"]),
                    "interval_note": est["ref"][metric].reason,
                }
            )
    return rows


def compare(study: Study, eval_block: dict, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per-sequence paired differences, per-variant validation AUCs and wall times) of every finished variant,
    each against the variant it is compared with (the reference unless `compare_to` names another)."""
    from .protocols import EvalSettings

    ref = study.folder(study.reference)
    gap = revisit_gap.gap_s(revisit_gap.under(ref / "results"))
    st = EvalSettings.from_config(eval_block, gap, seed)
    seqs = sequences_of(ref)
    if study.roles is not None:  # e.g. a training study chooses on calibration only, never on evaluation
        seqs = seqs[seqs["role"].isin(study.roles)].reset_index(drop=True)
    loaded: dict[str, tuple[dict, dict]] = {}

    def run_of(name: str) -> tuple[dict, dict]:
        if name not in loaded:
            folder = study.folder(name)
            loaded[name] = (
                {r.key: load_run_sequence(folder, r.key, r.role, r.kind) for r in seqs.itertuples()},
                models_of(folder),
            )
        return loaded[name]

    diffs, runs = [], []
    for name in study.variants:
        folder = study.folder(name)
        if not (folder / "study_run.json").exists():
            continue
        record = json.loads((folder / "study_run.json").read_text())
        base = study.base_of(name)
        runs.append(
            {
                "variant": name,
                "description": study.descriptions[name],
                "compared_with": "" if name == study.reference else base,
                **val_auc(folder),
                "wall_s": record["wall_s"],
                "job_s": job_seconds(folder),
                "commit": record["commit"],
                "date": record["date"],
            }
        )
        if name == study.reference:
            continue
        if not (study.folder(base) / "study_run.json").exists():
            raise SynthlocError(f"study: {name!r} is compared with {base!r}, which has not run")
        base_seqs, base_models = run_of(base)
        var_seqs, var_models = run_of(name)
        for r in seqs.itertuples():
            for row in compare_sequence(base_seqs[r.key], var_seqs[r.key], base_models, var_models, st):
                diffs.append({"variant": name, "compared_with": base, **row})
    return pd.DataFrame(diffs), pd.DataFrame(runs)


def validation(study: Study, eval_block: dict, seed: int, net: str = "depth") -> pd.DataFrame:
    """Validation ROC-AUC of every finished run's trained and untrained `net` with block-bootstrap intervals,
    and paired differences against the run each variant is compared with (`validate_siamese`)."""
    from .protocols import EvalSettings
    from .validate_siamese import compare_validation, validation_distances

    ref = study.folder(study.reference)
    gap = revisit_gap.gap_s(revisit_gap.under(ref / "results"))
    st = EvalSettings.from_config(eval_block, gap, seed)
    cache: dict[str, list] = {}

    def of(name: str) -> list:
        if name not in cache:
            cache[name] = validation_distances(study.folder(name), net)
        return cache[name]

    rows = []
    for name in study.variants:
        if not (study.folder(name) / "study_run.json").exists():
            continue
        base = study.base_of(name)
        has_base = name != study.reference and (study.folder(base) / "study_run.json").exists()
        for r in compare_validation(of(base) if has_base else [], of(name), st):
            rows.append({"variant": name, "compared_with": base if has_base else "", "net": net, **r})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m synthloc.study", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="build the reference, then every variant, each in <workdir>/<variant>")
    r.add_argument("study")
    r.add_argument("--cores", type=int, default=2)
    r.add_argument("--only", default="", help="comma-separated variants to run (the reference runs if missing)")
    r.add_argument("--snakemake-args", default="", help="extra arguments passed to snakemake, quoted as one")
    c = sub.add_parser("check", help="validate every variant's merged config without running anything")
    c.add_argument("study")
    t = sub.add_parser("table", help="compare every finished variant with the reference")
    t.add_argument("study")
    t.add_argument("--out", default="docs/study", help="writes OUT.csv, OUT_runs.csv and OUT.md")
    t.add_argument(
        "--n-bootstrap",
        type=int,
        default=None,
        help="moving-block replicates of every interval (default: the reference config's eval.n_bootstrap); more "
        "shrinks the Monte Carlo error of the bounds the decisions rest on",
    )
    a = p.parse_args(argv)
    try:
        study = load_study(a.study)
        if a.cmd == "run":
            names = [n for n in a.only.split(",") if n] or list(study.variants)
            unknown = sorted(set(names) - set(study.variants))
            if unknown:
                raise SynthlocError(f"--only: no such variants {unknown} in {a.study}")
            if study.reference not in names and not (study.folder(study.reference) / "study_run.json").exists():
                names.insert(0, study.reference)
            names.sort(key=lambda n: n != study.reference)
            for name in names:
                rec = run_variant(study, name, a.cores, a.snakemake_args.split())
                print(f"{name}: {rec['wall_s']:.0f} s", flush=True)
            return 0
        if a.cmd == "check":
            print("\n".join(check_study(study)))
            return 0
        from .config import load

        ref_overlay = study.folder(study.reference) / "overlay.yaml"
        cfg = load(study.base[0], (*study.base[1:], *([ref_overlay] if ref_overlay.exists() else [])))
        eval_block = {**cfg["eval"], **({"n_bootstrap": a.n_bootstrap} if a.n_bootstrap else {})}
        diffs, runs = compare(study, eval_block, int(cfg["seed"]))
        vals = validation(study, eval_block, int(cfg["seed"]))
        out = ROOT / a.out if not Path(a.out).is_absolute() else Path(a.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        diffs.to_csv(f"{out}.csv", index=False)
        runs.to_csv(f"{out}_runs.csv", index=False)
        vals.to_csv(f"{out}_validation.csv", index=False)
        for j in study.judge:
            if {j["effect"], j["noise"]} <= set(diffs.get("variant", [])):
                judged(diffs, runs, j["effect"], j["noise"])[0].to_csv(
                    f"{out}_{j['effect']}_vs_{j['noise']}.csv", index=False
                )
        command = f"python -m synthloc.study run {a.study} && python -m synthloc.study table {a.study} --out {a.out}"
        command += f" --n-bootstrap {a.n_bootstrap}" if a.n_bootstrap else ""
        Path(f"{out}.md").write_text(markdown(study, diffs, runs, command, vals))
        print(f"wrote {out}.md ({len(runs)} runs, {len(diffs)} comparisons)")
        return 0
    except SynthlocError as e:
        print(f"synthloc study: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
