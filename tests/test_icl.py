"""ICL-NUIM: the sign convention (fy < 0 in ICL, converted to positive fy), both releases, flat walls, gravity."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.spatial import cKDTree

from synthloc.geometry import Intrinsics, backproject, camera_rays, poses_from_tum, transform
from synthloc.io import icl
from synthloc.io.datasets import read_dataset
from synthloc.utils import SynthlocError

F = np.diag([1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def sample(shared_data):
    return shared_data / "icl_nuim" / "living_room_5frames"


@pytest.fixture(scope="module")
def seq(sample):
    return read_dataset("icl_nuim", sample)


def cloud(seq, i, stride=4, K=None, T=None):
    K = K or seq.intrinsics
    T = seq.poses[i] if T is None else T
    return transform(T, backproject(seq.depth(i), K, stride=stride)[0])


def median_nn(a, b):
    return float(np.median(cKDTree(b).query(a)[0]))


def test_reader_on_the_sample(seq, sample):
    assert len(seq) == 5 and seq.dropped == 0
    K = seq.intrinsics
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (640, 480, 481.2, 480.0, 319.5, 239.5)
    assert seq.rgb(0).shape == (480, 640, 3)
    d = seq.depth(0)
    assert 1.5 < d[d > 0].min() < 2.0 and 3.3 < d.max() < 3.6
    raw = poses_from_tum(np.loadtxt(sample / "pose.txt"))
    F4 = np.diag([1.0, -1.0, 1.0, 1.0])
    assert np.allclose(seq.poses, F4 @ raw @ F4)
    assert np.allclose(seq.poses[1, :3, 3], [-0.101611, -0.08215, -2.33163])  # y mirrored
    assert np.allclose(np.linalg.det(seq.poses[:, :3, :3]), 1.0)  # proper rotations, storable as quaternions


def test_converted_frames_back_project_onto_each_other(seq, sample):
    """ICL's own reading (fy = -480, raw poses) and the converted one (fy = +480, F T F) give the same geometry up to
    the mirror F; the naive reading (fy = +480, raw poses) does not."""
    raw = poses_from_tum(np.loadtxt(sample / "pose.txt"))
    K_icl = Intrinsics(640, 480, 481.2, -480.0, 319.5, 239.5)
    for i in range(5):
        assert np.allclose(cloud(seq, i), cloud(seq, i, K=K_icl, T=raw[i]) @ F, atol=1e-9)
    # overlapping pairs of the sample (files 5.png/2.png, 5.png/1.png, 4.png/1.png)
    for a, b, conv_max, naive_min in [(4, 1, 0.05, 0.2), (4, 0, 0.02, 0.04), (3, 0, 0.03, 0.05)]:
        conv = median_nn(cloud(seq, a), cloud(seq, b))
        naive = median_nn(cloud(seq, a, T=raw[a]), cloud(seq, b, T=raw[b]))
        assert conv < conv_max < naive_min < naive, (a, b, conv, naive)


def _plane_fit(P, rng, tol=0.01, trials=300):
    """Largest plane by seeded RANSAC, refined by SVD: (inlier fraction, rms distance of the inliers, normal)."""
    i = rng.integers(0, len(P), size=(trials, 3))
    n = np.cross(P[i[:, 1]] - P[i[:, 0]], P[i[:, 2]] - P[i[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    support = (np.abs(np.einsum("tmk,tk->tm", P[None] - P[i[:, 0]][:, None], n)) < tol).sum(axis=1)
    k = int(np.argmax(support))
    inl = np.abs((P - P[i[k, 0]]) @ n[k]) < tol
    Q = P[inl] - P[inl].mean(axis=0)
    s = np.linalg.svd(Q, full_matrices=False)
    return inl.mean(), float(s[1][-1] / np.sqrt(len(Q))), s[2][-1]


def test_flat_wall_stays_flat(seq):
    """File 4.png looks at a plain wall: one plane holds most of it with millimetre residuals."""
    P = backproject(seq.depth(3), seq.intrinsics, stride=4)[0]
    frac, rms, _ = _plane_fit(P, np.random.default_rng(0))
    assert frac > 0.4 and rms < 0.003


def test_gravity_is_world_plus_y_and_matches_the_floor(seq):
    assert np.allclose(seq.gravity, [0, 1, 0]) and seq.gravity_source == "dataset convention"
    P = np.concatenate([cloud(seq, i) for i in range(5)])
    h = P @ seq.gravity
    floor = P[h > np.percentile(h, 97)]  # the lowest points: the floor under the sofa and the plant
    frac, rms, n = _plane_fit(floor, np.random.default_rng(1), tol=0.02)
    assert frac > 0.6
    assert np.degrees(np.arccos(abs(n @ seq.gravity))) < 3.0
    assert seq.poses[0, :3, 1] @ seq.gravity > 0.99  # frame 0 is a level camera: image down = world down


def _write_povray(folder, seq, frames, units=1.0):
    """An ICL POV-Ray tree made from the PNG release: ray-distance text depth and POV-Ray camera files."""
    K = seq.intrinsics
    F4 = np.diag([1.0, -1.0, 1.0, 1.0])
    norm = np.linalg.norm(camera_rays(K), axis=-1)
    for k, i in enumerate(frames):
        stem = folder / f"scene_00_{k:04d}"
        dist = seq.depth(i).astype(np.float64) * norm * units
        stem.with_suffix(".depth").write_text(" ".join(f"{x:.6f}" for x in dist.ravel()) + " ")
        T = F4 @ seq.poses[i] @ F4  # back to ICL's convention: columns x right, y up, z forward
        f = 1.0
        vec = {
            "cam_pos": T[:3, 3] * units,
            "cam_dir": T[:3, 2] * f,
            "cam_up": T[:3, 1] * (K.height * f / K.fy),
            "cam_lookat": [0, 0, 1],
            "cam_sky": [0, 1, 0],
            "cam_right": T[:3, 0] * (K.width * f / K.fx),
        }
        lines = [f"{k:<12} = [{', '.join(f'{x:.9g}' for x in v)}]';" for k, v in vec.items()]
        stem.with_suffix(".txt").write_text("\n".join(lines + ["cam_angle    = 90;"]) + "\n")
        shutil.copy(seq.rgb_paths[i], stem.with_suffix(".png"))


def test_povray_release_ray_distance_to_z(tmp_path, seq):
    _write_povray(tmp_path, seq, [3, 4])
    pov = read_dataset("icl_nuim_povray", tmp_path)
    assert len(pov) == 2
    K = pov.intrinsics
    assert K.fx == pytest.approx(481.2) and K.fy == pytest.approx(480.0) and (K.cx, K.cy) == (319.5, 239.5)
    assert np.allclose(pov.poses, seq.poses[[3, 4]], atol=1e-7)
    assert np.allclose(pov.depth(0), seq.depth(3), atol=1e-5)
    assert np.allclose(pov.gravity, [0, 1, 0])
    # the wall is flat after the conversion, curved if the ray distance were taken as z
    P = backproject(pov.depth(0), K, stride=4)[0]
    frac, rms, _ = _plane_fit(P, np.random.default_rng(0))
    assert frac > 0.4 and rms < 0.003
    dist = pov.depth(0) * np.linalg.norm(camera_rays(K), axis=-1).astype(np.float32)
    frac2, rms2, _ = _plane_fit(backproject(dist, K, stride=4)[0], np.random.default_rng(0))
    assert frac2 < 0.5 * frac or rms2 > 3 * rms
    # centimetre files with depth_scale 100 read the same
    cm = tmp_path / "cm"
    cm.mkdir()
    _write_povray(cm, seq, [3], units=100.0)
    pcm = read_dataset("icl_nuim_povray", cm, depth_scale=100.0)
    assert np.allclose(pcm.poses[0], seq.poses[3], atol=1e-6)
    assert np.allclose(pcm.depth(0), seq.depth(3), atol=1e-5)


def test_errors_name_file_and_line(tmp_path, seq, sample):
    _write_povray(tmp_path, seq, [0])
    cam = tmp_path / "scene_00_0000.txt"
    text = cam.read_text().splitlines()
    cam.write_text("\n".join(text[:1] + ["cam_dir      = [0.1, oops, 0.9]';"] + text[2:]))
    with pytest.raises(SynthlocError, match=r"scene_00_0000\.txt:2: cam_dir is not a vector"):
        read_dataset("icl_nuim_povray", tmp_path)
    cam.write_text("\n".join(t for t in text if not t.startswith("cam_up")))
    with pytest.raises(SynthlocError, match=r"scene_00_0000\.txt: camera file lacks cam_up"):
        read_dataset("icl_nuim_povray", tmp_path)
    png = tmp_path / "png"
    shutil.copytree(sample, png)
    (png / "pose.txt").write_text("0 0 0 0 0 0 1\n0 0 0 0 0 0 1\nbad row\n")
    with pytest.raises(SynthlocError, match=r"pose\.txt:3: expected|pose\.txt:3: not a number"):
        read_dataset("icl_nuim", png)
    (png / "pose.txt").write_text("0 0 0 0 0 0 1\n" * 4)
    with pytest.raises(SynthlocError, match="5 depth images, 5 colour images and 4 poses"):
        read_dataset("icl_nuim", png)
    (png / "pose.txt").write_text("0 0 0 0 0 0 2\n" * 5)
    with pytest.raises(SynthlocError, match="row 1 has a quaternion of norm 2"):
        read_dataset("icl_nuim", png)


def test_povray_depth_of_wrong_size(tmp_path, seq):
    _write_povray(tmp_path, seq, [0])
    (tmp_path / "scene_00_0000.depth").write_text("1 2 3")
    pov = read_dataset("icl_nuim_povray", tmp_path)
    with pytest.raises(SynthlocError, match=r"scene_00_0000\.depth: 3 depth values, expected 640 x 480"):
        pov.depth(0)


def test_povray_default_camera_and_mirrored_right_vector():
    cam = {
        "cam_pos": np.array([1.0, 2.0, 3.0]),
        "cam_dir": np.array([0.0, 0.0, 1.0]),
        "cam_up": np.array([0.0, 1.0, 0.0]),
        "cam_right": np.array([4 / 3, 0.0, 0.0]),
    }
    K = icl.povray_intrinsics(cam, 640, 480)
    assert (K.fx, K.fy, K.cx, K.cy) == (480.0, 480.0, 319.5, 239.5)
    T = icl.icl_to_opencv(icl.povray_pose_icl(cam))
    # the camera looks along world +z, image down is world +y (down in the converted world), x stays x
    assert np.allclose(T[:3, :3], np.eye(3)) and np.allclose(T[:3, 3], [1.0, -2.0, 3.0])
    assert np.allclose(icl.icl_to_opencv(icl.icl_to_opencv(T)), T)  # the conversion is its own inverse
    with pytest.raises(SynthlocError, match="cam_right .* is not along cam_up x cam_dir"):
        icl.povray_pose_icl(dict(cam, cam_right=-cam["cam_right"]), "cam.txt")


def test_timestamps_follow_the_original_frame_numbers(shared_data):
    """Every 10th frame of kt0 (numbers 2, 12, ..., 1502) spans 50 s at 30 Hz, not the 5 s of 151 renumbered frames."""
    seq = icl.read_icl_nuim(shared_data / "icl_nuim" / "office_kt0_every10")
    assert len(seq) == 151
    assert seq.timestamps[0] == pytest.approx(2 / 30) and seq.timestamps[-1] - seq.timestamps[0] == pytest.approx(50.0)
    assert np.allclose(np.diff(seq.timestamps), 1 / 3)
