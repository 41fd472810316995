# Shared by every stage: the plan derived from the config, wildcard constraints, path helpers, code hashes.
# Every list and decision lives in synthloc.plan.Plan (unit-tested); each rule file reads only PLAN and the helpers
# below, never another rule file's globals, so the rule files can be included in any order.

import sys
from pathlib import Path

from synthloc import config as slconfig
from synthloc.contracts import descriptors as descriptor_contract
from synthloc.contracts import overlap as overlap_contract
from synthloc.contracts import joint_models, revisit_gap
from synthloc.plan import Plan, SeqKey, rule_path
from synthloc.imports import source_hash
from synthloc.utils import SynthlocError

try:
    PLAN = Plan(config, workflow.basedir)
    PLAN.check_files()  # every configured mesh, pose file, dataset folder and weights file, named by its key
    PLAN.check_weights()  # shapes of the Places / GoogLeNet weights from their headers (no weights are read)
except SynthlocError as e:
    sys.exit(f"synthloc: invalid configuration: {e}")

R = config["results"]


wildcard_constraints:
    scene="[A-Za-z0-9_]+",
    traj="[A-Za-z0-9_]+",
    lighting="on|dim",
    dataset="[A-Za-z0-9_]+",
    sequence="[A-Za-z0-9_]+",


def res(path):
    """A path under the results folder."""
    return f"{R}/{path}"


def revisit_gap_file():
    """The revisit gap (rule choose_revisit_gap; read through synthloc.contracts.revisit_gap)."""
    return res(revisit_gap.RELPATH)


def joint_models_file():
    """The calibrated joint models (rule summarise_joint; read through synthloc.contracts.joint_models)."""
    return res(joint_models.RELPATH)


# -- the files between stages: each spelled here once, the rule files name them through these ----------------------
def scene_file(name, scene="{scene}"):
    """scenes/<scene>/<name>: mesh.ply, scene.yaml, free_space.png (make_scene, or fuse_scene for `fusion:`)."""
    return res(f"scenes/{scene}/{name}")


def fusion_file(name, scene="{scene}"):
    """fusion/<scene>/<name>: observed.npy, test (the held-out TUM folder) of a fused scene (fuse_scene)."""
    return res(f"fusion/{scene}/{name}")


def trajectory_file(name, scene="{scene}", traj="{traj}"):
    """trajectories/<scene>/<traj>/<name>: groundtruth.txt, trajectory_full.txt (plan_trajectory)."""
    return res(f"trajectories/{scene}/{traj}/{name}")


def render_dir(scene="{scene}", traj="{traj}", lighting="{lighting}"):
    """render/<scene>/<traj>/<lighting>: a rendered TUM folder (render_sequence)."""
    return res(f"render/{scene}/{traj}/{lighting}")


def dataset_dir(key="{dataset}/{sequence}"):
    """datasets/<dataset>/<sequence>: an imported TUM folder (import_dataset)."""
    return res(f"datasets/{key}")


def shard_file(name):
    """shards/<name>: pairs/train, pairs/val (synthloc.contracts.shards), summary.csv, overlap_hist.png."""
    return res(f"shards/{name}")


def joint_file(name):
    """joint/<name>: fits/<model>.csv, coefficients.csv, model_comparison.csv, slopes.csv (models.json:
    joint_models_file)."""
    return res(f"joint/{name}")


def eval_file(name):
    """eval/<name>: the place-recognition tables and figures (evaluate_place_recognition)."""
    return res(f"eval/{name}")


def scan_file(name, scan="{scan}"):
    """scans/<scan>/<name>: map, query (import_scan), reloc (relocalise_scan), top.png, cdf.png (plot_scan)."""
    return res(f"scans/{scan}/{name}")


def overlap_accuracy_file():
    """overlap/accuracy.csv (check_overlap_accuracy)."""
    return res("overlap/accuracy.csv")


def report_file(name):
    """report.md, manifest.tsv (write_report)."""
    return res(name)


def code(*modules):
    """Hash of the synthloc modules named and all they import (`synthloc.imports.source_hash`): goes into params,
    so that editing any module a job runs reruns it."""
    return source_hash(*modules)


def fail(message):
    """Stop at DAG time with a one-line configuration error."""
    sys.exit(f"synthloc: invalid configuration: {message}")


def rule_paths(paths):
    """`rule_path` of each path (a list, a dict's values, or one path): what a rule may record, so that a copied or
    moved run folder plans nothing."""
    if isinstance(paths, dict):
        return {k: rule_path(v) for k, v in paths.items()}
    if isinstance(paths, (list, tuple)):
        return [rule_path(p) for p in paths]
    return rule_path(paths)


def scan_format(scan, half):
    """The reader format of a scan's half (the query's own, when it names a sequence of its own)."""
    from synthloc.plan_scan import source_of

    return source_of(PLAN.scan(scan), half)[0]


def source_files(folder, fmt, where):
    """A dataset folder's fingerprint, a parameter of the rules that read it, so that a frame changed in place
    reruns the job; a broken link or unreadable file the reader needs stops at DAG time with one line naming it
    and the config entry."""
    from synthloc.io.fingerprint import source_fingerprint

    try:
        return source_fingerprint(folder, fmt, where)
    except SynthlocError as e:
        fail(e)


# -- path helpers: each file between stages is spelled here once ---------------------------------------------
# `k` is a SeqKey, a "dataset/sequence" string, or left out for the rule's wildcards {dataset}/{sequence}.
SEQ = "{dataset}/{sequence}"


def _key(k):
    return k.id if isinstance(k, SeqKey) else k


def overlap_file(name=overlap_contract.NAME, k=SEQ):
    """overlap/<dataset>/<sequence>/{overlap.npy, pairs.parquet, overlap.png}; the matrix is read and written only
    through synthloc.contracts.overlap"""
    return res(f"overlap/{_key(k)}/{name}")


def frames_file(modality="{modality}", ext="npy", k=SEQ):
    """shards/frames/<dataset>/<sequence>/<hha|rgb>.{npy,json}: frames at the Siamese input size"""
    return res(f"shards/frames/{_key(k)}/{modality}.{ext}")


DESCRIPTOR_FRAMES = descriptor_contract.FRAMES
DESCRIPTOR_META = descriptor_contract.META


def descriptor_file(name, k=SEQ):
    """descriptors/<dataset>/<sequence>/{depth,intensity,thumbnail}.npy, frames.csv, meta.yaml (the names and
    readers in synthloc.contracts.descriptors)"""
    return res(f"{descriptor_contract.folder(_key(k))}/{name}")


def per_sequence_file(k=SEQ):
    """joint/per_sequence/<dataset>/<sequence>.csv: the model comparison refitted on one sequence"""
    return res(f"joint/per_sequence/{_key(k)}.csv")


def siamese_file(name, net="{net}"):
    """models/siamese/<net>/{model.pt, train_log.csv, loss.png}"""
    return res(f"models/siamese/{net}/{name}")


def scan_base_net():
    """The depth net the `depth_net` descriptor starts from: `scan.net` when set, else the run's own trained depth
    net (so the scan waits for train_siamese only when that descriptor is chosen); none for the other descriptors."""
    if config["scan"]["descriptor"] != "depth_net":
        return []
    return rule_path(config["scan"]["net"]) if config["scan"].get("net") else siamese_file("model.pt", "depth")


def scan_net():
    """The depth net the scan's `depth_net` descriptor runs: with `scan.finetune.enabled` the scan's own fine-tuned
    net (finetune_scan_net: scans/<scan>/net/), else `scan_base_net()`."""
    if scan_base_net() and config["scan"]["finetune"]["enabled"]:
        return scan_file("net")
    return scan_base_net()


def scan_bow():
    """The ORB-BoW vocabulary file the `orb_bow` descriptor reads when `scan.bow_vocabulary` names one (none when
    it is learnt on the mapping frames, or for the other descriptors)."""
    if config["scan"]["descriptor"] != "orb_bow" or not config["scan"].get("bow_vocabulary"):
        return []
    return rule_path(config["scan"]["bow_vocabulary"])


def posenet_file(name, room="{scene}"):
    """posenet/<room>/...: a PoseNet room's frames, models, predictions and tables"""
    return res(f"posenet/{room}/{name}")


def seq_dir(dataset, sequence):
    """The TUM folder of a sequence (synthetic render in lighting 'on', or an imported real dataset)."""
    return PLAN.seq_dir(dataset, sequence, R)


def seq_dir_of(wildcards):
    return seq_dir(wildcards.dataset, wildcards.sequence)


def log_of(rule_name, pattern):
    return f"logs/{rule_name}/{pattern}.log"


def bench_of(rule_name, pattern):
    return f"benchmarks/{rule_name}/{pattern}.tsv"


# Each stage file registers the files its aggregate target builds: TARGETS["render"] = [...]. Read them only in
# input functions (evaluated after every rule file is included), never at include time.
TARGETS = {}


def all_targets(wildcards):
    return [f for files in TARGETS.values() for f in files]


def stage_targets(stage):
    """An input function for the aggregate target of `stage` (`snakemake <stage>`): its registered targets,
    or, when the config gives it nothing to build (its roles are empty), an error naming the roles it needs."""

    def inputs(wildcards):
        if not TARGETS[stage] and PLAN.missing_for(stage):
            raise SynthlocError(PLAN.missing_for(stage))
        return TARGETS[stage]

    return inputs


def targets_except(*stages):
    """An input function: every registered target but those of `stages` (the report's "everything")."""
    return lambda wildcards: [f for stage, files in TARGETS.items() if stage not in stages for f in files]


# -- PoseNet rooms (posenet.smk's input functions; the plan is asked once) ------------------------------------
_POSENET_ROOMS = {}


def posenet_rooms():
    """PLAN.posenet_rooms(R), computed once; a configuration error stops at DAG time."""
    if "rooms" not in _POSENET_ROOMS:
        try:
            _POSENET_ROOMS["rooms"] = PLAN.posenet_rooms(R)
        except SynthlocError as e:
            fail(e)
    return _POSENET_ROOMS["rooms"]


def pn_split_folders(wc):
    """The TUM folders of a room's training split or of one of its test sets."""
    room = posenet_rooms()[wc.scene]
    return rule_paths(room["train"] if wc.split == "train" else room["tests"][wc.split])


def pn_room_sets(wc):
    return list(posenet_rooms()[wc.scene]["tests"])


def pn_inputs(wc):
    """The inputs a room trains on (posenet.rooms[].inputs, default posenet.inputs)."""
    return PLAN.posenet_room_inputs(wc.scene)


def pn_set_files(name):
    """One file per input of the room, under {input}/{testset}/ (an input function)."""
    return lambda wc: [posenet_file(f"{i}/{wc.testset}/{name}", wc.scene) for i in pn_inputs(wc)]


def pn_frames_table(split=None):
    """The frame table of the training split (split "train") or of the job's test set (None), as the room's first
    input's encode job writes it (an input function)."""
    return lambda wc: posenet_file(f"frames/{split or wc.testset}_{pn_inputs(wc)[0]}.tsv", wc.scene)
