"""Coarse candidates for a query: top-k retrieval over the map's database frames with a learning-free descriptor.

The database is the real mapping frames (their depth and poses). A descriptor is a small zero-mean, unit-norm
image (`synthloc.descriptors.small_image`): `depth_thumbnail`, the depth itself area-resized (missing depth
averaged in as 0), `hha_thumbnail`, the HHA encoding (disparity, height, angle; gravity estimated from the
query's own depth, since a query's pose is unknown), or `depth_masked`, the depth thumbnail with missing depth
unknown rather than 0 (`masked_thumbnail`, compared over the cells valid in both: a synthetic view rendered from
the fused map is blank wherever the mapping frames did not look). Similarity is the dot product (the masked
correlation for `depth_masked`); the candidates are the k most similar database frames, and their poses are the
coarse guesses.

The database may be extended with rendered synthetic views (`Database.extend`, `views.view_database`). Hooks
for the next step of issue 23: descriptors of the project's nets (the depth Siamese net fine-tuned on the scan's
renders, its untrained init, ORB-BoW) or PoseNet's pose as one more candidate (`extra_poses` of
`candidates.relocalise`) need no change here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Intrinsics
from ..utils import SynthlocError

DESCRIPTORS = ("depth_thumbnail", "hha_thumbnail", "depth_masked")
MASKED_MIN_CELLS = 0.3  # depth_masked: pairs sharing fewer valid cells than this share of all score -1
MASKED_FULL_CELLS = 0.6  # ... and their correlation is scaled down below this share (little overlap, little trust)


def masked_thumbnail(depth: np.ndarray, size) -> np.ndarray:
    """`depth_masked`: the mean depth of the valid pixels of each cell of a `size` (width, height) grid and whether
    at least half the cell's pixels are valid, concatenated (2 F values, float32). A missing pixel is unknown, not
    0 m: a view rendered from a fused map has holes wherever the mapping frames did not look, and a real frame
    has holes at edges and beyond range; the similarity (`masked_similarity`) only compares cells valid in both."""
    import cv2

    d = np.asarray(depth, np.float32)
    m = (d > 0).astype(np.float32)
    wh = tuple(int(x) for x in size)
    s = cv2.resize(d * m, wh, interpolation=cv2.INTER_AREA)
    w = cv2.resize(m, wh, interpolation=cv2.INTER_AREA)
    ok = w >= 0.5
    return np.concatenate([np.where(ok, s / np.maximum(w, 1e-6), 0.0).ravel(), ok.ravel()]).astype(np.float32)


def masked_similarity(db: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Pearson correlation of the query's cells with each database entry's, over the cells valid in both (N,),
    times min(1, shared / (MASKED_FULL_CELLS F)); -1 where they share fewer than MASKED_MIN_CELLS F cells. Five
    matrix products over the database: no loop over entries."""
    F = query.shape[0] // 2
    E, Me = db[:, :F].astype(np.float64), db[:, F:].astype(np.float64)
    x, mq = query[:F].astype(np.float64), query[F:].astype(np.float64)
    M = Me * mq
    n = M.sum(axis=1)
    nn = np.maximum(n, 1.0)
    sx, sy = M @ x, (E * M).sum(axis=1)
    cov = (E * M) @ x - sx * sy / nn
    vx, vy = M @ (x * x) - sx**2 / nn, (E * E * M).sum(axis=1) - sy**2 / nn
    r = cov / np.sqrt(np.maximum(vx * vy, 1e-12))
    return np.where(n >= MASKED_MIN_CELLS * F, r * np.minimum(1.0, n / (MASKED_FULL_CELLS * F)), -1.0)


def describe(depth: np.ndarray, K: Intrinsics, kind: str, size) -> np.ndarray:
    """The descriptor (float32; unit norm or zero, or `masked_thumbnail`'s values and mask) of one z-depth frame
    (m, 0 = missing)."""
    from ..descriptors import small_image

    if kind == "depth_thumbnail":
        return small_image(np.asarray(depth, np.float32), tuple(size))
    if kind == "hha_thumbnail":
        from ..encodings import hha

        return small_image(hha(depth, K), tuple(size))
    if kind == "depth_masked":
        return masked_thumbnail(depth, size)
    raise SynthlocError(f"config key scan.descriptor: {kind!r} is not one of {', '.join(DESCRIPTORS)}")


@dataclass
class Database:
    """Database frames: descriptors (N, F) float32, camera-to-world poses (N, 4, 4), timestamps (N,) s and a
    label per frame (`real` for mapping frames, `render` for synthetic views, `scan.views`)."""

    descriptors: np.ndarray
    poses: np.ndarray
    timestamps: np.ndarray
    source: np.ndarray

    def extend(self, other: Database) -> Database:
        """This database and another's frames (e.g. rendered views) as one (an empty one adds nothing)."""
        if not len(other):
            return self
        if not len(self):
            return other
        if other.descriptors.shape[1] != self.descriptors.shape[1]:
            raise SynthlocError(
                f"scan: database descriptors of {self.descriptors.shape[1]} and {other.descriptors.shape[1]} "
                "values cannot be joined (different descriptor or thumbnail size)"
            )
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


def top_k(db: Database, query: np.ndarray, k: int, kind: str = "depth_thumbnail") -> np.ndarray:
    """Indices of the k database frames most similar to the query descriptor, best first (ties: lower index).
    Similarity: the dot product, or `masked_similarity` for `depth_masked`."""
    if not len(db):
        raise SynthlocError("scan: the database holds no frames to retrieve from")
    q = np.asarray(query, np.float32)
    sim = masked_similarity(db.descriptors, q) if kind == "depth_masked" else db.descriptors @ q
    order = np.lexsort((np.arange(len(sim)), -sim))
    return order[: min(int(k), len(sim))]
