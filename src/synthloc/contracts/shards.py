"""`shards/pairs/{train,val}/`: the Siamese nets' balanced pair shards, written by the build_shards stage
(`synthloc.shards`) and read back for training (`PairSet`, `PairBatches`).

Layout: Parquet files `part-NNNNN.parquet` with the columns PAIR_COLUMNS and `hard` (1 for a pair drawn as a hard
negative), and `index.json` (split, counts, trajectories, shard names, columns). A pair is two row indices into its
trajectory's frames file (`contracts.frames`); every mismatch (a shard naming a frame that does not exist, a frames
file of the wrong shape) is a `SynthlocError` naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..utils import SynthlocError
from .frames import open_frames

PAIR_COLUMNS = ("trajectory", "i", "j", "O", "label")


def write_split(tables: list, out_dir: str | Path, pairs_per_shard: int, split: str) -> list[str]:
    """Write the concatenated pair tables as Parquet shards `part-NNNNN.parquet` (+ `index.json`) atomically."""
    import pandas as pd

    from ..utils import atomic_dir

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


def read_split(split_dir: str | Path):
    """All pair rows of a split folder (its Parquet shards in order), checked for the expected columns: PAIR_COLUMNS
    and `hard` (1 for a pair drawn as a hard negative) and for labels 0 or 1."""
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
        missing = [c for c in (*PAIR_COLUMNS, "hard") if c not in t.columns]
        if missing:
            raise SynthlocError(
                f"{f}: pair shard lacks columns {missing} (expected {[*PAIR_COLUMNS, 'hard']}; rerun build_shards)"
            )
        tables.append(t[[*PAIR_COLUMNS, "hard"]])
    df = pd.concat(tables, ignore_index=True)
    bad = ~df["label"].isin([0, 1])
    if bad.any():
        raise SynthlocError(f"{split_dir}: labels must be 0 or 1 (row {int(np.flatnonzero(bad)[0])})")
    return df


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
