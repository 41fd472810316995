"""Rank coarse candidate poses by how well the query's depth agrees with the map rendered there, refine the best
by ICP, keep the best fit, and give it a confidence.

Candidates (`locate`): the retrieved database poses, each also turned about its camera's vertical axis
(`candidate_yaws`, `turned`), since a later pass of a handheld camera often stands near an earlier one and looks
elsewhere; ICP's basin (about 20 cm / 10 deg from the truth, bench/bench_icp.py) is far narrower than the 3-65 deg
by which such queries differ from the nearest mapping frame.

Agreement of a candidate (`agreement`): the map's depth is rendered at the candidate pose with the query's camera
(every `render_stride`-th pixel, `ScanMap.render_depth`); over the query's valid pixels (within the depth range)
the share whose depths differ by less than `agreement_tau` (a pixel the render leaves empty disagrees) and the
median absolute difference over the pixels valid in both. Candidates are ranked by the share (ties: the lower
median, then the retrieval order); the `refine_top` best are refined by ICP (`refine.refine`) and the fit with
the largest inlier fraction is kept, a lower residual breaking ties within 0.01.

Confidence = the inlier fraction of the kept fit: the share of the query's points that lie within
`inlier_distance` of the map after refinement. It lies in [0, 1] by construction, it is what a right pose
produces and a wrong one cannot (a pose in another room, or shifted along the room, leaves most points away from
every surface), and it needs no ground truth, so the same number can be thresholded on the mapping frames
(`threshold`) and on queries. Its known blind spot: a frame that sees a single plane fits it at many poses; the
refusal threshold is chosen on held-out mapping frames, where such frames show up as confident and wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .refine import Refined, query_points, refine
from .scanmap import ScanMap

TIE = 0.01  # inlier fractions closer than this count as equal; the residual decides


@dataclass
class Relocalisation:
    """One query's answer: refined pose, confidence, the coarse pose (the top-ranked candidate before ICP), which
    candidate won (index into the candidates given), its agreement share and the ICP result."""

    T_wc: np.ndarray
    confidence: float
    T_coarse: np.ndarray
    candidate: int
    agreement: float
    fit: Refined


def agreement(scan_map: ScanMap, depth: np.ndarray, poses: np.ndarray, tau: float, depth_range) -> np.ndarray:
    """(k, 2): per candidate pose, the share of the query's valid pixels whose rendered depth is within tau, and the
    median |difference| (m; inf where no pixel is valid in both)."""
    s = scan_map.render_stride
    q = np.asarray(depth, np.float32)[::s, ::s]
    valid = (q >= depth_range[0]) & (q <= depth_range[1])
    out = np.zeros((len(poses), 2))
    n = max(int(valid.sum()), 1)
    for c, T in enumerate(poses):
        r = scan_map.render_depth(T)
        both = valid & (r > 0)
        diff = np.abs(q - r)
        out[c, 0] = float((both & (diff < tau)).sum()) / n
        out[c, 1] = float(np.median(diff[both])) if both.any() else np.inf
    return out


def rank(scores: np.ndarray) -> np.ndarray:
    """Candidate order, best first: higher share, then lower median, then the given order."""
    return np.lexsort((np.arange(len(scores)), scores[:, 1], -scores[:, 0]))


def best_fit(fits: list[Refined]) -> int:
    """Index of the fit with the largest inlier fraction, the lowest residual among those within TIE of it."""
    frac = np.array([f.inlier_fraction for f in fits])
    res = np.array([f.residual if np.isfinite(f.residual) else np.inf for f in fits])
    near = np.flatnonzero(frac >= frac.max() - TIE)
    return int(near[np.argmin(res[near])])


def relocalise(scan_map: ScanMap, depth: np.ndarray, K, candidates: np.ndarray, block: dict) -> Relocalisation:
    """Relocalise one query depth frame (m, 0 = missing) seen with camera K from coarse candidate poses (k, 4, 4).

    `block`: the completed `scan` config block (agreement_tau, refine_top, depth_range).
    """
    poses = np.asarray(candidates, np.float64).reshape(-1, 4, 4)
    rng = block["depth_range"]
    scores = agreement(scan_map, depth, poses, float(block["agreement_tau"]), rng)
    order = rank(scores)
    pts = query_points(depth, K, scan_map.target.settings)
    top = order[: int(block["refine_top"])]
    fits = [refine(scan_map.target, pts, poses[c]) for c in top]
    b = best_fit(fits)
    fit = fits[b]
    return Relocalisation(
        fit.T_wc, float(fit.inlier_fraction), poses[order[0]], int(top[b]), float(scores[top[b], 0]), fit
    )


def nearest_icp(scan_map: ScanMap, depth: np.ndarray, K, index: int) -> Refined:
    """The baseline a sceptic asks for first: ICP (the chain's `refine`, same settings, same map) from the pose of
    database frame `index` alone, the top-1 retrieved one (`locate`'s first index): no turns, no ranking by
    rendered depth. Its inlier fraction is its confidence, as the chain's is."""
    pts = query_points(depth, K, scan_map.target.settings)
    return refine(scan_map.target, pts, scan_map.database.poses[int(index)])


def turned(poses: np.ndarray, yaws_deg) -> np.ndarray:
    """Each pose (k, 4, 4) turned by each angle (deg) about its own camera y axis at its camera centre: (k * n, 4, 4),
    pose-major. The camera's y axis (image down) is close to gravity for a handheld camera, so these are the same
    place looked at in other horizontal directions, which a later pass of the camera often is."""
    a = np.radians(np.asarray(yaws_deg, np.float64))
    Ry = np.zeros((len(a), 3, 3))
    Ry[:, 0, 0], Ry[:, 0, 2], Ry[:, 1, 1], Ry[:, 2, 0], Ry[:, 2, 2] = np.cos(a), np.sin(a), 1.0, -np.sin(a), np.cos(a)
    P = np.asarray(poses, np.float64)
    out = np.repeat(P, len(a), axis=0)
    out[:, :3, :3] = np.einsum("kij,njl->knil", P[:, :3, :3], Ry).reshape(-1, 3, 3)
    return out


def locate(
    scan_map: ScanMap,
    depth: np.ndarray,
    K,
    block: dict,
    extra_poses: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
    colour=None,
):
    """Relocalise one query: coarse candidates by retrieval over the map's database (`retrieval.top_k`, the
    `candidates` best), each also turned by `candidate_yaws`, plus `extra_poses` (k, 4, 4) from elsewhere (the hook
    for PoseNet's prediction or a learned descriptor's retrieval), then `relocalise`. `exclude` (bool, one a
    database frame): frames retrieval may not return (the threshold's impostors). `colour`: the query's colour
    image or its path (descriptor `orb_bow` only). Returns (Relocalisation, database indices retrieved)."""
    from .retrieval import describe_block, top_k

    query = describe_block(depth, K, block, colour, scan_map.database.vocabulary)
    db, allowed = scan_map.database, np.arange(len(scan_map.database))
    if exclude is not None:
        allowed = np.flatnonzero(~np.asarray(exclude, bool))
        db = db.subset(allowed)
    idx = allowed[top_k(db, query, int(block["candidates"]), block["descriptor"])]
    poses = turned(scan_map.database.poses[idx], block["candidate_yaws"])
    if extra_poses is not None and len(extra_poses):
        poses = np.concatenate([poses, np.asarray(extra_poses, np.float64).reshape(-1, 4, 4)])
    return relocalise(scan_map, depth, K, poses, block), idx
