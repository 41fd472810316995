"""Plausibility checks that stop a run whose numbers cannot be right, with a message that says why.

A wrong depth scale is the classic silent failure of RGB-D pipelines: `depth_scale: 1` for a 5000-units-per-metre
file reads every pixel as kilometres, which later stages drop, so overlap writes all-zero matrices that flow into
evaluation. These checks run where depth enters the pipeline (dataset import, rendering of a user mesh) and where
it is consumed (overlap): the median depth of a sequence must lie in `checks.median_depth_m` (default 0.2-10 m,
indoor RGB-D), a minimum share of pixels must hold depth, and at most `checks.max_frames_without_points` of a
sequence's frames may have no 3D point. A user mesh is checked the same way before its free space is sampled
(`check_mesh`: the largest side of its bounding box, its area and its triangle count; a Habitat GLB given
`scale: 100` is a 1 km room whose sampling would need tens of GB). The limits are config keys, so a user with
unusual data can widen them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from .. import schema as slschema
from ..utils import SynthlocError

log = logging.getLogger(__name__)

# stored-units-per-metre values that RGB-D datasets use (metres, cm, mm, TUM/ICL's 5000, 1/10 mm)
COMMON_SCALES = (1.0, 100.0, 1000.0, 5000.0, 10000.0)


@dataclass(frozen=True)
class Checks:
    """The `checks` config block (defaults from the schema)."""

    median_depth_m: tuple
    min_valid_fraction: float
    max_frames_without_points: float
    mesh_extent_m: tuple
    mesh_area_m2: tuple
    mesh_triangles: tuple
    free_space_max_cells: int
    free_space_max_samples: int
    fusion_max_voxels: int

    @classmethod
    def from_config(cls, block: dict | None) -> Checks:
        """The block completed with the schema's defaults (the one source of them)."""
        c = slschema.complete(block, "checks")
        return cls(
            tuple(c["median_depth_m"]),
            float(c["min_valid_fraction"]),
            float(c["max_frames_without_points"]),
            tuple(c["mesh_extent_m"]),
            tuple(c["mesh_area_m2"]),
            tuple(c["mesh_triangles"]),
            int(c["free_space_max_cells"]),
            int(c["free_space_max_samples"]),
            int(c["fusion_max_voxels"]),
        )


def frame_stats(depth_m: np.ndarray) -> tuple[float, float]:
    """(median depth of the valid pixels in metres, or 0 without any; share of pixels with depth)."""
    d = np.asarray(depth_m)
    valid = np.isfinite(d) & (d > 0)
    return (float(np.median(d[valid])) if valid.any() else 0.0), float(valid.mean()) if d.size else 0.0


def suggest_scale(
    median_m: float, scale: float, lo: float, hi: float, per_metre: bool = True, target: float = 2.0
) -> float | None:
    """The common scale that would put the median depth in [lo, hi], closest (in log) to `target` m; None if none.

    per_metre: `scale` counts stored units per metre (a depth file's depth_scale: metres = raw / scale);
    otherwise it multiplies to metres (a mesh's `scale`: metres = raw * scale).
    """
    raw = median_m * scale if per_metre else median_m / scale
    options = COMMON_SCALES if per_metre else tuple(1.0 / c for c in COMMON_SCALES)
    ok = [c for c in options if lo <= (raw / c if per_metre else raw * c) <= hi and c != scale]
    return min(ok, key=lambda c: abs(np.log((raw / c if per_metre else raw * c) / target))) if ok else None


def check_depth(
    medians, valid_fractions, checks: Checks, where: str, scale: float, scale_key: str, per_metre: bool = True
) -> None:
    """Raise a SynthlocError naming `where` when a sequence's depth is implausible.

    medians / valid_fractions: per frame (`frame_stats`). `scale` is the depth scale in use (stored units per
    metre; with per_metre False a mesh's multiplier to metres) and `scale_key` the config key that sets it.
    """
    med = np.asarray(medians, dtype=np.float64)
    val = np.asarray(valid_fractions, dtype=np.float64)
    lo, hi = checks.median_depth_m
    share = float(np.median(val)) if val.size else 0.0
    if share < checks.min_valid_fraction:
        raise SynthlocError(
            f"{where}: only {100 * share:.1f} % of the pixels hold depth (median over {len(val)} frames; "
            f"checks.min_valid_fraction is {checks.min_valid_fraction:g}): the depth files are empty or their "
            f"scale ({scale_key} {scale:g}) puts them out of range"
        )
    m = float(np.median(med[med > 0])) if (med > 0).any() else 0.0
    if not lo <= m <= hi:
        s = suggest_scale(m, scale, lo, hi, per_metre)
        hint = f": is {scale_key} {scale:g} meant to be {s:g}?" if s else f": check {scale_key} ({scale:g})"
        shown = f"{m:,.0f}" if m >= 100 else f"{m:.3g}"
        raise SynthlocError(
            f"{where}: median depth {shown} m over {len(med)} frames, outside the plausible "
            f"{lo:g}-{hi:g} m (checks.median_depth_m){hint}"
        )


def check_points(
    counts,
    checks: Checks,
    where: str,
    consequence: str = "their overlap would be 0 with every frame",
    warning: str = "their overlap with every frame is 0",
) -> None:
    """Warn about frames without any 3D point; raise when more than `checks.max_frames_without_points` have none.

    counts: per frame, its 3D points (or valid depth pixels); `consequence` (in the error) and `warning` say what
    such a frame gives."""
    counts = np.asarray(counts)
    empty = np.flatnonzero(counts == 0)
    if not empty.size:
        return
    share = empty.size / max(1, counts.size)
    shown = ", ".join(map(str, empty[:10])) + (" ..." if empty.size > 10 else "")
    msg = f"{where}: {empty.size} of {counts.size} frames have no 3D point (frames {shown})"
    if share > checks.max_frames_without_points:
        raise SynthlocError(
            f"{msg}: more than checks.max_frames_without_points ({100 * checks.max_frames_without_points:g} %); "
            f"{consequence}. Check the depth files and the depth scale"
        )
    log.warning("%s: %s", msg, warning)


def check_mesh(verts: np.ndarray, faces: np.ndarray, checks: Checks, where: str, scale: float, scale_key: str) -> None:
    """Raise a SynthlocError naming `where` when a mesh (in metres, after `scale`) is implausibly large or small.

    Cheap (one pass over the triangles) and run before anything whose cost grows with the mesh's size or area:
    the triangle count, the largest side of the bounding box and the surface area against `checks.mesh_*`.
    A wrong size suggests the common scale (m, cm, mm) that would fit, as `check_depth` does for depth.
    """
    n = len(faces)
    lo, hi = checks.mesh_triangles
    if not lo <= n <= hi:
        raise SynthlocError(
            f"{where}: {n:,} triangles, outside the plausible {lo:,.0f}-{hi:,.0f} (checks.mesh_triangles): "
            + ("decimate the mesh or raise checks.mesh_triangles" if n > hi else "is it a room?")
        )
    V = np.asarray(verts, dtype=np.float64)
    side = float(np.max(V.max(axis=0) - V.min(axis=0)))
    lo, hi = checks.mesh_extent_m
    _check_size(
        side,
        "m",
        "on the largest side of its bounding box",
        (lo, hi),
        "checks.mesh_extent_m",
        where,
        scale,
        scale_key,
        1,
    )
    tri = V[np.asarray(faces)]
    area = float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    _check_size(area, "m2", "of surface", checks.mesh_area_m2, "checks.mesh_area_m2", where, scale, scale_key, 2)


def _check_size(value, unit, what, limits, key, where, scale, scale_key, power) -> None:
    """Raise when `value` (a length, power 1, or an area, power 2) lies outside `limits`, with a scale hint."""
    lo, hi = limits
    if lo <= value <= hi:
        return
    root = value ** (1 / power)
    s = suggest_scale(
        root,
        scale,
        lo ** (1 / power),
        hi ** (1 / power),
        per_metre=False,
        target=float(np.sqrt(lo * hi)) ** (1 / power),
    )
    hint = f": is {scale_key} {scale:g} meant to be {s:g}?" if s else f": check {scale_key} ({scale:g})"
    shown = f"{value:,.0f}" if value >= 100 else f"{value:.3g}"
    raise SynthlocError(f"{where}: {shown} {unit} {what}, outside the plausible {lo:g}-{hi:g} {unit} ({key}){hint}")
