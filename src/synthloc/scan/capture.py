"""Capture feedback: was the scan good enough to relocalise in, and is a query inside what it mapped?

A user's first questions about their own capture (issue 23 part 7), answered from the map alone, no ground truth
of the queries needed:
- coverage: the volume the mapping frames saw free (TSDF voxels observed in front of a surface), the fused
  mesh's surface area, and its holes (total length of boundary edges: edges that only one triangle uses);
- consistency: the share of mapping frames whose own depth, placed at their own pose, re-fits the mesh (median
  point-to-surface distance within `refit_m`, 2 cm): a frame that does not re-fit has a bad pose or moved scenery;
- for each query, the distance from its predicted camera centre to the nearest mapping camera centre: a query
  far outside the mapped path is "outside the mapped area", not a pose to trust.
"""

from __future__ import annotations

import numpy as np

REFIT_M = 0.02  # the "re-fits the mesh within 2 cm"


def boundary_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Total length (m) of the mesh's boundary edges (used by exactly one triangle): its holes and open rims."""
    F = np.asarray(faces, np.int64)
    if not len(F):
        return 0.0
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    b = uniq[counts == 1]
    V = np.asarray(vertices, np.float64)
    return float(np.linalg.norm(V[b[:, 0]] - V[b[:, 1]], axis=1).sum())


def surface_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    V, F = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if not len(F):
        return 0.0
    t = V[F]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def refit_distances(scan_map, depths, K, poses) -> np.ndarray:
    """Per mapping frame, the median distance (m) of its own depth's points, at its own pose, to the map."""
    from .refine import query_points

    out = np.full(len(depths), np.nan)
    for k, (d, T) in enumerate(zip(depths, poses)):
        pts = query_points(d, K, scan_map.target.settings)
        if len(pts):
            out[k] = float(np.median(scan_map.target.distances(pts @ T[:3, :3].T + T[:3, 3])))
    return out


def nearest_mapping(centres: np.ndarray, mapping_poses: np.ndarray) -> np.ndarray:
    """Per camera centre (N, 3), the distance (m) to the nearest mapping camera centre (NaN for a NaN centre)."""
    from scipy.spatial import cKDTree

    c = np.asarray(centres, np.float64)
    out = np.full(len(c), np.nan)
    ok = np.isfinite(c).all(axis=1)
    if ok.any():
        out[ok] = cKDTree(np.asarray(mapping_poses)[:, :3, 3]).query(c[ok])[0]
    return out


def capture_report(scan_map, mapping_depths, K, mapping_poses, refit_m: float = REFIT_M) -> dict:
    """The coverage and consistency figures of a map (see the module docstring), as a JSON-ready dict."""
    refit = refit_distances(scan_map, mapping_depths, K, mapping_poses)
    ok = np.isfinite(refit)
    path = np.linalg.norm(np.diff(np.asarray(mapping_poses)[:, :3, 3], axis=0), axis=1).sum()
    return {
        "mapping_frames": int(len(mapping_depths)),
        "mapping_path_m": float(path),
        "observed_free_m3": scan_map.stats.get("observed_free_m3"),
        "mesh_faces": int(len(scan_map.faces)),
        "mesh_area_m2": surface_area(scan_map.vertices, scan_map.faces),
        "mesh_boundary_m": boundary_length(scan_map.vertices, scan_map.faces),
        "refit_within_m": refit_m,
        "refit_share": float((refit[ok] <= refit_m).mean()) if ok.any() else float("nan"),
        "refit_median_m": float(np.median(refit[ok])) if ok.any() else float("nan"),
        "frames_not_refitting": [int(i) for i in np.flatnonzero(~ok | (refit > refit_m))],
    }
