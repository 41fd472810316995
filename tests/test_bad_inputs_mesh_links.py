"""Issue 25, cases 2 and 3: a mesh in centimetres must fail in seconds (not eat the machine), and a dataset's
links (to folders, broken, unreadable) must neither go stale nor traceback at DAG time.

The mesh tests run make_scene in a child process with an address-space limit and a timeout, so the code before
the fix (23 GB, then killed) fails them instead of taking the machine down; the child reports its own peak RSS.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA

from synthloc.io import checks, datasets, fingerprint
from synthloc.scenes.free_space import barycentric_chunks, bounded_resolution, surface_samples
from synthloc.utils import SynthlocError

HABITAT = SHARED_DATA / "meshes" / "habitat_simple_room.glb"
TUM = SHARED_DATA / "tum" / "fr1_desk_9frames"
ICL = SHARED_DATA / "icl_nuim" / "living_room_5frames"

CHILD = """
import json, resource, sys, time
t = time.perf_counter()
from synthloc import scenes
from synthloc.utils import SynthlocError
out, mesh, scale, checks = sys.argv[1], sys.argv[2], float(sys.argv[3]), json.loads(sys.argv[4])
try:
    meta = scenes.make_scene("mine", {"mesh": mesh, "scale": scale, "seed": 1, "up_axis": "z"}, {},
                             out + "/mesh.ply", out + "/scene.yaml", out + "/free_space.png", mesh_path=mesh,
                             checks=checks)
    result = {"ok": meta["free_space"]["resolution"]}
except SynthlocError as e:
    result = {"error": str(e)}
result["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
result["s"] = time.perf_counter() - t
print(json.dumps(result))
"""


def make_scene_in_child(tmp_path: Path, mesh: Path, scale: float, checks_block=None, limit_s: int = 60) -> dict:
    """make_scene in a child limited to 3 GB of address space and `limit_s` seconds: its JSON result."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    out = tmp_path / "scene"
    out.mkdir(exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    try:
        p = subprocess.run(
            [sys.executable, "-c", CHILD, str(out), str(mesh), str(scale), json.dumps(checks_block or {})],
            capture_output=True, text=True, timeout=limit_s, preexec_fn=limit, env=env,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        pytest.fail(f"make_scene of {mesh.name} at scale {scale} ran past {limit_s} s")
    assert p.returncode == 0, f"make_scene died ({p.returncode}; out of memory?):\n{p.stderr[-2000:]}"
    return json.loads(p.stdout.strip().splitlines()[-1]) | {"files": sorted(os.listdir(out)), "log": p.stderr}


def procedural_room_in_cm(tmp_path: Path) -> Path:
    """A procedural room exported with its coordinates x100 (centimetres), as a PLY."""
    from synthloc.io.mesh import make_trimesh, save_mesh_ply
    from synthloc.scenes import build_room

    room = build_room("office", 3, [4.0, 3.5, 2.6], textures=False)
    V, F, C = room.geo.arrays()
    path = tmp_path / "office_cm.ply"
    save_mesh_ply(make_trimesh(np.asarray(V) * 100.0, F, C), path)
    return path


# -- case 2: a mesh in centimetres -------------------------------------------------------------------------------
def test_a_habitat_glb_at_scale_100_fails_in_seconds_naming_file_and_key(tmp_path):
    r = make_scene_in_child(tmp_path, HABITAT, 100.0)
    assert "error" in r, r
    msg = r["error"]
    assert "\n" not in msg and str(HABITAT) in msg
    assert "1,085 m on the largest side of its bounding box, outside the plausible 0.5-200 m" in msg
    assert msg.endswith("(checks.mesh_extent_m): is scenes[mine].scale 100 meant to be 1?")
    assert r["s"] < 10 and r["rss_mb"] < 1024, r  # the child's own time, imports included
    assert r["files"] == []  # nothing written, not even a part


def test_a_procedural_room_exported_in_centimetres_fails_in_seconds(tmp_path):
    mesh = procedural_room_in_cm(tmp_path)
    r = make_scene_in_child(tmp_path, mesh, 1.0)
    assert "error" in r and str(mesh) in r["error"], r
    assert r["error"].endswith("(checks.mesh_extent_m): is scenes[mine].scale 1 meant to be 0.01?")
    assert r["s"] < 10 and r["rss_mb"] < 1024, r  # the child's own time, imports included
    assert r["files"] == []


def test_the_right_scale_still_builds_the_scene_at_full_resolution(tmp_path):
    r = make_scene_in_child(tmp_path, HABITAT, 1.0)
    assert r.get("ok") == 0.025, r
    assert r["files"] == ["free_space.png", "mesh.ply", "scene.yaml"]


def test_free_space_stays_bounded_when_the_checks_are_widened(tmp_path):
    """With the size checks widened the 1 km room is sampled, at a coarsened resolution (logged), in bounded
    memory: the code before the fix built a 6-billion-point grid for one of its triangles."""
    wide = {"mesh_extent_m": [0.5, 5000], "mesh_area_m2": [0.1, 1e8]}
    r = make_scene_in_child(tmp_path, HABITAT, 100.0, wide)
    assert r.get("ok", 0) > 0.025, r
    assert "coarsened to" in r["log"] and "checks.free_space_max_samples" in r["log"]
    assert r["rss_mb"] < 1024 and r["s"] < 60, r


def test_mesh_checks_name_area_and_triangles():
    c = checks.Checks.from_config({"mesh_triangles": [2, 10]})
    V = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [4, 4, 0]], float)
    F = np.array([[0, 1, 2], [1, 3, 2]] * 6)
    with pytest.raises(SynthlocError, match=r"^room: 12 triangles, outside the plausible 2-10 \(checks.mesh_triang"):
        checks.check_mesh(V, F, c, "room", 1.0, "scenes[r].scale")
    c = checks.Checks.from_config({"mesh_area_m2": [20, 1000]})
    with pytest.raises(SynthlocError, match=r"16 m2 of surface, outside the plausible 20-1000 m2 \(checks.mesh_area"):
        checks.check_mesh(V, F[:2], c, "room", 1.0, "scenes[r].scale")
    checks.check_mesh(V, F[:2], checks.Checks.from_config({}), "room", 1.0, "k")  # plausible: no error


def test_barycentric_chunks_equal_the_whole_grid_and_respect_the_budget():
    kv = 7
    i, j = np.meshgrid(np.arange(kv + 1), np.arange(kv + 1), indexing="ij")
    m = (i + j) <= kv
    a, b = i[m] / kv, j[m] / kv
    whole = np.stack([a, b, 1.0 - a - b], axis=1)  # the grid as surface_samples built it whole before
    parts = list(barycentric_chunks(kv, 5))
    assert max(len(p) for p in parts) <= 5
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_surface_samples_of_a_huge_triangle_come_in_bounded_chunks():
    V = np.array([[0, 0, 0], [1000.0, 0, 0], [0, 1000.0, 0]])
    F = np.array([[0, 1, 2]])
    first = next(surface_samples(V, F, 0.5, budget=10_000))  # 2001 x 2001 / 2 points in all: never at once
    assert len(first) <= 10_000 and np.all(first.sum(axis=1) <= 1000.0 + 1e-9)


def test_bounded_resolution_keeps_a_normal_room_and_coarsens_a_huge_one():
    V = np.array([[0, 0, 0], [10.0, 0, 0], [0, 10.0, 0], [10, 10, 0]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    assert bounded_resolution(V, F, 0.025, 16_000_000, 50_000_000) == 0.025
    r = bounded_resolution(V * 100, F, 0.025, 16_000_000, 50_000_000)
    assert r > 0.025 and ((1000 + 8 * r) / r) ** 2 <= 16_000_000


# -- case 3: links in a dataset folder ---------------------------------------------------------------------------
def test_a_linked_depth_folder_changed_in_place_changes_the_fingerprint(tmp_path):
    real = tmp_path / "real_depth"
    shutil.copytree(ICL / "depth", real)
    src = tmp_path / "seq"
    src.mkdir()
    for p in ICL.iterdir():
        if p.name != "depth":
            os.symlink(p, src / p.name)
    os.symlink(real, src / "depth")
    before = datasets.source_fingerprint(src, "icl_nuim")
    assert before["files"] == sum(1 for p in ICL.rglob("*") if p.is_file())
    png = sorted(real.glob("*.png"))[1]
    os.utime(png, ns=(png.stat().st_atime_ns, png.stat().st_mtime_ns + 10**9))  # changed in place
    assert datasets.source_fingerprint(src, "icl_nuim") != before


def test_a_link_cycle_is_walked_once(tmp_path, caplog):
    src = tmp_path / "seq"
    shutil.copytree(ICL, src)
    os.symlink(src, src / "depth" / "loop")  # depth/loop -> the sequence itself
    fp = datasets.source_fingerprint(src, "icl_nuim")
    assert fp["files"] == sum(1 for p in ICL.rglob("*") if p.is_file())
    assert "already read" in caplog.text


def test_an_unlisted_broken_link_is_warned_about_and_skipped(tmp_path, caplog):
    src = tmp_path / "seq"
    shutil.copytree(TUM, src)
    clean = datasets.source_fingerprint(src, "tum")
    os.symlink(tmp_path / "gone.png", src / "rgb" / "stray.png")  # no list names it
    fp = datasets.source_fingerprint(src, "tum", "datasets entry tum/desk")
    assert fp["files"] == clean["files"] and fp != clean
    assert "datasets entry tum/desk: skipped 1 unreadable entries the reader does not use: " in caplog.text
    assert "rgb/stray.png (broken link)" in caplog.text


def test_a_broken_link_the_lists_name_is_an_error_naming_it(tmp_path):
    src = tmp_path / "seq"
    shutil.copytree(TUM, src)
    name = next(ln.split()[1] for ln in (src / "rgb.txt").read_text().splitlines() if (src / ln.split()[-1]).is_file()
                and not ln.startswith("#"))  # fmt: skip
    (src / name).unlink()
    os.symlink(tmp_path / "gone.png", src / name)
    with pytest.raises(SynthlocError) as e:
        datasets.source_fingerprint(src, "tum", "datasets entry tum/desk")
    assert (
        str(e.value) == f"datasets entry tum/desk: {src / name} cannot be read (broken link), and the reader needs it"
    )


def test_a_broken_frame_link_of_a_globbing_reader_is_an_error(tmp_path):
    src = tmp_path / "seq"
    shutil.copytree(ICL, src)
    os.symlink(tmp_path / "gone.png", src / "depth" / "99.png")
    with pytest.raises(SynthlocError, match=r"depth/99.png cannot be read \(broken link\), and the reader needs it"):
        datasets.source_fingerprint(src, "icl_nuim")


def test_an_unreadable_file_or_folder_does_not_traceback(tmp_path, monkeypatch, caplog):
    """Permissions cannot be tested as root, so os.stat and os.scandir are made to refuse, as they would."""
    src = tmp_path / "seq"
    shutil.copytree(ICL, src)
    (src / "notes").mkdir()
    real_stat, real_scandir = os.stat, os.scandir
    locked = {str(src / "notes"), str(src / "depth" / sorted(os.listdir(src / "depth"))[0])}

    def stat(p, *a, **k):
        if str(p) in locked and str(p).endswith(".png"):
            raise PermissionError(13, "Permission denied", str(p))
        return real_stat(p, *a, **k)

    def scandir(p="."):
        if str(p) in locked:
            raise PermissionError(13, "Permission denied", str(p))
        return real_scandir(p)

    monkeypatch.setattr(fingerprint.os, "stat", stat)
    monkeypatch.setattr(fingerprint.os, "scandir", scandir)
    with pytest.raises(SynthlocError, match=r"depth/\d+\.png cannot be read \(Permission denied\), and the reader"):
        datasets.source_fingerprint(src, "icl_nuim")
    locked.discard(next(p for p in locked if p.endswith(".png")))
    fp = datasets.source_fingerprint(src, "tum")  # a TUM reader needs no unlisted folder: warned, skipped
    assert fp["files"] > 0 and "notes (folder: Permission denied)" in caplog.text


def test_a_path_that_walks_the_disk_is_refused(tmp_path, monkeypatch):
    src = tmp_path / "seq"
    shutil.copytree(ICL, src)
    monkeypatch.setattr(fingerprint, "MAX_FILES", 3)
    with pytest.raises(SynthlocError, match=r"holds more than 3 files: not a dataset sequence folder"):
        datasets.source_fingerprint(src, "icl_nuim")


def test_a_fusion_source_with_poses_in_millimetres_stops_before_the_tsdf_is_allocated(tmp_path):
    """The fused scene's TSDF from poses in mm would ask for petabytes: one line naming the entry and the key."""
    from synthloc.fusion import stage

    src = tmp_path / "kitchen"
    shutil.copytree(SHARED_DATA / "7scenes" / "redkitchen", src, ignore=shutil.ignore_patterns("seq-01-all-poses"))
    for f in (src / "seq-01").glob("*.pose.txt"):
        T = np.loadtxt(f)
        T[:3, 3] *= 1000.0
        np.savetxt(f, T)
    out = tmp_path / "out"
    entry = {"name": "kitchen", "format": "7scenes", "path": "k", "every": 20, "test_offset": 10}
    files = [out / f for f in ("mesh.ply", "scene.yaml", "free_space.png", "observed.npy", "test")]
    with pytest.raises(SynthlocError) as e:
        stage.fuse_scene("kitchen", entry, src, *files)
    msg = str(e.value)
    assert msg.startswith("fusion entry kitchen: the fused frames span ") and "\n" not in msg
    assert "more than checks.fusion_max_voxels (100,000,000): are the poses in metres?" in msg
    assert not out.exists()
