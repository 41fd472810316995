"""Mesh loading (OBJ/PLY/GLB, up axis, scale, colours, errors) and the deterministic binary PLY writer."""

import numpy as np
import pytest
import trimesh
from conftest import kill_at_fsync

from synthloc.io.mesh import load_mesh, make_trimesh, mesh_to_world, save_mesh_ply, up_rotation
from synthloc.utils import SynthlocError

MESHES = "meshes"


def _cube(colours=True):
    m = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    fc = np.tile([10, 200, 30, 255], (len(m.faces), 1)).astype(np.uint8)
    fc[::2, 0] = 250
    return make_trimesh(m.vertices, m.faces, fc if colours else fc * 0 + 180)


def test_habitat_glb_is_flattened_z_up_with_colours(shared_data):
    path = shared_data / MESHES / "habitat_simple_room.glb"
    raw = trimesh.load(str(path))
    n_faces = sum(len(raw.geometry[raw.graph[n][1]].faces) for n in raw.graph.nodes_geometry)
    m = load_mesh(path)
    assert len(m.faces) == n_faces
    ext = m.bounds[1] - m.bounds[0]
    # its stage_config.json says up = [0, 0, 1]: the file is z-up already (a 10 x 10 m room, 2.2 m high)
    assert ext[2] < 2.5 and ext[0] > 9 and ext[1] > 9
    assert m.visual.face_colors.shape == (len(m.faces), 4)
    assert len(np.unique(m.visual.face_colors[:, :3], axis=0)) >= 2  # material colour + fallback grey


def test_vertex_colours_become_face_colours(shared_data):
    path = shared_data / MESHES / "open3d_frag_115.ply"
    raw = trimesh.load(str(path), process=False)
    m = load_mesh(path)
    assert len(np.unique(m.visual.face_colors, axis=0)) > 1000
    # faces keep their order (only degenerate ones are dropped): compare a face's colour with its vertices' mean
    k = 100
    fv = raw.faces[k]
    expect = np.round(raw.visual.vertex_colors[fv].astype(float).mean(axis=0)).astype(np.uint8)
    hit = np.nonzero(np.all(np.isclose(m.vertices[m.faces][:, 0], raw.vertices[fv[0]]), axis=1))[0]
    assert len(hit) and np.array_equal(m.visual.face_colors[hit[0]], expect)


@pytest.mark.parametrize("axis", ["x", "y", "z", "-x", "-y", "-z"])
def test_up_rotations_are_proper_and_map_the_axis_to_z(axis):
    R = up_rotation(axis)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    v = np.zeros(3)
    v["xyz".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
    assert np.allclose(R @ v, [0, 0, 1])


def test_up_axis_and_scale_applied(tmp_path):
    cube = _cube()
    p = tmp_path / "cube.ply"
    save_mesh_ply(cube, p)
    z = load_mesh(p)
    y = load_mesh(p, up_axis="y", scale=0.5)
    assert np.allclose(y.vertices, 0.5 * z.vertices @ up_rotation("y").T, atol=1e-6)
    assert np.allclose(y.bounds[1] - y.bounds[0], [1.0, 0.25, 0.5], atol=1e-6)  # old y (1 m) is up now
    assert np.allclose(mesh_to_world(0.5, "y")[:3, :3], 0.5 * up_rotation("y"))
    with pytest.raises(SynthlocError, match="up_axis"):
        load_mesh(p, up_axis="w")


def test_obj_and_fallback_colour(tmp_path):
    p = tmp_path / "box.obj"
    trimesh.creation.box().export(str(p))
    m = load_mesh(p, colour=[1, 2, 3])
    assert len(m.faces) == 12
    assert np.all(m.visual.face_colors[:, :3] == [1, 2, 3])
    with pytest.raises(SynthlocError, match="colour"):
        load_mesh(p, colour=[1, 2, 300])


def test_ply_writer_is_deterministic_and_round_trips(tmp_path):
    cube = _cube()
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    save_mesh_ply(cube, a)
    save_mesh_ply(_cube(), b)
    assert a.read_bytes() == b.read_bytes()
    head = a.read_bytes().split(b"end_header\n")[0].decode()
    assert "format binary_little_endian 1.0" in head
    assert head.index("element face") < head.index("property uchar red") < head.index("property uchar blue")
    back = load_mesh(a)
    assert np.array_equal(back.faces, cube.faces)
    assert np.allclose(back.vertices, cube.vertices, atol=1e-6)
    assert np.array_equal(back.visual.face_colors, cube.visual.face_colors)
    assert not list(tmp_path.glob(".*tmp*"))


def test_errors_name_the_file(tmp_path):
    missing = tmp_path / "missing.ply"
    with pytest.raises(SynthlocError, match="not found") as e:
        load_mesh(missing)
    assert str(missing) in str(e.value)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 9\nend_header\n\x00\x01")
    with pytest.raises(SynthlocError) as e:
        load_mesh(junk)
    assert str(junk) in str(e.value)
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    with pytest.raises(SynthlocError, match="no (faces|triangle mesh)"):
        load_mesh(empty)
    cloud = tmp_path / "cloud.ply"
    cloud.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
    )
    with pytest.raises(SynthlocError, match="no (faces|triangle mesh)") as e:
        load_mesh(cloud)
    assert str(cloud) in str(e.value)


@pytest.mark.parametrize("suffix", ["ply", "obj"])
def test_nan_vertices_rejected(tmp_path, suffix):
    p = tmp_path / f"nan.{suffix}"
    if suffix == "ply":
        p.write_text(
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"
        )
    else:
        p.write_text("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SynthlocError, match="NaN") as e:
        load_mesh(p)
    assert str(p) in str(e.value)


def test_killed_ply_writer_leaves_no_mesh(tmp_path):
    target = tmp_path / "mesh.ply"
    kill_at_fsync(
        f"save_mesh_ply(trimesh.creation.icosphere(4), {str(target)!r})",
        "import trimesh\nfrom synthloc.io.mesh import save_mesh_ply",
    )
    assert not target.exists()
