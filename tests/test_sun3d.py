"""SUN3D: bit-rotated depth on the SUN RGB-D frame of ../shared/data/formats/, and a tiny SUN3D tree built from it."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from synthloc.geometry import look_at
from synthloc.io import sun3d
from synthloc.io.datasets import read_dataset
from synthloc.utils import SynthlocError

K_TEXT = "518.857901 0 325.582449\n0 519.469611 253.736166\n0 0 1\n"


@pytest.fixture(scope="module")
def formats(shared_data):
    return shared_data / "formats"


def test_bit_rotation_decoding_on_the_sun_frame(formats):
    raw = cv2.imread(str(formats / "SUN_depth.png"), cv2.IMREAD_UNCHANGED)
    m = sun3d.decode_sun_depth(raw).astype(np.float64) / 1000
    v = m[m > 0]
    assert v.min() == pytest.approx(1.057) and v.max() == pytest.approx(9.87)
    assert 2.5 < np.median(v) < 3.0  # an indoor scene at a few metres
    naive = raw[raw > 0] / 1000.0
    assert np.median(naive) > 15  # read without the rotation: 8x too far
    # the formula of the README: (((d >> 3) | (d << 13)) & 0xFFFF) / 1000, and the inverse
    d = raw.astype(np.int64)
    assert np.array_equal(sun3d.decode_sun_depth(raw), (((d >> 3) | (d << 13)) & 0xFFFF).astype(np.uint16))
    every = np.arange(65536, dtype=np.uint16)
    assert np.array_equal(sun3d.decode_sun_depth(sun3d.encode_sun_depth(every)), every)


def _tree(root, formats, n=3, depth_names=None):
    """A SUN3D folder: n frames (the SUN RGB-D frame, depth shifted per frame), intrinsics, one extrinsics file."""
    (root / "image").mkdir(parents=True)
    (root / "depth").mkdir()
    (root / "extrinsics").mkdir()
    raw = cv2.imread(str(formats / "SUN_depth.png"), cv2.IMREAD_UNCHANGED)
    mm = sun3d.decode_sun_depth(raw)
    names = [f"{k + 1:07d}-{(k * 33366):012d}" for k in range(n)]
    for s in names:
        shutil.copy(formats / "SUN_color.jpg", root / "image" / f"{s}.jpg")
    for k, s in enumerate(depth_names or names):
        d = np.where(mm > 0, mm + 10 * k, 0).astype(np.uint16)  # frame k a centimetre per frame further
        cv2.imwrite(str(root / "depth" / f"{s}.png"), sun3d.encode_sun_depth(d))
    (root / "intrinsics.txt").write_text(K_TEXT)
    T = look_at(np.array([[0.0, 0.1 * k, 1.4] for k in range(n)]), np.array([[3.0, 0.0, 1.0]] * n))
    (root / "extrinsics" / "20130101000000.txt").write_text("0 0 0 0\n" * 3 * n)  # an older revision
    rows = "\n".join(" ".join(f"{x:.9f}" for x in row) for M in T for row in M[:3])
    (root / "extrinsics" / "20140101000000.txt").write_text(rows + "\n")
    return T, mm


def test_tiny_tree(tmp_path, formats):
    T, mm = _tree(tmp_path / "seq", formats)
    s = read_dataset("sun3d", tmp_path / "seq")
    assert len(s) == 3 and s.dropped == 0 and s.gravity is None and s.gravity_source == "none"
    K = s.intrinsics
    assert (K.width, K.height) == (640, 480) and K.fx == pytest.approx(518.857901) and K.cy == pytest.approx(253.736166)
    assert np.allclose(s.poses, T, atol=1e-8)
    assert np.allclose(s.depth(0), mm / 1000.0, atol=1e-6)
    assert np.allclose(s.depth(2)[mm > 0], mm[mm > 0] / 1000.0 + 0.02, atol=1e-6)
    assert np.allclose(s.timestamps, [0, 0.033366, 0.066732])
    assert s.meta["extrinsics"].endswith("20140101000000.txt")  # the latest revision
    assert s.rgb(1).shape == (480, 640, 3)


def test_unequal_folders_pair_by_name_timestamp(tmp_path, formats):
    names = [f"{k + 1:07d}-{(k * 33366):012d}" for k in range(3)]
    _tree(tmp_path / "seq", formats, depth_names=[names[0], names[2]])
    s = read_dataset("sun3d", tmp_path / "seq", max_dt=0.02)
    assert len(s) == 2 and s.dropped == 1 and s.meta["dropped_by"] == {"no_depth": 1}
    assert [p.split("/")[-1] for p in s.depth_paths] == [f"{names[0]}.png", f"{names[2]}.png"]
    for p in (tmp_path / "seq" / "image").iterdir():
        p.rename(p.with_name(p.name.split("-")[0] + ".jpg"))
    with pytest.raises(SynthlocError, match="no '<frame>-<timestamp>'"):
        read_dataset("sun3d", tmp_path / "seq")


def test_errors_name_the_file(tmp_path, formats):
    _tree(tmp_path / "seq", formats)
    ext = tmp_path / "seq" / "extrinsics" / "20140101000000.txt"
    lines = ext.read_text().splitlines()
    ext.write_text("\n".join(lines[:4] + ["1 0 zero 0"] + lines[5:]))
    with pytest.raises(SynthlocError, match=r"20140101000000\.txt:5: not a number"):
        read_dataset("sun3d", tmp_path / "seq")
    ext.write_text("\n".join(lines[:6]))
    with pytest.raises(SynthlocError, match=r"20140101000000\.txt: 2 camera matrices for 3 colour images"):
        read_dataset("sun3d", tmp_path / "seq")
    ext.write_text("\n".join(lines[:5]))
    with pytest.raises(SynthlocError, match="3 rows per frame"):
        read_dataset("sun3d", tmp_path / "seq")
    ext.write_text("\n".join(lines))
    (tmp_path / "seq" / "intrinsics.txt").write_text("518 0 325\n0 519 253\n")
    with pytest.raises(SynthlocError, match=r"intrinsics\.txt: expected 3 rows"):
        read_dataset("sun3d", tmp_path / "seq")
    s = read_dataset("sun3d", tmp_path / "seq", camera={"fx": 500, "fy": 500, "cx": 320, "cy": 240})
    assert s.intrinsics.fx == 500 and s.intrinsics.width == 640
    shutil.rmtree(tmp_path / "seq" / "extrinsics")
    with pytest.raises(SynthlocError, match="no extrinsics"):
        read_dataset("sun3d", tmp_path / "seq")
