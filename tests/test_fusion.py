"""TSDF fusion: a planted box scene recovered within a voxel, gravity alignment, the frame split, and the fused
7-Scenes redkitchen: renders at held-out real poses match the real depth, trajectories stay in observed free space,
evo reads the held-out TUM folder."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from synthloc import render
from synthloc.fusion import stage
from synthloc.fusion.tsdf import TSDFVolume, drop_small_components
from synthloc.geometry import Intrinsics, look_at
from synthloc.io.sevenscenes import gravity_rotation
from synthloc.utils import SynthlocError

# -- a planted box scene: a closed room [0, 4] x [0, 3] x [0, 2.5] with a block [1.5, 2.5] x [1, 2] x [0, 0.8] --------
# (shifted off the voxel grid, so that no planted plane holds voxel centres)
SHIFT = np.array([0.013, 0.021, 0.017])
ROOM = np.array([[0.0, 0.0, 0.0], [4.0, 3.0, 2.5]]) + SHIFT
BLOCK = np.array([[1.5, 1.0, 0.0], [2.5, 2.0, 0.8]]) + SHIFT
KB = Intrinsics(160, 120, 120.0, 120.0, 79.5, 59.5)
VOXEL = 0.05


def box_depth(T: np.ndarray, K: Intrinsics = KB) -> np.ndarray:
    """Analytic z-depth of the box scene seen from camera-to-world T: the nearest of the room's inside and the
    block's outside along every pixel's ray."""
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    rc = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], axis=-1).reshape(-1, 3)
    d = rc @ T[:3, :3].T  # world direction per unit camera z: t is the z-depth
    c = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_room = np.where(d > 0, (ROOM[1] - c) / d, np.where(d < 0, (ROOM[0] - c) / d, np.inf)).min(axis=1)
        t1, t2 = (BLOCK[0] - c) / d, (BLOCK[1] - c) / d
    near = np.nan_to_num(np.minimum(t1, t2), nan=-np.inf).max(axis=1)
    far = np.nan_to_num(np.maximum(t1, t2), nan=np.inf).min(axis=1)
    hit = (near <= far) & (near > 0)
    return np.where(hit, np.minimum(near, t_room), t_room).reshape(K.height, K.width).astype(np.float32)


def box_poses() -> np.ndarray:
    """Cameras at 1.2-1.6 m on a circle around the block, looking at it and across the room."""
    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    pos = np.column_stack([2.0 + 1.3 * np.cos(a), 1.5 + 1.1 * np.sin(a), 1.2 + 0.4 * (np.arange(16) % 2)])
    across = pos + np.column_stack([np.sin(a), -np.cos(a), np.full(16, -0.6)])
    tgt = np.where((np.arange(16) % 3 == 0)[:, None], [2.0, 1.5, 0.4], across)
    return look_at(pos + SHIFT, tgt + SHIFT)


def surface_distance(p: np.ndarray) -> np.ndarray:
    """Unsigned distance of points inside the room to the nearest surface (room walls or block faces)."""
    room = np.minimum(p - ROOM[0], ROOM[1] - p).min(axis=1)
    out = np.linalg.norm(np.maximum(np.maximum(BLOCK[0] - p, p - BLOCK[1]), 0), axis=1)
    inside = np.minimum(p - BLOCK[0], BLOCK[1] - p).min(axis=1)
    block = np.where(out > 0, out, inside)
    return np.minimum(np.abs(room), block)


@pytest.fixture(scope="module")
def box_volume() -> TSDFVolume:
    vol = TSDFVolume.empty(ROOM[0] - 0.1, ROOM[1] + 0.1, VOXEL, 3 * VOXEL)
    for T in box_poses():
        vol.integrate(box_depth(T), KB, T, (0.1, 8.0))
    return vol


def test_box_scene_is_recovered_within_a_voxel(box_volume):
    V, F = box_volume.extract_mesh()
    assert len(F) > 1000
    d = surface_distance(V)  # the vertices lie on the planted surfaces: median 1.5 mm, 99.5 % within a voxel, all
    # within two (projective TSDF: a voxel just beside the block, hidden behind its edge from a camera beyond it, takes
    # small negative values from that view, so the mesh bulges at the block's convex edges by a voxel or so)
    assert np.median(d) < 0.05 * VOXEL and np.quantile(d, 0.995) < VOXEL and d.max() < 2 * VOXEL
    from scipy.spatial import cKDTree

    # and the surfaces the cameras saw are there: every 4th pixel of two frames, back-projected
    v, u = np.mgrid[0 : KB.height : 4, 0 : KB.width : 4]
    rays = np.stack([(u - KB.cx) / KB.fx, (v - KB.cy) / KB.fy, np.ones(u.shape)], axis=-1).reshape(-1, 3)
    seen = [(rays * box_depth(T)[::4, ::4].reshape(-1, 1)) @ T[:3, :3].T + T[:3, 3] for T in box_poses()[[0, 5]]]
    assert np.quantile(cKDTree(V).query(np.vstack(seen))[0], 0.99) < VOXEL
    # normals point into free space: the floor and block top up, the wall x = 4 towards -x
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    c = tri.mean(axis=1) - SHIFT
    floor = (c[:, 2] < 0.02) & np.all((c[:, :2] > 0.2) & (c[:, :2] < [3.8, 2.8]), axis=1) & (c[:, 0] < 1.3)
    block_top = (np.abs(c[:, 2] - 0.8) < 0.02) & (np.abs(c[:, 0] - 2) < 0.4) & (np.abs(c[:, 1] - 1.5) < 0.4)
    far_wall = (c[:, 0] > 3.98) & (np.abs(c[:, 1] - 1.5) < 1.2) & (np.abs(c[:, 2] - 1.2) < 0.8)
    for region, direction in ((floor, [0, 0, 1]), (block_top, [0, 0, 1]), (far_wall, [-1, 0, 0])):
        total = n[region].sum(axis=0)
        assert region.sum() > 50 and total @ direction > 0.99 * np.linalg.norm(total)


def test_marching_cubes_meshes_only_fully_observed_cubes(box_volume):
    """scikit-image reads a cube's mask at its far corner; a mask off by one voxel would mesh the back of the
    truncation band against unobserved voxels (a second, inverted floor 3 voxels below the real one)."""
    V, F = box_volume.extract_mesh()
    base = np.floor((V[F].mean(axis=1) - box_volume.origin) / box_volume.voxel).astype(np.int64)  # each face's cube
    seen = box_volume.weight > 0
    for d in np.ndindex(2, 2, 2):
        ijk = np.minimum(base + d, np.array(box_volume.shape) - 1)
        assert seen[ijk[:, 0], ijk[:, 1], ijk[:, 2]].all()
    assert V[:, 2].min() > SHIFT[2] - VOXEL  # nothing below the floor (the planted failure: a surface at -truncation)


def test_observed_free_voxels_lie_in_free_space(box_volume):
    free = box_volume.observed_free()
    assert free.sum() > 10_000
    idx = np.argwhere(free)
    p = box_volume.origin + box_volume.voxel * idx
    in_block = np.all((p > BLOCK[0] + VOXEL) & (p < BLOCK[1] - VOXEL), axis=1)
    in_room = np.all((p > ROOM[0] - VOXEL) & (p < ROOM[1] + VOXEL), axis=1)
    assert in_room.all() and not in_block.any()  # never inside the block, nor outside the room


def test_fusion_is_byte_reproducible(box_volume, tmp_path):
    from synthloc.io.mesh import make_trimesh, save_mesh_ply

    again = TSDFVolume.empty(ROOM[0] - 0.1, ROOM[1] + 0.1, VOXEL, 3 * VOXEL)
    for T in box_poses():
        again.integrate(box_depth(T), KB, T, (0.1, 8.0), chunk=5000)  # other slab sizes, the same bytes
    assert again.tsdf.tobytes() == box_volume.tsdf.tobytes()
    assert again.weight.tobytes() == box_volume.weight.tobytes()
    for name, vol in (("a.ply", box_volume), ("b.ply", again)):
        V, F = vol.extract_mesh()
        save_mesh_ply(make_trimesh(V, F, np.full((len(F), 3), 180, np.uint8)), tmp_path / name)
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()


def test_tsdf_refuses_a_truncation_below_one_and_a_half_voxels():
    with pytest.raises(SynthlocError, match="truncation"):
        TSDFVolume.empty([0, 0, 0], [1, 1, 1], 0.05, 0.05)
    vol = TSDFVolume.empty([0, 0, 0], [1, 1, 1], 0.05, 0.15)
    with pytest.raises(SynthlocError, match="no voxel was observed"):
        vol.extract_mesh()


def test_small_components_are_dropped_and_the_rest_keeps_its_order():
    V = np.arange(18, dtype=float).reshape(6, 3)
    F = np.array([[0, 1, 2], [1, 2, 3], [4, 5, 4]])  # a 2-face piece and a 1-face speck
    V2, F2 = drop_small_components(V, F, 2)
    assert np.array_equal(V2, V[:4]) and np.array_equal(F2, F[:2])


# -- gravity -----------------------------------------------------------------------------------------------------------
def test_gravity_rotation_maps_a_planted_gravity_to_minus_z():
    rng = np.random.default_rng(3)
    for g in [*rng.normal(size=(20, 3)), [0.0, 0.0, -2.0], [0.0, 0.0, 1.0], [1e-9, 0.0, 1.0]]:
        R = gravity_rotation(g)
        assert np.allclose(R @ (np.asarray(g) / np.linalg.norm(g)), [0, 0, -1], atol=1e-9)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(gravity_rotation([0, 0, -1]), np.eye(3))
    # the smallest rotation: the axis g x -z stays where it is (no spin about the vertical)
    g = np.array([0.0, 0.9, 0.43])
    axis = np.cross(g, [0, 0, -1])
    assert np.allclose(gravity_rotation(g) @ axis, axis)
    # 7-Scenes' y-down world: gravity +y becomes -z, so the world's y points up afterwards
    assert np.allclose(gravity_rotation([0, 1, 0]) @ [0, -1, 0], [0, 0, 1])
    for bad in ([0, 0, 0], [np.nan, 0, 1], [1, 2]):
        with pytest.raises(SynthlocError, match="gravity"):
            gravity_rotation(bad)


# -- the frame split ---------------------------------------------------------------------------------------------------
def test_split_keeps_the_held_out_frames_out_of_the_fusion():
    k = np.arange(0, 1000, 10)
    fused, test = stage.split_frames(k, 20, 0, 10)
    assert list(k[fused]) == list(range(0, 1000, 20)) and list(k[test]) == list(range(10, 1000, 20))
    assert not set(fused) & set(test)
    with pytest.raises(SynthlocError, match="would be fused"):
        stage.split_frames(k, 20, 10, 10)
    with pytest.raises(SynthlocError, match="every"):
        stage.split_frames(k, 20, 0, 25)


def test_camera_height_band_rounds_inwards():
    assert stage.camera_height_band(np.array([1.2431, 1.4, 1.5776])) == [1.25, 1.57]


# -- the fused redkitchen ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kitchen(shared_data, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fused")
    entry = {"name": "kitchen", "format": "7scenes", "path": "7scenes/redkitchen", "every": 20, "test_offset": 10}
    stage.fuse_scene(
        "kitchen",
        entry,
        shared_data / "7scenes" / "redkitchen",
        out / "mesh.ply",
        out / "scene.yaml",
        out / "free_space.png",
        out / "observed.npy",
        out / "test",
    )
    return out


def test_scene_metadata_lists_only_the_fused_frames(kitchen):
    meta = yaml.safe_load((kitchen / "scene.yaml").read_text())
    f = meta["fusion"]
    assert f["fused_frames"] == [f"seq-01/frame-{k:06d}" for k in range(0, 1000, 20)]
    assert f["held_out_frames"] == [f"seq-01/frame-{k:06d}" for k in range(10, 1000, 20)]
    assert yaml.safe_load((kitchen / "test" / "import.yaml").read_text())["source_frames"] == f["held_out_frames"]
    assert meta["floor_z"] == 0.0 and meta["up_axis"] == "z" and meta["type"] == "fused"
    assert (kitchen / "test" / "gravity.txt").read_text().split() == ["0", "0", "-1"]


def test_fused_scene_is_z_up_by_the_gravity_file(kitchen, shared_data):
    from synthloc.io.mesh import load_mesh
    from synthloc.scenes.free_space import estimate_floor_z

    meta = yaml.safe_load((kitchen / "scene.yaml").read_text())
    M = np.array(meta["mesh_to_world"])
    g = np.loadtxt(shared_data / "7scenes" / "redkitchen" / "gravity-direction.txt")
    assert np.allclose(M[:3, :3] @ (g / np.linalg.norm(g)), [0, 0, -1], atol=1e-6)
    mesh = load_mesh(kitchen / "mesh.ply")
    assert abs(estimate_floor_z(np.asarray(mesh.vertices), np.asarray(mesh.faces))) < 0.01  # the floor at z = 0
    # the fused floor is horizontal: its upward faces' normals within 3 degrees of +z on average
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    low = (np.abs(tri[:, :, 2].mean(axis=1)) < 0.03) & (n[:, 2] > 0)
    mean = n[low].sum(axis=0)
    assert low.sum() > 500 and np.degrees(np.arccos(mean[2] / np.linalg.norm(mean))) < 3.0


def test_fused_mesh_renders_onto_the_real_depth_at_held_out_poses(kitchen, shared_data):
    """Pose conventions end to end, on a mesh that no compared frame built: the fused mesh rendered at the held-out
    frames' poses (the TUM folder, z-up frame) matches their real Kinect depth (median |dz| < 3 cm)."""
    from synthloc.io import tum_folder
    from synthloc.io.images import read_depth_png
    from synthloc.io.mesh import load_mesh

    mesh = load_mesh(kitchen / "mesh.ply")
    test = tum_folder.read_sequence(kitchen / "test")
    assert len(test) == 50
    r = render.Renderer(np.asarray(mesh.vertices), np.asarray(mesh.faces), test.intrinsics, colour=False)
    medians = []
    for i in range(0, 50, 7):
        real, z = test.depth(i), r.depth(test.poses[i])
        both = (real > 0) & (z > 0)
        assert both.mean() > 0.3
        medians.append(float(np.median(np.abs(z[both] - real[both]))))
    assert max(medians) < 0.03, medians
    # the folder's depth is the dataset's (mm -> 5000 per metre, 65535 invalid -> 0)
    raw = read_depth_png(shared_data / "7scenes" / "redkitchen" / "seq-01" / "frame-000010.depth.png")
    src = np.where(raw == 65535, 0, raw) / 1000.0
    assert np.abs(test.depth(0) - src).max() < 1e-3
    # wrong conventions do not match: the 7-Scenes world pose (no gravity alignment) and world-to-camera
    T7 = np.loadtxt(shared_data / "7scenes" / "redkitchen" / "seq-01" / "frame-000010.pose.txt")
    for T in (T7, np.linalg.inv(test.poses[0])):
        z = r.depth(T)
        both = (test.depth(0) > 0) & (z > 0)
        assert both.mean() < 0.3 or np.median(np.abs(z[both] - test.depth(0)[both])) > 0.1


def test_trajectories_stay_in_observed_free_space(kitchen, tmp_path):
    from synthloc import trajectories
    from synthloc.io.poses import read_tum_poses

    meta = yaml.safe_load((kitchen / "scene.yaml").read_text())
    states = np.load(kitchen / "observed.npy")
    obs = meta["fusion"]["observed"]
    assert list(states.shape) == obs["shape"]

    def state(p):
        ijk = np.rint((p - np.array(obs["origin"])) / obs["voxel"]).astype(int)
        ok = np.all((ijk >= 0) & (ijk < states.shape), axis=1)
        ijk = np.clip(ijk, 0, np.array(states.shape) - 1)
        return np.where(ok, states[ijk[:, 0], ijk[:, 1], ijk[:, 2]], stage.UNOBSERVED)

    settings = {"n_poses": 600, "height": [1.1, 1.7]}
    for t in range(2):
        full = tmp_path / f"full{t}.txt"
        trajectories.plan_trajectory(
            kitchen / "scene.yaml", tmp_path / f"gt{t}.txt", full, name=f"kitchen/t0{t}", seed=11 + t, settings=settings
        )
        _, T = read_tum_poses(full)
        p = T[:, :3, 3]
        assert np.all(state(p) == stage.FREE)
        lo, hi = meta["camera_heights"]
        assert p[:, 2].min() >= lo - 1e-9 and p[:, 2].max() <= hi + 1e-9  # trajectory.height cut to the band
    # the check can fail: the scan's own camera centres were never seen by a frame (the camera is behind its view)
    gt = np.loadtxt(kitchen / "test" / "groundtruth.txt")
    assert (state(gt[:, 1:4]) != stage.FREE).mean() > 0.3


def test_planner_refuses_heights_outside_the_observed_band():
    from synthloc import trajectories

    st = trajectories.Settings.from_config({"height": [1.1, 1.7]})
    assert trajectories.scene_heights(st, {"camera_heights": [1.25, 1.57]}, "s/t").height == (1.25, 1.57)
    assert trajectories.scene_heights(st, {}, "s/t") is st
    with pytest.raises(SynthlocError, match="camera_heights"):
        trajectories.scene_heights(st, {"name": "s", "camera_heights": [1.8, 2.0]}, "s/t")


def test_evo_reads_the_held_out_groundtruth(kitchen):
    from evo.tools import file_interface

    traj = file_interface.read_tum_trajectory_file(str(kitchen / "test" / "groundtruth.txt"))
    gt = np.loadtxt(kitchen / "test" / "groundtruth.txt")
    assert traj.num_poses == 50
    assert np.allclose(traj.positions_xyz, gt[:, 1:4]) and np.allclose(traj.timestamps, np.arange(10, 1000, 20) / 30)


# -- the workflow ----------------------------------------------------------------------------------------------------
def test_plan_makes_each_fusion_entry_a_scene():
    from helpers.configs import default_config

    from synthloc import config
    from synthloc.plan import Plan

    root = Path(__file__).resolve().parents[1]
    plan = Plan(config.validate(default_config()), root)
    assert plan.fused_scenes() == ["redkitchen_fused"] and plan.fused_pattern() == "redkitchen_fused"
    assert plan.fusion("redkitchen_fused")["every"] == 20 and plan.scene("redkitchen_fused")["trajectories"] == 3
    assert ("fusion[0].path", plan.data_path("7scenes/redkitchen"), "folder") in plan.configured_files()
    assert plan.missing_for("fusion") is None
    c = config.load(root / "config" / "smoke.yaml")
    assert Plan(c).fused_scenes() == [] and "no fusion entry" in Plan(c).missing_for("fusion")
    entry = {"name": "k", "format": "7scenes", "path": "7scenes/redkitchen", "trajectories": 1}
    c["fusion"] = [dict(entry)]
    plan = Plan(config.validate(c))
    assert plan.trajectories[-1] == ("k", "t00") and plan.scene("k")["fusion"]["voxel"] == 0.03
    for change, message in (
        ({"name": "smoke_room"}, "defined twice"),
        ({"name": "7scenes"}, "also a scene name"),
        ({"test_offset": 0}, r"fusion\[0\].*must differ"),
        ({"reader": {"undistort": True}}, r"fusion\[0\]\.reader.*takes no option undistort"),
    ):
        c["fusion"] = [dict(entry, **change)]
        with pytest.raises(SynthlocError, match=message):
            Plan(config.validate(c))


@pytest.mark.workflow
def test_fuse_scene_rule_plans_and_renders_in_the_fused_scene(tmp_path):
    from conftest import ROOT, snakemake

    cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    cfg["fusion"] = [{"name": "kitchen", "format": "7scenes", "path": "7scenes/redkitchen", "trajectories": 1}]
    overlay = tmp_path / "fusion.yaml"
    overlay.write_text(yaml.safe_dump(cfg))
    work = tmp_path / "run"
    targets = ["results/fusion/kitchen/test", "results/render/kitchen/t00/on", "results/fusion/kitchen/observed.npy"]
    snakemake(work, "--cores", "2", *targets, configfile=overlay, timeout=900)
    log = (work / "logs" / "fuse_scene" / "kitchen.log").read_text()
    assert "integrated 50/50 frames" in log and "free area" in log
    assert (work / "benchmarks" / "fuse_scene" / "kitchen.tsv").is_file()
    meta = yaml.safe_load((work / "results" / "scenes" / "kitchen" / "scene.yaml").read_text())
    assert meta["fusion"]["held_out_folder"] == "results/fusion/kitchen/test"
    from synthloc.io import tum_folder

    seq = tum_folder.read_sequence(work / "results" / "render" / "kitchen" / "t00" / "on")
    assert len(seq) == 30 and np.median([(seq.depth(i) > 0).mean() for i in range(0, 30, 5)]) > 0.5
