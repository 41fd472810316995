"""The one in-memory RGB-D sequence type that every reader returns and every stage consumes.

Frames are loaded lazily (a sequence of thousands of frames must not sit in memory); subclasses only change
how a file decodes (`_decode_depth`, `_decode_rgb`), e.g. SUN3D's bit-rotated millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geometry import TUM_DEPTH_SCALE, Intrinsics
from ..utils import SynthlocError


@dataclass
class Sequence:
    """An RGB-D sequence: per frame an RGB image, a z-depth image (metres, 0 = missing) and a camera-to-world pose.

    Attributes:
        name: a label for messages (e.g. the folder).
        timestamps: (N,) float64 seconds (the depth frame's timestamp).
        rgb_paths, depth_paths: per-frame files (rgb may be None where a sequence has no colour).
        poses: (N, 4, 4) camera-to-world, OpenCV camera axes.
        intrinsics: the depth camera (RGB is assumed registered unless `rgb_registered` is False).
        depth_scale: stored depth units per metre (5000 for TUM PNGs, 1000 for millimetres).
        gravity: world-frame unit vector pointing down, or None when unknown.
        gravity_source: where `gravity` came from ("pose", "dataset file", "none"), for the report.
        dropped: frames that were skipped (no pose / no depth) when reading, for the report.
        rgb_registered: False when colour and depth come from different cameras (7-Scenes).
        meta: anything else a reader wants to record (source format, distortion, ...).
    """

    name: str
    timestamps: np.ndarray
    rgb_paths: list
    depth_paths: list
    poses: np.ndarray
    intrinsics: Intrinsics
    depth_scale: float = TUM_DEPTH_SCALE
    gravity: np.ndarray | None = None
    gravity_source: str = "none"
    dropped: int = 0
    rgb_registered: bool = True
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.depth_paths)
        if not (len(self.timestamps) == len(self.rgb_paths) == n == len(self.poses)):
            raise SynthlocError(
                f"{self.name}: inconsistent sequence ({len(self.timestamps)} timestamps, {len(self.rgb_paths)} "
                f"rgb, {n} depth, {len(self.poses)} poses)"
            )
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64)
        self.poses = np.asarray(self.poses, dtype=np.float64).reshape(n, 4, 4)
        if self.gravity is not None:
            g = np.asarray(self.gravity, dtype=np.float64)
            self.gravity = g / np.linalg.norm(g)

    def __len__(self) -> int:
        return len(self.depth_paths)

    # -- decoding hooks -------------------------------------------------------------------------------------
    def _decode_depth(self, path: Path) -> np.ndarray:
        """Raw stored depth values of one file (uint16 PNG by default)."""
        from .images import read_depth_png

        return read_depth_png(path)

    def _decode_rgb(self, path: Path) -> np.ndarray:
        from .images import read_rgb

        return read_rgb(path)

    # -- frames ---------------------------------------------------------------------------------------------
    def depth(self, i: int) -> np.ndarray:
        """Frame i's z-depth in metres, float32, 0 where missing."""
        raw = self._decode_depth(Path(self.depth_paths[i]))
        d = raw.astype(np.float32) / np.float32(self.depth_scale)
        d[~np.isfinite(d)] = 0
        if d.shape != (self.intrinsics.height, self.intrinsics.width):
            raise SynthlocError(
                f"{self.depth_paths[i]}: depth is {d.shape[1]}x{d.shape[0]}, camera is "
                f"{self.intrinsics.width}x{self.intrinsics.height}"
            )
        return d

    def rgb(self, i: int) -> np.ndarray:
        """Frame i's colour image, uint8 (H, W, 3) RGB."""
        p = self.rgb_paths[i]
        if p is None:
            raise SynthlocError(f"{self.name}: frame {i} has no colour image")
        return self._decode_rgb(Path(p))

    def gravity_camera(self, i: int) -> np.ndarray | None:
        """Gravity (down) in frame i's camera frame, or None when the sequence does not know it."""
        if self.gravity is None:
            return None
        return self.poses[i, :3, :3].T @ self.gravity

    def subsample(self, stride: int) -> Sequence:
        """Every `stride`-th frame (the paper keeps every 10th of full sequences)."""
        if stride < 1:
            raise SynthlocError(f"{self.name}: stride must be >= 1, got {stride}")
        import copy

        s = copy.copy(self)
        s.timestamps = self.timestamps[::stride]
        s.rgb_paths = list(self.rgb_paths[::stride])
        s.depth_paths = list(self.depth_paths[::stride])
        s.poses = self.poses[::stride]
        return s
