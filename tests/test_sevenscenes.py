"""7-Scenes reader on the shared redkitchen sample: counts, depth, poses, gravity frame, real overlap."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from synthloc.geometry import backproject, transform
from synthloc.io import sevenscenes
from synthloc.io.datasets import read_dataset
from synthloc.overlap import sequence_overlap
from synthloc.utils import SynthlocError


@pytest.fixture(scope="module")
def kitchen(shared_data):
    return shared_data / "7scenes" / "redkitchen"


@pytest.fixture(scope="module")
def seq(kitchen):
    return read_dataset("7scenes", kitchen)


def take(seq, idx):
    """The frames `idx` of a sequence, as a sequence of the same type."""
    idx = list(idx)
    return dataclasses.replace(
        seq,
        timestamps=seq.timestamps[idx],
        rgb_paths=[seq.rgb_paths[i] for i in idx],
        depth_paths=[seq.depth_paths[i] for i in idx],
        poses=seq.poses[idx],
    )


def test_sample_counts_camera_and_flags(seq):
    assert len(seq) == 100 and seq.dropped == 0
    assert seq.meta["frames"][0] == "seq-01/frame-000000" and seq.meta["frames"][-1] == "seq-01/frame-000990"
    K = seq.intrinsics
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (640, 480, 585.0, 585.0, 320.0, 240.0)
    assert seq.rgb_registered is False
    assert seq.depth_scale == 1000.0
    assert np.allclose(np.diff(seq.timestamps), 10 / 30.0)  # every 10th frame at 30 Hz
    assert seq.rgb(0).shape == (480, 640, 3)


def test_depth_in_metres_and_known_pose(seq, kitchen):
    d = seq.depth(0)
    v = d[d > 0]
    assert d.dtype == np.float32
    assert 0.3 < v.min() < 1.0 and 3.0 < v.max() < 4.0  # redkitchen frame 0: 0.5 .. 3.49 m
    assert 1.7 < np.median(v) < 2.1
    T = np.loadtxt(kitchen / "seq-01" / "frame-000500.pose.txt")
    assert np.allclose(seq.poses[50], T, atol=1e-3)  # rotations orthonormalised (the file's are off by ~4e-4)
    assert np.array_equal(seq.poses[50, :3, 3], T[:3, 3])
    R = seq.poses[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert 1e-4 < seq.meta["max_rotation_error"] < 1e-3


def test_invalid_depth_65535_is_missing(tmp_path, kitchen):
    import cv2

    src = kitchen / "seq-01"
    for f in ("frame-000000.depth.png", "frame-000000.color.jpg", "frame-000000.pose.txt"):
        shutil.copy(src / f, tmp_path / f)
    d = cv2.imread(str(src / "frame-000000.depth.png"), cv2.IMREAD_UNCHANGED)
    d[:10, :] = 65535
    cv2.imwrite(str(tmp_path / "frame-000000.depth.png"), d)
    s = read_dataset("7scenes", tmp_path)  # a flat folder of frames
    assert len(s) == 1 and s.intrinsics.fx == 585.0  # the default camera when no camera-intrinsics.txt
    assert np.all(s.depth(0)[:10] == 0) and s.depth(0)[10:].max() < 4


def _horizontal_plane(points, up_guess, rng, cone_deg=30.0, tol=0.02, trials=400):
    """The largest plane within `cone_deg` of horizontal (seeded RANSAC, then SVD on its inliers): (normal, inliers)."""
    i = rng.integers(0, len(points), size=(trials, 3))
    a, b, c = points[i[:, 0]], points[i[:, 1]], points[i[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    ok = np.abs(n @ up_guess) > np.cos(np.radians(cone_deg))
    n, a = n[ok], a[ok]
    support = (np.abs((points[None, :, :] - a[:, None, :]) @ n[..., None])[..., 0] < tol).sum(axis=1)
    k = int(np.argmax(support))
    inl = np.abs((points - a[k]) @ n[k]) < tol
    Q = points[inl] - points[inl].mean(axis=0)
    normal = np.linalg.svd(Q, full_matrices=False)[2][-1]
    return normal * np.sign(normal @ up_guess), inl


def test_gravity_file_is_in_the_world_frame_not_frame0_camera(seq, kitchen):
    """The shipped gravity direction agrees with the floor in the world frame (< 3 deg), not in frame 0's camera frame.

    Frames 70-90 look at the kitchen floor (about a third of their points); the floor is found without using
    either hypothesis beyond a 30-degree 'roughly horizontal' cone around their mean.
    """
    g_file = np.loadtxt(kitchen / "gravity-direction.txt")
    g_world = g_file / np.linalg.norm(g_file)
    g_cam0 = seq.poses[0, :3, :3] @ g_world  # the same numbers read in frame 0's camera frame
    assert np.degrees(np.arccos(g_world @ g_cam0)) == pytest.approx(6.6, abs=0.1)
    assert np.allclose(seq.gravity, g_world) and seq.gravity_source == "dataset file"
    P = np.concatenate(
        [transform(seq.poses[i], backproject(seq.depth(i), seq.intrinsics, stride=8)[0]) for i in (7, 8, 9)]
    )
    mean = (g_world + g_cam0) / np.linalg.norm(g_world + g_cam0)
    normal, inl = _horizontal_plane(P, mean, np.random.default_rng(0))
    assert inl.mean() > 0.25  # the floor is the largest horizontal plane of these frames
    cams = seq.poses[[7, 8, 9], :3, 3] @ g_world
    assert np.median(P[inl] @ g_world) - cams.max() > 1.0  # well below the cameras: the floor
    ang = lambda a, b: np.degrees(np.arccos(np.clip(abs(a @ b), -1, 1)))  # noqa: E731
    assert ang(normal, g_world) < 3.0
    assert ang(normal, g_cam0) > 5.0
    # the option for a file given in the first camera's frame rotates it into the world
    s2 = read_dataset("7scenes", kitchen, gravity_frame="first_camera")
    assert np.allclose(s2.gravity, seq.poses[0, :3, :3] @ g_world)


def test_real_overlap_exact_at_stride_4(seq):
    """Frames 0/10 almost the same view, 0/960 the loop closure, 100/500 other parts of the kitchen."""
    ids = [0, 10, 100, 500, 960]
    sub = take(seq, [i // 10 for i in ids])
    O = sequence_overlap(sub, stride=4, method="exact")
    assert O[0, 1] > 0.9
    assert O[0, 4] > 0.3
    assert O[2, 3] < 0.3
    assert np.allclose(O, O.T) and np.allclose(np.diag(O), 1)


def test_sequence_selection_and_layout_errors(tmp_path, kitchen):
    with pytest.raises(SynthlocError, match="no sequence folder 'seq-09'"):
        read_dataset("7scenes", kitchen, sequence="seq-09")
    s = read_dataset("7scenes", kitchen, sequence="seq-01")
    assert len(s) == 100
    for k in ("seq-01", "seq-02"):
        (tmp_path / k).mkdir()
        for f in ("frame-000000.depth.png", "frame-000000.color.jpg", "frame-000000.pose.txt"):
            shutil.copy(kitchen / "seq-01" / f, tmp_path / k / f)
    with pytest.raises(SynthlocError, match="several sequences"):
        read_dataset("7scenes", tmp_path)
    both = read_dataset("7scenes", tmp_path, sequence=["seq-01", "seq-02"])
    assert len(both) == 2 and np.all(np.diff(both.timestamps) > 0)
    (tmp_path / "empty").mkdir()
    with pytest.raises(SynthlocError, match="not a 7-Scenes folder"):
        read_dataset("7scenes", tmp_path / "empty")


def test_missing_colour_or_pose_dropped_and_bad_pose_named(tmp_path, kitchen):
    for k in (0, 10, 20):
        for ext in ("depth.png", "color.jpg", "pose.txt"):
            shutil.copy(kitchen / "seq-01" / f"frame-{k:06d}.{ext}", tmp_path / f"frame-{k:06d}.{ext}")
    (tmp_path / "frame-000010.color.jpg").unlink()
    (tmp_path / "frame-000020.pose.txt").write_text("inf inf inf inf\n" * 3 + "0 0 0 1\n")
    s = sevenscenes.read_sevenscenes(tmp_path)
    assert len(s) == 1 and s.dropped == 2
    assert s.meta["dropped_by"] == {"no_color": 1, "no_pose": 0, "invalid_pose": 1}
    (tmp_path / "frame-000000.pose.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 x\n0 0 0 1\n")
    with pytest.raises(SynthlocError, match=r"frame-000000\.pose\.txt:3: not a number"):
        sevenscenes.read_sevenscenes(tmp_path)
    (tmp_path / "frame-000000.pose.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 0\n")
    with pytest.raises(SynthlocError, match=r"frame-000000\.pose\.txt: expected 4 rows"):
        sevenscenes.read_sevenscenes(tmp_path)
    (tmp_path / "frame-000000.pose.txt").write_text("2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(SynthlocError, match=r"frame-000000\.pose\.txt: rotation part"):
        sevenscenes.read_sevenscenes(tmp_path)
