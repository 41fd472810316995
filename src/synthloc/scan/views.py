"""Synthetic database views of a scan: depth rendered from the fused map at poses near the mapping camera path.

Why: a later pass of a handheld camera stands 0.05-0.5 m and looks 3-65 deg away from the nearest mapping frame
(the shared redkitchen's cross-pass queries), so a database of the mapping frames alone often holds no view like
the query's. The map can be looked at from anywhere the mapping frames saw empty: each mapping pose is perturbed
`per_frame` times (in the camera's own frame, since the user's world frame need not be z-up: the camera's y axis,
image down, is near gravity for a handheld camera), every view's camera centre must lie in a TSDF voxel that the
mapping frames observed in front of a surface and at least one truncation distance from it, or within
`camera_radius` of a mapping camera centre where no frame saw a surface (`FreeSpace.free_at`), and the
view is rendered with the query camera's intrinsics (every `stride`-th pixel), through the Kinect noise model
(`synthloc.depth_noise`, the renders' defaults) when `noise` is on, and described as the real frames are
(`retrieval.describe`). The views join the database with source `render`; the chain's candidates come from the
union, and the report pairs the chain against the same chain over the real mapping frames only.

Perturbation (a priori defaults, config/README "Bring your scan"): camera centre moved by N(0, translation_sigma)
along the camera's x and z axes and N(0, translation_sigma / 4) along y (height changes little by hand); the view
turned about the camera's y axis by U(-yaw_range, yaw_range) and tilted about x and z by N(0, tilt_sigma) deg.
A draw whose centre is not free is drawn again (`attempts` times), then dropped; the log counts both.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..geometry import Intrinsics
from ..utils import stable_seed
from .retrieval import Database, describe_block

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ViewSettings:
    """The `scan.views` block: how many views a mapping frame, how far they stray, how they are rendered."""

    enabled: bool
    per_frame: int
    translation_sigma: float
    yaw_range: float
    tilt_sigma: float
    stride: int
    noise: bool
    attempts: int
    camera_radius: float
    seed: int

    @classmethod
    def from_block(cls, block: dict | None) -> ViewSettings:
        """The settings of a (possibly partial) `scan` block, completed by the schema."""
        from ..schema import complete

        b = complete(block, "scan")
        v = b["views"]
        return cls(
            bool(v["enabled"]),
            int(v["per_frame"]),
            float(v["translation_sigma"]),
            float(v["yaw_range"]),
            float(v["tilt_sigma"]),
            int(v["stride"]),
            bool(v["noise"]),
            int(v["attempts"]),
            float(v["camera_radius"]),
            int(b["seed"]),
        )


@dataclass(frozen=True)
class FreeSpace:
    """Where a camera may stand: a TSDF voxel observed free at least a truncation from any surface, or one within
    `radius` of a mapping camera centre that no frame saw near a surface (a handheld camera rarely looks back at
    where it is held, so the space it moved through is mostly unobserved)."""

    origin: np.ndarray
    voxel: float
    free: np.ndarray  # bool (nx, ny, nz): observed, tsdf at its clipped maximum
    blocked: np.ndarray  # bool (nx, ny, nz): observed within a truncation of a surface, or behind one
    cameras: np.ndarray  # (n, 3) mapping camera centres
    radius: float

    @classmethod
    def from_volume(cls, vol, cameras=None, radius: float = 0.0) -> FreeSpace:
        """From a `fusion.tsdf.TSDFVolume` and the mapping camera centres (n, 3)."""
        seen = vol.weight > 0
        near = vol.tsdf < 0.999
        cams = np.zeros((0, 3)) if cameras is None else np.asarray(cameras, np.float64).reshape(-1, 3)
        return cls(np.asarray(vol.origin, np.float64), float(vol.voxel), seen & ~near, seen & near, cams, float(radius))

    def free_at(self, centres: np.ndarray) -> np.ndarray:
        """Whether each point (N, 3) may hold a camera (outside the grid or not finite: no)."""
        c = np.asarray(centres, np.float64).reshape(-1, 3)
        fin = np.isfinite(c).all(axis=1)
        ijk = np.zeros((len(c), 3), np.int64)
        ijk[fin] = np.rint((c[fin] - self.origin) / self.voxel).astype(np.int64)
        ok = np.all((ijk >= 0) & (ijk < np.array(self.free.shape)), axis=1) & fin
        out = np.zeros(len(c), bool)
        i, j, k = ijk[ok].T
        out[ok] = self.free[i, j, k]
        if self.radius > 0 and len(self.cameras):
            from scipy.spatial import cKDTree

            near = cKDTree(self.cameras).query(c[ok], distance_upper_bound=self.radius)[0] <= self.radius
            out[ok] |= near & ~self.blocked[i, j, k]
        return out


def _rot(axis: int, a: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by angles a (rad) about a coordinate axis."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[:, axis, axis] = 1.0
    R[:, i, i], R[:, j, j], R[:, i, j], R[:, j, i] = c, c, -s, s
    return R


def perturb(poses: np.ndarray, st: ViewSettings, rng: np.random.Generator) -> np.ndarray:
    """One perturbed camera-to-world pose per given pose (n, 4, 4), in each camera's own frame (module docstring)."""
    P = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    n = len(P)
    step = rng.standard_normal((n, 3)) * st.translation_sigma * np.array([1.0, 0.25, 1.0])
    yaw = np.radians(rng.uniform(-st.yaw_range, st.yaw_range, n))
    pitch, roll = np.radians(rng.standard_normal((2, n)) * st.tilt_sigma)
    turn = np.einsum("nij,njk,nkl->nil", _rot(1, yaw), _rot(0, pitch), _rot(2, roll))
    out = P.copy()
    out[:, :3, :3] = np.einsum("nij,njk->nik", P[:, :3, :3], turn)
    out[:, :3, 3] = P[:, :3, 3] + np.einsum("nij,nj->ni", P[:, :3, :3], step)
    return out


def view_poses(poses: np.ndarray, free: FreeSpace, st: ViewSettings) -> tuple[np.ndarray, np.ndarray, int]:
    """(view poses (m, 4, 4), index of the mapping pose each came from (m,), draws dropped): `per_frame` views a
    mapping pose, each redrawn up to `attempts` times until its centre is free. Seeded by `st.seed` alone, so
    the same mapping poses give the same views."""
    P = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    src = np.repeat(np.arange(len(P)), st.per_frame)
    rng = np.random.default_rng(stable_seed(st.seed, "scan", "views"))
    out = np.full((len(src), 4, 4), np.nan)
    todo = np.arange(len(src))
    for _ in range(max(1, st.attempts)):
        if not len(todo):
            break
        cand = perturb(P[src[todo]], st, rng)
        ok = free.free_at(cand[:, :3, 3])
        out[todo[ok]] = cand[ok]
        todo = todo[~ok]
    keep = np.isfinite(out[:, 0, 0])
    return out[keep], src[keep], int(len(todo))


def render_views(vertices, faces, K: Intrinsics, poses: np.ndarray, st: ViewSettings) -> list[np.ndarray]:
    """Depth (m, 0 = none) of the mesh at each pose, at every `stride`-th pixel of camera K. With `st.noise` each
    view is rendered at K's full resolution and goes through the Kinect noise model there (its disparity steps,
    lateral jitter and edge holes are in the sensor's pixels), then subsampled; each view's noise is seeded by its
    index."""
    from ..depth_noise import kinect_noise
    from ..render import RenderConfig, Renderer

    s = max(1, int(st.stride))
    r = Renderer(vertices, faces, K if st.noise else K.strided(s), colour=False)
    noise = RenderConfig.from_dict({"noise": {"enabled": True}}).noise
    depths = []
    for i, T in enumerate(np.asarray(poses, np.float64)):
        hits = r.cast(T)
        d = hits.depth.reshape(r.K.height, r.K.width)
        if st.noise:
            rng = np.random.default_rng(stable_seed(st.seed, "view", i))
            d = kinect_noise(d, r.incidence(hits), K, noise, rng)[::s, ::s]
        depths.append(np.ascontiguousarray(d, np.float32))
    return depths


def view_database(vertices, faces, K: Intrinsics, poses, timestamps, free: FreeSpace, block: dict) -> tuple:
    """(Database of the synthetic views (source `render`, timestamp = the mapping frame each came from), stats):
    views around mapping poses `poses` (n, 4, 4) with `timestamps` (n,), rendered from the mesh with camera K and
    described with the block's descriptor."""
    from ..schema import complete

    b = complete(block, "scan")
    st = ViewSettings.from_block(b)
    P, src, dropped = view_poses(poses, free, st)
    sK = K.strided(st.stride)
    depths = render_views(vertices, faces, K, P, st)
    desc = [describe_block(d, sK, b) for d in depths]
    D = np.stack(desc) if desc else np.zeros((0, 1), np.float32)  # an empty database extends nothing
    db = Database(D, P, np.asarray(timestamps, np.float64)[src], np.full(len(P), "render"))
    log.info(
        "scan views: %d rendered around %d mapping poses (%d draws not in free space dropped)",
        len(P),
        len(poses),
        dropped,
    )
    return db, {"n_views": int(len(P)), "views_dropped": dropped}
