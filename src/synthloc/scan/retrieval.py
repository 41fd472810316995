"""Coarse candidates for a query: top-k retrieval over the map's database frames with a learning-free descriptor.

The database is the real mapping frames (their depth and poses). A descriptor is a small zero-mean, unit-norm
image (`synthloc.descriptors.small_image`): `depth_thumbnail`, the depth itself area-resized (missing depth
averaged in as 0), or `hha_thumbnail`, the HHA encoding (disparity, height, angle; gravity estimated from the
query's own depth, since a query's pose is unknown). Similarity is the dot product; the candidates are the k
most similar database frames, and their poses are the coarse guesses.

Hooks for the next step of issue 23: a database extended with rendered synthetic views (`Database.extend`) and
descriptors of the project's nets (the depth Siamese net fine-tuned on the scan's renders, its untrained init,
ORB-BoW) or PoseNet's pose as one more candidate (`extra_poses` of `candidates.relocalise`) need no change here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Intrinsics
from ..utils import SynthlocError

DESCRIPTORS = ("depth_thumbnail", "hha_thumbnail")


def describe(depth: np.ndarray, K: Intrinsics, kind: str, size) -> np.ndarray:
    """The descriptor (float32, unit norm or zero) of one z-depth frame (m, 0 = missing)."""
    from ..descriptors import small_image

    if kind == "depth_thumbnail":
        return small_image(np.asarray(depth, np.float32), tuple(size))
    if kind == "hha_thumbnail":
        from ..encodings import hha

        return small_image(hha(depth, K), tuple(size))
    raise SynthlocError(f"config key scan.descriptor: {kind!r} is not one of {', '.join(DESCRIPTORS)}")


@dataclass
class Database:
    """Database frames: descriptors (N, F) float32, camera-to-world poses (N, 4, 4), timestamps (N,) s and a
    label per frame (`real` for mapping frames; a hook for `render` views)."""

    descriptors: np.ndarray
    poses: np.ndarray
    timestamps: np.ndarray
    source: np.ndarray

    def extend(self, other: Database) -> Database:
        """This database and another's frames (e.g. rendered views) as one."""
        return Database(
            np.concatenate([self.descriptors, other.descriptors]),
            np.concatenate([self.poses, other.poses]),
            np.concatenate([self.timestamps, other.timestamps]),
            np.concatenate([self.source, other.source]),
        )

    def subset(self, keep: np.ndarray) -> Database:
        """The frames where `keep` (bool or indices) holds."""
        return Database(self.descriptors[keep], self.poses[keep], self.timestamps[keep], self.source[keep])

    def __len__(self) -> int:
        return len(self.poses)


def database_from_frames(depths, K: Intrinsics, poses, timestamps, kind: str, size) -> Database:
    """A database of real frames: their descriptors, poses and timestamps."""
    desc = np.stack([describe(d, K, kind, size) for d in depths]) if len(depths) else np.zeros((0, 1), np.float32)
    return Database(desc, np.asarray(poses, np.float64), np.asarray(timestamps, np.float64), np.full(len(desc), "real"))


def top_k(db: Database, query: np.ndarray, k: int) -> np.ndarray:
    """Indices of the k database frames most similar to the query descriptor, best first (ties: lower index)."""
    if not len(db):
        raise SynthlocError("scan: the database holds no frames to retrieve from")
    sim = db.descriptors @ np.asarray(query, np.float32)
    order = np.lexsort((np.arange(len(sim)), -sim))
    return order[: min(int(k), len(sim))]
