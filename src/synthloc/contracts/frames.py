"""`shards/frames/{dataset}/{sequence}/{modality}.npy`: a sequence's frames at the Siamese nets' input size.

Layout: one uint8 ``N x S x S x 3`` ``.npy`` (HHA for depth, or the RGB image, resized to a square) and its sidecar
``{modality}.json`` (sequence, modality, frames, size, shape, gravity, resize, timestamps). The encode_frames stage
(`synthloc.encode_frames`) writes both; the pair shards' training reader (`contracts.shards.PairSet`), the
descriptor stage and the CLI read them through `open_frames` / `check_frames_modality`, which check what they read.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..utils import SynthlocError

MODALITIES = ("hha", "rgb")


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


def frames_paths(frames_root: str | Path, trajectories, modality: str) -> dict[str, Path]:
    """trajectory id -> its frames file `frames_root/{dataset}/{sequence}/{modality}.npy`."""
    return {t: Path(frames_root) / t / f"{modality}.npy" for t in trajectories}
