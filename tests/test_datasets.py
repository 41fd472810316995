"""Format dispatch, the TUM dataset layer (Kinect cameras, distortion) and the import to TUM folders."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from synthloc.geometry import read_camera_yaml
from synthloc.io import datasets, tum_rgbd
from synthloc.io.datasets import import_dataset, import_sequence, read_dataset
from synthloc.io.reader_common import read_matrix
from synthloc.io.tum_folder import read_sequence
from synthloc.utils import SynthlocError


# -- dispatch -------------------------------------------------------------------------------------------------
def test_dispatch_knows_every_schema_format_and_rejects_unknown_options(shared_data):
    from synthloc.config import SCHEMA

    schema = yaml.safe_load(SCHEMA.read_text())
    enum = schema["properties"]["datasets"]["items"]["properties"]["format"]["enum"]
    assert sorted(enum) == sorted(datasets.FORMATS)
    for f in datasets.FORMATS:
        assert datasets.reader_options(f)  # every reader takes options; the schema lists them
    with pytest.raises(SynthlocError, match="unknown dataset format 'nyu'"):
        read_dataset("nyu", shared_data)
    with pytest.raises(SynthlocError, match="takes no option undistort"):
        read_dataset("7scenes", shared_data / "7scenes" / "redkitchen", undistort=True)
    with pytest.raises(SynthlocError, match="dataset folder not found"):
        read_dataset("tum", shared_data / "no_such_folder")


def test_schema_entry_options_are_reader_options():
    """Every per-entry option of the config schema is taken by at least one reader (and only those)."""
    from synthloc.config import SCHEMA

    props = yaml.safe_load(SCHEMA.read_text())["properties"]["datasets"]["items"]["properties"]
    options = set(props) - set(datasets.ENTRY_KEYS)
    taken = {o for f in datasets.FORMATS for o in datasets.reader_options(f)}
    assert options and options <= taken


def test_read_matrix_names_file_and_line(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("# a comment\n1 2 3\n\n4 5 6\n")
    assert read_matrix(p, rows=2, cols=3).tolist() == [[1, 2, 3], [4, 5, 6]]
    p.write_text("1 2 3\n4 5\n")
    with pytest.raises(SynthlocError, match=r"m\.txt:2: expected 3 numbers, got 2"):
        read_matrix(p, cols=3)
    p.write_text("1 2 3\n4 nan 6\n")
    with pytest.raises(SynthlocError, match=r"m\.txt:2: NaN or infinite"):
        read_matrix(p)
    p.write_text("")
    with pytest.raises(SynthlocError, match="no numbers"):
        read_matrix(p)


# -- TUM RGB-D benchmark sequences ------------------------------------------------------------------------------
def test_tum_fr3_cabinet_keyframes(shared_data):
    s = read_dataset("tum", shared_data / "tum" / "fr3_cabinet_58keyframes")
    assert len(s) == 58 and s.dropped == 0
    K = s.intrinsics
    assert (K.fx, K.fy, K.cx, K.cy, K.width, K.height) == (535.4, 539.2, 320.1, 247.6, 640, 480)
    assert s.meta["camera_preset"] == "fr3" and s.meta["distortion"] == [0.0] * 5
    assert type(s).__name__ == "Sequence"  # fr3 needs no undistortion
    assert s.depth_scale == 5000.0 and s.gravity is None
    d = s.depth(0)
    assert 0.8 < d[d > 0].min() < 1.0 and 3.0 < d.max() < 3.3
    assert np.allclose(s.poses[0, :3, 3], [-2.5508, 0.9872, 1.1019])
    # the loop: the last keyframe ends 0.29 m from the first
    assert np.linalg.norm(s.poses[-1, :3, 3] - s.poses[0, :3, 3]) == pytest.approx(0.29, abs=0.01)


def test_tum_fr1_camera_detection_and_undistortion(shared_data):
    folder = shared_data / "tum" / "fr1_desk_9frames"
    s = read_dataset("tum", folder)
    assert len(s) == 9 and s.dropped == 586  # the full lists name frames that are not in the sample
    assert (s.intrinsics.fx, s.intrinsics.fy, s.intrinsics.cx, s.intrinsics.cy) == (517.3, 516.5, 318.6, 255.3)
    assert isinstance(s, tum_rgbd.UndistortedSequence)
    raw = read_dataset("tum", folder, undistort=False)
    assert type(raw).__name__ == "Sequence" and raw.meta["distortion"][0] == 0.2624
    d, d0 = s.depth(0), raw.depth(0)
    assert not np.array_equal(d, d0)
    # nearest-neighbour remap: no depth value is invented
    assert np.isin(np.unique(d[d > 0]), np.unique(d0[d0 > 0])).all()
    # near the principal point the radial distortion is negligible
    assert np.array_equal(d[250:260, 315:325], d0[250:260, 315:325])
    assert s.rgb(0).shape == (480, 640, 3)
    assert np.allclose(s.poses, raw.poses)


def test_tum_camera_option_and_detection(tmp_path, shared_data):
    assert tum_rgbd.detect_camera("/data/rgbd_dataset_freiburg2_xyz") == "fr2"
    assert tum_rgbd.detect_camera("/data/fr3_cabinet_58keyframes") == "fr3"
    assert tum_rgbd.detect_camera("/data/my_room") is None
    dst = tmp_path / "my_room"
    shutil.copytree(shared_data / "tum" / "fr3_cabinet_58keyframes", dst)
    with pytest.raises(SynthlocError, match="names no TUM camera"):
        read_dataset("tum", dst)
    s = read_dataset("tum", dst, camera="ros_default")
    assert (s.intrinsics.fx, s.intrinsics.cx) == (525.0, 319.5)
    s = read_dataset("tum", dst, camera={"fx": 500, "fy": 501, "cx": 320, "cy": 240})
    assert (s.intrinsics.fy, s.intrinsics.width) == (501.0, 640)
    with pytest.raises(SynthlocError, match="unknown camera preset 'fr9'"):
        read_dataset("tum", dst, camera="fr9")
    (dst / "gravity.txt").write_text("0 0 -2\n")
    s = read_dataset("tum", dst, camera="fr3")
    assert np.allclose(s.gravity, [0, 0, -1]) and s.gravity_source == "dataset file"
    assert read_dataset("tum", dst, camera="fr3", gravity="none").gravity is None


# -- import -------------------------------------------------------------------------------------------------------
def test_import_round_trip_7scenes(tmp_path, shared_data):
    src = shared_data / "7scenes" / "redkitchen"
    seq = read_dataset("7scenes", src)
    out = tmp_path / "imported"
    info = import_sequence(seq, out, stride=25, source=str(src), format="7scenes", threads=2)
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "associations.txt",
        "camera.yaml",
        "depth",
        "depth.txt",
        "gravity.txt",
        "groundtruth.txt",
        "import.yaml",
        "rgb",
        "rgb.txt",
    ]
    back = read_sequence(out)
    assert len(back) == 4 and back.dropped == 0
    assert back.intrinsics == seq.intrinsics and back.depth_scale == 5000.0 and back.intrinsics.fy > 0
    assert np.allclose(back.poses, seq.poses[::25], atol=1e-6)
    assert np.allclose(back.gravity, seq.gravity, atol=1e-8)
    for i in range(4):
        a, b = back.depth(i), seq.depth(25 * i)
        assert np.array_equal(a > 0, b > 0) and np.abs(a - b).max() <= 0.5 / 5000 + 1e-6
    assert (out / "rgb" / f"{back.timestamps[1]:.6f}.jpg").read_bytes() == (
        src / "seq-01" / "frame-000250.color.jpg"
    ).read_bytes()  # colour copied unchanged
    assert read_camera_yaml(out / "camera.yaml")[0] == seq.intrinsics
    assert yaml.safe_load((out / "camera.yaml").read_text())["rgb_registered"] is False
    meta = yaml.safe_load((out / "import.yaml").read_text())
    assert meta == info
    assert (meta["format"], meta["frames_read"], meta["stride"], meta["frames_written"]) == ("7scenes", 100, 25, 4)
    assert meta["dropped"] == 0 and meta["rgb_registered"] is False
    assert meta["gravity_source"] == "dataset file" and meta["hha_gravity"] == "dataset"
    assert any("not registered" in n for n in meta["notes"])
    assert 0.3 < meta["depth_range_m"][0] < meta["depth_range_m"][1] < 5


def test_import_is_byte_identical_and_atomic(tmp_path, shared_data, monkeypatch):
    seq = read_dataset("tum", shared_data / "tum" / "fr1_desk_9frames")
    a, b = tmp_path / "a", tmp_path / "b"
    import_sequence(seq, a, stride=4, source="x")
    import_sequence(seq, b, stride=4, source="x")
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 3 * 2 + 6  # frames 0, 4, 8; no gravity.txt
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    import cv2

    written = cv2.imread(str(a / "rgb" / f"{seq.timestamps[0]:.6f}.png"))[:, :, ::-1]
    assert np.array_equal(written, seq.rgb(0))  # the undistorted colour, not the file
    assert not np.array_equal(written, cv2.imread(seq.rgb_paths[0])[:, :, ::-1])
    meta = yaml.safe_load((a / "import.yaml").read_text())
    assert meta["gravity"] is None and meta["hha_gravity"] == "estimated"
    assert meta["dropped"] == 586 and meta["dropped_by"]["missing_depth_file"] == 586
    back = read_sequence(a)
    assert back.gravity is None and not (a / "gravity.txt").exists()
    # a failure halfway leaves neither a half-written folder nor the old one touched
    from synthloc.io import images

    calls = {"n": 0}
    real = images.write_depth_png

    def boom(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return real(*args, **kw)

    monkeypatch.setattr(images, "write_depth_png", boom)
    with pytest.raises(OSError):
        import_sequence(seq, tmp_path / "c", stride=4)
    assert not (tmp_path / "c").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".c")] == []


def test_import_dataset_entry_errors(tmp_path, shared_data):
    entry = {"dataset": "tum", "name": "x", "format": "tum", "path": "tum/nowhere", "stride": 1}
    with pytest.raises(SynthlocError, match=r"datasets entry tum/x: source folder .*nowhere not found .*data_root"):
        import_dataset(entry, shared_data / "tum" / "nowhere", tmp_path / "out")
    entry = {
        "dataset": "k",
        "name": "r",
        "format": "7scenes",
        "path": "7scenes/redkitchen",
        "stride": 50,
        "sequence": "seq-07",
    }
    with pytest.raises(SynthlocError, match="datasets entry k/r: .*no sequence folder 'seq-07'"):
        import_dataset(entry, shared_data / "7scenes" / "redkitchen", tmp_path / "out")
    entry["sequence"] = "seq-01"
    info = import_dataset(entry, shared_data / "7scenes" / "redkitchen", tmp_path / "out")
    assert info["frames_written"] == 2 and info["reader"]["sequences"] == ["seq-01"]


def test_config_entries_checked_and_missing_source_named(tmp_path, shared_data):
    from synthloc.config import validate
    from synthloc.plan import Plan

    base = yaml.safe_load((Path(__file__).parents[1] / "config" / "smoke.yaml").read_text())
    cfg = validate(dict(base, data_root=str(tmp_path / "absent")))
    datasets.check_entries(cfg["datasets"])
    with pytest.raises(SynthlocError, match=r"datasets entry 7scenes/redkitchen: source folder .*absent.* data_root"):
        datasets.source_folder(Plan(cfg), "7scenes", "redkitchen")
    cfg = validate(dict(base, data_root=str(shared_data)))
    assert datasets.source_folder(Plan(cfg), "7scenes", "redkitchen") == str(shared_data / "7scenes" / "redkitchen")
    bad = [dict(cfg["datasets"][0], undistort=False)]
    with pytest.raises(
        SynthlocError,
        match=r"datasets\[0\] \(7scenes/redkitchen\): format '7scenes' takes no "
        r"option undistort",
    ):
        datasets.check_entries(bad)
    with pytest.raises(SynthlocError, match=r"config key datasets\[0\]\.format: got .nyu., expected one of"):
        validate(dict(base, datasets=[dict(cfg["datasets"][0], format="nyu")]))
