"""Procedural albedo: per-face colours from world-space patterns (wood planks, tiles, stripes, noise, "paintings").

A `Pattern` is evaluated at face centroids by `pattern_colours`; `shapes.Geo` bakes it into the face colours of
subdivided boxes. Everything is a hash of integer lattice coordinates and the pattern's seed, so it is exact
and deterministic (no random state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .palette import ACCENTS, BOOKS


def _hash01(*ints: np.ndarray, seed: int = 0) -> np.ndarray:
    """Uniform [0, 1) values from integer lattice coordinates (vectorised, deterministic, seed-dependent)."""
    h = np.full(np.broadcast(*ints).shape, np.uint64(seed * 2654435761 + 97531), dtype=np.uint64)
    for k, a in enumerate(ints):
        a = np.asarray(a, dtype=np.int64).astype(np.uint64)
        h ^= a * np.uint64((0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019 * k) & 0xFFFFFFFFFFFFFFFF)
        h ^= h >> np.uint64(29)
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(32)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


@dataclass(frozen=True)
class Pattern:
    """A procedural albedo pattern: kind in flat, noise, wood, tiles, checker, stripes, art."""

    kind: str = "flat"
    scale: float = 0.1  # the pattern's period (plank width, tile size, stripe width, noise cell)
    strength: float = 0.08  # brightness variation
    colour2: tuple | None = None
    along: int = 0  # wood: axis the planks run along (0 x, 1 y)
    seed: int = 0

    def cell(self) -> np.ndarray:
        """Subdivision cell (x, y, z) a box with this pattern needs to show it."""
        s = self.scale
        if self.kind == "flat":
            return np.full(3, np.inf)
        if self.kind == "wood":
            c = np.full(3, s / 3)
            c[self.along] = s * 1.5
            return c
        if self.kind in ("tiles", "checker", "stripes"):
            return np.full(3, s / 2)
        return np.full(3, s)


def _in_plane(centroids: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two in-plane coordinates of each face (horizontal first for walls), from its dominant normal axis."""
    ax = np.argmax(np.abs(normals), axis=1)
    s = np.where(ax == 0, centroids[:, 1], centroids[:, 0])
    t = np.where(ax == 2, centroids[:, 1], centroids[:, 2])
    return s, t


def pattern_colours(centroids: np.ndarray, normals: np.ndarray, base, pat: Pattern) -> np.ndarray:
    """Per-face RGB (uint8) of a part with base colour `base` under pattern `pat`, evaluated at face centroids."""
    base = np.asarray(base, dtype=np.float64)
    n = len(centroids)
    col = np.tile(base, (n, 1))
    k, sc, st = pat.kind, pat.scale, pat.strength
    if k == "noise":
        i = np.floor(centroids / sc).astype(np.int64)
        v = _hash01(i[:, 0], i[:, 1], i[:, 2], seed=pat.seed) - 0.5
        col = col * (1 + 2 * st * v)[:, None]
    elif k == "wood":
        a, p = pat.along, 1 - pat.along
        plank = np.floor(centroids[:, p] / sc).astype(np.int64)
        off = _hash01(plank, seed=pat.seed + 1) * 2.0
        seg = np.floor((centroids[:, a] + off) / 1.2).astype(np.int64)
        v = _hash01(plank, seg, seed=pat.seed) - 0.5
        grain = np.sin(centroids[:, a] * 23.0 + 6.28 * _hash01(plank, seed=pat.seed + 2)) * 0.35
        col = col * (1 + 2 * st * (v + 0.3 * grain))[:, None]
    elif k in ("tiles", "checker"):
        s, t = _in_plane(centroids, normals)
        i, j = np.floor(s / sc).astype(np.int64), np.floor(t / sc).astype(np.int64)
        v = _hash01(i, j, seed=pat.seed) - 0.5
        col = col * (1 + 2 * st * v)[:, None]
        if pat.colour2 is not None:
            odd = ((i + j) % 2).astype(bool)
            col[odd] = np.asarray(pat.colour2, dtype=np.float64) * (1 + 2 * st * v[odd])[:, None]
    elif k == "stripes":
        s, _ = _in_plane(centroids, normals)
        odd = (np.floor(s / sc).astype(np.int64) % 2).astype(bool)
        c2 = np.asarray(pat.colour2 if pat.colour2 is not None else base * 0.88, dtype=np.float64)
        col[odd] = c2
    elif k == "art":
        s, t = _in_plane(centroids, normals)
        i, j = np.floor(s / sc).astype(np.int64), np.floor(t / sc).astype(np.int64)
        # blocks of saturated colours with smooth-ish shading: a crude abstract painting
        pal = np.array(ACCENTS + BOOKS[:6], dtype=np.float64)
        idx = (_hash01(i // 2, j // 3, seed=pat.seed) * len(pal)).astype(np.int64)
        col = pal[idx] * (1 + 2 * st * (_hash01(i, j, seed=pat.seed + 5) - 0.5))[:, None]
    return np.clip(np.round(col), 0, 255).astype(np.uint8)
