"""Fine relocalisation by geometry: multi-scale point-to-plane ICP of one depth frame against a scanned room.

The map side (`MapTarget`) is built once per map and reused by every query: points sampled on the fused mesh
(area-weighted, seeded), voxel-downsampled at each level's voxel size, with normals estimated from their
neighbours and a KD-tree per level (small_gicp's `PointCloud`, `KdTree`, `estimate_normals`). The query side is
the frame's back-projected depth, voxel-downsampled at the same sizes. `refine` runs small_gicp's `PLANE_ICP`
(point-to-plane, Gauss-Newton) level by level, coarse to fine, each level starting where the previous one ended
and accepting correspondences only within that level's distance, so that a start 20 cm off can still be pulled
in by the coarse levels while the fine level sees only the near, right matches.

After the last level the fit is judged independently of the optimiser's own cost: the query points (at the
finest voxel size) are moved by the refined pose and their distance to the map surface is taken (to the plane of
the nearest map point, `MapTarget.distances`); the inlier fraction is the share within `inlier_distance`, the
residual the RMS distance of those inliers. These are the numbers the
candidate ranking and the confidence use (`scan.candidates`).

small_gicp (pip `small-gicp`, numpy only, under 1 MB) was chosen over Open3D (a 105 MB wheel): see
bench/bench_icp.py and config/README.md (`scan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Intrinsics, backproject
from ..utils import SynthlocError


@dataclass(frozen=True)
class ICPSettings:
    """The ICP keys of the `scan` config block (defaults: the schema's, via `from_block`).

    voxels, max_distances: per level (coarse to fine), the voxel size (m) both clouds are downsampled to and the
    largest point-to-point distance (m) a correspondence may have; max_iterations per level; inlier_distance (m)
    decides the inlier fraction; query_stride, depth_range: which pixels of the query are back-projected;
    map_points: how many points are sampled on the mesh; normal_neighbors: points per normal estimate.
    """

    voxels: tuple[float, ...]
    max_distances: tuple[float, ...]
    max_iterations: int
    inlier_distance: float
    query_stride: int
    depth_range: tuple[float, float]
    map_points: int
    normal_neighbors: int
    min_points: int

    @classmethod
    def from_block(cls, block: dict | None) -> ICPSettings:
        """The settings of a (possibly partial) `scan` block, completed and validated by the schema."""
        from ..schema import complete

        b = complete(block, "scan")
        if len(b["icp_voxels"]) != len(b["icp_max_distances"]):
            raise SynthlocError(
                f"config key scan.icp_max_distances: {len(b['icp_max_distances'])} values, but scan.icp_voxels "
                f"has {len(b['icp_voxels'])} (one a level)"
            )
        return cls(
            tuple(float(v) for v in b["icp_voxels"]),
            tuple(float(v) for v in b["icp_max_distances"]),
            int(b["icp_max_iterations"]),
            float(b["inlier_distance"]),
            int(b["query_stride"]),
            (float(b["depth_range"][0]), float(b["depth_range"][1])),
            int(b["map_points"]),
            int(b["normal_neighbors"]),
            int(b["min_points"]),
        )


@dataclass
class Refined:
    """One ICP result: the refined camera-to-world pose, the fit's inlier fraction (share of the query's points
    within inlier_distance of the map), residual (RMS distance of the inliers, m), iterations (all levels) and
    whether every level converged. n_points: query points at the finest level (0: nothing to align)."""

    T_wc: np.ndarray
    inlier_fraction: float
    residual: float
    iterations: int
    converged: bool
    n_points: int


class MapTarget:
    """The map side of ICP, built once: per level a downsampled point cloud with normals and its KD-tree."""

    def __init__(self, points: np.ndarray, settings: ICPSettings, threads: int = 1):
        import small_gicp

        pts = np.ascontiguousarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < settings.normal_neighbors:
            raise SynthlocError(f"scan map: need at least {settings.normal_neighbors} map points, got {pts.shape}")
        self.settings, self.threads = settings, int(threads)
        self.levels = []
        self._finest = None  # (points, normals) of the finest level, as arrays, on first use
        for voxel in settings.voxels:
            cloud = small_gicp.voxelgrid_sampling(pts, voxel, 1)  # one thread: deterministic point sets
            tree = small_gicp.KdTree(cloud, self.threads)
            small_gicp.estimate_normals(cloud, tree, settings.normal_neighbors, self.threads)
            self.levels.append((cloud, tree))

    @classmethod
    def from_mesh(cls, vertices, faces, settings: ICPSettings, seed: int, threads: int = 1) -> MapTarget:
        """Sample `settings.map_points` points on the mesh (area-weighted, seeded) and build the levels."""
        return cls(sample_mesh(vertices, faces, settings.map_points, seed), settings, threads)

    def distances(self, pts_world: np.ndarray) -> np.ndarray:
        """Distance (m) of each world point to the map surface near it: to the plane of its nearest point of the
        finest level (the point and its normal), plus how far beyond one voxel it lies from that point along the
        plane, sqrt(plane^2 + max(0, |p - q| - voxel)^2). Unlike the plain nearest-point distance it does not grow
        with the spacing of the map's points; a point far from every map point still gets a large distance."""
        if not len(pts_world):
            return np.zeros(0)
        if self._finest is None:
            cloud, _ = self.levels[-1]
            self._finest = (cloud.points()[:, :3].copy(), cloud.normals()[:, :3].copy())
        q_pts, q_nrm = self._finest
        _, tree = self.levels[-1]
        p = np.ascontiguousarray(pts_world, np.float64)
        idx, sq = tree.batch_nearest_neighbor_search(p, self.threads)
        idx = np.asarray(idx, dtype=np.int64)
        plane = np.abs(np.einsum("ij,ij->i", p - q_pts[idx], q_nrm[idx]))
        lateral = np.maximum(0.0, np.sqrt(np.asarray(sq, np.float64)) - self.settings.voxels[-1])
        return np.sqrt(plane**2 + lateral**2)


def sample_mesh(vertices, faces, n: int, seed: int) -> np.ndarray:
    """n points on a triangle mesh, area-weighted, uniform within each triangle, from a seeded generator."""
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    if not len(F):
        raise SynthlocError("scan map: the mesh has no faces")
    tri = V[F]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not area.sum() > 0:
        raise SynthlocError("scan map: the mesh has no area")
    rng = np.random.default_rng(seed)
    f = rng.choice(len(F), size=int(n), p=area / area.sum())
    r1, r2 = rng.random(int(n)), rng.random(int(n))
    s = np.sqrt(r1)
    a, b, c = (1 - s), s * (1 - r2), s * r2
    return a[:, None] * tri[f, 0] + b[:, None] * tri[f, 1] + c[:, None] * tri[f, 2]


def query_points(depth: np.ndarray, K: Intrinsics, settings: ICPSettings, where: str = "query depth") -> np.ndarray:
    """Camera-frame points (M, 3) of a query depth image (m, 0 = missing) within the depth range."""
    d = np.asarray(depth)
    if d.shape != (K.height, K.width):
        raise SynthlocError(f"{where}: depth is {'x'.join(map(str, d.shape[::-1]))}, camera is {K.width}x{K.height}")
    pts, _ = backproject(d, K, settings.query_stride, settings.depth_range[1])
    return pts[pts[:, 2] >= settings.depth_range[0]]


def fit_quality(target: MapTarget, pts_cam: np.ndarray, T_wc: np.ndarray) -> tuple[float, float]:
    """(inlier fraction, inlier RMS distance in m) of camera points moved by T_wc against the map."""
    if not len(pts_cam):
        return 0.0, float("nan")
    d = target.distances(pts_cam @ T_wc[:3, :3].T + T_wc[:3, 3])
    inl = d < target.settings.inlier_distance
    rms = float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else float("nan")
    return float(inl.mean()), rms


def refine(target: MapTarget, pts_cam: np.ndarray, T_init: np.ndarray) -> Refined:
    """Multi-scale point-to-plane ICP of camera-frame points `pts_cam` against `target`, from pose T_init.

    Each level downsamples the query to its voxel and aligns it to that level's map cloud with small_gicp
    (`PLANE_ICP`, the level's max correspondence distance). Too few points (< settings.min_points at the finest
    level) return the start pose unrefined with inlier fraction 0: nothing to judge the fit on.
    """
    import small_gicp

    s = target.settings
    T = np.asarray(T_init, dtype=np.float64).copy()
    pts = np.ascontiguousarray(pts_cam, dtype=np.float64)
    finest = small_gicp.voxelgrid_sampling(pts, s.voxels[-1], 1).points()[:, :3] if len(pts) else np.zeros((0, 3))
    if len(finest) < s.min_points:
        return Refined(T, 0.0, float("nan"), 0, False, len(finest))
    iterations, converged = 0, True
    for (cloud, tree), voxel, dist in zip(target.levels, s.voxels, s.max_distances):
        src = small_gicp.voxelgrid_sampling(pts, voxel, 1)
        res = small_gicp.align(
            cloud,
            src,
            tree,
            init_T_target_source=T,
            registration_type="PLANE_ICP",
            max_correspondence_distance=dist,
            num_threads=target.threads,
            max_iterations=s.max_iterations,
        )
        iterations += int(res.iterations)
        converged &= bool(res.converged)
        if res.num_inliers > 0 and np.isfinite(res.T_target_source).all():
            T = np.asarray(res.T_target_source, dtype=np.float64)
    frac, rms = fit_quality(target, finest, T)
    return Refined(T, frac, rms, iterations, converged, len(finest))
