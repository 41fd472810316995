"""A synthetic scanned room for the scan tests: the camera K and a small `scan` block (BLOCK), room A (a box room with
seven furniture blocks, `room_mesh`), rendered depth frames of a room (`Frames`) and a TUM folder of them
(`write_folder`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from synthloc.geometry import Intrinsics, look_at
from synthloc.render import Renderer
from synthloc.schema import complete

K = Intrinsics(80, 60, 60.0, 60.0, 39.5, 29.5)
BLOCK = complete(
    {
        "map_voxel": 0.04,
        "map_truncation": 0.12,
        "map_points": 60000,
        "query_stride": 1,
        "render_stride": 2,
        "min_points": 50,
        "candidates": 4,
        "refine_top": 2,
        "threshold_folds": 4,
        "n_bootstrap": 50,
        "block_s": 0.3,
        "views": {"enabled": False},  # the chain on the real frames; tests/test_scan_views.py turns views on
        "posenet": {"enabled": False},  # tests/test_scan_posenet.py trains one
    },
    "scan",
)


def room_mesh(size, boxes) -> tuple[np.ndarray, np.ndarray]:
    """A closed box room [0, size] with furniture boxes (centre, extents, turn about z in deg): vertices, faces."""
    tf = trimesh.transformations
    parts = [trimesh.creation.box(extents=size, transform=tf.translation_matrix(np.array(size) / 2))]
    for centre, ext, turn in boxes:
        T = tf.translation_matrix(centre) @ tf.rotation_matrix(np.radians(turn), [0, 0, 1])
        parts.append(trimesh.creation.box(extents=ext, transform=T))
    m = trimesh.util.concatenate(parts)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


# room A: 5 x 4 x 2.5 m with seven blocks (two on the walls), turned and placed without symmetry (a bare box room
# looks the same turned by 90 or 180 deg).
ROOM_A_BOXES = [
    ((0.6, 0.5, 0.45), (0.8, 0.6, 0.9), 20),
    ((4.2, 3.2, 0.6), (0.9, 1.0, 1.2), -35),
    ((4.5, 0.5, 1.0), (0.5, 0.5, 2.0), 10),
    ((1.0, 3.4, 0.3), (1.6, 0.6, 0.6), 0),
    ((3.3, 1.0, 1.25), (0.3, 0.3, 2.5), 45),
    ((0.1, 2.0, 1.6), (0.3, 1.2, 0.5), 0),
    ((2.5, 3.9, 1.9), (1.0, 0.3, 0.4), 0),
]
ROOM_A = room_mesh([5.0, 4.0, 2.5], ROOM_A_BOXES)


class Frames:
    """A sequence-like set of rendered depth frames (what build_map and leave_block_out read)."""

    def __init__(self, mesh, poses):
        r = Renderer(*mesh, K, colour=False)
        self.intrinsics, self.poses = K, np.asarray(poses)
        self.timestamps = np.arange(len(poses)) / 3.0
        self.depths = [r.depth(T) for T in poses]

    def depth(self, i: int) -> np.ndarray:
        return self.depths[i]

    def __len__(self) -> int:
        return len(self.poses)


def write_folder(folder: Path, frames: Frames, poses: bool = True, camera: Intrinsics = K, scale=5000.0) -> Path:
    """A TUM folder of the frames' depth (5000 = 1 m), camera.yaml and, with `poses`, groundtruth.txt."""
    from synthloc.geometry import write_camera_yaml
    from synthloc.io.images import write_depth_png
    from synthloc.io.tum_folder import frame_name, write_sequence_lists

    (folder / "depth").mkdir(parents=True)
    names = [f"depth/{frame_name(t)}" for t in frames.timestamps]
    for n, d in zip(names, frames.depths):
        write_depth_png(folder / n, d)
    write_sequence_lists(folder, frames.timestamps, names, poses=frames.poses if poses else None)
    write_camera_yaml(folder / "camera.yaml", camera, scale)
    return folder


# room A's views and the scan CLI, shared by tests/test_scan.py and tests/test_scan_baseline.py
C = (2.2, 1.9)


BLOCKS_A = np.array([c for c, _, _ in ROOM_A_BOXES])


def views(turn: float, radius: float, height: float) -> np.ndarray:
    """One pose a block of room A: the camera on a circle round C (angle 2 pi j / n + turn), looking at block j."""
    a = turn + 2 * np.pi * np.arange(len(BLOCKS_A)) / len(BLOCKS_A)
    pos = np.stack([C[0] + radius * np.cos(a), C[1] + radius * np.sin(a), np.full(len(a), height)], axis=1)
    return look_at(pos, BLOCKS_A)


def two_passes() -> np.ndarray:
    """Mapping poses of two passes (a view of each block; the second pass 6 cm lower and a few degrees on), in time
    order: a block of one pass's frames has the other pass's views of the same furniture, as a real rescan has."""
    return np.concatenate([views(0.0, 0.5, 1.3), views(0.25, 0.5, 1.24)])


def offset(T: np.ndarray, metres: float, degrees: float, seed: int) -> np.ndarray:
    """T moved by `metres` along a random direction and turned by `degrees` about a random axis (camera centre)."""
    rng = np.random.default_rng(seed)
    u, w = rng.normal(size=3), rng.normal(size=3)
    out = T.copy()
    out[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * w / np.linalg.norm(w)).as_matrix() @ T[:3, :3]
    out[:3, 3] += metres * u / np.linalg.norm(u)
    return out


def cli(*args) -> int:
    from synthloc.cli import main

    return main([str(a) for a in args])


def scan_options() -> list[str]:
    keys = (
        "map_voxel",
        "map_truncation",
        "map_points",
        "query_stride",
        "render_stride",
        "min_points",
        "candidates",
        "refine_top",
        "threshold_folds",
        "n_bootstrap",
        "block_s",
    )
    opts = [x for k in keys for x in (f"--{k.replace('_', '-')}", str(BLOCK[k]))]
    return opts + ["--views", "{enabled: false}", "--posenet", "{enabled: false}", "--threads", "1"]
