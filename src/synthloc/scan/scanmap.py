"""The map of a scan, built once and shared by every query: the fused mesh, its ICP target, a depth renderer and
the retrieval database of the mapping frames and (`scan.views`) of synthetic views rendered around them.

The mapping frames are fused with the fusion stage's TSDF (`fusion.stage.fuse_frames`, `TSDFVolume`) in the
world frame of the poses the user gave: unlike the fusion stage, nothing is turned z-up, so every predicted pose
is in the user's frame and needs no map back.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Intrinsics
from ..utils import SynthlocError, stable_seed
from .refine import ICPSettings, MapTarget
from .retrieval import Database, database_from_frames

log = logging.getLogger(__name__)


@dataclass
class ScanMap:
    """Mesh (vertices, faces), ICP target, depth renderer at `render_K` (the query camera, strided), database
    (source `real` for mapping frames, `render` for synthetic views)."""

    vertices: np.ndarray
    faces: np.ndarray
    target: MapTarget
    renderer: object
    render_K: Intrinsics
    render_stride: int
    database: Database
    timing: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)  # what the fusion measured (observed-free volume)

    @classmethod
    def from_mesh(cls, vertices, faces, K: Intrinsics, block: dict, database: Database | None = None, threads=1):
        """A map of a given mesh (world frame) for queries taken with camera K; `block`: the `scan` config."""
        from ..render import Renderer
        from ..schema import complete

        b = complete(block, "scan")
        t0 = time.perf_counter()
        target = MapTarget.from_mesh(
            vertices, faces, ICPSettings.from_block(b), stable_seed(b["seed"], "scan", "map"), threads
        )
        rK = K.strided(b["render_stride"])
        renderer = Renderer(vertices, faces, rK, colour=False)
        if database is None:
            database = Database(np.zeros((0, 1), np.float32), np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0, str))
        timing = {"target_s": time.perf_counter() - t0}
        return cls(
            np.asarray(vertices), np.asarray(faces), target, renderer, rK, int(b["render_stride"]), database, timing
        )

    def for_camera(self, K: Intrinsics) -> ScanMap:
        """This map for queries taken with camera K: the same map, its renderer remade when K differs."""
        from dataclasses import replace

        from ..render import Renderer

        rK = K.strided(self.render_stride)
        if rK == self.render_K:
            return self
        return replace(self, renderer=Renderer(self.vertices, self.faces, rK, colour=False), render_K=rK)

    def real_only(self) -> ScanMap:
        """This map with the real mapping frames alone as its database (no synthetic views): the baseline that
        asks whether the rendered views earn their place."""
        from dataclasses import replace

        return replace(self, database=self.database.subset(self.database.source == "real"))

    def render_depth(self, T_wc: np.ndarray) -> np.ndarray:
        """Depth (m, 0 = nothing) of the mesh at pose T_wc, at the strided query camera."""
        return self.renderer.depth(T_wc)


def fuse_mesh(depths, K: Intrinsics, poses, block: dict, stats: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of the TSDF fused from depth frames at camera-to-world poses, in their world frame.
    `stats`, when given, receives the volume the frames saw free (`observed_free_m3`, for the capture report) and
    where a camera may stand (`free_space`, a `views.FreeSpace`, for the synthetic views)."""
    from ..fusion.stage import backprojected_bounds
    from ..fusion.tsdf import TSDFVolume

    if len(depths) < 2:
        raise SynthlocError(f"scan: a map needs at least 2 mapping frames, got {len(depths)}")
    rng = tuple(float(x) for x in block["depth_range"])
    poses = np.asarray(poses, np.float64)
    lo, hi = backprojected_bounds(depths, K, poses, rng)
    pad = float(block["map_truncation"]) + float(block["map_voxel"])
    vol = TSDFVolume.empty(lo - pad, hi + pad, float(block["map_voxel"]), float(block["map_truncation"]))
    for d, T in zip(depths, poses):
        vol.integrate(d, K, T, rng)
    if stats is not None:
        from .views import FreeSpace

        stats["observed_free_m3"] = float(vol.observed_free().sum()) * float(block["map_voxel"]) ** 3
        radius = float(block["views"]["camera_radius"]) if "views" in block else 0.0
        stats["free_space"] = FreeSpace.from_volume(vol, poses[:, :3, 3], radius)
    return vol.extract_mesh(int(block["min_component_faces"]))


def build_map(seq, idx, block: dict | None, threads: int = 1, depths=None) -> ScanMap:
    """The map of frames `idx` of a sequence: fused mesh, ICP target, renderer and their retrieval database (the
    frames, and with `scan.views.enabled` the synthetic views rendered around their poses, `views`).

    `depths` (optional): the frames' depth images already read (in `idx` order), to read each file once.
    """
    from ..schema import complete

    b = complete(block, "scan")
    idx = np.asarray(idx, dtype=np.int64)
    K = seq.intrinsics
    t0 = time.perf_counter()
    depths = [seq.depth(int(i)) for i in idx] if depths is None else depths
    t1 = time.perf_counter()
    stats: dict = {}
    V, F = fuse_mesh(depths, K, seq.poses[idx], b, stats)
    t2 = time.perf_counter()
    from .retrieval import check_descriptor, frame_colours

    check_descriptor(b)
    colours = frame_colours(seq, idx, b, f"mapping frames of {getattr(seq, 'name', 'the scan')}")
    db = database_from_frames(depths, K, seq.poses[idx], seq.timestamps[idx], b, colours)
    t3 = time.perf_counter()
    if b["views"]["enabled"]:
        from .views import view_database

        views, vstats = view_database(V, F, K, seq.poses[idx], seq.timestamps[idx], stats["free_space"], b)
        db = db.extend(views)
        stats.update(vstats)
    t4 = time.perf_counter()
    m = ScanMap.from_mesh(V, F, K, b, db, threads)
    m.timing.update(read_s=t1 - t0, fuse_s=t2 - t1, describe_s=t3 - t2, views_s=t4 - t3)
    m.stats.update(stats)
    log.info(
        "scan map: %d frames fused into %d faces, database %d frames (read %.1f s, fuse %.1f s, describe %.1f s, "
        "views %.1f s, ICP target %.1f s)",
        len(idx),
        len(F),
        len(db),
        t1 - t0,
        t2 - t1,
        t3 - t2,
        t4 - t3,
        m.timing["target_s"],
    )
    return m
