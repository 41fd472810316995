"""Camera trajectories (Sizikova et al. 2016, section 3.1): two smooth closed Bezier curves around a room.

The first curve carries the camera, the second the point it looks at. Both are closed C2 piecewise-cubic Bezier
curves: the Bezier form of a closed uniform cubic B-spline, whose control points circle the room's free space
`loops` times with a radius that changes from loop to loop and point to point (so the path revisits places from
new viewpoints, which is what makes loop closures). Camera control points sit at handheld heights; look-at control
points lie across the room at lower heights, so the camera sees furniture and the far walls. The camera does not
move at constant speed: a smooth random time density along the path makes it linger in some parts and hurry
through others ("varying time spent in different parts of the scene").

Validity: every pose of the full curve keeps `clearance` from walls and furniture (checked against the scene's
free-space grid, a conservative bound), lies within the height range (and, for PoseNet trajectories, within the
PoseNet volume), and has a finite pose with a unit quaternion. A scene whose scene.yaml gives `camera_heights`
(a fused scan, observed free only at the heights its camera was held at) cuts the height range to them. Control
points are pushed out of violations along the signed distance field's gradient; if that fails, new control points
are drawn (a fixed number of times).

Outputs (TUM, camera-to-world, OpenCV camera axes): `trajectory_full.txt` with all `n_poses` poses at `rate_hz`
and `groundtruth.txt` with every `keep_every`-th pose (the ones rendered). A user's TUM file instead is taken as
the kept poses as they are (converted by the scene's mesh_to_world, validated) and copied to both files.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import schema as slschema
from .geometry import look_at, poses_to_tum
from .io.poses import read_tum_poses, write_tum_poses
from .scenes.free_space import FreeSpace
from .scenes.scene_file import read_scene
from .utils import SynthlocError

log = logging.getLogger(__name__)

MARGIN = 0.03  # control points are drawn this much deeper than the clearance asks
MIN_LOOK_DIST = 0.6  # minimum horizontal distance camera -> look-at point (m)
MAX_PITCH_DEG = 60.0
ATTEMPTS = 12
REPAIR_ITERS = 150


@dataclass(frozen=True)
class Settings:
    """The `trajectory` config block (plus the PoseNet volume for PoseNet trajectories); its defaults are the
    schema's (`from_config` fills them in)."""

    n_poses: int
    rate_hz: float
    keep_every: int
    loops: tuple
    height: tuple
    clearance: float
    look_height: tuple
    speed_variation: float
    control_points: tuple
    volume: tuple | None = None  # not a config key: the PoseNet volume, given for PoseNet trajectories only

    @classmethod
    def from_config(cls, traj: dict | None, volume=None) -> Settings:
        t = slschema.complete(traj, "trajectory")
        s = cls(
            int(t["n_poses"]),
            float(t["rate_hz"]),
            int(t["keep_every"]),
            tuple(t["loops"]),
            tuple(t["height"]),
            float(t["clearance"]),
            tuple(t["look_height"]),
            float(t["speed_variation"]),
            tuple(t["control_points"]),
            None if volume is None else tuple(float(v) for v in volume),
        )
        s.check()
        return s

    def check(self) -> None:
        for key, (lo, hi) in (
            ("height", self.height),
            ("look_height", self.look_height),
            ("loops", self.loops),
            ("control_points", self.control_points),
        ):
            if not lo <= hi:
                raise SynthlocError(f"config key trajectory.{key}: range [{lo}, {hi}] is empty (need low <= high)")
        if self.height[0] <= 0:
            raise SynthlocError(f"config key trajectory.height: heights must be above the floor, got {self.height}")
        if math.floor(self.loops[1]) < max(1, math.ceil(self.loops[0])):
            raise SynthlocError(f"config key trajectory.loops: {list(self.loops)} holds no whole number >= 1")
        if self.control_points[0] < 4:
            raise SynthlocError("config key trajectory.control_points: need at least 4 control points a loop")
        if self.speed_variation < 1:
            raise SynthlocError("config key trajectory.speed_variation: must be >= 1 (1 = constant speed)")


# ----------------------------------------------------------------------------------------------------------
# closed C2 piecewise cubic Bezier curves


def bspline_to_bezier(P: np.ndarray) -> np.ndarray:
    """Bezier control points (N, 4, D) of the closed uniform cubic B-spline with control points P (N, D).

    Segment i runs from (P[i] + 4 P[i+1] + P[i+2]) / 6 to (P[i+1] + 4 P[i+2] + P[i+3]) / 6 (indices mod N);
    consecutive segments meet with equal first and second derivatives, and the last meets the first.
    """
    P = np.asarray(P, dtype=np.float64)
    P0, P1, P2, P3 = (np.roll(P, -k, axis=0) for k in range(4))
    return np.stack([(P0 + 4 * P1 + P2) / 6, (2 * P1 + P2) / 3, (P1 + 2 * P2) / 3, (P1 + 4 * P2 + P3) / 6], axis=1)


def eval_bezier(B: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Points of the closed piecewise Bezier curve B (N, 4, D) at global parameters u in [0, 1) (periodic)."""
    n = B.shape[0]
    x = (np.asarray(u, dtype=np.float64) % 1.0) * n
    seg = np.minimum(np.floor(x).astype(np.int64), n - 1)
    s = (x - seg)[:, None]
    b = B[seg]
    return (1 - s) ** 3 * b[:, 0] + 3 * (1 - s) ** 2 * s * b[:, 1] + 3 * (1 - s) * s**2 * b[:, 2] + s**3 * b[:, 3]


def _basis(u: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """For parameters u: the 4 control-point indices (M, 4) that move the curve there and their weights."""
    x = (np.asarray(u, dtype=np.float64) % 1.0) * n
    seg = np.minimum(np.floor(x).astype(np.int64), n - 1)
    s = x - seg
    w = np.stack([(1 - s) ** 3, 3 * s**3 - 6 * s**2 + 4, -3 * s**3 + 3 * s**2 + 3 * s + 1, s**3], 1) / 6
    return (seg[:, None] + np.arange(4)[None, :]) % n, w


# ----------------------------------------------------------------------------------------------------------
# the room as the planner sees it


class Field:
    """Signed clearance over the free-space grid, the region control points are drawn from, the volume box."""

    def __init__(self, fs: FreeSpace, st: Settings):
        from scipy import ndimage

        self.fs, self.st = fs, st
        r = fs.resolution
        inside = ndimage.distance_transform_edt(np.pad(fs.free, 1))[1:-1, 1:-1] * r
        outside = ndimage.distance_transform_edt(~fs.free) * r
        # the same conservative bound as FreeSpace.clearance_map (1.5 cells), extended inside obstacles
        self.sdf = np.where(fs.free, inside - 1.5 * r, -outside - 1.5 * r)
        gy, gx = np.gradient(ndimage.gaussian_filter(self.sdf, 1.0), r)
        self.grad = np.stack([gx, gy], axis=-1)
        self.box = self._volume_box()
        safe = self.sdf >= st.clearance + MARGIN
        if self.box is not None:
            safe &= self._in_box_mask()
        lab, n = ndimage.label(safe)
        if n == 0:
            best = float(self.sdf.max())
            where = " inside the PoseNet volume" if self.box is not None else ""
            raise SynthlocError(
                f"no place{where} keeps trajectory.clearance = {st.clearance} m from walls and "
                f"furniture (the most this room allows is {max(best, 0):.2f} m)"
            )
        sizes = np.bincount(lab.ravel())[1:]
        self.region = lab == 1 + int(np.argmax(sizes))
        ii, jj = np.nonzero(self.region)
        self.centre = fs.origin + (np.array([jj.mean(), ii.mean()]) + 0.5) * r
        bb = fs.bbox()
        self.room_lo, self.room_hi = bb[0], bb[1]

    def _volume_box(self):
        if self.st.volume is None:
            return None
        vx, vy, vz = self.st.volume
        c = self.fs.centre()
        zc = self.fs.floor_z + (self.st.height[0] + self.st.height[1]) / 2
        return np.array([[c[0] - vx / 2, c[1] - vy / 2, zc - vz / 2], [c[0] + vx / 2, c[1] + vy / 2, zc + vz / 2]])

    def _in_box_mask(self) -> np.ndarray:
        r, o = self.fs.resolution, self.fs.origin
        ny, nx = self.fs.free.shape
        xs, ys = o[0] + (np.arange(nx) + 0.5) * r, o[1] + (np.arange(ny) + 0.5) * r
        bx, by = (xs >= self.box[0, 0]) & (xs <= self.box[1, 0]), (ys >= self.box[0, 1]) & (ys <= self.box[1, 1])
        return by[:, None] & bx[None, :]

    def z_range(self) -> tuple[float, float]:
        lo, hi = (self.fs.floor_z + h for h in self.st.height)
        if self.box is not None:
            lo, hi = max(lo, self.box[0, 2]), min(hi, self.box[1, 2])
            if lo > hi:
                raise SynthlocError(
                    f"config key posenet.volume: its z extent {self.st.volume[2]} m leaves no "
                    f"height within trajectory.height {list(self.st.height)}"
                )
        return lo, hi

    def _cells(self, xy):
        i, j, ok = self.fs.cells(xy)
        return i, j, ok

    def signed(self, xy: np.ndarray) -> np.ndarray:
        i, j, ok = self._cells(xy)
        return np.where(ok, self.sdf[i, j], -1.0)

    def gradient(self, xy: np.ndarray) -> np.ndarray:
        i, j, ok = self._cells(xy)
        g = self.grad[i, j]
        g[~ok] = self.centre - np.atleast_2d(xy)[~ok]
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return np.where(n > 1e-12, g / np.maximum(n, 1e-12), 0.0)

    def in_region(self, xy: np.ndarray) -> np.ndarray:
        i, j, ok = self._cells(xy)
        return ok & self.region[i, j]

    def clip_box(self, xy: np.ndarray) -> np.ndarray:
        if self.box is None:
            return xy
        return np.clip(xy, self.box[0, :2] + 1e-6, self.box[1, :2] - 1e-6)

    def violations(self, xy: np.ndarray) -> np.ndarray:
        """How far (m) each point falls short of the clearance (<= 0: fine)."""
        return self.st.clearance - self.signed(xy)


# ----------------------------------------------------------------------------------------------------------
# planning


def _ray_radii(field: Field, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For rays from the region's centre: sample radii (R,), per ray the in-region mask (N, R), the outer radius."""
    r = field.fs.resolution / 2
    diag = float(np.linalg.norm(field.fs.free.shape)) * field.fs.resolution
    radii = np.arange(0.0, diag, r)
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    pts = field.centre[None, None, :] + radii[None, :, None] * d[:, None, :]
    inside = field.in_region(pts.reshape(-1, 2)).reshape(len(angles), len(radii))
    outer = np.where(inside.any(axis=1), radii[np.argmax(np.where(inside, radii[None, :], -1.0), axis=1)], 0.0)
    return radii, inside, outer


def _camera_controls(field: Field, rng: np.random.Generator, n_loops: int, shrink: float) -> np.ndarray:
    """Control points circling the region's centre n_loops times, radius varying per loop and point."""
    k_lo, k_hi = field.st.control_points
    k = int(rng.integers(k_lo, k_hi + 1))
    n = n_loops * k
    step = 2 * math.pi / k
    angles = rng.uniform(0, 2 * math.pi) + np.arange(n) * step + rng.uniform(-0.25, 0.25, n) * step
    radii, inside, outer = _ray_radii(field, angles)
    base = np.repeat(rng.uniform(0.45, 1.0, n_loops), k)
    frac = np.clip((base + rng.uniform(-0.15, 0.15, n)) * shrink, 0.1, 1.0)
    want = frac * outer
    cost = np.where(inside, np.abs(radii[None, :] - want[:, None]), np.inf)
    pick = radii[np.argmin(cost, axis=1)]
    xy = field.centre + pick[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    # rays that never meet the region (a non-star-shaped room): use the region cell nearest to the wanted point
    none = ~inside.any(axis=1)
    if none.any():
        ii, jj = np.nonzero(field.region)
        cells = field.fs.origin + (np.stack([jj, ii], 1) + 0.5) * field.fs.resolution
        for q in np.nonzero(none)[0]:
            xy[q] = cells[np.argmin(np.linalg.norm(cells - xy[q], axis=1))]
    z_lo, z_hi = field.z_range()
    z = rng.uniform(z_lo, z_hi, n)
    return np.column_stack([field.clip_box(xy), z])


def _repair(field: Field, P: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, float]:
    """Push camera control points until the curve keeps the clearance at every sample u; returns (P, worst)."""
    P = P.copy()
    n = len(P)
    worst = np.inf
    for _ in range(REPAIR_ITERS):
        xy = eval_bezier(bspline_to_bezier(P), u)[:, :2]
        short = field.violations(xy)
        worst = float(short.max())
        if worst <= 0:
            return P, worst
        bad = short > 0
        idx, w = _basis(u[bad], n)
        push = field.gradient(xy[bad]) * (short[bad] + 0.5 * field.fs.resolution)[:, None]
        acc = np.zeros((n, 2))
        wsum = np.zeros(n)
        np.add.at(acc, idx.ravel(), (w[:, :, None] * push[:, None, :]).reshape(-1, 2))
        np.add.at(wsum, idx.ravel(), w.ravel())
        moved = wsum > 0
        P[moved, :2] += acc[moved] / wsum[moved, None]
        P[:, :2] = field.clip_box(P[:, :2])
    return P, worst


def _look_controls(field: Field, rng: np.random.Generator, P: np.ndarray) -> np.ndarray:
    """Look-at control points: roughly across the room from each camera control point, at lower heights."""
    n = len(P)
    v = P[:, :2] - field.centre
    ang = np.arctan2(v[:, 1], v[:, 0]) + math.pi + rng.uniform(-0.7, 0.7, n)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    # distance from the centre to the room's bounding box along d
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(
            d[:, 0] > 0,
            (field.room_hi[0] - field.centre[0]) / d[:, 0],
            np.where(d[:, 0] < 0, (field.room_lo[0] - field.centre[0]) / d[:, 0], np.inf),
        )
        ty = np.where(
            d[:, 1] > 0,
            (field.room_hi[1] - field.centre[1]) / d[:, 1],
            np.where(d[:, 1] < 0, (field.room_lo[1] - field.centre[1]) / d[:, 1], np.inf),
        )
    ext = np.minimum(tx, ty)
    xy = field.centre + (rng.uniform(0.2, 0.8, n) * ext)[:, None] * d
    z = field.fs.floor_z + rng.uniform(*field.st.look_height, n)
    return np.column_stack([xy, z])


def _time_warp(
    rng: np.random.Generator, pos: np.ndarray, u: np.ndarray, n_poses: int, variation: float, n_loops: int
) -> np.ndarray:
    """Curve parameters of n_poses frames equally spaced in time, the speed varying smoothly along the path.

    The time spent per metre is exp(a g(s)) for a random periodic g in [-1, 1] of the arc-length fraction s,
    with a = ln(variation) / 2: the fastest stretch is `variation` times faster than the slowest.
    """
    seg = np.linalg.norm(np.diff(np.vstack([pos, pos[:1]]), axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    su = np.append(u, 1.0)
    sig = s / total
    n_h = int(rng.integers(3, 7))
    f = rng.integers(1, 2 * n_loops + 3, n_h)
    a, b = rng.normal(size=n_h), rng.normal(size=n_h)
    g = (a[:, None] * np.cos(2 * np.pi * f[:, None] * sig) + b[:, None] * np.sin(2 * np.pi * f[:, None] * sig)).sum(0)
    g = 2 * (g - g.min()) / max(g.max() - g.min(), 1e-12) - 1
    dens = np.exp(0.5 * math.log(variation) * g)
    tau = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(sig))])
    tau /= tau[-1]
    t = np.arange(n_poses) / n_poses
    return np.interp(np.interp(t, tau, sig) * total, s, su)


def plan(fs: FreeSpace, st: Settings, seed: int, name: str = "trajectory") -> tuple[np.ndarray, np.ndarray, dict]:
    """Plan one trajectory: (timestamps (n,), T_wc (n, 4, 4), info) for all n_poses poses."""
    rng = np.random.default_rng(seed)
    field = Field(fs, st)
    lo, hi = st.loops
    n_loops = int(rng.integers(max(1, math.ceil(lo)), math.floor(hi) + 1))
    for attempt in range(ATTEMPTS):
        shrink = 1.0 - 0.05 * attempt
        P = _camera_controls(field, rng, n_loops, shrink)
        m = max(24 * len(P), 4 * st.n_poses)
        u_dense = np.arange(m) / m
        P, worst = _repair(field, P, u_dense)
        if worst > 0:
            log.info("%s: attempt %d leaves the clearance short by %.3f m; drawing again", name, attempt, worst)
            continue
        B = bspline_to_bezier(P)
        dense = eval_bezier(B, u_dense)
        u = _time_warp(rng, dense, u_dense, st.n_poses, st.speed_variation, n_loops)
        pos = eval_bezier(B, u)
        if field.violations(pos[:, :2]).max() > 0:  # frames between dense samples
            continue
        for _ in range(20):
            Q = _look_controls(field, rng, P)
            tgt = eval_bezier(bspline_to_bezier(Q), u)
            dxy = np.linalg.norm(tgt[:, :2] - pos[:, :2], axis=1)
            pitch = np.degrees(np.arctan2(np.abs(tgt[:, 2] - pos[:, 2]), dxy))
            if dxy.min() >= MIN_LOOK_DIST and pitch.max() <= MAX_PITCH_DEG:
                break
        else:
            continue
        T = look_at(pos, tgt)
        ts = np.arange(st.n_poses) / st.rate_hz
        length = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        info = {
            "loops": n_loops,
            "control_points": len(P),
            "attempts": attempt + 1,
            "length_m": length,
            "mean_speed_mps": length / (st.n_poses / st.rate_hz),
        }
        validate(fs, st, ts, T, name, field)
        if info["mean_speed_mps"] > 1.5:
            log.warning(
                "%s: the camera moves at %.1f m/s on average (%.0f m in %.0f s); raise trajectory.n_poses "
                "or lower trajectory.loops for a walking pace",
                name,
                info["mean_speed_mps"],
                length,
                st.n_poses / st.rate_hz,
            )
        return ts, T, info
    raise SynthlocError(
        f"{name}: could not plan a path keeping trajectory.clearance = {st.clearance} m in "
        f"{ATTEMPTS} attempts (the room's free space is too tight; lower the clearance)"
    )


def validate(
    fs: FreeSpace, st: Settings | None, ts: np.ndarray, T: np.ndarray, name: str, field: Field | None = None
) -> None:
    """Finite poses, unit quaternions, increasing time; with settings: clearance, heights, PoseNet volume."""
    if not (np.isfinite(T).all() and np.isfinite(ts).all()):
        raise SynthlocError(f"{name}: NaN or infinite poses")
    if len(ts) > 1 and np.any(np.diff(ts) <= 0):
        raise SynthlocError(f"{name}: timestamps do not increase")
    q = poses_to_tum(T)[:, 3:]
    if np.abs(np.linalg.norm(q, axis=1) - 1).max() > 1e-9:
        raise SynthlocError(f"{name}: non-unit quaternion")
    R = T[:, :3, :3]
    if np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() > 1e-9:
        raise SynthlocError(f"{name}: a rotation is not orthonormal")
    if st is None:
        return
    p = T[:, :3, 3]
    c = fs.clearance(p[:, :2])
    if (c < st.clearance).any():
        k = int(np.argmin(c))
        raise SynthlocError(
            f"{name}: pose {k} at {p[k].round(3).tolist()} is {c[k]:.3f} m from walls or furniture "
            f"(trajectory.clearance = {st.clearance})"
        )
    z_lo, z_hi = fs.floor_z + st.height[0], fs.floor_z + st.height[1]
    if (p[:, 2] < z_lo - 1e-9).any() or (p[:, 2] > z_hi + 1e-9).any():
        raise SynthlocError(f"{name}: camera heights leave trajectory.height {list(st.height)}")
    if field is not None and field.box is not None:
        b = field.box
        if (p < b[0] - 1e-9).any() or (p > b[1] + 1e-9).any():
            raise SynthlocError(f"{name}: a camera position leaves the PoseNet volume")


# ----------------------------------------------------------------------------------------------------------
# the rule's entry point


def plan_trajectory(
    scene_yaml, out_groundtruth, out_full, *, name: str, seed: int, settings: dict, volume=None, user_file=None
) -> dict:
    """Plan (or import) one trajectory of a scene and write groundtruth.txt (kept poses) and trajectory_full.txt.

    `settings` is the `trajectory` config block; `volume` the PoseNet volume (x, y, z extents, m) for PoseNet
    trajectories, else None; `user_file` a TUM file to use instead of planning.
    """
    meta, fs = read_scene(scene_yaml)
    st = scene_heights(Settings.from_config(settings, volume), meta, name)
    if user_file is not None:
        return _import_user_file(Path(user_file), meta, fs, name, out_groundtruth, out_full)
    ts, T, info = plan(fs, st, seed, name)
    keep = np.arange(0, st.n_poses, st.keep_every)
    head = (
        f"synthloc trajectory {name} (seed {seed}): {st.n_poses} poses at {st.rate_hz:g} Hz, "
        f"{info['loops']} loops, {info['length_m']:.1f} m"
    )
    write_tum_poses(out_full, ts, T, head + "; full curve")
    write_tum_poses(out_groundtruth, ts[keep], T[keep], head + f"; every {st.keep_every}th pose kept")
    info.update(n_poses=int(st.n_poses), n_kept=int(len(keep)))
    log.info("%s: %s", name, {k: (round(v, 3) if isinstance(v, float) else v) for k, v in info.items()})
    return info


def scene_heights(st: Settings, meta: dict, name: str) -> Settings:
    """The settings with `height` cut to the scene's `camera_heights` when scene.yaml has them (a fused scan is
    observed free only at the heights its camera was held at: see synthloc.fusion); an empty overlap is an error."""
    band = meta.get("camera_heights")
    if not band:
        return st
    lo, hi = max(st.height[0], float(band[0])), min(st.height[1], float(band[1]))
    if lo > hi:
        raise SynthlocError(
            f"{name}: config key trajectory.height {list(st.height)} does not meet the heights {list(band)} m "
            f"at which scene {meta.get('name')!r} is observed free (its scene.yaml camera_heights)"
        )
    if (lo, hi) != tuple(st.height):
        log.info("%s: camera heights %s cut to the scene's observed band [%g, %g] m", name, list(st.height), lo, hi)
    return replace(st, height=(lo, hi))


def _import_user_file(path: Path, meta: dict, fs: FreeSpace, name: str, out_gt, out_full) -> dict:
    """A user's TUM poses (in the mesh file's frame) -> synthloc's frame; copied to both outputs."""
    ts, T = read_tum_poses(path)
    M = np.asarray(meta.get("mesh_to_world", np.eye(4)), dtype=np.float64)
    scale = float(np.cbrt(np.linalg.det(M[:3, :3])))
    Rm = M[:3, :3] / scale
    T2 = T.copy()
    T2[:, :3, :3] = Rm @ T[:, :3, :3]
    T2[:, :3, 3] = T[:, :3, 3] @ M[:3, :3].T + M[:3, 3]
    validate(fs, None, ts, T2, f"{path}")
    inside = fs.is_free(T2[:, :2, 3])
    frac = float(inside.mean())
    if frac < 0.5:
        raise SynthlocError(
            f"{path}: only {100 * frac:.0f} % of the poses lie in the free space of scene "
            f"{meta.get('name')}; are they in the mesh's frame (scale, up axis)?"
        )
    if frac < 1:
        log.warning("%s: %d of %d poses lie outside the scene's free space", path, int((~inside).sum()), len(ts))
    head = f"synthloc trajectory {name}: imported from {path.name} ({len(ts)} poses)"
    write_tum_poses(out_full, ts, T2, head)
    write_tum_poses(out_gt, ts, T2, head)
    return {"n_poses": int(len(ts)), "n_kept": int(len(ts)), "source": str(path), "inside_free_space": frac}


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule plan_trajectory: the trajectory `conf["traj"]` of scene `conf["scene"]`, planned in its free space, or
    the user's pose file given as the input `poses`: groundtruth.txt (kept poses) and the full curve."""
    poses = inputs.get("poses") or []  # a path, or an empty list when the trajectory is planned
    poses = [poses] if isinstance(poses, str) else list(poses)
    plan_trajectory(
        inputs.scene,
        outputs.groundtruth,
        outputs.full,
        name=f"{conf['scene']}/{conf['traj']}",
        seed=int(conf["seed"]),
        settings=dict(conf["settings"]),
        volume=conf["volume"],
        user_file=poses[0] if poses else None,
    )
