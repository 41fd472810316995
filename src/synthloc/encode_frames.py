"""The encode_frames stage: every frame of a sequence encoded once for the Siamese nets (HHA for depth, or the RGB
image), resized to the network's square input (aspect not kept, area interpolation), written as the frames file
of `contracts.frames` that training memory-maps. A pair is two row indices into it; frames are never copied per pair.
"""

from __future__ import annotations

import json
import logging
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .contracts.frames import MODALITIES
from .utils import SynthlocError, atomic_path, atomic_write, progress

log = logging.getLogger("synthloc.encode_frames")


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


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule encode_frames: the sequence `seq`'s frames of `conf["modality"]` at `conf["size"]` px (`frames`, `info`)."""
    return encode_frames(
        inputs.seq, outputs.frames, conf["modality"], int(conf["size"]), threads=threads, info_path=outputs.info
    )
