"""The TUM RGB-D folder reader: association, dropped frames, cameras, gravity, the list writers."""

from pathlib import Path

import numpy as np
import pytest

from synthloc.geometry import Intrinsics, look_at, write_camera_yaml
from synthloc.io import tum_folder
from synthloc.io.images import write_depth_png, write_rgb_png
from synthloc.io.poses import read_tum_poses
from synthloc.utils import SynthlocError

FR1 = Intrinsics(640, 480, 517.3, 516.5, 318.6, 255.3)
FR3 = Intrinsics(640, 480, 535.4, 539.2, 320.1, 247.6)


def _greedy_reference(ta, tb, tol):
    """TUM associate.py, literally: all candidate pairs sorted by difference, accepted greedily."""
    cands = sorted((abs(a - b), i, j) for i, a in enumerate(ta) for j, b in enumerate(tb) if abs(a - b) < tol)
    used_a, used_b, out = set(), set(), []
    for _, i, j in cands:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((i, j))
    return sorted(out)


@pytest.mark.parametrize("seed", range(5))
def test_associate_equals_associate_py(seed):
    rng = np.random.default_rng(seed)
    ta = np.sort(rng.uniform(0, 3, 90))
    tb = rng.uniform(0, 3, 70)  # unsorted on purpose
    ia, ib = tum_folder.associate(ta, tb, 0.02)
    assert list(zip(ia.tolist(), ib.tolist())) == _greedy_reference(ta, tb, 0.02)
    assert len(set(ib.tolist())) == len(ib)  # one-to-one


def test_associate_is_strict_and_handles_empty():
    ia, ib = tum_folder.associate(np.array([0.0, 1.0]), np.array([0.02, 1.0199]), 0.02)
    assert ia.tolist() == [1] and ib.tolist() == [1]
    ia, ib = tum_folder.associate(np.array([]), np.array([1.0]))
    assert len(ia) == len(ib) == 0


def test_fr1_desk_lists_name_missing_frames(shared_data):
    folder = shared_data / "tum" / "fr1_desk_9frames"
    seq = tum_folder.read_sequence(folder, camera=FR1)
    listed = len(tum_folder.read_list(folder / "depth.txt")[0])
    assert len(seq) == 9
    assert seq.dropped == listed - 9
    assert seq.meta["dropped_by"]["missing_depth_file"] == listed - 9
    assert seq.intrinsics == FR1 and seq.depth_scale == 5000.0
    # association agrees with the folder's own associate.txt (first two frames)
    t_rgb, rgb, t_depth, depth = tum_folder.read_associations(folder / "associate.txt")
    for k in range(len(depth)):
        i = int(np.argmin(np.abs(seq.timestamps - t_depth[k])))
        assert Path(seq.depth_paths[i]).name == Path(depth[k]).name
        assert Path(seq.rgb_paths[i]).name == Path(rgb[k]).name
    # every pose is the ground-truth row nearest in time, within 0.02 s
    tp, T = read_tum_poses(folder / "groundtruth.txt")
    for i in range(len(seq)):
        j = int(np.argmin(np.abs(tp - seq.timestamps[i])))
        assert abs(tp[j] - seq.timestamps[i]) < 0.02
        assert np.allclose(seq.poses[i], T[j])
    assert np.all(np.diff(seq.timestamps) > 0)
    assert all(Path(p).is_file() for p in seq.depth_paths + seq.rgb_paths)
    d = seq.depth(0)
    assert d.shape == (480, 640) and d.dtype == np.float32 and 0.3 < np.median(d[d > 0]) < 5


def test_fr3_cabinet(shared_data):
    seq = tum_folder.read_sequence(shared_data / "tum" / "fr3_cabinet_58keyframes", camera=FR3)
    assert len(seq) == 58 and seq.dropped == 0
    assert seq.rgb_paths[0].endswith(".jpg")
    assert seq.rgb(0).shape == (480, 640, 3)
    assert seq.gravity is None and seq.gravity_source == "none"
    # the keyframes close a loop: the last camera is near the first
    assert np.linalg.norm(seq.poses[0, :3, 3] - seq.poses[-1, :3, 3]) < 0.5


def test_no_camera_is_a_clear_error(shared_data):
    with pytest.raises(SynthlocError, match="camera"):
        tum_folder.read_sequence(shared_data / "tum" / "fr3_cabinet_58keyframes")


def _folder(tmp_path, n=6, rgb=True):
    """A small TUM folder written by the package's own writers."""
    K = Intrinsics(16, 12, 10.0, 10.0, 7.5, 5.5)
    t = 100.0 + np.arange(n) / 30.0
    T = look_at(
        np.stack([np.arange(n) * 0.1, np.zeros(n), np.ones(n)], 1),
        np.stack([np.arange(n) * 0.1, np.ones(n) * 3, np.ones(n)], 1),
    )
    names = [tum_folder.frame_name(x) for x in t]
    for k, name in enumerate(names):
        write_depth_png(tmp_path / "depth" / name, np.full((12, 16), 1.0 + k))
        write_depth_png(tmp_path / "depth_gt" / name, np.full((12, 16), 2.0 + k))
        if rgb:
            write_rgb_png(tmp_path / "rgb" / name, np.full((12, 16, 3), k, np.uint8))
    tum_folder.write_sequence_lists(
        tmp_path, t, [f"depth/{x}" for x in names], [f"rgb/{x}" for x in names] if rgb else None, T
    )
    write_camera_yaml(tmp_path / "camera.yaml", K, 5000.0)
    tum_folder.write_gravity(tmp_path / "gravity.txt", (0, 0, -1))
    return t, T, K


def test_written_folder_round_trip(tmp_path):
    t, T, K = _folder(tmp_path)
    seq = tum_folder.read_sequence(tmp_path, camera=Intrinsics(1, 1, 1, 1, 0, 0))
    assert seq.intrinsics == K  # camera.yaml wins over the argument
    assert seq.meta["camera"] == "camera.yaml"
    assert len(seq) == 6 and seq.dropped == 0
    assert np.allclose(seq.timestamps, t) and np.allclose(seq.poses, T, atol=1e-8)
    assert np.allclose(seq.gravity, [0, 0, -1]) and seq.gravity_source == "dataset file"
    assert np.allclose(seq.depth(2), 3.0)
    assert seq.rgb(3)[0, 0, 0] == 3
    gt = tum_folder.read_sequence(tmp_path, depth_dir="depth_gt")
    assert np.allclose(gt.depth(2), 4.0)
    lines = (tmp_path / "associations.txt").read_text().splitlines()
    assert lines[0] == f"{t[0]:.6f} rgb/{t[0]:.6f}.png {t[0]:.6f} depth/{t[0]:.6f}.png"
    assert (tmp_path / "rgb.txt").read_text().startswith("# color images\n")


def test_unsorted_comments_missing_files_and_missing_poses(tmp_path):
    t, T, K = _folder(tmp_path)
    rows = (tmp_path / "depth.txt").read_text().splitlines()
    body = [r for r in rows if not r.startswith("#")]
    body.append(f"{t[-1] + 1:.6f} depth/not_there.png")  # listed, file missing
    (tmp_path / "depth.txt").write_text("# comment\n\n" + "\n".join(body[::-1]) + "\n")
    (tmp_path / "rgb" / tum_folder.frame_name(t[1])).unlink()  # colour image missing for frame 1
    gt = (tmp_path / "groundtruth.txt").read_text().splitlines()
    (tmp_path / "groundtruth.txt").write_text("\n".join(r for r in gt if not r.startswith(f"{t[4]:.6f}")) + "\n")
    seq = tum_folder.read_sequence(tmp_path)
    assert len(seq) == 4
    assert seq.dropped == 3
    assert seq.meta["dropped_by"] == {"missing_depth_file": 1, "rgb_entries_missing_file": 1, "no_rgb": 1, "no_pose": 1}
    assert np.allclose(seq.timestamps, t[[0, 2, 3, 5]])
    assert np.all(np.diff(seq.timestamps) > 0)


def test_associations_file_when_lists_are_absent(tmp_path):
    t, T, K = _folder(tmp_path)
    (tmp_path / "depth.txt").unlink()
    (tmp_path / "rgb.txt").unlink()
    seq = tum_folder.read_sequence(tmp_path)
    assert len(seq) == 6 and seq.meta["lists"] == "associations.txt"


def test_depth_only_folder(tmp_path):
    _folder(tmp_path, rgb=False)
    seq = tum_folder.read_sequence(tmp_path)
    assert len(seq) == 6 and seq.rgb_paths == [None] * 6


def test_errors_name_file_and_line(tmp_path):
    _folder(tmp_path)
    with open(tmp_path / "rgb.txt", "a") as fh:
        fh.write("12x.5 rgb/a.png\n")
    with pytest.raises(SynthlocError, match=r"rgb\.txt:10: timestamp"):
        tum_folder.read_sequence(tmp_path)
    with pytest.raises(SynthlocError, match="not found"):
        tum_folder.read_sequence(tmp_path / "nope")
    (tmp_path / "gravity.txt").write_text("0 0\n")
    with pytest.raises(SynthlocError, match="gravity"):
        tum_folder.read_gravity(tmp_path / "gravity.txt")
    with pytest.raises(SynthlocError, match="no depth_x"):
        tum_folder.read_sequence(tmp_path, depth_dir="depth_x")


def test_rgb_registered_flag_survives_the_camera_file(tmp_path):
    """An imported folder whose colour is not registered to depth (7-Scenes) reads back flagged."""
    import numpy as np

    from synthloc.geometry import Intrinsics, write_camera_yaml
    from synthloc.io import tum_folder
    from synthloc.io.images import write_depth_png, write_rgb_png
    from synthloc.io.poses import write_tum_poses

    K = Intrinsics(8, 6, 5.0, 5.0, 3.5, 2.5)
    (tmp_path / "depth").mkdir()
    (tmp_path / "rgb").mkdir()
    write_depth_png(tmp_path / "depth" / "1.000000.png", np.ones((6, 8)))
    write_rgb_png(tmp_path / "rgb" / "1.000000.png", np.zeros((6, 8, 3), np.uint8))
    (tmp_path / "depth.txt").write_text("1.000000 depth/1.000000.png\n")
    (tmp_path / "rgb.txt").write_text("1.000000 rgb/1.000000.png\n")
    write_tum_poses(tmp_path / "groundtruth.txt", np.array([1.0]), np.eye(4)[None])
    write_camera_yaml(tmp_path / "camera.yaml", K, 5000)
    assert tum_folder.read_sequence(tmp_path).rgb_registered
    write_camera_yaml(tmp_path / "camera.yaml", K, 5000, rgb_registered=False)
    assert not tum_folder.read_sequence(tmp_path).rgb_registered
