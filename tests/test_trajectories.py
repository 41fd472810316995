"""Trajectories: closed C2 Bezier curves, clearance, heights, loops, uneven time, PoseNet volume, files."""

import math

import numpy as np
import pytest

from synthloc import geometry, scenes
from synthloc import trajectories as tr
from synthloc.io.poses import read_tum_poses, write_tum_poses
from synthloc.utils import SynthlocError

GEN = {
    "room_size": {"x": [4.5, 6.0], "y": [4.0, 5.5], "z": [2.4, 3.0]},
    "textures": False,
    "free_space_resolution": 0.025,
    "obstacle_heights": [0.2, 2.0],
}
SETTINGS = {
    "n_poses": 600,
    "rate_hz": 30,
    "keep_every": 10,
    "loops": [2, 4],
    "height": [1.1, 1.7],
    "clearance": 0.35,
    "look_height": [0.5, 1.3],
    "speed_variation": 3.0,
    "control_points": [6, 9],
}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    scenes.make_scene(
        "room",
        {"name": "room", "type": "living_room", "seed": 4},
        GEN,
        d / "mesh.ply",
        d / "scene.yaml",
        d / "free_space.png",
    )
    return d / "scene.yaml"


def _plan(scene_yaml, tmp_path, seed=1, volume=None, **kw):
    gt, full = tmp_path / f"gt{seed}.txt", tmp_path / f"full{seed}.txt"
    info = tr.plan_trajectory(
        scene_yaml, gt, full, name="room/t", seed=seed, settings=dict(SETTINGS, **kw), volume=volume
    )
    return info, gt, full


def _exact_clearance(meta, p):
    """Distance of points to the room's walls and to the footprints of obstacles (from scene.yaml)."""
    (x0, x1), (y0, y1) = meta["room"]["x"], meta["room"]["y"]
    d = np.minimum.reduce([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]])
    for f in meta["furniture"]:
        if not f["obstacle"]:
            continue
        a, b, c, e = f["footprint"]
        dx = np.maximum.reduce([a - p[:, 0], np.zeros(len(p)), p[:, 0] - c])
        dy = np.maximum.reduce([b - p[:, 1], np.zeros(len(p)), p[:, 1] - e])
        d = np.minimum(d, np.hypot(dx, dy))
    return d


def test_closed_c2_bezier():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(7, 3))
    B = tr.bspline_to_bezier(P)
    # segment ends meet, with equal first and second derivatives, including last -> first
    nxt = np.roll(B, -1, axis=0)
    assert np.allclose(B[:, 3], nxt[:, 0])
    assert np.allclose(3 * (B[:, 3] - B[:, 2]), 3 * (nxt[:, 1] - nxt[:, 0]))
    assert np.allclose(6 * (B[:, 3] - 2 * B[:, 2] + B[:, 1]), 6 * (nxt[:, 2] - 2 * nxt[:, 1] + nxt[:, 0]))
    u = np.array([0.0, 1 - 1e-12, 0.3])
    pts = tr.eval_bezier(B, u)
    assert np.allclose(pts[0], pts[1], atol=1e-9)
    # the basis weights reproduce the curve from the control points
    idx, w = tr._basis(u, len(P))
    assert np.allclose((w[:, :, None] * P[idx]).sum(axis=1), pts)
    assert np.allclose(w.sum(axis=1), 1.0)


def test_planned_trajectory_properties(scene, tmp_path):
    meta, fs = scenes.read_scene(scene)
    info, gt, full = _plan(scene, tmp_path)
    ts, T = read_tum_poses(full)
    assert len(ts) == SETTINGS["n_poses"]
    assert np.allclose(ts, np.arange(len(ts)) / 30.0, atol=1e-6)
    p = T[:, :3, 3]
    assert np.all(_exact_clearance(meta, p[:, :2]) >= SETTINGS["clearance"])
    assert np.all(fs.clearance(p[:, :2]) >= SETTINGS["clearance"])
    assert p[:, 2].min() >= 1.1 - 1e-6 and p[:, 2].max() <= 1.7 + 1e-6
    R = T[:, :3, :3]
    assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-8)
    assert np.allclose(np.linalg.det(R), 1.0)
    # OpenCV axes with z up in the world: image x is horizontal, image y points (partly) down
    assert np.allclose(R[:, 2, 0], 0, atol=1e-8) and np.all(R[:, 2, 1] < 0)
    # the path winds around the centre of the free space `loops` times (in the configured range)
    c = tr.Field(fs, tr.Settings.from_config(SETTINGS)).centre
    ang = np.unwrap(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))
    turns = abs(ang[-1] - ang[0] + (ang[1] - ang[0])) / (2 * math.pi)
    assert 2 <= round(turns) <= 4 and round(turns) == info["loops"]
    # closed: the step from the last pose back to the first is an ordinary step
    steps = np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1)
    assert steps[-1] < 3 * np.median(steps)


def test_kept_poses_are_every_kth_line(scene, tmp_path):
    _, gt, full = _plan(scene, tmp_path, seed=2)
    g = [l for l in gt.read_text().splitlines() if not l.startswith("#")]
    f = [l for l in full.read_text().splitlines() if not l.startswith("#")]
    assert len(g) == math.ceil(SETTINGS["n_poses"] / SETTINGS["keep_every"]) and g == f[:: SETTINGS["keep_every"]]


def test_deterministic_and_seed_dependent(scene, tmp_path):
    _, gt1, full1 = _plan(scene, tmp_path / "a", seed=3)
    _, gt2, full2 = _plan(scene, tmp_path / "b", seed=3)
    assert gt1.read_bytes() == gt2.read_bytes() and full1.read_bytes() == full2.read_bytes()
    _, gt3, _ = _plan(scene, tmp_path / "c", seed=4)
    assert gt3.read_bytes() != gt1.read_bytes()


def test_time_is_spent_unevenly(scene, tmp_path):
    _, _, full = _plan(scene, tmp_path, seed=5)
    p = read_tum_poses(full)[1][:, :3, 3]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert np.percentile(step, 95) / np.percentile(step, 5) > 1.8
    _, _, full = _plan(scene, tmp_path, seed=6, speed_variation=1.0)
    p = read_tum_poses(full)[1][:, :3, 3]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert np.percentile(step, 95) / np.percentile(step, 5) < 1.1


def test_camera_looks_at_the_second_curve_across_the_room(scene, tmp_path):
    meta, fs = scenes.read_scene(scene)
    _, _, full = _plan(scene, tmp_path, seed=7)
    T = read_tum_poses(full)[1]
    fwd = T[:, :3, 2]
    pitch = np.degrees(np.arcsin(-fwd[:, 2]))
    assert np.all(pitch > -5) and np.all(pitch < tr.MAX_PITCH_DEG)  # mostly looking slightly down
    # views sweep all directions over the trajectory
    yaw = np.degrees(np.arctan2(fwd[:, 1], fwd[:, 0]))
    assert len(np.unique(np.floor((yaw + 180) / 45))) == 8


def test_posenet_volume_respected(scene, tmp_path):
    _, fs = scenes.read_scene(scene)
    vol = [2.0, 1.5, 0.4]
    _, gt, full = _plan(scene, tmp_path, seed=8, volume=vol)
    p = read_tum_poses(full)[1][:, :3, 3]
    c = fs.centre()
    zc = (1.1 + 1.7) / 2
    assert np.all(np.abs(p[:, 0] - c[0]) <= vol[0] / 2 + 1e-9)
    assert np.all(np.abs(p[:, 1] - c[1]) <= vol[1] / 2 + 1e-9)
    assert np.all(np.abs(p[:, 2] - zc) <= vol[2] / 2 + 1e-9)
    assert np.ptp(p[:, 0]) > 0.5 * vol[0] and np.ptp(p[:, 1]) > 0.5 * vol[1]  # and uses it


def test_impossible_clearance_is_a_clear_error(scene, tmp_path):
    with pytest.raises(SynthlocError, match="trajectory.clearance"):
        _plan(scene, tmp_path, clearance=2.5)


@pytest.mark.parametrize("key,value", [("height", [1.7, 1.1]), ("loops", [2.2, 2.8]), ("speed_variation", 0.5)])
def test_bad_settings_name_the_key(scene, tmp_path, key, value):
    with pytest.raises(SynthlocError, match=f"trajectory.{key}"):
        _plan(scene, tmp_path, **{key: value})


def test_user_pose_file_is_validated_and_copied(scene, tmp_path):
    meta, fs = scenes.read_scene(scene)
    c = fs.centre()
    n = 25
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = np.column_stack([c[0] + 0.5 * np.cos(a), c[1] + 0.5 * np.sin(a), np.full(n, 1.4)])
    T = geometry.look_at(pos, pos + np.column_stack([np.cos(a), np.sin(a), np.zeros(n)]))
    src = tmp_path / "mine.txt"
    write_tum_poses(src, np.arange(n) * 0.5, T)
    gt, full = tmp_path / "gt.txt", tmp_path / "full.txt"
    info = tr.plan_trajectory(scene, gt, full, name="room/t", seed=0, settings=SETTINGS, user_file=src)
    assert info["n_kept"] == n
    ts, T2 = read_tum_poses(gt)
    assert np.allclose(T2, T, atol=1e-8) and np.allclose(ts, np.arange(n) * 0.5)
    assert read_tum_poses(full)[0].shape == (n,)
    # a file in another frame (everything 20 m away) is refused with a hint
    far = T.copy()
    far[:, 0, 3] += 20
    write_tum_poses(src, np.arange(n) * 0.5, far)
    with pytest.raises(SynthlocError, match="free space"):
        tr.plan_trajectory(scene, gt, full, name="room/t", seed=0, settings=SETTINGS, user_file=src)
    # a malformed file names its line
    src.write_text("0 1 2 3 0 0 0 1\n1 1 2 3 0 0 1\n")
    with pytest.raises(SynthlocError, match=r"mine.txt:2:"):
        tr.plan_trajectory(scene, gt, full, name="room/t", seed=0, settings=SETTINGS, user_file=src)


def test_user_file_follows_the_mesh_conversion(tmp_path):
    """Poses given in a y-up mesh's own frame are converted with it (same rotation and scale as the mesh)."""
    fs = scenes.FreeSpace(np.ones((40, 40), bool), np.array([-1.0, -1.0]), 0.05)
    import yaml

    from synthloc.io.mesh import mesh_to_world

    M = mesh_to_world(2.0, "y")
    meta = {"name": "m", "mesh_to_world": M.tolist(), "free_space": fs.meta()}
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(meta))
    fs.save_png(tmp_path / "free_space.png")
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, 3] = [[0.1, 0.6, -0.2], [0.2, 0.6, -0.2], [0.3, 0.6, -0.1]]  # y is up in the file
    write_tum_poses(tmp_path / "p.txt", np.arange(3.0), T)
    tr.plan_trajectory(
        tmp_path / "scene.yaml",
        tmp_path / "gt.txt",
        tmp_path / "f.txt",
        name="m/t",
        seed=0,
        settings=SETTINGS,
        user_file=tmp_path / "p.txt",
    )
    T2 = read_tum_poses(tmp_path / "gt.txt")[1]
    assert np.allclose(T2[:, :3, 3], T[:, :3, 3] @ M[:3, :3].T, atol=1e-8)
    assert np.allclose(T2[:, 2, 3], 2 * 0.6)  # file y (0.6) -> z, times the scale 2
    assert np.allclose(T2[:, :3, :3], M[:3, :3] / 2.0 @ T[:, :3, :3], atol=1e-8)


def test_failed_write_leaves_no_groundtruth(scene, tmp_path, monkeypatch):
    calls = []
    real = tr.write_tum_poses

    def flaky(path, *a, **k):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full (simulated)")
        real(path, *a, **k)

    monkeypatch.setattr(tr, "write_tum_poses", flaky)
    with pytest.raises(OSError):
        _plan(scene, tmp_path, seed=9)
    assert not (tmp_path / "gt9.txt").exists()  # the file later stages read is written last
    assert not list(tmp_path.glob(".*tmp*"))
