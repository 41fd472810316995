"""Procedural rooms and user-mesh scenes: determinism, plausible non-intersecting furniture, free space."""

import itertools

import numpy as np
import pytest
import yaml

from synthloc import scenes
from synthloc.io.mesh import load_mesh
from synthloc.utils import SynthlocError

GEN = {
    "room_size": {"x": [3.0, 7.0], "y": [3.0, 6.0], "z": [2.4, 3.0]},
    "textures": True,
    "free_space_resolution": 0.025,
    "obstacle_heights": [0.2, 2.0],
}


def _room(kind, seed, textures=True):
    size = scenes.room_size("t", {"type": kind, "seed": seed}, GEN)
    return scenes.build_room(kind, seed, size, textures)


def _make(tmp_path, sub, scene, gen=GEN, mesh_path=None):
    d = tmp_path / sub
    out = (d / "mesh.ply", d / "scene.yaml", d / "free_space.png")
    meta = scenes.make_scene("s", dict(scene), dict(gen), *out, mesh_path=mesh_path)
    return meta, out


def test_same_seed_same_bytes_other_seed_other_room(tmp_path):
    scene = {"name": "s", "type": "office", "seed": 11}
    _, a = _make(tmp_path, "a", scene)
    _, b = _make(tmp_path, "b", scene)
    for fa, fb in zip(a, b):
        assert fa.read_bytes() == fb.read_bytes(), fa.name
    _, c = _make(tmp_path, "c", dict(scene, seed=12))
    assert a[0].read_bytes() != c[0].read_bytes()
    assert not list(tmp_path.rglob(".*tmp*"))


@pytest.mark.parametrize("kind", scenes.ROOM_TYPES)
def test_room_types_build_plausibly(kind):
    expected = {"bathroom": {"bathtub", "toilet", "vanity"}, "living_room": {"sofa"}, "office": {"desk"}}[kind]
    for seed in range(4):
        room = _room(kind, seed)
        kinds = {it.kind for it in room.items}
        assert expected <= kinds, (seed, kinds)
        assert len(room.items) >= 6
        assert sum(o.kind == "door" for o in room.openings) == 1
        V, F, C = room.geo.arrays()
        assert 5_000 <= len(F) <= 100_000, len(F)
        assert np.isfinite(V).all() and F.max() < len(V)
        # the shell: floor top at z = 0, ceiling at H, walls WALL_T thick outside the inner rectangle
        assert np.isclose(V[:, 2].min(), -0.05) and np.isclose(V[:, 2].max(), room.H + 0.05)
        assert np.allclose(V[:, :2].min(axis=0), -scenes.WALL_T)
        assert np.allclose(V[:, :2].max(axis=0), [room.W + scenes.WALL_T, room.D + scenes.WALL_T])


@pytest.mark.parametrize("kind", scenes.ROOM_TYPES)
def test_furniture_boxes_disjoint_and_inside_the_room(kind):
    for seed in range(6):
        room = _room(kind, 100 + seed)
        for it in room.items:
            assert np.all(it.lo >= -1e-9) and it.hi[0] <= room.W + 1e-9 and it.hi[1] <= room.D + 1e-9, it
            assert it.hi[2] < room.H
        for a, b in itertools.combinations(room.items, 2):
            sep = np.maximum(a.lo - b.hi, b.lo - a.hi).max()  # > 0 when the boxes are apart along some axis
            assert sep >= scenes.GAP - 1e-9, (seed, a.name, b.name)


def test_door_zone_and_windows_kept_clear():
    for seed in range(6):
        room = _room("living_room", seed)
        door = [o for o in room.openings if o.kind == "door"][0]
        lo, hi = room.wall_box(door.wall, door.u0, door.u1, 0.0, 0.9, 0.0, room.H)
        for it in room.items:
            assert not scenes._overlap(it.lo, it.hi, lo, hi), it.name
        for w in (o for o in room.openings if o.kind == "window"):
            lo, hi = room.wall_box(w.wall, w.u0, w.u1, 0.0, 0.4, w.z0, w.z1)
            assert not any(scenes._overlap(it.lo, it.hi, lo, hi) for it in room.items)


def test_textures_vary_face_colours():
    tex, flat = _room("bathroom", 3, True), _room("bathroom", 3, False)
    n_tex = len(np.unique(tex.geo.arrays()[2], axis=0))
    n_flat = len(np.unique(flat.geo.arrays()[2], axis=0))
    assert n_tex > 5 * n_flat
    assert len(flat.geo.arrays()[1]) < len(tex.geo.arrays()[1])


def test_pattern_colours_are_functions_of_position():
    pat = scenes.Pattern("checker", 0.5, 0.0, colour2=(0, 0, 0))
    c = np.array([[0.25, 0.25, 0.0], [0.75, 0.25, 0.0], [0.75, 0.75, 0.0]])
    n = np.tile([0, 0, 1.0], (3, 1))
    out = scenes.pattern_colours(c, n, (200, 100, 50), pat)
    assert out.tolist() == [[200, 100, 50], [0, 0, 0], [200, 100, 50]]


def test_room_size_ranges_and_errors():
    s = scenes.room_size("r", {"type": "office", "seed": 1, "room_size": {"x": [4.0, 4.0]}}, GEN)
    assert s[0] == 4.0 and 3.0 <= s[1] <= 6.0 and 2.4 <= s[2] <= 3.0
    with pytest.raises(SynthlocError, match=r"scenes\[r\]\.room_size\.y"):
        scenes.room_size("r", {"type": "office", "seed": 1, "room_size": {"y": [5.0, 4.0]}}, GEN)
    with pytest.raises(SynthlocError, match=r"scene_gen\.room_size\.z"):
        scenes.room_size("r", {"type": "office", "seed": 1}, dict(GEN, room_size={"z": [1.0, 2.0]}))


def _dist_to_boxes(p, boxes, W, D):
    """Exact horizontal distance of points to obstacle footprints and to the walls of [0, W] x [0, D]."""
    d = np.minimum.reduce([p[:, 0], W - p[:, 0], p[:, 1], D - p[:, 1]])
    for lo, hi in boxes:
        dx = np.maximum.reduce([lo[0] - p[:, 0], np.zeros(len(p)), p[:, 0] - hi[0]])
        dy = np.maximum.reduce([lo[1] - p[:, 1], np.zeros(len(p)), p[:, 1] - hi[1]])
        d = np.minimum(d, np.hypot(dx, dy))
    return d


def test_free_space_is_exact_and_clearance_a_lower_bound():
    room = _room("living_room", 5)
    boxes = [(it.lo, it.hi) for it in room.items if it.hi[2] > 0.2 and it.lo[2] < 2.0] + room.fixtures
    fs = scenes.free_space_boxes(room.W, room.D, [(it.lo, it.hi) for it in room.items] + room.fixtures, 0.025)
    # rugs (below 0.2 m) do not block; everything else does
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(-0.3, room.W + 0.3, 20000), rng.uniform(-0.3, room.D + 0.3, 20000)])
    exact = _dist_to_boxes(p, boxes, room.W, room.D)
    inside_obstacle = exact <= 0
    assert not fs.is_free(p[inside_obstacle]).any()
    c = fs.clearance(p)
    assert np.all(c <= np.maximum(exact, 0) + 1e-9)  # never claims more room than there is
    far = exact > 0.1
    assert np.mean(c[far] >= exact[far] - 3 * fs.resolution) > 0.99  # and at most ~3 cells pessimistic
    assert fs.is_free(p[exact > 0.05]).all()


def test_free_space_from_mesh_agrees_with_the_boxes():
    room = _room("office", 7)
    V, F, C = room.geo.arrays()
    from synthloc.io.mesh import make_trimesh

    fs_mesh = scenes.free_space_from_mesh(make_trimesh(V, F, C), 0.05)
    fs_box = scenes.free_space_boxes(room.W, room.D, [(it.lo, it.hi) for it in room.items] + room.fixtures, 0.05)
    assert abs(fs_mesh.floor_z) < 1e-9
    r = 0.05
    ii, jj = np.nonzero(fs_mesh.free)
    centres = fs_mesh.origin + (np.column_stack([jj, ii]) + 0.5) * r
    # free by the mesh => free by the boxes or within a cell of their boundary
    assert np.mean(fs_box.clearance(centres) > 0) > 0.9
    assert np.mean(fs_box.is_free(centres)) > 0.97
    ii, jj = np.nonzero(fs_box.free)
    centres = fs_box.origin + (np.column_stack([jj, ii]) + 0.5) * r
    assert np.mean(fs_mesh.is_free(centres)) > 0.9  # boxes are conservative (chairs, tables are solid boxes)


def test_scene_yaml_and_free_space_round_trip(tmp_path):
    meta, (mesh, yml, png) = _make(tmp_path, "a", {"name": "s", "type": "bathroom", "seed": 3})
    m = load_mesh(mesh)
    assert len(m.faces) == meta["n_faces"]
    d = yaml.safe_load(yml.read_text())
    assert d["type"] == "bathroom" and d["source"] == "procedural" and d["seed"] == 3 and d["up_axis"] == "z"
    assert len(d["furniture"]) >= 5 and all(len(f["footprint"]) == 4 for f in d["furniture"])
    assert np.asarray(d["lights"]).shape[1] == 3
    meta2, fs = scenes.read_scene(yml)
    assert meta2 == d
    assert fs.free.shape == tuple(d["free_space"]["shape"]) and fs.free.any()
    assert np.isclose(fs.free.sum() * fs.resolution**2, d["free_space"]["free_area_m2"], atol=1e-3)


def test_user_mesh_scene(tmp_path, shared_data):
    path = shared_data / "meshes" / "habitat_simple_room.glb"
    scene = {"name": "hab", "mesh": "meshes/habitat_simple_room.glb", "scale": 1.0, "up_axis": "z", "seed": 1}
    meta, (mesh, yml, png) = _make(tmp_path, "u", scene, mesh_path=path)
    assert meta["source"] == "file" and meta["furniture"] == []
    # a 10.5 x 10.8 m floor slab (top at z = 0.15) with a table and a 2 m cube on it, no walls
    assert meta["floor_z"] == pytest.approx(0.1535, abs=0.01)
    _, fs = scenes.read_scene(yml)
    assert 90 < fs.free.sum() * fs.resolution**2 < 110
    assert not fs.is_free(np.array([[2.37, -1.39], [0.25, 0.25]])).any()  # inside the cube, under the table
    assert fs.is_free(np.array([[-3.0, 3.0], [4.0, -4.0]])).all()
    # the same file declared y-up is turned on its side: the free space changes (floor_z follows)
    meta_y, _ = _make(tmp_path, "v", dict(scene, up_axis="y"), mesh_path=path)
    assert meta_y["bounds"] != meta["bounds"]


def test_failed_scene_write_leaves_nothing_finished(tmp_path, monkeypatch):
    def boom(path, meta):
        raise SynthlocError("disk full (simulated)")

    monkeypatch.setattr("synthloc.scenes.make.write_scene_yaml", boom)  # where make_scene looks it up
    with pytest.raises(SynthlocError):
        _make(tmp_path, "f", {"name": "s", "type": "office", "seed": 1})
    assert not (tmp_path / "f" / "scene.yaml").exists()
    assert not list((tmp_path / "f").glob(".*tmp*"))
