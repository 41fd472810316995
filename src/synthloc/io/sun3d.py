"""SUN3D (Xiao et al., ICCV 2013): `image/`, `depth/`, `intrinsics.txt`, `extrinsics/*.txt`.

- Depth: 16-bit PNG in millimetres whose bits are rotated by 3 (SUN3D / SUN RGB-D's storage):
  metres = (((d >> 3) | (d << 13)) & 0xFFFF) / 1000. Registered to colour.
- `intrinsics.txt`: the 3x3 camera matrix (fx 0 cx; 0 fy cy; 0 0 1).
- `extrinsics/*.txt`: the last file in sorted order (SUN3D keeps revisions, timestamped names) holds N stacked
  3x4 camera-to-world matrices [R | t], one per colour image in sorted order, OpenCV axes.
- Frames pair by sorted order: the k-th image, the k-th depth image, the k-th matrix. When the two image
  folders differ in length, each image takes the depth whose name's timestamp (SUN3D names are
  `<frame>-<timestamp>.<ext>`) is nearest; images without one within `max_dt` are dropped and counted.
- Gravity: SUN3D ships none; HHA estimates it (unless the `gravity` option gives a file or a vector).
- Timestamps: from the names when they carry one (microseconds in SUN3D), else frame index / 30 Hz.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..utils import SynthlocError
from .reader_common import (
    camera_option,
    check_rotations,
    gravity_option,
    image_size,
    intrinsics_from_K,
    orthonormalize,
    read_matrix,
)
from .sequence import Sequence

RATE_HZ = 30.0
_STAMP = re.compile(r"^(\d+)-(\d+)$")
IMAGE_EXT = (".jpg", ".jpeg", ".png")


def decode_sun_depth(raw: np.ndarray) -> np.ndarray:
    """SUN3D/SUN RGB-D stored depth (uint16, bits rotated by 3) -> millimetres (uint16)."""
    d = np.asarray(raw, dtype=np.uint16)
    return ((d >> np.uint16(3)) | (d << np.uint16(13))).astype(np.uint16)


def encode_sun_depth(mm: np.ndarray) -> np.ndarray:
    """Millimetres (uint16) -> SUN3D storage (bits rotated left by 3): the inverse of `decode_sun_depth`."""
    d = np.asarray(mm, dtype=np.uint16)
    return ((d << np.uint16(3)) | (d >> np.uint16(13))).astype(np.uint16)


class Sun3dSequence(Sequence):
    """SUN3D depth: bit-rotated millimetres."""

    def _decode_depth(self, path: Path) -> np.ndarray:
        return decode_sun_depth(super()._decode_depth(path))


def _images(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise SynthlocError(f"{folder.parent}: not a SUN3D folder (no {folder.name}/)")
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXT)


def _stamps(paths: list[Path]) -> np.ndarray | None:
    """Seconds from `<frame>-<timestamp>` names (SUN3D: microseconds), or None when any name lacks one."""
    out = []
    for p in paths:
        m = _STAMP.match(p.stem)
        if not m:
            return None
        out.append(int(m.group(2)) / 1e6)
    return np.array(out, dtype=np.float64)


def read_extrinsics(path: Path, n: int) -> np.ndarray:
    """N stacked 3x4 camera-to-world matrices -> (N, 4, 4); N must be `n` (one per colour image)."""
    M = read_matrix(path, cols=4)
    if len(M) % 3:
        raise SynthlocError(f"{path}: {len(M)} rows of 4 numbers; expected 3 rows per frame (3x4 [R | t])")
    T = np.tile(np.eye(4), (len(M) // 3, 1, 1))
    T[:, :3, :] = M.reshape(-1, 3, 4)
    if len(T) != n:
        raise SynthlocError(f"{path}: {len(T)} camera matrices for {n} colour images (one each, in sorted order)")
    check_rotations(T[:, :3, :3], [f"{path}:{3 * k + 1}" for k in range(len(T))])
    return T


def read_sun3d(
    path: str | Path, camera=None, depth_scale: float = 1000.0, gravity=None, max_dt: float = 0.05
) -> Sequence:
    """Read a SUN3D sequence folder.

    Args:
        camera: override `intrinsics.txt` (mapping fx, fy, cx, cy).
        depth_scale: decoded units per metre (1000: millimetres).
        gravity: a gravity file (relative to the folder), three numbers, or 'none' (default: unknown).
        max_dt: largest colour-depth timestamp gap in seconds when the folders differ in length.
    """
    path = Path(path)
    imgs, deps = _images(path / "image"), _images(path / "depth")
    if not imgs or not deps:
        raise SynthlocError(f"{path}: SUN3D folder without images ({len(imgs)} in image/, {len(deps)} in depth/)")
    ext_dir = path / "extrinsics"
    ext = sorted(ext_dir.glob("*.txt")) if ext_dir.is_dir() else []
    if not ext:
        raise SynthlocError(f"{path}: no extrinsics/*.txt (the camera poses)")
    T, rot_err = orthonormalize(read_extrinsics(ext[-1], len(imgs)))
    dropped = {"no_depth": 0}
    t_img = _stamps(imgs)
    if len(imgs) == len(deps):
        depth_of = np.arange(len(imgs))
        keep = np.arange(len(imgs))
    else:
        t_dep = _stamps(deps)
        if t_img is None or t_dep is None:
            raise SynthlocError(
                f"{path}: {len(imgs)} colour and {len(deps)} depth images whose names carry no "
                f"'<frame>-<timestamp>' to pair them by"
            )
        j = np.clip(np.searchsorted(t_dep, t_img), 1, len(t_dep) - 1)
        j = np.where(np.abs(t_dep[j - 1] - t_img) <= np.abs(t_dep[j] - t_img), j - 1, j)
        ok = np.abs(t_dep[j] - t_img) <= max_dt
        dropped["no_depth"] = int((~ok).sum())
        keep, depth_of = np.flatnonzero(ok), j[ok]
    intr = path / "intrinsics.txt"
    w, h = image_size(deps[0])
    K = camera_option(camera, w, h, source=f"{path} (camera)")
    if K is None:
        if not intr.is_file():
            raise SynthlocError(f"{path}: no intrinsics.txt (and no camera option)")
        K = intrinsics_from_K(read_matrix(intr, rows=3, cols=3), w, h, str(intr))
    ts = t_img[keep] if t_img is not None and np.all(np.diff(t_img[keep]) > 0) else keep / RATE_HZ
    g, g_src = gravity_option(gravity, path)
    return Sun3dSequence(
        name=path.name,
        timestamps=ts,
        rgb_paths=[str(imgs[k]) for k in keep],
        depth_paths=[str(deps[k]) for k in depth_of],
        poses=T[keep],
        intrinsics=K,
        depth_scale=float(depth_scale),
        gravity=g,
        gravity_source="dataset file" if g is not None else "none",
        dropped=int(sum(dropped.values())),
        meta={
            "format": "sun3d",
            "extrinsics": str(ext[-1]),
            "dropped_by": dropped,
            "gravity_file": g_src,
            "max_rotation_error": rot_err,
            "notes": [
                "SUN3D depth decoded: bits rotated right by 3, millimetres",
                f"poses from {ext[-1].name} ({len(ext)} extrinsics file(s); the last in sorted order)",
            ],
        },
    )
