"""Training data for the Siamese nets: per-sequence frame arrays and balanced pair shards.

Two products, written once and shared by every pair that uses them:

- `encode_frames`: every frame of a sequence encoded (HHA for depth, or the RGB image), resized to the network's
  square input (aspect not kept, area interpolation) and stored as one uint8 ``N x S x S x 3`` ``.npy`` that the
  training DataLoader memory-maps. A pair is two row indices into it; frames are never copied per pair.
- `build_shards`: all pairs (i < j) of each trajectory labelled by 3D overlap (positive when O > T), balanced per
  trajectory by seeded sampling (`pair_sampling`: optional hard negatives, a minimum time gap for positives, a
  left-out band), written as Parquet shards of pair indices (trajectory, i, j, O, label, hard) for the training
  split (`siamese_train` trajectories only) and the validation split (`siamese_val` only), drawn the same way.

`PairSet` / `PairDataset` read them back for training; every mismatch (a shard naming a frame that does not
exist, a frames file of the wrong shape) is a `SynthlocError` naming the file.
"""

from __future__ import annotations

import json
import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .contracts import overlap as overlap_file
from .pair_sampling import Sampling, distribution, plot_sample, sample_pairs
from .utils import SynthlocError, atomic_path, atomic_write, progress, rng

log = logging.getLogger("synthloc.shards")

MODALITIES = ("hha", "rgb")
PAIR_COLUMNS = ("trajectory", "i", "j", "O", "label")


# ---------------------------------------------------------------------------------------------------------------
# frames
# ---------------------------------------------------------------------------------------------------------------
def resize_square(img: np.ndarray, size: int) -> np.ndarray:
    """`img` warped to size x size (aspect not kept) with OpenCV's area interpolation (INTER_AREA)."""
    import cv2

    return cv2.resize(img, (int(size), int(size)), interpolation=cv2.INTER_AREA)


def gravity_source(seq) -> str:
    """How HHA finds gravity for `seq`: from the poses ("pose: <where the sequence's gravity came from>") or
    estimated from each frame's normals (Gupta et al.'s iterative method) when the sequence does not know it."""
    if getattr(seq, "gravity", None) is None:
        return "estimated"
    return f"pose ({getattr(seq, 'gravity_source', 'known')})"


def encode_frame(seq, i: int, modality: str, size: int) -> np.ndarray:
    """Frame `i` of `seq` as a uint8 size x size x 3 array: HHA at full resolution then resized, or RGB resized."""
    if modality == "hha":
        from .encodings import hha

        img = hha(seq.depth(i), seq.intrinsics, gravity_cam=seq.gravity_camera(i))
    elif modality == "rgb":
        img = seq.rgb(i)
    else:
        raise SynthlocError(f"unknown frame modality {modality!r} (expected one of {', '.join(MODALITIES)})")
    img = np.asarray(img)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise SynthlocError(f"{seq.name}: frame {i} {modality} is {img.dtype} {img.shape}, expected uint8 HxWx3")
    return resize_square(img, size)


def _encode_into(arr: np.ndarray, seq, modality: str, size: int, threads: int) -> None:
    """Fill `arr[i]` with frame i's encoding, frames spread over `threads` worker threads."""

    def work(i: int) -> None:
        arr[i] = encode_frame(seq, i, modality, size)

    with ThreadPoolExecutor(max_workers=max(1, int(threads))) as pool:
        for _ in progress(pool.map(work, range(len(seq))), total=len(seq), desc=f"{modality} {seq.name}"):
            pass


def encode_sequence(
    seq,
    out_path: str | Path,
    modality: str,
    size: int,
    threads: int = 1,
    info_path: str | Path | None = None,
    source: str | None = None,
) -> dict:
    """Encode every frame of `seq` into `out_path` (uint8 N x S x S x 3 .npy, written atomically).

    Frames are processed by `threads` worker threads (OpenCV and the vectorised numpy of HHA release the GIL) and
    written straight into a memory-mapped temporary file, so a long sequence never sits in memory twice. The
    sidecar `info_path` (JSON) records the sequence (`source`, default its name), size, modality, frame count,
    timestamps and the gravity source.
    """
    if modality not in MODALITIES:
        raise SynthlocError(f"unknown frame modality {modality!r} (expected one of {', '.join(MODALITIES)})")
    n = len(seq)
    if n == 0:
        raise SynthlocError(f"{seq.name}: sequence has no frames")
    if modality == "rgb":
        missing = [k for k, p in enumerate(seq.rgb_paths) if p is None]
        if missing:
            raise SynthlocError(
                f"{seq.name}: {len(missing)} frames have no colour image (first: frame {missing[0]})"
                f"; the rgb modality needs colour"
            )
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        arr = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(n, size, size, 3))
        _encode_into(arr, seq, modality, size, threads)
        arr.flush()
        del arr  # close the map before the rename
    info = {
        "sequence": str(source if source is not None else seq.name),
        "modality": modality,
        "frames": int(n),
        "size": int(size),
        "shape": [int(n), int(size), int(size), 3],
        "gravity": gravity_source(seq) if modality == "hha" else "not used",
        "resize": "cv2.INTER_AREA to a square (aspect not kept)",
        "timestamps": [float(t) for t in seq.timestamps],
    }
    if info_path is not None:
        with atomic_write(info_path, "w") as fh:
            json.dump(info, fh, indent=1)
    log.info("%s: %d %s frames at %d px (gravity: %s) -> %s", seq.name, n, modality, size, info["gravity"], out_path)
    return info


def encode_frames(
    seq_dir: str | Path,
    out_path: str | Path,
    modality: str,
    size: int,
    threads: int = 1,
    info_path: str | Path | None = None,
) -> dict:
    """Read the TUM folder `seq_dir` (`io.tum_folder.read_sequence`) and encode its frames (see `encode_sequence`)."""
    from .io.tum_folder import read_sequence

    return encode_sequence(
        read_sequence(seq_dir), out_path, modality, size, threads=threads, info_path=info_path, source=str(seq_dir)
    )


def frames_info(path: str | Path) -> Path:
    """The sidecar of a frames file: `hha.npy` -> `hha.json` (what `encode_sequence` writes with `info_path`)."""
    return Path(path).with_suffix(".json")


def check_frames_modality(path: str | Path, modality: str) -> None:
    """The frames file `path` holds `modality` frames, as its sidecar JSON (`frames_info`) records.

    Why: HHA and RGB frames are both uint8 N x S x S x 3, so frames of one modality handed in for the other (the
    CLI's --hha-frames and --rgb-frames swapped) would run and give wrong descriptors; only the sidecar knows.
    A frames file without its sidecar is refused rather than guessed at."""
    path, info = Path(path), frames_info(path)
    if not path.exists():
        raise SynthlocError(f"{path}: frames file not found (run the encode_frames rule for this sequence)")
    if not info.is_file():
        raise SynthlocError(
            f"{path}: no {info.name} beside it to say which modality its frames are (expected {modality!r}; "
            f"encode_frames and `synthloc hha --size` write it): cannot check they are {modality} frames"
        )
    try:
        found = json.loads(info.read_text()).get("modality")
    except (OSError, ValueError, AttributeError) as e:
        raise SynthlocError(f"{info}: not a frames info file ({type(e).__name__}: {e})") from None
    if found != modality:
        raise SynthlocError(
            f"{path}: holds {found!r} frames ({info.name}), expected {modality!r} frames (are the HHA and RGB "
            f"frames files swapped?)"
        )


def open_frames(path: str | Path, size: int | None = None, modality: str | None = None) -> np.ndarray:
    """Memory-map a frames file read-only, checking it is uint8 N x S x S x 3 (and S == `size` when given, and
    of `modality` by its sidecar when given: `check_frames_modality`)."""
    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{path}: frames file not found (run the encode_frames rule for this sequence)")
    if modality is not None:
        check_frames_modality(path, modality)
    try:
        arr = np.load(path, mmap_mode="r")
    except (ValueError, OSError, EOFError) as e:
        raise SynthlocError(f"{path}: not a readable .npy frames file ({e})") from None
    if arr.dtype != np.uint8 or arr.ndim != 4 or arr.shape[3] != 3 or arr.shape[1] != arr.shape[2]:
        raise SynthlocError(f"{path}: frames must be uint8 N x S x S x 3, found {arr.dtype} {arr.shape}")
    if size is not None and arr.shape[1] != size:
        raise SynthlocError(
            f"{path}: frames are {arr.shape[1]} px, the network expects {size} px "
            f"(siamese.input_size changed? rerun encode_frames)"
        )
    return arr


# ---------------------------------------------------------------------------------------------------------------
# pairs
# ---------------------------------------------------------------------------------------------------------------
def all_pairs(O: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All pairs i < j of an N x N overlap matrix: (i, j, O_ij, label) with label 1 where O_ij > threshold."""
    i, j = np.triu_indices(O.shape[0], k=1)
    o = O[i, j].astype(np.float32)
    return i.astype(np.int32), j.astype(np.int32), o, (o > threshold).astype(np.int8)


def balanced_indices(labels: np.ndarray, generator: np.random.Generator, max_pairs: int | None = None) -> np.ndarray:
    """Indices of a balanced, seeded sample of `labels`: n positives and n negatives, n = min(#pos, #neg),
    capped at max_pairs // 2 each. Returned sorted, so the sample depends only on the generator's seed."""
    pos = np.flatnonzero(labels == 1)
    neg = np.flatnonzero(labels == 0)
    n = min(len(pos), len(neg))
    if max_pairs is not None:
        n = min(n, int(max_pairs) // 2)
    take_p = generator.choice(pos, size=n, replace=False) if n < len(pos) else pos
    take_n = generator.choice(neg, size=n, replace=False) if n < len(neg) else neg
    return np.sort(np.concatenate([take_p, take_n]))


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


def write_split(tables: list, out_dir: str | Path, pairs_per_shard: int, split: str) -> list[str]:
    """Write the concatenated pair tables as Parquet shards `part-NNNNN.parquet` (+ `index.json`) atomically."""
    import pandas as pd

    from .utils import atomic_dir

    df = (
        pd.concat(tables, ignore_index=True)
        if tables
        else pd.DataFrame(
            {
                "trajectory": pd.Series([], dtype="string"),
                "i": np.array([], np.int32),
                "j": np.array([], np.int32),
                "O": np.array([], np.float32),
                "label": np.array([], np.int8),
                "hard": np.array([], np.int8),
            }
        )
    )
    if len(df) == 0:
        raise SynthlocError(
            f"shards: the {split} split has no balanced pairs (every trajectory is all positive or all negative at "
            f"siamese.positive_overlap, or has no positive more than shards.positive_min_gap_s apart); check the "
            f"overlap matrices"
        )
    names = []
    with atomic_dir(out_dir) as tmp:
        for k, start in enumerate(range(0, len(df), pairs_per_shard)):
            name = f"part-{k:05d}.parquet"
            df.iloc[start : start + pairs_per_shard].to_parquet(tmp / name, index=False)
            names.append(name)
        index = {
            "split": split,
            "pairs": int(len(df)),
            "positives": int(df["label"].sum()),
            "hard_negatives": int(df["hard"].sum()),
            "trajectories": sorted(df["trajectory"].unique().tolist()),
            "shards": names,
            "columns": [*PAIR_COLUMNS, "hard"],
        }
        (tmp / "index.json").write_text(json.dumps(index, indent=1))
    return names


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


# ---------------------------------------------------------------------------------------------------------------
# reading shards back
# ---------------------------------------------------------------------------------------------------------------
def read_split(split_dir: str | Path):
    """All pair rows of a split folder (its Parquet shards in order), checked for the expected columns: PAIR_COLUMNS
    and `hard` (1 for a pair drawn as a hard negative)."""
    import pandas as pd

    split_dir = Path(split_dir)
    files = sorted(split_dir.glob("part-*.parquet"))
    if not files:
        raise SynthlocError(f"{split_dir}: no pair shards (part-*.parquet) found (run the build_shards rule)")
    tables = []
    for f in files:
        try:
            t = pd.read_parquet(f)
        except Exception as e:  # pyarrow raises several types for a damaged file
            raise SynthlocError(f"{f}: cannot read pair shard ({e})") from None
        missing = [c for c in PAIR_COLUMNS if c not in t.columns]
        if missing:
            raise SynthlocError(f"{f}: pair shard lacks columns {missing} (expected {list(PAIR_COLUMNS)})")
        if "hard" not in t.columns:  # shards from before hard negatives: none of their pairs is one
            t = t.assign(hard=np.zeros(len(t), np.int8))
        tables.append(t[[*PAIR_COLUMNS, "hard"]])
    df = pd.concat(tables, ignore_index=True)
    bad = ~df["label"].isin([0, 1])
    if bad.any():
        raise SynthlocError(f"{split_dir}: labels must be 0 or 1 (row {int(np.flatnonzero(bad)[0])})")
    return df


def frames_paths(frames_root: str | Path, trajectories, modality: str) -> dict[str, Path]:
    """trajectory id -> its frames file `frames_root/{dataset}/{sequence}/{modality}.npy`."""
    return {t: Path(frames_root) / t / f"{modality}.npy" for t in trajectories}


class PairSet:
    """The pairs of one split joined to their memory-mapped frames.

    All trajectories' frames are memory-mapped once; `fetch(rows)` gathers a batch with one fancy-indexing read
    per trajectory (no per-pair copy is ever stored). Construction checks that every trajectory named in the
    shards has a frames file and that every index lies inside it, naming the file otherwise.
    """

    def __init__(self, split_dir: str | Path, frames: dict[str, str | Path], size: int | None = None):
        df = read_split(split_dir)
        self.split_dir = Path(split_dir)
        self.trajectories = sorted(df["trajectory"].unique().tolist())
        self.paths: dict[str, Path] = {}
        for t in self.trajectories:
            if t not in frames:
                raise SynthlocError(
                    f"{self.split_dir}: shards name trajectory {t!r}, which has no frames file "
                    f"among the inputs ({len(frames)} given)"
                )
            self.paths[t] = Path(frames[t])
        self.size = size
        self._frames: list | None = None
        self.traj_index = np.searchsorted(self.trajectories, df["trajectory"].to_numpy(dtype=str)).astype(np.int32)
        self.i = df["i"].to_numpy(np.int64)
        self.j = df["j"].to_numpy(np.int64)
        self.O = df["O"].to_numpy(np.float32)
        self.label = df["label"].to_numpy(np.float32)
        self._check_indices()

    def _check_indices(self) -> None:
        for k, t in enumerate(self.trajectories):
            arr = open_frames(self.paths[t], self.size)
            sel = self.traj_index == k
            hi = int(max(self.i[sel].max(), self.j[sel].max()))
            lo = int(min(self.i[sel].min(), self.j[sel].min()))
            if lo < 0 or hi >= arr.shape[0]:
                bad = hi if hi >= arr.shape[0] else lo
                raise SynthlocError(
                    f"{self.split_dir}: trajectory {t} pairs name frame {bad}, but {self.paths[t]} "
                    f"holds frames 0..{arr.shape[0] - 1} (shards and frames come from different "
                    f"runs? rerun build_shards / encode_frames)"
                )
            if self.size is None:
                self.size = int(arr.shape[1])

    @property
    def frames(self) -> list:
        """The memory-mapped frame arrays (opened lazily, so each DataLoader worker maps its own)."""
        if self._frames is None:
            self._frames = [open_frames(self.paths[t], self.size) for t in self.trajectories]
        return self._frames

    def __len__(self) -> int:
        return len(self.label)

    def __getstate__(self):  # workers re-open the memory maps instead of pickling them
        d = dict(self.__dict__)
        d["_frames"] = None
        return d

    def gather(self, traj: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Frames (B x S x S x 3 uint8) for (trajectory index, frame index) arrays, one read per trajectory."""
        out = np.empty((len(idx), self.size, self.size, 3), np.uint8)
        for k in np.unique(traj):
            sel = np.flatnonzero(traj == k)
            out[sel] = self.frames[k][idx[sel]]
        return out

    def fetch(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(frames of the first images, frames of the second images, labels) of pair rows `rows`."""
        rows = np.asarray(rows, dtype=np.int64)
        t = self.traj_index[rows]
        return self.gather(t, self.i[rows]), self.gather(t, self.j[rows]), self.label[rows]

    def unique_frames(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The distinct frames used by pair rows, as (trajectory index, frame index) arrays, and for every row the
        positions of its two frames in that list (shape rows x 2): evaluation embeds each frame once."""
        rows = np.asarray(rows, dtype=np.int64)
        t = np.concatenate([self.traj_index[rows], self.traj_index[rows]]).astype(np.int64)
        f = np.concatenate([self.i[rows], self.j[rows]])
        key = t * (1 << 32) + f
        uniq, inv = np.unique(key, return_inverse=True)
        return (uniq >> 32).astype(np.int32), (uniq & 0xFFFFFFFF).astype(np.int64), inv.reshape(2, -1).T


class PairBatches:
    """A torch map-style dataset over `PairSet` whose items are whole batches (the sampler yields row arrays),
    so a DataLoader worker gathers a batch with a few vectorised memmap reads instead of per-pair calls."""

    def __init__(self, pairs: PairSet):
        self.pairs = pairs

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, rows):
        import torch

        a, b, y = self.pairs.fetch(rows)
        return torch.from_numpy(a), torch.from_numpy(b), torch.from_numpy(y)
