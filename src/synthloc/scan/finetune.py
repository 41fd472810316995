"""The depth net fine-tuned on this scan's renders (issue 23 part 3): `synthloc scan-finetune MAP --net BASE`.

Why: the project's Siamese depth net learns places from procedural rooms; a user's own room is none of them. The
fused map can show the net that room: synthetic views rendered around the mapping camera path (the views' free-space
test and perturbation, `scan.views`, with the fine-tune's own seed and count, through the Kinect noise model), their
3D point overlap (`synthloc.overlap`, the pairs' labels as the paper defines them), and the net trained further on
balanced pairs of those renders alone, from the given net's weights, with the net's own loss and settings
(`siamese.Trainer`; `scan.finetune` sets the iterations, learning rate, batch and pairs).

What it is measured on: the REAL mapping frames, which it never trains on: their own overlap matrix gives balanced
validation pairs, and the validation ROC-AUC of the given net (iteration 0) and of the fine-tuned net on them is
written (`finetune.json`, `train_log.csv`), beside the untrained initialisation's when the given net has an
init.pt. The fine-tuned model.pt is the depth net file `scan.net` (`descriptor: depth_net`) takes.

Frames are HHA at the net's input size with gravity estimated from each frame's depth, as `retrieval.net_descriptor`
encodes a query (a query's pose is unknown).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..utils import SynthlocError, stable_seed

log = logging.getLogger(__name__)
TRAJECTORY = "scan/renders"  # the one trajectory id of the training pairs (and `scan/real` of the validation pairs)


def view_settings(block: dict):
    """The views' settings with the fine-tune's count, stride, noise and seed (`scan.finetune`)."""
    from .views import ViewSettings

    ft = block["finetune"]
    st = ViewSettings.from_block(block)
    return replace(
        st,
        per_frame=int(ft["views_per_frame"]),
        stride=int(ft["stride"]),
        noise=bool(ft["noise"]),
        seed=int(ft["seed"]),
    )


def world_points(depths, K, poses, stride: int = 2, max_depth: float = 8.0) -> list[np.ndarray]:
    """Each depth frame's valid pixels (every `stride`-th) in the world frame of its pose."""
    from ..geometry import backproject

    out = []
    for d, T in zip(depths, np.asarray(poses, np.float64)):
        p, _ = backproject(np.asarray(d, np.float32), K, stride, max_depth)
        out.append(p @ T[:3, :3].T + T[:3, 3])
    return out


def balanced_pairs(O: np.ndarray, positive: float, n: int, seed: int, trajectory: str):
    """A table of up to n pairs (i < j) of the overlap matrix O, half with O >= positive (label 1), half below
    (label 0), drawn without replacement where there are enough (the shards' columns, `contracts.shards`)."""

    i, j = np.triu_indices(len(O), 1)
    o = O[i, j]
    pos, neg = np.flatnonzero(o >= positive), np.flatnonzero(o < positive)
    if not len(pos) or not len(neg):
        raise SynthlocError(
            f"scan finetune: the {trajectory} frames give {len(pos)} pairs with overlap >= {positive} and {len(neg)} "
            "below; both are needed (more views, or a scan whose frames overlap)"
        )
    rng = np.random.default_rng(stable_seed(seed, "scan", "finetune", trajectory))
    k = max(1, int(n) // 2)
    take = [rng.choice(s, size=k, replace=len(s) < k) for s in (pos, neg)]
    sel = np.concatenate(take)
    return pair_table(i[sel], j[sel], o[sel], positive, trajectory)


def all_pairs(O: np.ndarray, positive: float, trajectory: str):
    """Every pair (i < j) of the overlap matrix O, labelled 1 where O >= positive: the validation pairs (an AUC
    needs no balance, and no pair is drawn twice)."""

    i, j = np.triu_indices(len(O), 1)
    o = O[i, j]
    if not (o >= positive).any() or (o >= positive).all():
        raise SynthlocError(f"scan finetune: the {trajectory} frames give no pairs on one side of overlap {positive}")
    return pair_table(i, j, o, positive, trajectory)


def pair_table(i, j, o, positive: float, trajectory: str):
    """Pairs (frame indices i, j, overlap o) as the shards' table (`contracts.shards`): label 1 where o >= positive,
    no hard negatives."""
    import pandas as pd

    return pd.DataFrame(
        {
            "trajectory": pd.Series([trajectory] * len(i), dtype="string"),
            "i": np.asarray(i).astype(np.int32),
            "j": np.asarray(j).astype(np.int32),
            "O": np.asarray(o).astype(np.float32),
            "label": (np.asarray(o) >= positive).astype(np.int8),
            "hard": np.zeros(len(i), np.int8),
        }
    )


def paired_auc(nets: dict, pairs, timestamps, block: dict) -> dict:
    """ROC-AUC (score: minus the embedding distance, each net's own metric) of each net (CPU) on the validation
    pairs, with moving-block intervals over the mapping frames (`scan.block_s`, `scan.n_bootstrap`), and every net
    minus the first (the given net), paired on the same replicates."""
    import torch

    from ..blockboot import FrameBootstrap
    from ..siamese.validation import pair_distances

    boot = FrameBootstrap.from_timestamps(
        np.asarray(timestamps, np.float64), float(block["block_s"]), int(block["n_bootstrap"]), int(block["seed"])
    )
    rows = np.arange(len(pairs))
    est = {}
    for name, (branch, meta) in nets.items():
        cpu = torch.device("cpu")
        d = pair_distances(branch.cpu().eval(), pairs, rows, cpu, metric=meta.get("metric", "euclidean"))
        est[name] = boot.pair_metrics(-d.astype(np.float64), pairs.label > 0.5, pairs.i, pairs.j)["roc_auc"]
    first = next(iter(est))
    out = {}
    for name, e in est.items():
        out[name] = {"auc": e.point, "low": e.low, "high": e.high}
        if name != first:
            out[name][f"minus_{first}"] = boot.difference(e, est[first])
    return out


def encode(depths, K, size: int) -> np.ndarray:
    """HHA (gravity estimated from each frame's depth) resized to size x size: N x S x S x 3 uint8."""
    from ..encode_frames import resize_square
    from ..encodings import hha

    return np.stack([resize_square(hha(np.asarray(d, np.float32), K), size) for d in depths]).astype(np.uint8)


def net_settings(meta: dict, block: dict):
    """The given net's `siamese` settings with the fine-tune's iterations, learning rate (constant: no warm-up or
    steps), batch and validation cadence; no cross-room negatives (one room)."""
    from ..siamese.settings import Settings

    ft = block["finetune"]
    s = dict(meta.get("siamese") or {})
    if not s:
        raise SynthlocError("scan finetune: the given net records no siamese settings (not a train_siamese model.pt)")
    it = int(ft["iterations"])
    s.update(iterations=it, lr=float(ft["lr"]), batch_size=int(ft["batch_size"]), warmup=0, lr_steps=[])
    s.update(val_every=max(1, it // 4), checkpoint_every=it + 1, keep_checkpoints=1, cross_room_negatives=False)
    s.update(workers=0, val_pairs=int(ft["pairs"]), threshold_pairs=min(int(ft["pairs"]), 2000))
    return Settings.from_config({k: v for k, v in s.items() if k != "rgb_iterations"})


def finetune(base: str, V, F, K, mposes, mdepths, free, block: dict, out, threads: int = 1, mtimes=None) -> dict:
    """Fine-tune the depth net file `base` on renders of the mesh (V, F) around the mapping poses; validate on the
    real mapping frames `mdepths` (all their pairs; with their timestamps `mtimes`, the AUC of the given net, its
    init.pt when one lies beside it, and the fine-tuned net with paired moving-block intervals); write model.pt,
    train_log.csv, finetune.json into `out` (atomically)."""
    import shutil

    import torch

    from ..contracts.shards import PairSet, write_split
    from ..siamese.outputs import load_model, save_model, write_log
    from ..siamese.trainer import Trainer
    from ..utils import atomic_dir
    from .views import render_views, view_poses

    ft = block["finetune"]
    t0 = time.perf_counter()
    branch, meta = load_model(base, "cpu")
    if meta.get("modality") != "hha":
        raise SynthlocError(
            f"{base} (scan finetune --net): a net trained on {meta.get('modality')!r}; need the depth net"
        )
    cfg = net_settings(meta, block)
    size, T = int(meta["input_size"]), float(cfg.positive_overlap)
    st = view_settings(block)
    P, _, dropped = view_poses(mposes, free, st)
    vK = K.strided(st.stride)
    vdepths = render_views(V, F, K, P, st)
    t1 = time.perf_counter()
    O_views = _overlap(vdepths, vK, P)
    O_real = _overlap(mdepths, K, mposes)
    t2 = time.perf_counter()
    train_pairs = balanced_pairs(O_views, T, int(ft["pairs"]), int(ft["seed"]), TRAJECTORY)
    val_pairs = all_pairs(O_real, T, "scan/real")
    with atomic_dir(out) as tmp:
        work = tmp / "work"
        work.mkdir()
        np.save(work / "renders.npy", encode(vdepths, vK, size))
        np.save(work / "real.npy", encode(mdepths, K, size))
        write_split([train_pairs], work / "train", 100_000, "train")
        write_split([val_pairs], work / "val", 100_000, "val")
        frames = {TRAJECTORY: work / "renders.npy", "scan/real": work / "real.npy"}
        t3 = time.perf_counter()
        torch.set_num_threads(max(1, int(threads)))
        val_set = PairSet(work / "val", frames, size)
        train_set = PairSet(work / "train", frames, size)
        trainer = Trainer("depth", cfg, train_set, val_set, work / "ckpt", int(ft["seed"]), "auto")
        trainer.branch.load_state_dict(branch.state_dict())  # start from the given net, not a fresh draw
        trainer.run(workers=0)
        t4 = time.perf_counter()
        rows = trainer.state.rows
        compared = None
        if mtimes is not None:
            nets = {"given": (branch, meta)}
            init = Path(base).with_name("init.pt")
            if init.is_file() and init != Path(base):
                nets["untrained"] = load_model(init, "cpu")
            nets["finetuned"] = (trainer.branch, {"metric": trainer.metric})
            compared = paired_auc(nets, val_set, mtimes, block)
        info = {
            "base": str(base),
            "views": int(len(P)),
            "views_dropped": int(dropped),
            "train_pairs": int(len(train_pairs)),
            "train_positives": int(train_pairs["label"].sum()),
            "val_pairs": int(len(val_pairs)),
            "val_frames": int(len(mdepths)),
            "positive_overlap": T,
            "iterations": int(trainer.state.iteration),
            "val_auc_base": float(rows[0]["val_auc"]),
            "val_auc_finetuned": float(rows[-1]["val_auc"]),
            "val_auc_intervals": compared,
            "settings": dict(ft),
            "timing_s": {"render": t1 - t0, "overlap": t2 - t1, "encode": t3 - t2, "train": t4 - t3},
        }
        save_model(tmp / "model.pt", trainer.branch, {**trainer.meta(), "finetune": info})
        write_log(rows, tmp / "train_log.csv")
        (tmp / "finetune.json").write_text(json.dumps(info, indent=2, default=_plain) + "\n")
        shutil.rmtree(work)
    log.info(
        "scan finetune: %d views, %d training pairs, %d iterations in %.0f s; val AUC on the real mapping pairs %.3f "
        "(given net) -> %.3f (fine-tuned)",
        len(P),
        len(train_pairs),
        info["iterations"],
        t4 - t3,
        info["val_auc_base"],
        info["val_auc_finetuned"],
    )
    return info


def _plain(x):
    """numpy scalars as Python numbers for JSON."""
    return x.item() if hasattr(x, "item") else str(x)


def _overlap(depths, K, poses) -> np.ndarray:
    from ..overlap import overlap_from_points

    return overlap_from_points(world_points(depths, K, poses), eps=0.075)


def finetune_folder(map_dir, base: str, out, block: dict | None = None, threads: int = 1, checks=None) -> dict:
    """`finetune` on the TUM folder `map_dir` (with poses): its frames fused into the map the chain uses."""
    from ..schema import complete
    from .run import read_depths, read_frames
    from .scanmap import fuse_mesh

    b = complete(block, "scan")
    seq, has_gt = read_frames(map_dir, "mapping")
    if not has_gt:
        raise SynthlocError(f"{map_dir}: mapping folder has no groundtruth.txt (the map is fused from its poses)")
    depths = read_depths(seq, checks, f"mapping folder {map_dir}")
    stats: dict = {}
    V, F = fuse_mesh(depths, seq.intrinsics, seq.poses, b, stats)
    free = stats["free_space"]
    return finetune(base, V, F, seq.intrinsics, seq.poses, depths, free, b, Path(out), threads, seq.timestamps)


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule finetune_scan_net: the depth net `net` fine-tuned on renders of the scan fused from `map` (the `scan`
    block `block`, its `finetune` settings), into the folder `run`."""
    return finetune_folder(inputs.map, str(inputs.net), outputs.run, dict(conf["block"]), threads, dict(conf["checks"]))
