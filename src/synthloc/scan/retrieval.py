"""Coarse candidates for a query: top-k retrieval over the map's database frames.

The database is the real mapping frames (their depth and poses). A learning-free descriptor is a small zero-mean,
unit-norm image (`synthloc.descriptors.small_image`): `depth_thumbnail`, the depth itself area-resized (missing
depth averaged in as 0), `hha_thumbnail`, the HHA encoding (disparity, height, angle; gravity estimated from the
query's own depth, since a query's pose is unknown), or `depth_masked`, the depth thumbnail with missing depth
unknown rather than 0 (`masked_thumbnail`, compared over the cells valid in both: a synthetic view rendered from
the fused map is blank wherever the mapping frames did not look). The learned one, `depth_net` (`net_descriptor`),
runs the project's Siamese depth net (the file `scan.net`: a trained model.pt, or its init.pt, the untrained
baseline a sceptic asks for) on the frame's HHA resized to the net's input, as the descriptor stage does for
rendered frames, and L2-normalises the `net_layer` activations. `orb_bow` is the loop-closure descriptor of
feature-based SLAM (`synthloc.bow`: ORB features of the frame's colour image, words of a vocabulary, TF-IDF,
L2-normalised), on the REAL frames' colour: the vocabulary is the file `scan.bow_vocabulary` (a `train_bow`
vocabulary.npz) or, by default, learnt on the database's own mapping frames (`scan.bow_words` words, the scan's
seed), so it needs no data beyond the capture; synthetic views are depth only, so `orb_bow` takes no views
(`check_descriptor`). Similarity is the dot product (the masked correlation for `depth_masked`); the candidates
are the k most similar database frames, and their poses are the coarse guesses.

The database may be extended with rendered synthetic views (`Database.extend`, `views.view_database`). PoseNet's
pose as one more candidate goes in through `extra_poses` of `candidates.locate` and needs no change here.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..geometry import Intrinsics
from ..utils import SynthlocError

DESCRIPTORS = ("depth_thumbnail", "hha_thumbnail", "depth_masked", "depth_net", "orb_bow")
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


@functools.lru_cache(maxsize=4)
def _load_net(path: str):
    """The Siamese depth branch (CPU, eval) and its meta of a model file, loaded once per process."""
    from ..siamese import load_model

    branch, meta = load_model(path, "cpu")
    if meta.get("modality") != "hha":
        raise SynthlocError(
            f"{path} (config key scan.net): a Siamese net trained on {meta.get('modality')!r} frames; the depth_net "
            "descriptor needs the depth (HHA) net"
        )
    return branch, meta


def net_descriptor(depth: np.ndarray, K: Intrinsics, net: str | None, layer: str = "fc6") -> np.ndarray:
    """`depth_net`: the L2-normalised `layer` activations (float32) of the Siamese depth net in file `net` on the
    frame's HHA (gravity estimated from its depth), resized to the net's input as the descriptor stage does."""
    import torch

    from ..descriptors import l2_normalise
    from ..encode_frames import resize_square
    from ..encodings import hha
    from ..siamese import normalise

    if not net:
        raise SynthlocError(
            "config key scan.net: the depth_net descriptor needs a Siamese depth model file (a train_siamese "
            "model.pt, e.g. results/models/siamese/depth/model.pt, or its init.pt)"
        )
    branch, meta = _load_net(str(net))
    img = resize_square(hha(np.asarray(depth, np.float32), K), int(meta["input_size"]))
    with torch.no_grad():
        f = branch.features(normalise(torch.from_numpy(img[None].copy())), layer)
    return l2_normalise(torch.flatten(f, 1).float().numpy())[0]


def check_descriptor(block: dict, where: str = "config key scan.descriptor") -> None:
    """A descriptor the database can hold: `orb_bow` describes colour images, and synthetic views are depth only."""
    if block["descriptor"] == "orb_bow" and block["views"]["enabled"]:
        raise SynthlocError(
            f"{where}: orb_bow describes the frames' colour images and synthetic views are depth only; set "
            "scan.views.enabled: false (or --views '{enabled: false}') or another descriptor"
        )


def frame_colours(seq, idx, block: dict, where: str):
    """The colour image paths of frames `idx` of `seq` when the descriptor needs them (`orb_bow`), else None; a
    frame without colour is an error naming the folder."""
    if block["descriptor"] != "orb_bow":
        return None
    paths = [seq.rgb_paths[int(i)] for i in idx]
    missing = [float(seq.timestamps[int(i)]) for i, p in zip(idx, paths) if p is None]
    if missing:
        raise SynthlocError(
            f"{where}: {len(missing)} frames have no colour image (first at t = {missing[0]:.3f} s); config key "
            "scan.descriptor orb_bow needs the rgb image of every frame (rgb.txt)"
        )
    return paths


def bow_vocabulary(colours, block: dict):
    """The ORB-BoW vocabulary of the `scan` block: its file `bow_vocabulary`, or learnt on `colours` (the
    database's mapping frames) with `bow_words` words and the scan's seed."""
    from ..bow import Vocabulary, train_vocabulary
    from ..utils import stable_seed

    if block.get("bow_vocabulary"):
        return Vocabulary.load(block["bow_vocabulary"])
    if not colours:
        raise SynthlocError("scan: the orb_bow descriptor needs colour images of the mapping frames to learn words on")
    seed = stable_seed(block["seed"], "scan", "bow")
    return train_vocabulary(colours, k=int(block["bow_words"]), seed=seed, meta={"sources": "scan mapping frames"})


def describe(
    depth: np.ndarray,
    K: Intrinsics,
    kind: str,
    size,
    net: str | None = None,
    layer: str = "fc6",
    colour=None,
    vocabulary=None,
):
    """The descriptor (float32; unit norm or zero, or `masked_thumbnail`'s values and mask) of one z-depth frame
    (m, 0 = missing); `net`, `layer`: the depth net's file and layer (`depth_net` only); `colour` (image or path)
    and `vocabulary`: the frame's colour and the words (`orb_bow` only)."""
    from ..descriptors import small_image

    if kind == "depth_net":
        return net_descriptor(depth, K, net, layer)
    if kind == "orb_bow":
        if colour is None or vocabulary is None:
            raise SynthlocError("scan.descriptor orb_bow: the frame's colour image and a vocabulary are needed")
        return vocabulary.describe(colour)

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
    vocabulary: object = None  # orb_bow: the words the descriptors were made with (queries need the same)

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
            self.vocabulary,
        )

    def subset(self, keep: np.ndarray) -> Database:
        """The frames where `keep` (bool or indices) holds."""
        return Database(
            self.descriptors[keep], self.poses[keep], self.timestamps[keep], self.source[keep], self.vocabulary
        )

    def __len__(self) -> int:
        return len(self.poses)


def describe_block(depth: np.ndarray, K: Intrinsics, block: dict, colour=None, vocabulary=None) -> np.ndarray:
    """`describe` with the completed `scan` block's descriptor keys (descriptor, thumbnail_size, net, net_layer)."""
    kind, size, net, layer = block["descriptor"], block["thumbnail_size"], block.get("net"), block["net_layer"]
    return describe(depth, K, kind, size, net, layer, colour, vocabulary)


def database_from_frames(depths, K: Intrinsics, poses, timestamps, block: dict, colours=None) -> Database:
    """A database of real frames: their descriptors (`describe_block`), poses and timestamps; `colours` (image
    paths, `frame_colours`): for `orb_bow`, whose vocabulary (`bow_vocabulary`) the database keeps."""
    poses, ts = np.asarray(poses, np.float64), np.asarray(timestamps, np.float64)
    if block["descriptor"] == "orb_bow":
        from ..bow import bow_descriptors

        vocab = bow_vocabulary(colours, block)
        desc = bow_descriptors(list(colours), vocab) if len(depths) else np.zeros((0, vocab.k), np.float32)
        return Database(desc, poses, ts, np.full(len(desc), "real"), vocab)
    desc = np.stack([describe_block(d, K, block) for d in depths]) if len(depths) else np.zeros((0, 1), np.float32)
    return Database(desc, poses, ts, np.full(len(desc), "real"))


def top_k(db: Database, query: np.ndarray, k: int, kind: str = "depth_thumbnail") -> np.ndarray:
    """Indices of the k database frames most similar to the query descriptor, best first (ties: lower index).
    Similarity: the dot product, or `masked_similarity` for `depth_masked`."""
    if not len(db):
        raise SynthlocError("scan: the database holds no frames to retrieve from")
    q = np.asarray(query, np.float32)
    sim = masked_similarity(db.descriptors, q) if kind == "depth_masked" else db.descriptors @ q
    order = np.lexsort((np.arange(len(sim)), -sim))
    return order[: min(int(k), len(sim))]
