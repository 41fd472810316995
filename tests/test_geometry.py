"""Conventions shared by every stage: quaternions, poses, back-projection, look-at."""

import numpy as np
import pytest

from synthloc import geometry as g
from synthloc.utils import SynthlocError


def test_quaternion_round_trip_and_canonical_sign():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = g.quat_to_rot(q)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    q2 = g.rot_to_quat(R)
    assert np.all(q2[:, 3] >= 0)
    assert np.allclose(np.abs(np.sum(q2 * q, axis=1)), 1.0, atol=1e-9)


def test_known_rotation_about_z():
    a = np.radians(90)
    q = np.array([0, 0, np.sin(a / 2), np.cos(a / 2)])
    assert np.allclose(g.quat_to_rot(q) @ [1, 0, 0], [0, 1, 0])


def test_rotation_error():
    q = np.array([0.1, -0.2, 0.3, 0.9])
    assert g.rotation_error_deg(q, q) == pytest.approx(0, abs=1e-5)
    assert g.rotation_error_deg(q, -q) == pytest.approx(0, abs=1e-5)
    a = np.radians(30)
    qz = np.array([0, 0, np.sin(a / 2), np.cos(a / 2)])
    assert g.rotation_error_deg(np.array([0, 0, 0, 1.0]), qz) == pytest.approx(30, abs=1e-6)


def test_tum_rows_round_trip():
    rows = np.array([[1, 2, 3, 0, 0, 0, 1], [0, 0, 1, 0.5, 0.5, 0.5, 0.5]], dtype=float)
    T = g.poses_from_tum(rows)
    assert np.allclose(g.poses_to_tum(T), rows)


def test_look_at_is_opencv_camera():
    T = g.look_at(np.array([[0, 0, 1.5]]), np.array([[2, 0, 1.5]]))[0]
    assert np.allclose(T[:3, 2], [1, 0, 0])  # z forward
    assert np.allclose(T[:3, 1], [0, 0, -1])  # y down
    assert np.allclose(T[:3, 0], [0, -1, 0])  # x right
    assert np.allclose(g.gravity_in_camera(T), [0, 1, 0])  # down is +y in the image


def test_backproject_and_transform_recover_a_plane():
    K = g.Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    depth = np.full((48, 64), 2.0, np.float32)
    depth[0, :] = 0
    pts, idx = g.backproject(depth, K, stride=2)
    assert np.allclose(pts[:, 2], 2.0)
    assert len(pts) == (24 - 1) * 32  # first row missing
    u = idx % 64
    assert np.allclose(pts[:, 0], (u - K.cx) * 2 / K.fx)
    T = g.look_at(np.array([[0, 0, 1]]), np.array([[0, 5, 1]]))[0]
    w = g.transform(T, pts)
    assert np.allclose(w[:, 1], 2.0)  # the plane z_cam = 2 is the world plane y = 2
    assert np.allclose(g.transform(g.invert(T), w), pts)


def test_backproject_rejects_wrong_shape():
    K = g.Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    with pytest.raises(SynthlocError, match="64x48"):
        g.backproject(np.zeros((10, 10)), K)


def test_scaled_intrinsics_keep_pixel_centres():
    K = g.Intrinsics(640, 480, 525, 525, 319.5, 239.5)
    S = K.scaled(320, 240)
    assert (S.fx, S.cx, S.cy) == (262.5, 159.5, 119.5)


def test_camera_yaml_round_trip(tmp_path):
    K = g.Intrinsics(640, 480, 525, 526, 319.5, 239.5)
    g.write_camera_yaml(tmp_path / "camera.yaml", K, 5000)
    K2, s = g.read_camera_yaml(tmp_path / "camera.yaml")
    assert K2 == K and s == 5000
    (tmp_path / "bad.yaml").write_text("width: 3\n")
    with pytest.raises(SynthlocError, match="bad.yaml"):
        g.read_camera_yaml(tmp_path / "bad.yaml")
