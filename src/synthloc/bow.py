"""ORB bag of visual words (ORB-BoW): the loop-closure baseline of feature-based SLAM, as a place descriptor.

What it is: the place recognition that users of SLAM systems know (ORB-SLAM's loop closing and relocalisation
query a DBoW2 vocabulary of ORB words; Galvez-Lopez and Tardos 2012, Mur-Artal et al. 2015), here as one more
per-frame descriptor of the evaluation, scored like the others by descriptor distance. It is a baseline that a
reader can place the learnt descriptors against, not a substitute for PlacesNet or the depth net, and not
ORB-SLAM's loop detector (which adds covisibility consistency and geometric verification on top of it).

How a frame is described:
- ORB features (OpenCV, `n_features` per image, default 500, FAST + Harris ranking on an 8-level 1.2 pyramid) on
  the grey full-resolution colour image;
- every 256-bit descriptor becomes the word of its nearest vocabulary centre;
- TF-IDF: term frequency (word count / feature count of the image) times the word's inverse document frequency
  log(N / n_w) over the N training images with features (n_w: those containing word w, at least 1);
- L2-normalised, so the Euclidean distance the evaluation takes ranks pairs as the cosine similarity does
  (d^2 = 2 - 2 cos; TF-IDF is non-negative, so d lies in [0, sqrt 2]).
An image without ORB features (or whose words all have IDF 0) gets the zero row. In the evaluation (Euclidean
distances of the rows) it is at distance 1 from every frame with features, midway in [0, sqrt 2], and at
distance 0 from another featureless frame: two featureless frames would be taken for the best match.
`extract` counts such frames in meta.yaml (`frames_without_features`) and warns.

The vocabulary (`train_vocabulary`) is learnt on the colour frames of the TRAINING trajectories only
(`roles.siamese_train`, the synthetic renders the nets train on), never on evaluated sequences: k words
(default 500) from scikit-learn's MiniBatchKMeans, seeded, on the descriptors' bits unpacked to 0/1 floats
(a seeded subsample of at most `max_descriptors`); IDF from all training images.

How it differs from DBoW2:
- a flat vocabulary of k words from one k-means, instead of a vocabulary tree (hierarchical k-means, k^L words
  at the leaves: the tree makes the lookup logarithmic and allows millions of words; with k = 500 a flat
  nearest-centre search costs little);
- k-means in Euclidean space on the 0/1 bits, whose centres are the bits' means (real numbers in [0, 1]), instead
  of DBoW2's k-medians / k-majority in Hamming distance with binary centres; a word is the centre nearest in
  Euclidean distance to the descriptor's bits;
- the score is the Euclidean distance of L2-normalised TF-IDF vectors (cosine), instead of DBoW2's default L1
  score 1 - |v/|v| - w/|w||_1 / 2; there is no inverted or direct index (every pair is scored) and no temporal
  consistency or geometric check.

Reproducibility: ORB is deterministic; k-means is seeded (`stable_seed(seed, "bow", ...)`), so the same images,
settings and seed give the same vocabulary (on the same machine, threads and versions), and the vocabulary is
saved with fixed bytes (`utils.atomic_npz`). The centres are rounded to multiples of 2^-16: the dot product of
0/1 bits with them is then exact in float32 in any summation order (every partial sum is a multiple of 2^-16
below 2^8, within float32's 24-bit significand), so a descriptor's word does not depend on BLAS, threads or
how many descriptors are assigned at once.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .utils import SynthlocError, atomic_npz, progress, stable_seed

BOW_VOCABULARY = "models/bow/vocabulary.npz"  # under results: the train_bow rule's output

log = logging.getLogger("synthloc.bow")

FORMAT = "synthloc-orb-bow-1"
BITS = 256  # an ORB descriptor: 32 bytes
QUANTUM = 2.0**-16  # centres are multiples of it (exact assignment, see the module docstring)
ORB_DEFAULTS = {
    "n_features": 500,
    "scale_factor": 1.2,
    "n_levels": 8,
    "edge_threshold": 31,
    "patch_size": 31,
    "fast_threshold": 20,
    "score": "harris",
}
KMEANS = {"batch_size": 1024, "max_iter": 100, "max_no_improvement": 10, "n_init": 1, "init": "k-means++"}
_CHUNK = 8192  # descriptors assigned per matrix product


# -- features ------------------------------------------------------------------------------------------------
def orb_settings(n_features: int | None = None, **overrides) -> dict:
    """ORB settings: `ORB_DEFAULTS` with `n_features` (and any other key) replaced."""
    s = dict(ORB_DEFAULTS, **overrides)
    if n_features is not None:
        s["n_features"] = int(n_features)
    unknown = set(s) - set(ORB_DEFAULTS)
    if unknown:
        raise SynthlocError(f"ORB settings: unknown keys {sorted(unknown)}")
    if int(s["n_features"]) < 1:
        raise SynthlocError(f"ORB settings: n_features must be >= 1, got {s['n_features']}")
    return s


def detector(settings: dict):
    """An OpenCV ORB detector with these settings (`orb_settings`); reuse it across images."""
    import cv2

    return cv2.ORB_create(
        nfeatures=int(settings["n_features"]),
        scaleFactor=float(settings["scale_factor"]),
        nlevels=int(settings["n_levels"]),
        edgeThreshold=int(settings["edge_threshold"]),
        firstLevel=0,
        WTA_K=2,
        scoreType=cv2.ORB_HARRIS_SCORE if settings["score"] == "harris" else cv2.ORB_FAST_SCORE,
        patchSize=int(settings["patch_size"]),
        fastThreshold=int(settings["fast_threshold"]),
    )


def grey(image) -> np.ndarray:
    """A uint8 image (H x W grey, H x W x 3 RGB, or a path to an image file) as H x W grey uint8."""
    import cv2

    if isinstance(image, (str, Path)):
        from .io.images import read_rgb

        image = read_rgb(image)
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise SynthlocError(f"ORB-BoW: images must be uint8, got {img.dtype}")
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)
    raise SynthlocError(f"ORB-BoW: expected an H x W or H x W x 3 image, got shape {img.shape}")


def orb_features(image, settings: dict | None = None, det=None) -> np.ndarray:
    """The ORB descriptors of an image (see `grey` for what it may be): M x 32 uint8, M = 0 without features.
    `det`: a `detector` of these settings to reuse."""
    det = det if det is not None else detector(settings or ORB_DEFAULTS)
    _, d = det.detectAndCompute(grey(image), None)
    return np.zeros((0, BITS // 8), np.uint8) if d is None else np.ascontiguousarray(d, dtype=np.uint8)


def unpack_bits(desc: np.ndarray) -> np.ndarray:
    """M x 32 uint8 ORB descriptors as M x 256 float32 0/1 (the space k-means clusters in)."""
    return np.unpackbits(np.asarray(desc, np.uint8), axis=1).astype(np.float32)


# -- the vocabulary --------------------------------------------------------------------------------------------
@dataclass
class Vocabulary:
    """k visual words: `centres` (k x 256 float32, the mean bits of each word's descriptors, multiples of 2^-16),
    `idf` (k float64) and `meta` (k, n_images, n_descriptors, the ORB and k-means settings, the seed, sources).

    Saved as `.npz` (`save`, `load`: arrays `centres`, `idf`, and `meta` as a JSON string; no pickle)."""

    centres: np.ndarray
    idf: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.centres = np.asarray(self.centres, np.float32)
        self.idf = np.asarray(self.idf, np.float64)
        if self.centres.ndim != 2 or self.centres.shape[1] != BITS or self.idf.shape != (self.centres.shape[0],):
            raise SynthlocError(
                f"ORB-BoW vocabulary: expected k x {BITS} centres and k IDF weights, got "
                f"{self.centres.shape} and {self.idf.shape}"
            )
        # |c|^2 / 2, exact in float64 (multiples of 2^-33 below 2^8)
        self._half_sq = (self.centres.astype(np.float64) ** 2).sum(axis=1) / 2

    @property
    def k(self) -> int:
        return int(self.centres.shape[0])

    @property
    def orb(self) -> dict:
        """The ORB settings the vocabulary was learnt with (descriptors must use the same)."""
        return orb_settings(**self.meta.get("orb", {}))

    def words(self, desc: np.ndarray) -> np.ndarray:
        """The word (nearest centre, squared Euclidean distance to the 0/1 bits) of each M x 32 uint8 descriptor."""
        desc = np.asarray(desc, np.uint8)
        out = np.empty(len(desc), np.int64)
        ct = np.ascontiguousarray(self.centres.T)
        for s in range(0, len(desc), _CHUNK):
            # |x - c|^2 / 2 = |x|^2 / 2 - x.c + |c|^2 / 2, and |x|^2 is the same for every centre; x.c is exact in
            # float32 (see the module docstring), the rest in float64: the nearest centre is found exactly
            d = (unpack_bits(desc[s : s + _CHUNK]) @ ct).astype(np.float64)
            np.subtract(self._half_sq[None, :], d, out=d)
            out[s : s + len(d)] = np.argmin(d, axis=1)
        return out

    def tfidf(self, desc: np.ndarray) -> np.ndarray:
        """The L2-normalised TF-IDF vector (k float32) of one image's descriptors; zero without features."""
        v = np.zeros(self.k, np.float64)
        if len(desc):
            v = np.bincount(self.words(desc), minlength=self.k) / len(desc) * self.idf
        n = np.linalg.norm(v)
        return (v / n if n > 0 else np.zeros_like(v)).astype(np.float32)

    def describe(self, image, det=None) -> np.ndarray:
        """`tfidf` of an image's ORB features (with the vocabulary's ORB settings)."""
        return self.tfidf(orb_features(image, self.orb, det))

    def save(self, path: str | Path) -> None:
        """Write the vocabulary as `.npz` (fixed bytes for the same vocabulary; loads without pickle)."""
        meta = json.dumps(self.meta, sort_keys=True, allow_nan=False)
        atomic_npz({"format": np.array(FORMAT), "centres": self.centres, "idf": self.idf, "meta": np.array(meta)}, path)

    @classmethod
    def load(cls, path: str | Path) -> Vocabulary:
        path = Path(path)
        if not path.exists():
            raise SynthlocError(f"{path}: ORB-BoW vocabulary not found (run the train_bow rule)")
        try:
            with np.load(path, allow_pickle=False) as z:
                fmt = str(z["format"]) if "format" in z.files else None
                if fmt != FORMAT:
                    raise SynthlocError(f"{path}: not an ORB-BoW vocabulary (format {fmt!r}, expected {FORMAT!r})")
                centres, idf, meta = z["centres"], z["idf"], json.loads(str(z["meta"]))
        except SynthlocError:
            raise
        except (OSError, ValueError, KeyError) as e:
            raise SynthlocError(f"{path}: cannot read ORB-BoW vocabulary ({e})") from None
        return cls(centres, idf, meta)


def _images(images, desc: str):
    """Iterate over images (a list or a lazy iterable: frames are decoded one at a time) with a progress bar."""
    if isinstance(images, (str, Path, np.ndarray)):
        raise SynthlocError("ORB-BoW: expected a list of images or image paths, got a single one")
    return progress(images, total=len(images) if hasattr(images, "__len__") else None, desc=desc)


def train_vocabulary(
    images: Iterable,
    k: int = 500,
    seed: int = 0,
    max_descriptors: int = 100_000,
    n_features: int = ORB_DEFAULTS["n_features"],
    meta: dict | None = None,
) -> Vocabulary:
    """Learn a k-word vocabulary and its IDF weights from training images (uint8 arrays or image paths).

    ORB features of every image; MiniBatchKMeans (`KMEANS`, seeded from `seed`) on the bits of at most
    `max_descriptors` of them (a seeded uniform subsample); every descriptor assigned to its nearest centre;
    IDF log(N / n_w) over the N images with features. `meta` adds to the vocabulary's meta (e.g. sources).
    """
    from sklearn import __version__ as sklearn_version
    from sklearn.cluster import MiniBatchKMeans

    k, max_descriptors = int(k), int(max_descriptors)
    if k < 2:
        raise SynthlocError(f"config key baselines.bow_words: need at least 2 words, got {k}")
    orb = orb_settings(n_features)
    det = detector(orb)
    tic = time.perf_counter()
    per_image = [orb_features(im, orb, det) for im in _images(images, "ORB (vocabulary)")]
    t_orb = time.perf_counter() - tic
    if not per_image:
        raise SynthlocError("ORB-BoW: no training images")
    counts = np.array([len(d) for d in per_image])
    n_desc = int(counts.sum())
    if n_desc < k:
        raise SynthlocError(
            f"ORB-BoW: {n_desc} ORB descriptors in {len(per_image)} training images, fewer than the "
            f"{k} words asked for (config key baselines.bow_words)"
        )
    all_desc = np.concatenate(per_image)
    if n_desc > max_descriptors:
        pick = np.sort(
            np.random.default_rng(stable_seed(seed, "bow", "subsample")).choice(n_desc, max_descriptors, False)
        )
        sample = all_desc[pick]
    else:
        sample = all_desc
    tic = time.perf_counter()
    km = MiniBatchKMeans(n_clusters=k, random_state=stable_seed(seed, "bow", "kmeans"), **KMEANS)
    km.fit(unpack_bits(sample))
    t_km = time.perf_counter() - tic
    centres = (np.round(km.cluster_centers_.astype(np.float64) / QUANTUM) * QUANTUM).astype(np.float32)
    vocab = Vocabulary(centres, np.zeros(k))
    tic = time.perf_counter()
    words = vocab.words(all_desc)
    image_of = np.repeat(np.arange(len(per_image)), counts)
    df = np.bincount(np.unique(image_of * k + words) % k, minlength=k)  # images containing each word
    n_with = int((counts > 0).sum())
    vocab.idf = np.log(n_with / np.maximum(df, 1))
    t_assign = time.perf_counter() - tic
    vocab.meta = {
        "format": FORMAT,
        "k": k,
        "n_images": len(per_image),
        "n_images_with_features": n_with,
        "n_descriptors": n_desc,
        "n_descriptors_kmeans": int(len(sample)),
        "max_descriptors": max_descriptors,
        "seed": int(seed),
        "orb": orb,
        "kmeans": {**KMEANS, "n_steps": int(km.n_steps_), "inertia_per_descriptor": float(km.inertia_ / len(sample))},
        "unused_words": int((df == 0).sum()),
        "centres_quantum": QUANTUM,
        "idf": "log(N / n_w), N = training images with features, n_w = those containing word w (>= 1)",
        "sklearn": sklearn_version,
        **(meta or {}),
    }
    log.info(
        "ORB-BoW vocabulary: %d words from %d of %d descriptors (%d images, %.0f per image); ORB %.1f s "
        "(%.1f ms/image), k-means %.1f s (%d steps), assignment and IDF %.1f s",
        k,
        len(sample),
        n_desc,
        len(per_image),
        counts.mean(),
        t_orb,
        1e3 * t_orb / len(per_image),
        t_km,
        km.n_steps_,
        t_assign,
    )
    return vocab


def one_blas_thread():
    """A context in which BLAS runs on one thread: a frame's product (500 x 256 by 256 x k) is too small to gain
    from more, and on busy cores a second BLAS thread made it 5-10x slower (2 ms -> 15 ms)."""
    from threadpoolctl import threadpool_limits  # scikit-learn's dependency

    return threadpool_limits(limits=1, user_api="blas")


def bow_descriptors(images: Iterable, vocab: Vocabulary) -> np.ndarray:
    """The ORB-BoW descriptors (N x k float32, rows unit-norm or zero) of images (uint8 arrays or paths)."""
    det = detector(vocab.orb)
    with one_blas_thread():
        rows = [vocab.describe(im, det) for im in _images(images, "ORB-BoW")]
    return np.stack(rows) if rows else np.zeros((0, vocab.k), np.float32)


# -- the workflow's stage ---------------------------------------------------------------------------------------
def _frames(seqs: list) -> Iterable[np.ndarray]:
    """Every colour frame of the sequences, decoded one at a time."""
    for seq in seqs:
        for i in range(len(seq)):
            yield seq.rgb(i)


def train_bow_job(
    seq_dirs,
    out_npz,
    k: int = 500,
    seed: int = 0,
    n_features: int = ORB_DEFAULTS["n_features"],
    max_descriptors: int = 100_000,
) -> dict:
    """The train_bow rule: a vocabulary from every colour frame (full resolution) of the training trajectories'
    TUM folders `seq_dirs`, written to `out_npz`. Returns its meta."""
    from .io.tum_folder import read_sequence

    folders = [str(f) for f in seq_dirs]
    if not folders:
        raise SynthlocError("ORB-BoW: no training trajectories (roles.siamese_train is empty)")
    seqs = [read_sequence(f) for f in folders]
    vocab = train_vocabulary(
        _frames(seqs),
        k=k,
        seed=seed,
        max_descriptors=max_descriptors,
        n_features=n_features,
        meta={"sources": {f: len(s) for f, s in zip(folders, seqs)}},
    )
    vocab.save(out_npz)
    return vocab.meta


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule train_bow: the ORB vocabulary from the training sequences `seqs` into `vocabulary`."""
    train_bow_job(
        list(inputs.seqs),
        outputs.vocabulary,
        k=int(conf["words"]),
        seed=int(conf["seed"]),
        n_features=int(conf["features"]),
        max_descriptors=int(conf["max_descriptors"]),
    )
