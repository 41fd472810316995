"""Geometry accumulation: `Geo` collects boxes, cylinders and spheres as triangles with per-face colours.

Every part of a procedural room (shell and furniture) goes through a `Geo`; the order of its calls fixes the
mesh bytes. Textured boxes are subdivided on the world lattice of their pattern's cell (`grid_box`) so that
each quad shows one pattern cell. `rot` gives the exact 90-degree rotations that items are placed with.
"""

from __future__ import annotations

import math

import numpy as np

from .albedo import Pattern, pattern_colours

MAX_QUADS_PER_BOX = 12000


_BOX_CORNERS = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64
)
_BOX_FACES = np.array(
    [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ],
    dtype=np.int64,
)


def _unit_cylinder(sections: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    c = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    return np.asarray(c.vertices), np.asarray(c.faces)


def _unit_sphere() -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    return np.asarray(s.vertices), np.asarray(s.faces)


def grid_box(lo, hi, cell) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box whose six faces are grids of quads no larger than `cell` (x, y, z); outward winding."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    cell = np.array(np.broadcast_to(np.asarray(cell, dtype=np.float64), (3,)))
    n = np.maximum(1, np.ceil((hi - lo) / cell - 1e-9))
    quads = sum(n[(a + 1) % 3] * n[(a + 2) % 3] for a in range(3))
    if 2 * quads > MAX_QUADS_PER_BOX:  # keep triangle counts bounded for huge boxes
        cell = cell * math.sqrt(2 * quads / MAX_QUADS_PER_BOX)
    # grid lines on the world lattice of the cell size, so that each quad lies in one pattern cell
    lines = [_lattice(lo[a], hi[a], cell[a]) for a in range(3)]
    V, F, off = [], [], 0
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        B, C = np.meshgrid(lines[b], lines[c], indexing="ij")
        idx = np.arange(B.size).reshape(B.shape)
        q00, q10, q11, q01 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        for side, val in ((0, lo[a]), (1, hi[a])):
            P = np.empty((B.size, 3))
            P[:, a], P[:, b], P[:, c] = val, B.ravel(), C.ravel()
            if side == 1:  # outward normal +a: (b, c) is cyclic after a
                tris = np.concatenate([np.stack([q00, q10, q11], 1), np.stack([q00, q11, q01], 1)])
            else:
                tris = np.concatenate([np.stack([q00, q11, q10], 1), np.stack([q00, q01, q11], 1)])
            V.append(P)
            F.append(tris + off)
            off += len(P)
    return np.concatenate(V), np.concatenate(F)


def _lattice(lo: float, hi: float, cell: float) -> np.ndarray:
    """lo, the multiples of `cell` strictly inside (lo, hi) (not within 0.1 mm of an end), hi."""
    if not np.isfinite(cell):
        return np.array([lo, hi])
    k = np.arange(math.ceil(lo / cell), math.floor(hi / cell) + 1) * cell
    k = k[(k > lo + 1e-4) & (k < hi - 1e-4)]
    return np.concatenate([[lo], k, [hi]])


class Geo:
    """Triangles with per-face colours, accumulated part by part (the order of calls fixes the mesh bytes)."""

    _cyl: dict = {}
    _sph: tuple | None = None

    def __init__(self, textures: bool = True):
        self.textures = textures
        self.V: list[np.ndarray] = []
        self.F: list[np.ndarray] = []
        self.C: list[np.ndarray] = []

    def _add(self, V: np.ndarray, F: np.ndarray, C: np.ndarray) -> None:
        """Append a part; faces index the part's own vertices (offsets are applied in `arrays`)."""
        self.V.append(np.asarray(V, dtype=np.float64))
        self.F.append(np.asarray(F, dtype=np.int64))
        self.C.append(np.broadcast_to(np.asarray(C, dtype=np.uint8), (len(F), 3)))

    def _coloured(self, V, F, colour, pat: Pattern | None) -> np.ndarray:
        if pat is None or pat.kind == "flat" or not self.textures:
            return np.asarray(colour, dtype=np.uint8)
        tri = V[F]
        cen = tri.mean(axis=1)
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return pattern_colours(cen, nrm, colour, pat)

    def box(self, lo, hi, colour, pat: Pattern | None = None) -> None:
        """One box; subdivided (to show `pat`) when textures are on."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if np.any(hi - lo <= 1e-6):
            return
        if pat is not None and pat.kind != "flat" and self.textures:
            V, F = grid_box(lo, hi, pat.cell())
        else:
            V, F = lo + _BOX_CORNERS * (hi - lo), _BOX_FACES
        self._add(V, F, self._coloured(V, F, colour, pat))

    def boxes(self, lo: np.ndarray, hi: np.ndarray, colours: np.ndarray) -> None:
        """Many plain boxes at once (books, fins, legs): lo, hi (N, 3), colours (N, 3)."""
        lo, hi = np.atleast_2d(lo).astype(float), np.atleast_2d(hi).astype(float)
        keep = np.all(hi - lo > 1e-6, axis=1)
        lo, hi, colours = lo[keep], hi[keep], np.atleast_2d(colours)[keep]
        if not len(lo):
            return
        V = (lo[:, None, :] + _BOX_CORNERS[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
        F = (_BOX_FACES[None] + 8 * np.arange(len(lo))[:, None, None]).reshape(-1, 3)
        self._add(V, F, np.repeat(np.asarray(colours, dtype=np.uint8), 12, axis=0))

    def cylinder(self, cx, cy, z0, z1, r, colour, sections: int = 16, pat: Pattern | None = None) -> None:
        if sections not in Geo._cyl:
            Geo._cyl[sections] = _unit_cylinder(sections)
        V, F = Geo._cyl[sections]
        V = V * np.array([r, r, z1 - z0]) + np.array([cx, cy, (z0 + z1) / 2])
        self._add(V, F, self._coloured(V, F, colour, pat))

    def sphere(self, centre, r, colour, pat: Pattern | None = None, squash: float = 1.0) -> None:
        if Geo._sph is None:
            Geo._sph = _unit_sphere()
        V, F = Geo._sph
        V = V * np.array([r, r, r * squash]) + np.asarray(centre, float)
        self._add(V, F, self._coloured(V, F, colour, pat))

    def extend(self, other: Geo, R: np.ndarray | None = None, t=(0.0, 0.0, 0.0)) -> None:
        """Append another Geo, its xy rotated by the 2x2 `R` (a multiple of 90 degrees) and translated by t."""
        for V, F, C in zip(other.V, other.F, other.C):
            V = V.copy()
            if R is not None:
                V[:, :2] = V[:, :2] @ R.T
            V += np.asarray(t, float)
            self._add(V, F, C)

    def bounds(self) -> np.ndarray:
        V = np.concatenate(self.V)
        return np.stack([V.min(axis=0), V.max(axis=0)])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        offsets = np.cumsum([0] + [len(v) for v in self.V[:-1]])
        F = np.concatenate([f + o for f, o in zip(self.F, offsets)])
        return np.concatenate(self.V), F, np.concatenate(self.C)

    def n_faces(self) -> int:
        return int(sum(len(f) for f in self.F))


def rot(k: int) -> np.ndarray:
    """Rotation by k * 90 degrees about z, exact."""
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][k % 4]
    return np.array([[c, -s], [s, c]], dtype=np.float64)
