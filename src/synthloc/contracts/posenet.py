"""The names the PoseNet stage shares with the workflow plan and its rules: the input kinds `posenet.inputs` may
name (`posenet.data.channels` checks against them), the test sources and the names a test set may not take, the
extrapolation poses' trajectory, and the `posenet` config keys that do not change a trained model (so that the plan
leaves them out of the training rule's params).

And the one writer and reader of PoseNet's pose files (`write_poses`, `read_poses`): the predictions of each input
and test set, the test ground truth and the baselines' predictions, all TUM trajectories (`timestamp tx ty tz qx
qy qz qw`, camera to world) that `evo_ape tum` reads. Which rooms and sequences PoseNet trains on is the workflow
plan's business (`Plan.posenet_rooms`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

INPUTS = ("single", "triple", "normals", "jet", "rgb")
# the `posenet` config keys that do not change training (nn_size or the test cap leave trained models alone; noise
# changes the training renders, which are the training job's inputs)
NON_TRAINING_KEYS = (
    "scene",
    "rooms",
    "volume",
    "inputs",
    "nn_size",
    "max_test_frames",
    "threads",
    "allow_pickle",
    "noise",
    "test_sets",
    "extrapolation_min_m",
    "extrapolation_frames",
    "extrapolation_height",
    "block_s",
    "n_bootstrap",
    "ci",
)
TEST_SOURCES = ("posenet_test", "extrapolation", "held_out", "folder")
EXTRAPOLATION_TRAJ = (
    "pn_extrapolation"  # the extrapolation poses' trajectory name: trajectories/<scene>/pn_extrapolation
)
RESERVED_SET_NAMES = ("train", "frames", "sets", *INPUTS)  # a test set's name is a path part beside these


def write_poses(path: str | Path, stamps: np.ndarray, poses7: np.ndarray, comment: str) -> None:
    """A TUM trajectory file of (n, 7) poses `tx ty tz qx qy qz qw` at `stamps`, written atomically."""
    from ..geometry import poses_from_tum
    from ..io.poses import write_tum_poses

    write_tum_poses(path, np.asarray(stamps, dtype=np.float64), poses_from_tum(poses7), comment=comment)


def read_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps, (n, 7) poses) of a TUM trajectory file, validated by `io.poses.read_tum_poses`."""
    from ..geometry import poses_to_tum
    from ..io.poses import read_tum_poses

    t, T = read_tum_poses(path)
    return t, poses_to_tum(T)
