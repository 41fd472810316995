"""Workflow outputs of the render and overlap stages in the shared smoke run."""

import numpy as np
import pytest
from conftest import ROOT, snakemake

from synthloc import config as slconfig
from synthloc.geometry import read_camera_yaml
from synthloc.io import tum_folder
from synthloc.io.images import read_depth_png
from synthloc.plan import Plan

pytestmark = pytest.mark.workflow

TUM_FILES = ("rgb.txt", "depth.txt", "groundtruth.txt", "associations.txt", "camera.yaml", "gravity.txt")


@pytest.fixture(scope="module")
def plan():
    cfg = slconfig.load(ROOT / "config" / "smoke.yaml")
    return cfg, Plan(cfg, ROOT)


def test_render_folders_are_complete_tum_sequences(smoke_results, plan):
    cfg, p = plan
    renders = p.renders()
    assert any(l == "dim" for _, _, l in renders)
    cam = cfg["camera"]
    for scene, traj, lighting in renders:
        folder = smoke_results / "render" / scene / traj / lighting
        for name in TUM_FILES:
            assert (folder / name).is_file(), folder / name
        K, scale = read_camera_yaml(folder / "camera.yaml")
        assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (
            cam["width"],
            cam["height"],
            cam["fx"],
            cam["fy"],
            cam["cx"],
            cam["cy"],
        )
        assert scale == 5000.0
        seq = tum_folder.read_sequence(folder)
        traj_file = smoke_results / "trajectories" / scene / traj / "groundtruth.txt"
        n_poses = sum(1 for line in traj_file.read_text().splitlines() if line and not line.startswith("#"))
        assert len(seq) == n_poses and seq.dropped == 0
        raw = read_depth_png(seq.depth_paths[0])
        assert raw.dtype == np.uint16 and raw.shape == (cam["height"], cam["width"])
        assert (raw > 0).mean() > 0.5
        assert len(list((folder / "rgb").glob("*.png"))) == len(seq)


def test_depth_noise_follows_the_roles(smoke_results, plan):
    # Siamese, calibration and evaluation renders noisy (depth_gt/ clean beside depth/), PoseNet's by posenet.noise
    _, p = plan
    for scene, traj, lighting in p.renders():
        folder = smoke_results / "render" / scene / traj / lighting
        assert (folder / "depth_gt").is_dir() == p.depth_noise(scene, traj), folder
    assert all(p.depth_noise("smoke_room", f"t0{k}") for k in range(4))


def test_dim_renders_share_depth_and_differ_in_colour(smoke_results, plan):
    """Depth is not affected by light (Li et al.): lit and night frames share it; the colour differs (the night
    camera's auto-exposure brightens a dark scene with noise, tested on a planted card in test_render.py)."""
    _, p = plan
    from synthloc.io.images import read_rgb

    for scene, traj, lighting in p.renders():
        if lighting != "dim":
            continue
        on = smoke_results / "render" / scene / traj / "on"
        dim = smoke_results / "render" / scene / traj / "dim"
        names = sorted(x.name for x in (on / "depth").iterdir())
        for name in names[:: max(1, len(names) // 5)]:
            assert (on / "depth" / name).read_bytes() == (dim / "depth" / name).read_bytes()
            night, day = read_rgb(dim / "rgb" / name).astype(float), read_rgb(on / "rgb" / name).astype(float)
            assert np.abs(night - day).mean() > 5.0


def test_overlap_outputs(smoke_results, plan):
    import pyarrow.parquet as pq

    _, p = plan
    keys = p.overlap_sequences()
    assert keys
    for k in keys:
        d = smoke_results / "overlap" / k.dataset / k.sequence
        O = np.load(d / "overlap.npy")
        seq = tum_folder.read_sequence(smoke_results.parent / p.seq_dir(k.dataset, k.sequence, "results"))
        assert O.dtype == np.float32 and O.shape == (len(seq), len(seq))
        assert np.array_equal(O, O.T) and np.all(np.diag(O) == 1)
        assert np.all((O >= 0) & (O <= 1))
        t = pq.read_table(d / "pairs.parquet")
        assert t.num_rows == len(O) * (len(O) - 1) // 2
        assert (d / "overlap.png").stat().st_size > 1000
        if k.synthetic:
            off = O[np.triu_indices(len(O), 1)]
            assert (off > 0.3).any() and (off < 0.1).any()  # a trajectory round a room revisits and turns away


def test_forced_rerun_of_compute_overlap_is_byte_identical(smoke_run, plan):
    _, p = plan
    k = p.overlap_sequences()[0]
    d = smoke_run / "results" / "overlap" / k.dataset / k.sequence
    before = {f: (d / f).read_bytes() for f in ("overlap.npy", "pairs.parquet", "overlap.png")}
    target = f"results/overlap/{k.dataset}/{k.sequence}/overlap.npy"
    snakemake(smoke_run, target, "--cores", "2", "--forcerun", "compute_overlap")
    log = smoke_run / "logs" / "compute_overlap" / k.dataset / f"{k.sequence}.log"
    assert log.is_file() and "done in" in log.read_text()
    after = {f: (d / f).read_bytes() for f in before}
    assert before == after
