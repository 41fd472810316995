"""TUM RGB-D benchmark sequences (Sturm et al., IROS 2012) as a dataset: the Kinects' cameras on top of the reader.

The folder format (lists, association, dropped frames) is `synthloc.io.tum_folder.read_sequence`'s; this module
adds what a sequence downloaded from the benchmark lacks: its camera. The benchmark's three Kinects have published
intrinsics and distortion (the depth images are registered to colour, so the colour camera applies to both):

| camera | fx | fy | cx | cy | d0..d4 (OpenCV k1 k2 p1 p2 k3) |
|---|---|---|---|---|---|
| fr1 | 517.3 | 516.5 | 318.6 | 255.3 | 0.2624 -0.9531 -0.0054 0.0026 1.1633 |
| fr2 | 520.9 | 521.0 | 325.1 | 249.7 | 0.2312 -0.7849 -0.0033 -0.0001 0.9172 |
| fr3 | 535.4 | 539.2 | 320.1 | 247.6 | none (fr3 images were undistorted at recording) |

The camera is taken, in this order, from the `camera` option (a preset name or a mapping), the folder's
`camera.yaml`, or the folder name (`freiburg1`/`fr1`... anywhere in the path). Depth: 5000 = 1 m.

Distortion (fr1, fr2): with `undistort` (the default) frames are remapped to the same pinhole camera on
decoding (colour bilinear, depth nearest-neighbour so no depth is invented between surfaces), so that every
stage back-projects with the pinhole model; `undistort: false` keeps the raw images and records the
coefficients in `meta["distortion"]` only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..utils import SynthlocError
from .reader_common import camera_option, gravity_option, image_size
from .sequence import Sequence
from .tum_folder import TOLERANCE

CAMERAS = {
    "fr1": {"fx": 517.3, "fy": 516.5, "cx": 318.6, "cy": 255.3},
    "fr2": {"fx": 520.9, "fy": 521.0, "cx": 325.1, "cy": 249.7},
    "fr3": {"fx": 535.4, "fy": 539.2, "cx": 320.1, "cy": 247.6},
    "ros_default": {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5},
}
DISTORTION = {
    "fr1": (0.2624, -0.9531, -0.0054, 0.0026, 1.1633),
    "fr2": (0.2312, -0.7849, -0.0033, -0.0001, 0.9172),
    "fr3": (0.0, 0.0, 0.0, 0.0, 0.0),
    "ros_default": (0.0, 0.0, 0.0, 0.0, 0.0),
}
_NAME_RE = re.compile(r"(?:freiburg|fr)([123])(?![0-9])", re.IGNORECASE)


def detect_camera(path: str | Path) -> str | None:
    """'fr1' / 'fr2' / 'fr3' from a path containing e.g. `rgbd_dataset_freiburg1_desk` or `fr3_cabinet`."""
    for part in reversed(Path(path).resolve().parts):
        m = _NAME_RE.search(part)
        if m:
            return f"fr{m.group(1)}"
    return None


@dataclass
class UndistortedSequence(Sequence):
    """A sequence whose frames are remapped from a distorted camera (OpenCV k1 k2 p1 p2 k3) to its pinhole K."""

    distortion: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)

    def _maps(self):
        if getattr(self, "_map_cache", None) is None:
            import cv2

            K = self.intrinsics
            self._map_cache = cv2.initUndistortRectifyMap(
                K.K, np.asarray(self.distortion, dtype=np.float64), None, K.K, (K.width, K.height), cv2.CV_32FC1
            )
        return self._map_cache

    def _decode_depth(self, path: Path) -> np.ndarray:
        import cv2

        mx, my = self._maps()
        return cv2.remap(super()._decode_depth(path), mx, my, cv2.INTER_NEAREST, borderValue=0)

    def _decode_rgb(self, path: Path) -> np.ndarray:
        import cv2

        mx, my = self._maps()
        return cv2.remap(super()._decode_rgb(path), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def read_tum_dataset(
    path: str | Path,
    camera=None,
    depth_scale: float | None = None,
    undistort: bool = True,
    gravity=None,
    tolerance: float = TOLERANCE,
) -> Sequence:
    """Read a TUM RGB-D benchmark folder (rgb.txt, depth.txt, groundtruth.txt) with its Kinect's camera.

    Args:
        camera: `fr1`, `fr2`, `fr3`, `ros_default` or a mapping fx, fy, cx, cy [, width, height, distortion];
            default the folder's camera.yaml, else detected from the folder name.
        depth_scale: stored units per metre (default: camera.yaml's, else 5000).
        undistort: remap fr1/fr2 frames to the pinhole camera (see the module text).
        gravity: a gravity file (relative to the folder), three numbers, or 'none'; default `gravity.txt` if
            present (the benchmark ships none: HHA then estimates gravity).
        tolerance: timestamp association tolerance in seconds (default TUM's 0.02).
    """
    from .tum_folder import read_sequence

    path = Path(path)
    preset = camera if isinstance(camera, str) else None
    dist = tuple(camera.get("distortion", (0.0,) * 5)) if isinstance(camera, dict) else None
    if camera is None and not (path / "camera.yaml").exists():
        preset = detect_camera(path)
        if preset is None:
            raise SynthlocError(
                f"{path}: no camera.yaml and the folder name names no TUM camera (freiburg1/2/3, "
                f"fr1/2/3); set the dataset option camera: fr1|fr2|fr3|ros_default or "
                f"{{fx, fy, cx, cy}}"
            )
    K = None
    if camera is not None or preset is not None:
        first = _first_depth(path)
        w, h = image_size(first) if first is not None else (640, 480)
        K = camera_option(camera if camera is not None else preset, w, h, CAMERAS, f"{path} (camera)")
    seq = read_sequence(path, camera=K, depth_scale=depth_scale, tolerance=float(tolerance))
    if camera is not None and (path / "camera.yaml").exists():
        seq.intrinsics = K  # the option wins over the folder's file
        if depth_scale is not None:
            seq.depth_scale = float(depth_scale)
    if dist is None:
        dist = DISTORTION.get(preset, (0.0,) * 5)
    if len(dist) != 5:
        raise SynthlocError(f"{path} (camera): distortion needs 5 coefficients k1 k2 p1 p2 k3, got {list(dist)}")
    g, g_src = gravity_option(gravity, path, "gravity.txt")
    seq.gravity, seq.gravity_source = g, ("dataset file" if g is not None else "none")
    seq.meta.update(
        {"format": "tum", "camera_preset": preset, "distortion": [float(x) for x in dist], "gravity_file": g_src}
    )
    notes = seq.meta.setdefault("notes", [])
    if preset:
        notes.append(f"camera: TUM {preset} intrinsics")
    if any(dist) and undistort:
        notes.append(
            f"frames undistorted to the pinhole camera (k1 k2 p1 p2 k3 = {list(dist)}; depth nearest-neighbour)"
        )
        fields = {f: getattr(seq, f) for f in Sequence.__dataclass_fields__}
        return UndistortedSequence(**fields, distortion=tuple(float(x) for x in dist))
    if any(dist):
        notes.append(f"lens distortion NOT removed (undistort: false): {list(dist)}")
    return seq


def _first_depth(path: Path) -> Path | None:
    """The first existing depth image listed in depth.txt (or found in depth/), to learn the image size."""
    from .tum_folder import read_list

    if (path / "depth.txt").exists():
        _, names = read_list(path / "depth.txt")
        for n in names:
            if (path / n).is_file():
                return path / n
    files = sorted((path / "depth").glob("*.png")) if (path / "depth").is_dir() else []
    return files[0] if files else None
