"""TUM pose files: round trip, byte-reproducible writing, validation errors that name file and line."""

import re

import numpy as np
import pytest
from conftest import kill_at_fsync

from synthloc import geometry
from synthloc.io.poses import format_tum_poses, read_tum_poses, write_tum_poses
from synthloc.utils import SynthlocError


def _poses(n=20, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = np.column_stack([rng.uniform(-3, 3, (n, 3)), q])
    return np.arange(n) / 30.0 + 100.0, geometry.poses_from_tum(rows)


def test_round_trip_and_bytes_reproducible(tmp_path):
    ts, T = _poses()
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    write_tum_poses(a, ts, T, comment="two\nline comment")
    write_tum_poses(b, ts, T, comment="two\nline comment")
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text().splitlines()
    assert text[0] == "# two" and text[1] == "# line comment" and text[2].startswith("# timestamp tx ty tz")
    assert len(text) == 3 + len(ts)
    first = text[3].split()
    assert first[0] == "100.000000"
    assert all(re.fullmatch(r"-?\d+\.\d{9}", v) for v in first[1:])
    ts2, T2 = read_tum_poses(a)
    assert np.allclose(ts2, ts, atol=1e-6)
    assert np.allclose(T2, T, atol=1e-8)
    assert not list(tmp_path.glob(".*tmp"))


def test_written_file_is_what_evo_reads(tmp_path):
    from evo.tools import file_interface

    ts, T = _poses(12)
    p = tmp_path / "gt.txt"
    write_tum_poses(p, ts, T)
    traj = file_interface.read_tum_trajectory_file(str(p))
    assert traj.num_poses == 12
    assert np.allclose(traj.positions_xyz, T[:, :3, 3], atol=1e-8)
    assert np.allclose(traj.poses_se3[3][:3, :3], T[3, :3, :3], atol=1e-8)


def test_no_negative_zero_and_canonical_sign():
    T = np.tile(np.eye(4), (2, 1, 1))
    T[0, :3, 3] = [-1e-13, 0.0, -0.0]
    text = format_tum_poses(np.array([0.0, 1.0]), T)
    assert "-0.000000000" not in text
    assert (
        text.splitlines()[1] == "0.000000 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000 "
        "0.000000000 1.000000000"
    )


def test_comments_and_blank_lines_skipped(tmp_path):
    p = tmp_path / "p.txt"
    p.write_text("# header\n\n1.0 0 0 0 0 0 0 1\n  # indented comment\n2.0 1,2,3 0 0 0 1\n")
    ts, T = read_tum_poses(p)
    assert ts.tolist() == [1.0, 2.0]
    assert np.allclose(T[1, :3, 3], [1, 2, 3])


@pytest.mark.parametrize(
    "body,line,what",
    [
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n", 3, "expected 8 columns"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1 5\n", 3, "expected 8 columns"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 x 0 0 0 1\n", 3, "not a number"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 nan 0 0 0 0 1\n", 3, "NaN"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1.01\n", 3, "norm 1.01"),
        ("1.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", 3, "not larger"),
        ("1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n", 3, "not larger"),
    ],
)
def test_errors_name_file_and_line(tmp_path, body, line, what):
    p = tmp_path / "poses.txt"
    p.write_text("# a comment\n" + body)
    with pytest.raises(SynthlocError) as e:
        read_tum_poses(p)
    assert f"{p}:{line}:" in str(e.value)
    assert what in str(e.value)


def test_quaternion_within_tolerance_is_accepted(tmp_path):
    p = tmp_path / "p.txt"
    p.write_text("0 0 0 0 0 0 0 1.0009\n")
    _, T = read_tum_poses(p)
    assert np.allclose(T[0], np.eye(4))


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(SynthlocError, match="cannot read pose file"):
        read_tum_poses(tmp_path / "nope.txt")
    (tmp_path / "e.txt").write_text("# only a comment\n")
    with pytest.raises(SynthlocError, match="no poses"):
        read_tum_poses(tmp_path / "e.txt")


def test_writer_rejects_bad_input(tmp_path):
    ts, T = _poses(3)
    with pytest.raises(ValueError):
        write_tum_poses(tmp_path / "x.txt", ts[:2], T)
    T[1, 0, 0] = np.nan
    with pytest.raises(ValueError):
        write_tum_poses(tmp_path / "x.txt", ts, T)
    with pytest.raises(ValueError):
        write_tum_poses(tmp_path / "x.txt", ts[::-1], _poses(3)[1])
    assert not (tmp_path / "x.txt").exists()


def assert_temporary(folder):
    assert list(folder.glob(".groundtruth.txt.*.tmp"))  # the data went to a temporary


def test_killed_writer_leaves_no_file(tmp_path):
    """A process killed while writing (after the data, before the rename) leaves no groundtruth.txt."""
    target = tmp_path / "groundtruth.txt"
    kill_at_fsync(
        f"write_tum_poses({str(target)!r}, np.arange(5.0), np.tile(np.eye(4), (5, 1, 1)))",
        "import numpy as np\nfrom synthloc.io.poses import write_tum_poses",
        lambda: assert_temporary(tmp_path),
    )
    assert not target.exists()
