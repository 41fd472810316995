"""HHA images of a sequence as PNG files: the `synthloc hha` stage on a TUM folder or a folder of depth PNGs.

Full resolution: each frame's HHA (`encodings.hha`, gravity from the sequence's poses where it knows gravity, else
estimated from the frame's normals) as an RGB PNG (R = disparity, G = height, B = angle), named after the depth
file. With `size`, the frames are the workflow's Siamese input instead: `encode_frames.encode_sequence` writes the
`hha.npy` (N x S x S x 3) and `hha.json` that the encode_frames rule writes, byte for byte, and the PNGs show
those same arrays.
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .utils import SynthlocError, progress

log = logging.getLogger("synthloc.hha")


def png_names(seq) -> list[str]:
    """The output PNG name of each frame: its depth file's stem (unique within a sequence folder)."""
    names = [f"{Path(p).stem}.png" for p in seq.depth_paths]
    if len(set(names)) != len(names):
        raise SynthlocError(f"{seq.name}: two depth files share a name; HHA PNGs are named after them")
    return names


def check_valid_depth(seq, checks: dict | None, threads: int = 1, where: str | None = None) -> None:
    """Stop before any HHA is written when more than `checks.max_frames_without_points` of the frames have no
    valid depth pixel (their HHA would be black), warn about fewer: what overlap does with frames without points.

    Why: all-zero depth (a wrong folder, a failed export) gave black images and exit status 0."""
    from .io.checks import Checks, check_points

    def valid(i: int) -> int:
        d = seq.depth(i)
        return int(np.count_nonzero(np.isfinite(d) & (d > 0)))

    with ThreadPoolExecutor(max(1, int(threads))) as ex:
        counts = list(ex.map(valid, range(len(seq))))
    where = f"HHA of {where or seq.name}"
    check_points(counts, Checks.from_config(checks), where, "their HHA would be black", "their HHA images are black")


def write_hha(
    seq,
    out_dir: str | Path,
    size: int | None = None,
    threads: int = 1,
    source: str | None = None,
    checks: dict | None = None,
) -> dict:
    """Write the HHA PNG of every frame of `seq` to `out_dir` (and, with `size`, hha.npy and hha.json there),
    after `check_valid_depth` (config block `checks`).

    Returns {"frames", "size", "gravity", "files"}."""
    from .encode_frames import encode_sequence, gravity_source
    from .encodings import hha
    from .io.images import write_rgb_png

    n = len(seq)
    if n == 0:
        raise SynthlocError(f"{seq.name}: no frames")
    names = png_names(seq)
    check_valid_depth(seq, checks, threads, source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if size is not None:
        encode_sequence(
            seq, out / "hha.npy", "hha", int(size), threads=threads, info_path=out / "hha.json", source=source
        )
        frames = np.load(out / "hha.npy", mmap_mode="r")

        def one(i: int) -> None:
            write_rgb_png(out / names[i], frames[i])

        desc = "write PNGs"
    else:

        def one(i: int) -> None:
            write_rgb_png(out / names[i], hha(seq.depth(i), seq.intrinsics, gravity_cam=seq.gravity_camera(i)))

        desc = f"hha {seq.name}"
    with ThreadPoolExecutor(max(1, int(threads))) as ex:
        list(progress(ex.map(one, range(n)), total=n, desc=desc))
    info = {"frames": n, "size": size, "gravity": gravity_source(seq), "files": names}
    log.info(
        "%s: %d HHA images (%s, gravity: %s) -> %s",
        seq.name,
        n,
        f"{size} px" if size else "full size",
        info["gravity"],
        out,
    )
    return info
