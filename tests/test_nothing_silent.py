"""Inputs that used to pass silently now stop with a message that names the file or key (issue "Nothing silent").

Each test plants a known fault: a depth scale off by 5000, a mesh in centimetres, frames without depth, a
mistyped path, a frame fixed in place, a dataset imported from two places, frames a list names but lacks.
"""

import logging
import os
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from conftest import ROOT, SHARED_DATA, mesh_only_config, snakemake_with

from synthloc import config
from synthloc.io import checks, datasets
from synthloc.io.datasets import import_dataset
from synthloc.plan import Plan
from synthloc.schema import complete
from synthloc.utils import SynthlocError

ICL = SHARED_DATA / "icl_nuim" / "living_room_5frames"


def icl_entry(**kw) -> dict:
    return {"dataset": "icl", "name": "lr", "format": "icl_nuim", "path": "icl_nuim/living_room_5frames", **kw}


# -- case 1: a wrong depth scale ----------------------------------------------------------------------------------
def test_a_depth_scale_off_by_5000_stops_the_import_and_says_which_it_likely_is(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SynthlocError) as e:
        import_dataset(icl_entry(depth_scale=1), ICL, out)
    msg = str(e.value)
    assert msg.startswith("datasets entry icl/lr (icl_nuim/living_room_5frames): median depth")
    assert "outside the plausible 0.2-10 m (checks.median_depth_m): is depth_scale 1 meant to be 5000?" in msg
    assert not out.exists() and not list(tmp_path.glob(".out*"))  # nothing half-written
    info = import_dataset(icl_entry(), ICL, out)  # the right scale imports
    assert 0.5 < info["depth_range_m"][1] < 10


def test_limits_are_config_keys(tmp_path):
    wide = {"median_depth_m": [0.2, 100000.0]}
    info = import_dataset(icl_entry(depth_scale=1), ICL, tmp_path / "out", checks=wide)
    assert info["frames_written"] == 5
    with pytest.raises(SynthlocError, match=r"only 0\.0 % of the pixels hold depth"):
        checks.check_depth([0, 0], [0.0, 0.0], checks.Checks.from_config(None), "x", 5000, "depth_scale")


def test_a_zero_depth_scale_in_a_camera_file_is_refused(tmp_path):
    from synthloc.geometry import read_camera_yaml

    f = tmp_path / "camera.yaml"
    f.write_text("width: 64\nheight: 48\nfx: 50\nfy: 50\ncx: 31.5\ncy: 23.5\ndepth_scale: 0\n")
    with pytest.raises(SynthlocError, match=r"camera\.yaml: depth_scale must be .* > 0, got 0"):
        read_camera_yaml(f)
    with pytest.raises(SynthlocError, match=r"datasets\[0\]\.depth_scale: got 0, expected a number > 0"):
        cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
        cfg["datasets"] = [icl_entry(depth_scale=0)]
        config.validate(cfg)


def test_suggested_scales():
    assert checks.suggest_scale(10000.0, 1.0, 0.2, 10.0) == 5000.0  # TUM/ICL read with scale 1
    assert checks.suggest_scale(2.5e-3, 1000.0, 0.2, 10.0) == 1.0  # metres read as millimetres
    assert checks.suggest_scale(250.0, 1.0, 0.2, 10.0, per_metre=False) == 0.01  # a mesh in centimetres


def test_a_mesh_in_centimetres_stops_the_render(tmp_path):
    import trimesh

    from synthloc import render
    from synthloc.geometry import Intrinsics
    from synthloc.io.poses import write_tum_poses

    room = trimesh.creation.box(extents=(500.0, 400.0, 260.0))  # a 5 x 4 x 2.6 m room in cm, read as metres
    room.faces = room.faces[:, ::-1]  # normals inwards
    room.export(tmp_path / "room.ply")
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # looking along +y
    T[:, 0, 3] = [0.0, 10.0, 20.0]
    write_tum_poses(tmp_path / "poses.txt", np.arange(3) / 30.0, T)
    K = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    with pytest.raises(SynthlocError, match=r"median depth 2\d\d m .* is scene room's scale 1 meant to be 0\.01\?"):
        render.render_sequence(
            tmp_path / "room.ply",
            tmp_path / "poses.txt",
            tmp_path / "out",
            camera=K,
            scene="room",
            config={"lights": {"max_edge": 0, "shadows": False}},  # no shading grid over a 500 m room
        )
    assert not (tmp_path / "out").exists()


def test_frames_without_points_are_counted_warned_and_stop_overlap_past_the_limit(tmp_path, caplog):
    from synthloc import overlap

    seq = datasets.read_dataset("icl_nuim", ICL)
    src = tmp_path / "seq"
    datasets.import_sequence(seq, src, source="icl")
    depth = sorted((src / "depth").glob("*.png"))
    blank = np.zeros((480, 640), dtype=np.uint16)
    import cv2

    cv2.imwrite(str(depth[1]), blank)  # 1 of 5 frames empty: 20 % > 5 %
    outs = [tmp_path / n for n in ("o.npy", "p.parquet", "o.png")]
    with pytest.raises(SynthlocError, match=r"1 of 5 frames have no 3D point \(frames 1\).*max_frames_without_points"):
        overlap.compute_overlap(src, *outs, **complete({}, "overlap"))
    assert not outs[0].exists()
    with caplog.at_level(logging.WARNING):
        O = overlap.compute_overlap(src, *outs, **complete({}, "overlap"), checks={"max_frames_without_points": 0.25})
    assert "1 of 5 frames have no 3D point (frames 1): their overlap with every frame is 0" in caplog.text
    assert O[1, 0] == 0 and O[0, 2] > 0


# -- cases 2 and 7: configured paths checked when the DAG is built ---------------------------------------------------
def smoke(**extra) -> dict:
    cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    cfg.update(extra)
    return config.validate(cfg)


def test_every_configured_path_is_checked_naming_its_key(tmp_path):
    cfg = smoke(data_root=str(SHARED_DATA))
    Plan(cfg, ROOT).check_files()
    bad = smoke(data_root=str(SHARED_DATA))
    bad["scenes"].append({"name": "mine", "mesh": "meshes/habitat_simple_rom.glb", "trajectories": 1})
    with pytest.raises(SynthlocError, match=r"config key scenes\[1\]\.mesh: .*habitat_simple_rom\.glb not found"):
        Plan(bad, ROOT).check_files()
    bad = smoke(data_root=str(SHARED_DATA))
    bad["trajectory"]["files"] = {"smoke_room/t03": str(tmp_path / "poses.txt")}
    with pytest.raises(
        SynthlocError, match=r"config key trajectory\.files\['smoke_room/t03'\]: .*poses\.txt not found"
    ):
        Plan(bad, ROOT).check_files()
    (tmp_path / "afile").write_text("x")
    bad = smoke(data_root=str(tmp_path), datasets=[icl_entry(path="afile")])
    with pytest.raises(SynthlocError, match=r"config key datasets\[0\]\.path: .*afile is a file, not a folder"):
        Plan(bad, ROOT).check_files()
    bad = smoke(data_root=str(SHARED_DATA))
    bad["intensity"]["weights"] = "weights/places365.pth"
    with pytest.raises(SynthlocError, match=r"config key intensity\.weights: .*places365\.pth not found"):
        Plan(bad, ROOT).check_files()


def run_smk(tmp_path, cfg: dict, *args) -> subprocess.CompletedProcess:
    return snakemake_with(tmp_path, cfg, "--cores", "2", *args)


def test_a_mistyped_mesh_after_an_earlier_run_is_not_silently_replaced_by_the_old_scene(tmp_path):
    mesh = tmp_path / "room.glb"
    shutil.copy(SHARED_DATA / "meshes" / "habitat_simple_room.glb", mesh)
    cfg = mesh_only_config(tmp_path, mesh)
    p = run_smk(tmp_path, cfg, "scenes")
    assert p.returncode == 0, p.stderr[-2000:]
    cfg["scenes"][0]["mesh"] = str(tmp_path / "rom.glb")
    p = run_smk(tmp_path, cfg, "-n", "scenes")
    assert p.returncode != 0 and f"config key scenes[0].mesh: {tmp_path / 'rom.glb'} not found" in p.stderr


# -- case 4: a dataset whose files change in place is re-imported ----------------------------------------------------
def test_the_source_fingerprint_sees_a_file_changed_in_place(tmp_path):
    src = tmp_path / "d"
    shutil.copytree(ICL, src)
    before = datasets.source_fingerprint(src)
    png = sorted((src / "depth").glob("*.png"))[0]
    data = png.read_bytes()
    png.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))  # same size, new content
    os.utime(png, ns=(png.stat().st_atime_ns, png.stat().st_mtime_ns + 10**9))
    after = datasets.source_fingerprint(src)
    assert before["files"] == after["files"] and before["digest"] != after["digest"]
    assert datasets.source_fingerprint(src) == after


def test_the_workflow_reimports_a_dataset_whose_frame_was_fixed_in_place(tmp_path):
    root = tmp_path / "data"
    shutil.copytree(ICL, root / "lr")
    cfg = mesh_only_config(tmp_path)
    cfg.update(data_root=str(root), datasets=[icl_entry(path="lr", roles=["evaluation"])])
    p = run_smk(tmp_path, cfg, "datasets")
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Nothing to be done" in run_smk(tmp_path, cfg, "-n", "datasets").stdout
    png = sorted((root / "lr" / "depth").glob("*.png"))[2]
    png.write_bytes(png.read_bytes())  # rewritten in place: the folder's own mtime does not change
    os.utime(png, ns=(png.stat().st_atime_ns, png.stat().st_mtime_ns + 10**9))
    p = run_smk(tmp_path, cfg, "-n", "datasets")
    assert p.returncode == 0 and "import_dataset" in p.stdout, p.stdout[-2000:]


# -- case 5: imports do not record where the data sat ----------------------------------------------------------------
def test_the_same_data_imported_from_two_places_gives_the_same_files(tmp_path):
    outs = []
    for where in ("a", "b"):
        shutil.copytree(SHARED_DATA / "7scenes" / "redkitchen", tmp_path / where / "7scenes" / "redkitchen")
        entry = {"dataset": "k", "name": "r", "format": "7scenes", "path": "7scenes/redkitchen", "stride": 25}
        out = tmp_path / f"out_{where}"
        import_dataset(entry, tmp_path / where / "7scenes" / "redkitchen", out)
        outs.append(out)
    files = sorted(p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file())
    assert len(files) > 8
    for f in files:
        assert (outs[0] / f).read_bytes() == (outs[1] / f).read_bytes(), f
    text = (outs[0] / "import.yaml").read_text() + (outs[0] / "depth.txt").read_text()
    assert str(tmp_path) not in text and "source: 7scenes/redkitchen" in text


# -- case 7: dropped frames, file paths, empty lists ----------------------------------------------------------------
def test_dropped_frames_are_warned_about_with_counts_per_reason(tmp_path, caplog):
    entry = {"dataset": "tum", "name": "desk", "format": "tum", "path": "tum/fr1_desk_9frames", "stride": 4}
    with caplog.at_level(logging.WARNING, logger="synthloc"):
        info = import_dataset(entry, SHARED_DATA / "tum" / "fr1_desk_9frames", tmp_path / "out")
    assert info["dropped"] == 586
    assert "586 listed frames dropped (586 missing depth file" in caplog.text


def test_a_file_for_a_folder_and_an_empty_list_are_named(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(SynthlocError, match=r"afile is a file, not a folder"):
        import_dataset(icl_entry(path="afile"), tmp_path / "afile", tmp_path / "out")
    from synthloc.io.tum_folder import read_sequence

    with pytest.raises(SynthlocError, match=r"afile: a file, not a sequence folder"):
        read_sequence(tmp_path / "afile")
    seq = tmp_path / "seq"
    (seq / "depth").mkdir(parents=True)
    (seq / "depth.txt").write_text("# depth\n")
    (seq / "groundtruth.txt").write_text("0.0 0 0 0 0 0 0 1\n")
    (seq / "camera.yaml").write_text("width: 64\nheight: 48\nfx: 50\nfy: 50\ncx: 31.5\ncy: 23.5\n")
    with pytest.raises(SynthlocError, match=r"seq/depth\.txt: lists no depth frames"):
        read_sequence(seq)
    (seq / "depth.txt").write_text("0.0 depth/0.png\n")
    with pytest.raises(SynthlocError, match=r"depth\.txt: none of its 1 frames can be used \(1 missing depth file\)"):
        read_sequence(seq)


# -- case 8: wrong-shaped weights are found when the DAG is built, not in extract_descriptors -------------------------
def test_wrong_shaped_places_weights_fail_at_dag_time(tmp_path):
    import torch

    f = tmp_path / "places.pth"
    torch.save({"features.0.weight": torch.zeros(64, 3, 5, 5), "features.0.bias": torch.zeros(64)}, f)
    cfg = smoke(data_root=str(SHARED_DATA))
    cfg["intensity"].update(weights=str(f), layout="torchvision")
    with pytest.raises(SynthlocError, match=r"places\.pth"):
        Plan(cfg, ROOT).check_weights()
    run_cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    run_cfg.update(data_root=str(SHARED_DATA), intensity={"weights": str(f), "layout": "torchvision"})
    p = run_smk(tmp_path, run_cfg, "-n", "all")
    assert p.returncode != 0 and "synthloc: invalid configuration:" in p.stderr and "places.pth" in p.stderr
    assert len(p.stderr.splitlines()) < 10, p.stderr[-2000:]
