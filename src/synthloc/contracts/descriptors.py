"""`descriptors/<dataset>/<sequence>/`: one sequence's frame descriptors, written by `extract_descriptors` and read
by the joint model, the evaluation, the previews and the studies.

Layout: `<stem>.npy` per method (float32 N x F, frames in the order of the sequence's depth.txt; `FILES` maps the
evaluation's method names to the stems), `frames.csv` (columns index, timestamp (s, strictly increasing), rgb,
depth; one row a frame) and `meta.yaml` (the networks, layers and departures behind the matrices). Readers check
what they read and name the file in one line; this module imports neither torch nor a stage, so the evaluation
can name the files without importing the networks that made them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..utils import SynthlocError, atomic_path, atomic_write

# the evaluation's method names -> their descriptor file stems (<stem>.npy per sequence)
FILES = {
    "Depth": "depth",
    "Depth-untrained": "depth_untrained",
    "HHA-thumbnail": "hha_thumbnail",
    "Thumbnail": "thumbnail",
    "Intensity": "intensity",
    "Intensity-ImageNet": "intensity_imagenet",
    "ORB-BoW": "orb_bow",
}
FRAMES = "frames.csv"
META = "meta.yaml"
FRAME_COLUMNS = ("index", "timestamp", "rgb", "depth")


def folder(key: str) -> str:
    """The descriptor folder of the sequence `key` ("dataset/sequence") relative to the results folder."""
    return f"descriptors/{key}"


def matrix_name(stem: str) -> str:
    """The file name of a method's matrix (`stem` a value of FILES)."""
    return f"{stem}.npy"


# -- matrices ----------------------------------------------------------------------------------------------------
def write_matrix(path: str | Path, X: np.ndarray) -> None:
    """Write an N x F matrix as contiguous float32, atomically."""
    X = np.asarray(X)
    if X.ndim != 2:
        raise SynthlocError(f"{path}: descriptors must be an N x F matrix, got shape {X.shape}")
    with atomic_path(path) as tmp:
        np.save(tmp, np.ascontiguousarray(X, dtype=np.float32))


def read_matrix(path: str | Path, n: int | None = None) -> np.ndarray:
    """A descriptor matrix as float64, checked: 2-D with at least one column, finite, `n` rows if given."""
    try:
        X = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise SynthlocError(f"{path}: cannot read descriptors ({e})") from None
    if X.ndim != 2 or X.shape[1] < 1:
        raise SynthlocError(f"{path}: descriptors must be an N x F matrix, got shape {X.shape}")
    if n is not None and X.shape[0] != n:
        raise SynthlocError(f"{path}: {X.shape[0]} descriptor rows but the overlap matrix has {n} frames")
    X = np.asarray(X, dtype=np.float64)
    if not np.isfinite(X).all():
        raise SynthlocError(f"{path}: descriptors contain NaN or infinite values")
    return X


# -- frames.csv --------------------------------------------------------------------------------------------------
def write_frames(path: str | Path, table) -> None:
    """Write the frames table (a DataFrame with FRAME_COLUMNS) atomically, byte-stable."""
    missing = [c for c in FRAME_COLUMNS if c not in table.columns]
    if missing:
        raise SynthlocError(f"{path}: the frames table lacks the columns {missing}")
    with atomic_write(path, "w") as fh:
        table.to_csv(fh, index=False, lineterminator="\n")


def read_timestamps(path: str | Path, n: int | None = None, what: str = "the overlap matrix") -> np.ndarray:
    """The frames' timestamps (s) from frames.csv, checked: finite, strictly increasing and, with `n`, one per
    frame of `what`; one line naming the file otherwise."""
    import pandas as pd

    from ..protocols import check_timestamps

    try:
        t = pd.read_csv(path)["timestamp"].to_numpy(dtype=np.float64)
    except (OSError, KeyError, ValueError, pd.errors.ParserError) as e:
        raise SynthlocError(f"{path}: cannot read the frames' timestamps ({e})") from None
    if n is not None and len(t) != n:
        raise SynthlocError(f"{path}: {len(t)} frames, but {what} has {n}")
    return check_timestamps(t, str(path))


# -- meta.yaml ---------------------------------------------------------------------------------------------------
def write_meta(path: str | Path, meta: dict) -> None:
    """Write the metadata (plain YAML, keys in the given order) atomically."""
    import yaml

    with atomic_write(path, "w") as fh:
        yaml.safe_dump(meta, fh, sort_keys=False)


def read_meta(path: str | Path | None) -> dict:
    """The metadata as a dict ({} for no path); one line naming the file when it cannot be read."""
    import yaml

    if not path:
        return {}
    try:
        meta = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read descriptor metadata ({e})") from None
    if not isinstance(meta, dict):
        raise SynthlocError(f"{path}: descriptor metadata must be a mapping, found {type(meta).__name__}")
    return meta
