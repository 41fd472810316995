"""Workflow outputs of the scenes and trajectories stages in the shared smoke run."""

import math

import numpy as np
import pytest
from conftest import ROOT

from synthloc import config as slconfig
from synthloc import scenes, trajectories
from synthloc.io.mesh import load_mesh
from synthloc.io.poses import read_tum_poses
from synthloc.plan import Plan
from synthloc.utils import stable_seed

pytestmark = pytest.mark.workflow


@pytest.fixture(scope="module")
def plan():
    cfg = slconfig.load(ROOT / "config" / "smoke.yaml")
    return cfg, Plan(cfg, ROOT)


def test_scenes_exist_and_are_valid(smoke_results, plan):
    cfg, p = plan
    for name, s in p.scenes.items():
        d = smoke_results / "scenes" / name
        mesh = load_mesh(d / "mesh.ply")
        assert 5_000 <= len(mesh.faces) <= 100_000
        assert len(np.unique(mesh.visual.face_colors, axis=0)) > 50  # textured, coloured parts
        meta, fs = scenes.read_scene(d / "scene.yaml")
        assert meta["type"] == s["type"] and meta["seed"] == s["seed"] and meta["source"] == "procedural"
        assert meta["n_faces"] == len(mesh.faces)
        assert np.allclose(meta["bounds"], mesh.bounds, atol=1e-5)
        (x0, x1), (y0, y1) = meta["room"]["x"], meta["room"]["y"]
        rs = s.get("room_size", {})
        assert rs["x"][0] <= x1 - x0 <= rs["x"][1] and rs["y"][0] <= y1 - y0 <= rs["y"][1]
        assert fs.free.sum() * fs.resolution**2 > 0.3 * (x1 - x0) * (y1 - y0)


def test_scene_is_byte_identical_when_rebuilt(smoke_results, plan, tmp_path):
    cfg, p = plan
    name, s = next(iter(p.scenes.items()))
    out = [tmp_path / f for f in ("mesh.ply", "scene.yaml", "free_space.png")]
    entry = {k: v for k, v in s.items() if k != "trajectories"}
    scenes.make_scene(name, entry, cfg["scene_gen"], *out)
    for f in out:
        assert f.read_bytes() == (smoke_results / "scenes" / name / f.name).read_bytes(), f.name


def test_trajectories_exist_and_are_valid(smoke_results, plan):
    cfg, p = plan
    tc = cfg["trajectory"]
    for scene, traj in p.trajectories:
        d = smoke_results / "trajectories" / scene / traj
        ts_full, T_full = read_tum_poses(d / "trajectory_full.txt")
        ts, T = read_tum_poses(d / "groundtruth.txt")
        assert len(ts_full) == tc["n_poses"] and len(ts) == math.ceil(tc["n_poses"] / tc["keep_every"])
        assert np.allclose(T, T_full[:: tc["keep_every"]], atol=1e-8)
        assert np.allclose(np.diff(ts_full), 1 / tc["rate_hz"], atol=2e-6)
        _, fs = scenes.read_scene(smoke_results / "scenes" / scene / "scene.yaml")
        pos = T_full[:, :3, 3]
        assert np.all(fs.clearance(pos[:, :2]) >= tc["clearance"])
        assert np.all((pos[:, 2] >= tc["height"][0] - 1e-6) & (pos[:, 2] <= tc["height"][1] + 1e-6))
        if p.role_of[(scene, traj)] in ("posenet_train", "posenet_test"):
            vol = np.asarray(cfg["posenet"]["volume"]) / 2
            c = fs.centre()
            assert np.all(np.abs(pos[:, :2] - c) <= vol[:2] + 1e-6)


def test_trajectory_is_byte_identical_when_replanned(smoke_results, plan, tmp_path):
    cfg, p = plan
    scene, traj = p.trajectories[0]
    settings = {k: v for k, v in cfg["trajectory"].items() if k not in ("files", "per_scene")}
    gt, full = tmp_path / "groundtruth.txt", tmp_path / "trajectory_full.txt"
    trajectories.plan_trajectory(
        smoke_results / "scenes" / scene / "scene.yaml",
        gt,
        full,
        name=f"{scene}/{traj}",
        seed=stable_seed(cfg["seed"], "trajectory", scene, traj),
        settings=settings,
    )
    d = smoke_results / "trajectories" / scene / traj
    assert gt.read_bytes() == (d / "groundtruth.txt").read_bytes()
    assert full.read_bytes() == (d / "trajectory_full.txt").read_bytes()


def test_groundtruth_is_readable_by_evo(smoke_results, plan):
    from evo.tools import file_interface

    cfg, p = plan
    scene, traj = p.trajectories[-1]
    path = smoke_results / "trajectories" / scene / traj / "groundtruth.txt"
    t = file_interface.read_tum_trajectory_file(str(path))
    assert t.num_poses == math.ceil(cfg["trajectory"]["n_poses"] / cfg["trajectory"]["keep_every"])


def test_logs_and_benchmarks_written(smoke_run, plan):
    cfg, p = plan
    for scene in p.scenes:
        assert (smoke_run / "logs" / "make_scene" / f"{scene}.log").stat().st_size > 0
        assert (smoke_run / "benchmarks" / "make_scene" / f"{scene}.tsv").is_file()
    for scene, traj in p.trajectories:
        log = (smoke_run / "logs" / "plan_trajectory" / scene / f"{traj}.log").read_text()
        assert "loops" in log
