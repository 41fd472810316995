"""Image file I/O with clear errors: 16-bit depth PNGs and 8-bit colour images (PNG/JPEG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import TUM_DEPTH_SCALE
from ..utils import SynthlocError, atomic_path


def read_depth_png(path: str | Path) -> np.ndarray:
    """A single-channel 16-bit image as stored (uint16), unchanged."""
    import cv2

    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{path}: depth image not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SynthlocError(f"{path}: cannot decode depth image")
    if img.ndim != 2:
        raise SynthlocError(f"{path}: depth image must have one channel, has {img.shape[2]}")
    if img.dtype != np.uint16:
        raise SynthlocError(f"{path}: depth image must be 16-bit, is {img.dtype}")
    return img


def read_rgb(path: str | Path) -> np.ndarray:
    """A colour image as uint8 (H, W, 3) in RGB order (grey images are expanded)."""
    import cv2

    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{path}: colour image not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SynthlocError(f"{path}: cannot decode colour image")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.shape[2] == 4:
        img = img[:, :, :3]
    return np.ascontiguousarray(img[:, :, ::-1])


def write_depth_png(path: str | Path, depth_m: np.ndarray, scale: float = TUM_DEPTH_SCALE) -> None:
    """Write z-depth in metres as a uint16 PNG (value = round(depth * scale), 0 = missing), atomically."""
    import cv2

    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    v = np.rint(d * scale)
    v[(v < 0) | (v > 65535)] = 0
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), v.astype(np.uint16)):
            raise SynthlocError(f"{path}: cannot write PNG")


def write_rgb_png(path: str | Path, rgb: np.ndarray) -> None:
    """Write an RGB uint8 image as PNG, atomically."""
    import cv2

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8)[:, :, ::-1])):
            raise SynthlocError(f"{path}: cannot write PNG")
