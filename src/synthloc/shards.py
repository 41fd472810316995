"""The build_shards stage: the Siamese nets' balanced pair shards.

`build_shards`: all pairs (i < j) of each trajectory labelled by 3D overlap (positive when O > T), balanced per
  trajectory by seeded sampling (`pair_sampling`: optional hard negatives, a minimum time gap for positives, a
  left-out band), written as Parquet shards of pair indices (trajectory, i, j, O, label, hard) for the training
  split (`siamese_train` trajectories only) and the validation split (`siamese_val` only), drawn the same way.
The shard files' layout, their writer and their training-time reader (`PairSet`) are `contracts.shards`; the frames
the pairs index are the encode_frames stage's (`contracts.frames`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .contracts import overlap as overlap_file
from .contracts.shards import write_split
from .pair_sampling import Sampling, distribution, plot_sample, sample_pairs
from .utils import SynthlocError, atomic_write, rng

log = logging.getLogger("synthloc.shards")


def all_pairs(O: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All pairs i < j of an N x N overlap matrix: (i, j, O_ij, label) with label 1 where O_ij > threshold."""
    i, j = np.triu_indices(O.shape[0], k=1)
    o = O[i, j].astype(np.float32)
    return i.astype(np.int32), j.astype(np.int32), o, (o > threshold).astype(np.int8)


@dataclass
class TrajectoryPairs:
    """The sampled pairs of one trajectory and the counts the summary reports."""

    trajectory: str
    split: str
    frames: int
    i: np.ndarray
    j: np.ndarray
    O: np.ndarray
    label: np.ndarray
    hard: np.ndarray
    all_pairs: int
    all_positives: int
    counts: dict

    def table(self):
        import pandas as pd

        return pd.DataFrame(
            {
                "trajectory": pd.Series([self.trajectory] * len(self.i), dtype="string"),
                "i": self.i,
                "j": self.j,
                "O": self.O,
                "label": self.label,
                "hard": self.hard.astype(np.int8),
            }
        )


def summary_row(trajectory: str, split: str, parts: list[TrajectoryPairs], s: Sampling) -> dict:
    """One summary.csv row for pairs of one or several trajectories (a split's `all` row): counts and shares."""
    cat = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("i", "j", "O", "label", "hard")}
    pos = int(cat["label"].sum())
    total = {k: sum(p.counts[k] for p in parts) for k in parts[0].counts} if parts else {}
    return {
        "trajectory": trajectory,
        "split": split,
        "frames": sum(p.frames for p in parts),
        "all_pairs": sum(p.all_pairs for p in parts),
        "all_positives": sum(p.all_positives for p in parts),
        "all_negatives": sum(p.all_pairs - p.all_positives for p in parts),
        "pairs": int(len(cat["label"])),
        "positives": pos,
        "negatives": int(len(cat["label"])) - pos,
        "hard_negatives": int(cat["hard"].sum()),
        **total,
        **distribution(cat["i"], cat["j"], cat["O"], cat["label"], cat["hard"], s),
    }


def read_cameras(seq_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (s), camera-to-world poses) of a TUM folder, as the overlap stage read its frames."""
    from .io.tum_folder import read_sequence

    seq = read_sequence(seq_dir)
    return np.asarray(seq.timestamps, np.float64), np.asarray(seq.poses, np.float64)


def trajectory_pairs(
    trajectory: str, split: str, overlap_path: str | Path, sampling: Sampling, seed: int, cameras=None
) -> tuple[TrajectoryPairs, np.ndarray]:
    """Label and sample the pairs of one trajectory (`pair_sampling.sample_pairs`); also return all its O values
    (for the histogram). cameras: (timestamps, poses) or the trajectory's TUM folder, when sampling needs them."""
    O = overlap_file.read(overlap_path)
    i, j, o, y = all_pairs(O, sampling.threshold)
    t = poses = None
    if cameras is not None:
        t, poses = read_cameras(cameras) if isinstance(cameras, (str, Path)) else cameras
        if len(t) != O.shape[0] or len(poses) != O.shape[0]:
            raise SynthlocError(
                f"{overlap_path}: {O.shape[0]} frames, but the trajectory's cameras have {len(t)} "
                f"(overlap and renders from different runs? rerun compute_overlap)"
            )
    ps = sample_pairs(i, j, o, sampling, rng(seed, "shards", trajectory), t, poses)
    if len(ps.keep) == 0:
        log.warning(
            "%s: no balanced pairs (%d positives, %d of them closer than %.2f s, %d negatives of %d pairs at T = %.2f)",
            trajectory,
            int(y.sum()),
            ps.counts["close_positives_left_out"],
            sampling.positive_min_gap_s,
            int(len(y) - y.sum()),
            len(y),
            sampling.threshold,
        )
    k = ps.keep
    tp = TrajectoryPairs(
        trajectory, split, int(O.shape[0]), i[k], j[k], o[k], y[k], ps.hard, int(len(y)), int(y.sum()), ps.counts
    )
    return tp, o


def build_shards(
    overlaps: dict[str, dict[str, str | Path]],
    out_dirs: dict[str, str | Path],
    summary_csv: str | Path,
    hist_png: str | Path,
    *,
    sampling: Sampling,
    seed: int,
    pairs_per_shard: int,
    cameras: dict[str, dict] | None = None,
) -> object:
    """Sampled pair shards for each split, both splits drawn the same way.

    Args:
        overlaps: split ("train" / "val") -> {trajectory id "dataset/sequence": its overlap.npy}. The workflow
            passes `siamese_train` trajectories as train and `siamese_val` as val, so the roles never mix.
        out_dirs: split -> the folder of its Parquet shards.
        sampling: how pairs are drawn (`pair_sampling.Sampling`: T, the cap, hard negatives, the time gap).
        seed: the configured seed (each trajectory draws from stable_seed(seed, "shards", trajectory)).
        pairs_per_shard: rows per Parquet file (shards.pairs_per_shard).
        cameras: split -> {trajectory: its TUM folder or (timestamps, poses)}, needed for a time gap or hard
            negatives.
    Returns the summary table (pandas DataFrame: a row per trajectory and an `all` row per split), also written to
    `summary_csv`; `hist_png` shows the distributions.
    """
    import pandas as pd

    s = sampling
    shared = set(overlaps.get("train", {})) & set(overlaps.get("val", {}))
    if shared:
        raise SynthlocError(f"shards: trajectories in both the training and validation split: {sorted(shared)}")
    rows, hist, chosen, pos_lags = [], {}, {}, []
    for split, trajs in overlaps.items():
        parts, values = [], []
        for traj in sorted(trajs):
            cams = (cameras or {}).get(split, {}).get(traj)
            tp, o = trajectory_pairs(traj, split, trajs[traj], s, seed, cams)
            parts.append(tp)
            values.append(o)
            rows.append(summary_row(traj, split, [tp], s))
            if split == "train":
                ii, jj = np.triu_indices(tp.frames, k=1)
                pos_lags.append((jj - ii)[o > s.threshold])
        write_split([p.table() for p in parts], out_dirs[split], pairs_per_shard, split)
        if parts:
            rows.append(summary_row("all", split, parts, s))
            cat = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("i", "j", "O", "label", "hard")}
            chosen[split] = (cat["O"], cat["label"], cat["hard"], np.abs(cat["j"] - cat["i"]))
        hist[split] = np.concatenate(values) if values else np.zeros(0, np.float32)
    summary = pd.DataFrame(rows)
    with atomic_write(summary_csv, "w") as fh:
        summary.to_csv(fh, index=False)
    plot_sample(hist, np.concatenate(pos_lags) if pos_lags else np.zeros(0, np.int64), chosen, s, hist_png)
    for split in overlaps:
        a = summary[(summary["split"] == split) & (summary["trajectory"] == "all")]
        if len(a):
            r = a.iloc[0]
            log.info(
                "%s: %d pairs (%d positive, %d hard negatives) of %d; positives within 3 frames %.0f %%",
                split,
                r["pairs"],
                r["positives"],
                r["hard_negatives"],
                r["all_pairs"],
                100 * r["pos_lag_1_3"],
            )
    return summary


def main(conf, inputs, outputs, threads: int = 1):
    """Rule build_shards: the training and validation pair shards from the trajectories' overlap matrices
    (`train`, `val`, in the order of `train_ids`, `val_ids`), their TUM folders and the revisit gap (`gap`, when
    the config leaves shards.positive_min_gap_s to it)."""
    from .contracts import revisit_gap

    overlaps = {"train": dict(zip(conf["train_ids"], inputs.train)), "val": dict(zip(conf["val_ids"], inputs.val))}
    cameras = {
        "train": dict(zip(conf["train_ids"], inputs.train_seqs)),
        "val": dict(zip(conf["val_ids"], inputs.val_seqs)),
    }
    gap = revisit_gap.gap_s(inputs.gap[0]) if inputs.gap else None
    sampling = Sampling.from_blocks(dict(conf["shards"]), conf["threshold"], conf["eval_positive"], gap)
    return build_shards(
        overlaps,
        {"train": outputs.train, "val": outputs.val},
        outputs.summary,
        outputs.hist,
        seed=int(conf["seed"]),
        pairs_per_shard=int(conf["shards"]["pairs_per_shard"]),
        sampling=sampling,
        cameras=cameras,
    )
