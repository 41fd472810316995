"""Plausibility checks that stop a run whose numbers cannot be right, with a message that says why.

A wrong depth scale is the classic silent failure of RGB-D pipelines: `depth_scale: 1` for a 5000-units-per-metre
file reads every pixel as kilometres, which later stages drop, so overlap writes all-zero matrices that flow into
evaluation. These checks run where depth enters the pipeline (dataset import, rendering of a user mesh) and where
it is consumed (overlap): the median depth of a sequence must lie in `checks.median_depth_m` (default 0.2-10 m,
indoor RGB-D), a minimum share of pixels must hold depth, and at most `checks.max_frames_without_points` of a
sequence's frames may have no 3D point. The limits are config keys, so a user with unusual data can widen them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from . import schema as slschema
from .utils import SynthlocError

log = logging.getLogger(__name__)

# stored-units-per-metre values that RGB-D datasets use (metres, cm, mm, TUM/ICL's 5000, 1/10 mm)
COMMON_SCALES = (1.0, 100.0, 1000.0, 5000.0, 10000.0)


@dataclass(frozen=True)
class Checks:
    """The `checks` config block (defaults from the schema)."""

    median_depth_m: tuple
    min_valid_fraction: float
    max_frames_without_points: float

    @classmethod
    def from_config(cls, block: dict | None) -> Checks:
        c = slschema.complete(block, "checks")
        return cls(tuple(c["median_depth_m"]), float(c["min_valid_fraction"]), float(c["max_frames_without_points"]))


def frame_stats(depth_m: np.ndarray) -> tuple[float, float]:
    """(median depth of the valid pixels in metres, or 0 without any; share of pixels with depth)."""
    d = np.asarray(depth_m)
    valid = np.isfinite(d) & (d > 0)
    return (float(np.median(d[valid])) if valid.any() else 0.0), float(valid.mean()) if d.size else 0.0


def suggest_scale(median_m: float, scale: float, lo: float, hi: float, per_metre: bool = True) -> float | None:
    """The common scale that would put the median depth in [lo, hi], closest (in log) to 2 m; None if none.

    per_metre: `scale` counts stored units per metre (a depth file's depth_scale: metres = raw / scale);
    otherwise it multiplies to metres (a mesh's `scale`: metres = raw * scale).
    """
    raw = median_m * scale if per_metre else median_m / scale
    options = COMMON_SCALES if per_metre else tuple(1.0 / c for c in COMMON_SCALES)
    ok = [c for c in options if lo <= (raw / c if per_metre else raw * c) <= hi and c != scale]
    return min(ok, key=lambda c: abs(np.log((raw / c if per_metre else raw * c) / 2.0))) if ok else None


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
