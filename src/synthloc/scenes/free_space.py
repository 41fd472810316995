"""Free space: the occupancy grid (`FreeSpace`) the trajectory planner keeps its clearance against.

One format for procedural and user scenes: a boolean grid, row i / column j covering y in [y0 + i r,
y0 + (i+1) r), x in [x0 + j r, x0 + (j+1) r), True where the camera's carrier may be. Procedural rooms
rasterise the room's inner rectangle and the furniture boxes exactly (`free_space_boxes`); user meshes
rasterise samples of their triangles (`free_space_from_mesh`).

Light on purpose (numpy; scipy and PIL imported where used): the trajectory planner imports this module, and
it must not pull in the room generator.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..utils import SynthlocError, atomic_path
from .rounding import _r

log = logging.getLogger(__name__)


@dataclass
class FreeSpace:
    """Occupancy grid for planning. `free[i, j]` covers y in [y0 + i r, y0 + (i+1) r), x in [x0 + j r, ...).

    Cells outside the grid count as blocked. `z_range` is the height band above `floor_z` whose geometry blocks.
    """

    free: np.ndarray
    origin: np.ndarray
    resolution: float
    floor_z: float = 0.0
    z_range: tuple = (0.2, 2.0)
    _clear: np.ndarray | None = field(default=None, repr=False, compare=False)

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside-grid mask) of points (N, 2)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        j = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        ok = (i >= 0) & (j >= 0) & (i < self.free.shape[0]) & (j < self.free.shape[1])
        return np.clip(i, 0, self.free.shape[0] - 1), np.clip(j, 0, self.free.shape[1] - 1), ok

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        i, j, ok = self.cells(xy)
        return ok & self.free[i, j]

    def clearance_map(self) -> np.ndarray:
        """Per cell, a lower bound (m) on the distance from any point of the cell to anything blocked.

        The Euclidean distance transform gives centre-to-centre distances to blocked cells; since a cell is blocked
        when any obstacle overlaps it, subtracting 1.5 cells (two half-diagonals) makes it a bound for every point.
        """
        if self._clear is None:
            from scipy.ndimage import distance_transform_edt

            padded = np.pad(self.free, 1, constant_values=False)
            d = distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution
            self._clear = np.where(self.free, np.maximum(d - 1.5 * self.resolution, 0.0), 0.0)
        return self._clear

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Lower bound on the distance of points (N, 2) to walls and obstacles (0 outside the free space)."""
        i, j, ok = self.cells(xy)
        return np.where(ok, self.clearance_map()[i, j], 0.0)

    def centre(self) -> np.ndarray:
        ii, jj = np.nonzero(self.free)
        return self.origin + (np.array([jj.mean(), ii.mean()]) + 0.5) * self.resolution

    def bbox(self) -> np.ndarray:
        """[[xmin, ymin], [xmax, ymax]] of the free cells."""
        ii, jj = np.nonzero(self.free)
        r = self.resolution
        return np.array(
            [
                [self.origin[0] + jj.min() * r, self.origin[1] + ii.min() * r],
                [self.origin[0] + (jj.max() + 1) * r, self.origin[1] + (ii.max() + 1) * r],
            ]
        )

    def meta(self, file: str = "free_space.png") -> dict:
        return {
            "file": file,
            "origin": _r(list(self.origin)),
            "resolution": _r(self.resolution),
            "shape": [int(self.free.shape[0]), int(self.free.shape[1])],
            "floor_z": _r(self.floor_z),
            "z_range": _r(list(self.z_range)),
            "free_area_m2": _r(float(self.free.sum()) * self.resolution**2, 3),
            "layout": "PNG row i covers y in [y0 + i*r, y0 + (i+1)*r), column j x in [x0 + j*r, ...); "
            "255 = free, 0 = blocked (wall, outside, or geometry within z_range above the floor)",
        }

    def save_png(self, path: str | Path) -> None:
        from PIL import Image

        with atomic_path(path) as tmp:
            Image.fromarray(np.where(self.free, 255, 0).astype(np.uint8), mode="L").save(tmp, format="PNG")

    @classmethod
    def from_meta(cls, meta: dict, png: str | Path) -> FreeSpace:
        from PIL import Image

        try:
            free = np.asarray(Image.open(png)) > 127
        except OSError as e:
            raise SynthlocError(f"{png}: cannot read the free-space image ({e})") from None
        if list(free.shape) != list(meta["shape"]):
            raise SynthlocError(f"{png}: image is {free.shape}, scene.yaml says {meta['shape']}")
        return cls(
            free,
            np.asarray(meta["origin"], float),
            float(meta["resolution"]),
            float(meta["floor_z"]),
            tuple(meta["z_range"]),
        )


def free_space_boxes(
    W: float,
    D: float,
    boxes,
    resolution: float,
    z_range=(0.2, 2.0),
    pad: float = 0.25,
) -> FreeSpace:
    """Free space of a rectangular room [0, W] x [0, D] with obstacle boxes (lo, hi): cells wholly inside the
    room and overlapped by no box whose height interval meets `z_range` (floor at z = 0)."""
    r = float(resolution)
    x0 = y0 = -pad
    nx, ny = int(math.ceil((W + 2 * pad) / r)), int(math.ceil((D + 2 * pad) / r))
    xl, yl = x0 + np.arange(nx) * r, y0 + np.arange(ny) * r
    e = 1e-9
    free = ((yl >= -e) & (yl + r <= D + e))[:, None] & ((xl >= -e) & (xl + r <= W + e))[None, :]
    for lo, hi in boxes:
        if hi[2] <= z_range[0] or lo[2] >= z_range[1]:
            continue
        cols = (xl + r > lo[0]) & (xl < hi[0])
        rows = (yl + r > lo[1]) & (yl < hi[1])
        free[np.ix_(rows, cols)] = False
    return FreeSpace(free, np.array([x0, y0]), r, 0.0, tuple(float(z) for z in z_range))


def estimate_floor_z(verts: np.ndarray, faces: np.ndarray) -> float:
    """Floor height of a z-up mesh: the 2 % area-weighted quantile of the heights of its upward-facing faces.

    Upward by winding (a floor slab's underside faces down and does not count); when the winding gives (almost)
    no upward area, horizontal faces of either orientation are used.
    """
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nn = np.linalg.norm(n, axis=1)
    flat = (nn > 0) & (np.abs(n[:, 2]) > 0.9 * nn)
    if not flat.any():
        return float(verts[:, 2].min())
    up = flat & (n[:, 2] > 0)
    horiz = up if nn[up].sum() >= 0.1 * nn[flat].sum() else flat
    z = tri[horiz, :, 2].mean(axis=1)
    w = nn[horiz]
    order = np.argsort(z, kind="stable")
    cw = np.cumsum(w[order]) / w.sum()
    return float(z[order][min(int(np.searchsorted(cw, 0.02)), len(z) - 1)])


def longest_edges(tri: np.ndarray) -> np.ndarray:
    """The longest edge of each triangle (T, 3, 3) -> (T,)."""
    return np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)


def barycentric_chunks(kv: int, budget: int):
    """The barycentric grid (i / kv, j / kv, 1 - (i + j) / kv), i + j <= kv, in row-major order, in pieces of at most
    `budget` points: one huge triangle (a mesh in centimetres) must not build a grid of billions of points at once."""
    starts = np.concatenate([[0], np.cumsum(kv + 1 - np.arange(kv + 1))])  # row i holds kv - i + 1 points
    for a in range(0, int(starts[-1]), budget):
        t = np.arange(a, min(a + budget, int(starts[-1])))
        i = np.searchsorted(starts, t, side="right") - 1
        ai, bj = i / kv, (t - starts[i]) / kv
        yield np.stack([ai, bj, 1.0 - ai - bj], axis=1)


def surface_samples(verts: np.ndarray, faces: np.ndarray, spacing: float, budget: int = 2_000_000):
    """Points on every triangle on a barycentric grid finer than `spacing`, yielded in chunks of about `budget`
    points whatever the triangles' sizes (deterministic)."""
    tri = verts[faces]
    k = np.maximum(1, np.ceil(longest_edges(tri) / spacing)).astype(np.int64)
    for kv in np.unique(k):
        idx = np.nonzero(k == kv)[0]
        for B in barycentric_chunks(int(kv), budget):
            step = max(1, budget // len(B))
            for s in range(0, len(idx), step):
                yield np.einsum("mk,nkd->nmd", B, tri[idx[s : s + step]]).reshape(-1, 3)


def sample_count(edges: np.ndarray, spacing: float) -> int:
    """How many points `surface_samples` yields for triangles with these longest edges."""
    k = np.maximum(1, np.ceil(edges / spacing))
    return int(((k + 1) * (k + 2) // 2).sum())


def bounded_resolution(verts: np.ndarray, faces: np.ndarray, resolution: float, max_cells, max_samples) -> float:
    """`resolution`, or a coarser one when the mesh's grid would exceed `max_cells` cells or its surface sampling
    `max_samples` points (checks.free_space_max_cells / _max_samples), with a warning: the grid's memory and the
    sampling's time then stay bounded whatever the mesh (the samples themselves come in chunks). The sample
    count cannot fall below 3 a triangle, so a mesh of many small triangles keeps its resolution."""
    r = float(resolution)
    if max_cells is None and max_samples is None:
        return r
    max_cells, max_samples = max_cells or np.inf, max_samples or np.inf
    ext = np.ptp(verts[:, :2], axis=0)
    edges = longest_edges(verts[faces])
    floor = 3 * len(faces)

    def sizes(r):
        return int(np.prod(np.ceil((ext + 8 * r) / r))), sample_count(edges, r / 2)

    cells, samples = sizes(r)
    new = r
    while cells > max_cells or samples > max(max_samples, floor):
        new *= max(1.1, min(4.0, np.sqrt(max(cells / max_cells, samples / max(max_samples, floor)))))
        cells, samples = sizes(new)
    if new > r:
        new = float(np.ceil(new * 1e4) / 1e4)
        c0, s0 = sizes(r)
        log.warning(
            "free space: %s cells and %s surface samples at %g m exceed checks.free_space_max_cells (%s) or "
            "checks.free_space_max_samples (%s): the grid is coarsened to %g m",
            f"{c0:,}",
            f"{s0:,}",
            r,
            f"{max_cells:,.0f}",
            f"{max_samples:,.0f}",
            new,
        )
    return new


def free_space_from_mesh(
    mesh,
    resolution: float,
    z_range=(0.2, 2.0),
    floor_z: float | None = None,
    max_cells: int | None = None,
    max_samples: int | None = None,
) -> FreeSpace:
    """Free space of an arbitrary z-up mesh: inside its footprint and clear of geometry in the height band.

    The footprint is the set of cells any part of the mesh projects onto, closed and hole-filled (so a floor with
    gaps, or walls alone, still enclose the room); blocked are cells holding surface samples between
    floor_z + z_range[0] and floor_z + z_range[1]. The largest connected free region is kept. With `max_cells` /
    `max_samples` the resolution is coarsened where the grid or the sampling would exceed them (`bounded_resolution`).
    """
    from scipy import ndimage

    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
    fz = estimate_floor_z(V, F) if floor_z is None else float(floor_z)
    r = bounded_resolution(V, F, resolution, max_cells, max_samples)
    lo = V[:, :2].min(axis=0) - 4 * r
    n = np.ceil((V[:, :2].max(axis=0) + 4 * r - lo) / r).astype(np.int64)
    foot = np.zeros((n[1], n[0]), bool)
    occ = np.zeros_like(foot)
    for pts in surface_samples(V, F, r / 2):
        c = np.floor((pts[:, :2] - lo) / r).astype(np.int64)
        foot[c[:, 1], c[:, 0]] = True
        h = pts[:, 2] - fz
        m = (h >= z_range[0]) & (h <= z_range[1])
        occ[c[m, 1], c[m, 0]] = True
    foot = ndimage.binary_fill_holes(ndimage.binary_closing(foot, np.ones((3, 3), bool), iterations=2))
    free = foot & ~occ
    lab, nlab = ndimage.label(free)
    if nlab == 0:
        raise SynthlocError(
            "the mesh leaves no free floor space between "
            f"{z_range[0]} and {z_range[1]} m above its floor (z = {fz:.3f})"
        )
    sizes = np.bincount(lab.ravel())[1:]
    free = lab == (1 + int(np.argmax(sizes)))
    return FreeSpace(free, lo, r, fz, tuple(float(z) for z in z_range))
