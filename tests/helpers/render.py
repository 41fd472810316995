"""A tiny rendered box room for the render and overlap tests: the camera K, the box [LO, HI] as a mesh
(`box_room`), the scene files with poses along it (`write_scene`), a seeded one-thread render of them
(`render_scene`) and a folder's bytes (`tree_bytes`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from synthloc import render
from synthloc.geometry import Intrinsics, look_at
from synthloc.io.mesh import make_trimesh, save_mesh_ply
from synthloc.io.poses import write_tum_poses

K = Intrinsics(80, 60, 60.0, 60.0, 39.5, 29.5)
LO, HI = np.array([-2.0, -1.5, 0.0]), np.array([2.0, 1.5, 2.5])


def box_room(lo=LO, hi=HI, colour=(200, 180, 160)):
    import trimesh

    m = trimesh.creation.box(extents=hi - lo)
    m.apply_translation((lo + hi) / 2)
    return np.asarray(m.vertices), np.asarray(m.faces), np.tile(colour, (len(m.faces), 1)).astype(np.uint8)


def write_scene(tmp_path, with_lights=False):
    """The box room as mesh.ply and scene.yaml in tmp_path and 5 poses along it (groundtruth.txt); returns them."""
    V, F, C = box_room()
    save_mesh_ply(make_trimesh(V, F, C), tmp_path / "mesh.ply")
    info = {"type": "box", "bounds": {"min": LO.tolist(), "max": HI.tolist()}}
    if with_lights:
        info["lights"] = [[0.0, 0.0, 2.2]]
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(info))
    n = 5
    T = look_at(
        np.stack([np.linspace(-1, 1, n), np.zeros(n), np.full(n, 1.3)], 1),
        np.stack([np.linspace(-1, 1, n), np.ones(n), np.full(n, 1.0)], 1),
    )
    write_tum_poses(tmp_path / "groundtruth.txt", np.arange(n) / 3.0, T)
    return T


def render_scene(tmp_path, out, **kw):
    """Render the scene `write_scene` put in tmp_path (lights on, seed 7, one thread) into `out`; `kw` overrides."""
    args = dict(
        scene_yaml=tmp_path / "scene.yaml",
        lighting="on",
        camera=K.to_dict(),
        seed=7,
        scene="box",
        traj="t00",
        threads=1,
    )
    args.update(kw)
    return render.render_sequence(tmp_path / "mesh.ply", tmp_path / "groundtruth.txt", out, **args)


def tree_bytes(folder):
    """Every file under `folder` (relative POSIX path -> bytes)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}
