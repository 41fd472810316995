"""PoseNet's extrapolation test set: camera poses at least `posenet.extrapolation_min_m` from every training pose.

Why: the interpolation test (a posenet_test trajectory planned like the training ones) lies inside dense training
coverage, where retrieving the nearest training frame is as good as regressing a pose (Sattler et al., CVPR 2019:
such test sets cannot tell learning from lookup). Test poses far from every training position show how PoseNet and
nearest neighbour degrade away from the training data.

How (`plan_extrapolation`): the trajectory planner's closed paths (`synthloc.trajectories.plan`, same clearance,
look-at curves and speeds) through the whole room's free space, without the PoseNet volume, at the camera heights
`posenet.extrapolation_height` (above the floor; the default band lies below the training heights, a region no
training pose visits; a fused scan's scene.yaml `camera_heights`, the band it was observed free in, cuts it). Of
each path's kept poses (every `trajectory.keep_every`-th) those at least the distance from every training position
(a KD-tree over the kept poses of every posenet_train trajectory) are kept, path after path (seeds derived from
the run's seed and the room), until `posenet.extrapolation_frames` are found; runs of
consecutive poses stay together, so the block bootstrap still draws blocks of consecutive frames. Before planning,
the farthest free place in the height band is measured: a distance no place of the room reaches is a one-line
error naming the key, as is a room where the paths find too few such poses.

Outputs: the TUM file the render stage reads (`groundtruth.txt`, camera-to-world, OpenCV axes) and a JSON file with
the settings and each pose's distance to the nearest training position.
"""

from __future__ import annotations

import json
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..io.poses import read_tum_poses, write_tum_poses
from ..trajectories import Settings, plan
from ..utils import SynthlocError, atomic_write, stable_seed

log = logging.getLogger("synthloc.posenet")

MAX_PATHS = 12  # planned paths before giving up (each a full trajectory of trajectory.n_poses poses)
PATH_GAP_S = 1.0  # seconds between the end of one path's timestamps and the start of the next


def training_positions(groundtruth_files) -> np.ndarray:
    """(N, 3) camera positions of every training trajectory's kept poses (their groundtruth.txt files)."""
    files = list(groundtruth_files)
    if not files:
        raise SynthlocError("PoseNet extrapolation: no training trajectories (roles.posenet_train) to keep away from")
    return np.concatenate([read_tum_poses(f)[1][:, :3, 3] for f in files])


def farthest_free_distance(fs, st: Settings, train_xyz: np.ndarray) -> float:
    """The largest distance (m) from the training positions of any camera place the planner may use: free cells
    with the trajectory's clearance, at the bottom or top of the height band (the extremes of the distance)."""
    from scipy.spatial import cKDTree

    ok = fs.clearance_map() >= st.clearance
    if not ok.any():
        return 0.0
    ii, jj = np.nonzero(ok)
    xy = fs.origin + (np.stack([jj, ii], axis=1) + 0.5) * fs.resolution
    tree = cKDTree(train_xyz)
    best = 0.0
    for h in st.height:
        pts = np.column_stack([xy, np.full(len(xy), fs.floor_z + h)])
        best = max(best, float(tree.query(pts)[0].max()))
    return best


def plan_extrapolation(
    fs, st: Settings, train_xyz: np.ndarray, min_m: float, n_frames: int, seed: int, name: str = "extrapolation"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """(timestamps (n,), T_wc (n, 4, 4), distance to the nearest training position (n,), info) of n_frames poses
    at least min_m from every training position; deterministic from `seed`. `st` are the planner's settings with
    the extrapolation heights and no volume."""
    from scipy.spatial import cKDTree

    if min_m <= 0 or n_frames < 1:
        raise SynthlocError(
            f"config key posenet.extrapolation_min_m / extrapolation_frames: need > 0 m and >= 1 frame, got "
            f"{min_m} m and {n_frames}"
        )
    reach = farthest_free_distance(fs, st, train_xyz)
    if reach < min_m:
        raise SynthlocError(
            f"config key posenet.extrapolation_min_m: {min_m} m is impossible in this room: no free place at "
            f"heights {list(st.height)} m (posenet.extrapolation_height) is farther than {reach:.2f} m from a "
            f"training position"
        )
    tree = cKDTree(train_xyz)
    keep = np.arange(0, st.n_poses, st.keep_every)
    period = st.n_poses / st.rate_hz + PATH_GAP_S
    stamps, poses, dists, kept_per_path = [], [], [], []
    found = 0
    for k in range(MAX_PATHS):
        ts, T, _ = plan(fs, st, stable_seed(seed, "extrapolation", k), f"{name} path {k}")
        ts, T = ts[keep], T[keep]
        d = tree.query(T[:, :3, 3])[0]
        far = d >= min_m
        take = np.flatnonzero(far)[: n_frames - found]
        kept_per_path.append(int(far.sum()))
        stamps.append(ts[take] + k * period)
        poses.append(T[take])
        dists.append(d[take])
        found += len(take)
        if found >= n_frames:
            break
    if found < n_frames:
        raise SynthlocError(
            f"config key posenet.extrapolation_frames: only {found} of {n_frames} poses of {MAX_PATHS} planned paths "
            f"lie at least {min_m} m (posenet.extrapolation_min_m) from every training position; lower either, or "
            f"move posenet.extrapolation_height away from the training heights"
        )
    ts, T, d = np.concatenate(stamps), np.concatenate(poses), np.concatenate(dists)
    info = {
        "frames": int(len(ts)),
        "min_distance_m": float(min_m),
        "height": [float(h) for h in st.height],
        "paths": len(kept_per_path),
        "far_poses_per_path": kept_per_path,
        "poses_per_path": int(len(keep)),
        "distance_m": {"min": float(d.min()), "median": float(np.median(d)), "max": float(d.max())},
        "farthest_free_m": reach,
        "seed": int(seed),
    }
    return ts, T, d, info


def plan_extrapolation_file(
    scene_yaml,
    train_groundtruths,
    out_groundtruth,
    out_info,
    *,
    settings: dict,
    min_m: float,
    n_frames: int,
    height,
    seed: int,
    name: str = "extrapolation",
) -> dict:
    """The rule's entry: plan the extrapolation poses of a scene and write groundtruth.txt and the info JSON.

    `settings` is the `trajectory` config block (its heights replaced by `height`, the PoseNet volume not applied);
    `train_groundtruths` the posenet_train trajectories' groundtruth.txt files."""
    from ..scenes.scene_file import read_scene

    meta, fs = read_scene(scene_yaml)
    lo, hi = (float(h) for h in height)
    if not 0 < lo <= hi:
        raise SynthlocError(f"config key posenet.extrapolation_height: need 0 < low <= high (m), got {[lo, hi]}")
    band = meta.get("camera_heights")  # a fused scan is observed free only at its camera's heights
    if band:
        lo, hi = max(lo, float(band[0])), min(hi, float(band[1]))
        if lo > hi:
            raise SynthlocError(
                f"config key posenet.extrapolation_height: {list(height)} m does not meet the heights {list(band)} m "
                f"at which scene {meta.get('name')!r} is observed free (scene.yaml camera_heights); set it inside "
                f"that band (the extrapolation poses then come from the regions no training pose visits)"
            )
    st = replace(Settings.from_config(settings), height=(lo, hi))
    train_xyz = training_positions(train_groundtruths)
    ts, T, d, info = plan_extrapolation(fs, st, train_xyz, float(min_m), int(n_frames), int(seed), name)
    write_tum_poses(
        out_groundtruth,
        ts,
        T,
        f"synthloc PoseNet extrapolation poses of {name} (seed {seed}): {len(ts)} poses at least {min_m} m from "
        f"every training position, heights {list(st.height)} m",
    )
    info["distance_to_training_m"] = [round(float(x), 4) for x in d]
    with atomic_write(Path(out_info), "w") as fh:
        json.dump(info, fh, indent=1)
    log.info(
        "%s: %d extrapolation poses from %d paths, distance to training %.2f-%.2f m (median %.2f)",
        name,
        len(ts),
        info["paths"],
        d.min(),
        d.max(),
        np.median(d),
    )
    return info


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule plan_posenet_extrapolation: poses at least `min_m` from every training pose (`train`) in the free
    space of `scene`, into `groundtruth` and `info`."""
    plan_extrapolation_file(
        inputs.scene,
        list(inputs.train),
        outputs.groundtruth,
        outputs.info,
        settings=dict(conf["settings"]),
        min_m=float(conf["min_m"]),
        n_frames=int(conf["frames"]),
        height=list(conf["height"]),
        seed=int(conf["seed"]),
        name=f"{conf['scene']}/extrapolation",
    )
