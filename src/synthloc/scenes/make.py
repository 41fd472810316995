"""Scenes stage entry point: `make_scene` builds one scene and writes mesh.ply, scene.yaml and free_space.png.

A procedural scene draws its size (`room_size`), builds and furnishes the room (`build_room`) and rasterises
its free space from the item and fixture boxes; a user scene loads its mesh (scale, up axis) and rasterises
the free space from the triangles. `workflow/scripts/make_scene.py` calls `make_scene`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .. import schema as slschema
from ..io.checks import Checks, check_mesh
from ..io.mesh import load_mesh, make_trimesh, mesh_to_world, save_mesh_ply
from ..utils import SynthlocError
from ..utils import rng as make_rng
from .free_space import free_space_boxes, free_space_from_mesh
from .furnish import FURNISH
from .room import WALL_T, Room
from .rounding import _r
from .scene_file import write_scene_yaml

log = logging.getLogger(__name__)


def room_size(name: str, scene: dict, scene_gen: dict) -> np.ndarray:
    """Draw W, D, H from the scene's `room_size` ranges (per axis), else `scene_gen.room_size` (whose defaults are
    the schema's)."""
    gen = slschema.complete(scene_gen, "scene_gen")["room_size"]
    own = scene.get("room_size") or {}
    limits = {"x": (2.5, 30.0), "y": (2.5, 30.0), "z": (2.2, 6.0)}
    rng = make_rng("room-size", scene.get("type"), int(scene["seed"]))
    out = []
    for ax in "xyz":
        lo, hi = own.get(ax) or gen[ax]
        key = f"scenes[{name}].room_size.{ax}" if own.get(ax) else f"scene_gen.room_size.{ax}"
        if not lo <= hi:
            raise SynthlocError(f"config key {key}: range [{lo}, {hi}] is empty (need low <= high)")
        if lo < limits[ax][0] or hi > limits[ax][1]:
            raise SynthlocError(f"config key {key}: [{lo}, {hi}] m is outside {list(limits[ax])} m")
        out.append(float(rng.uniform(lo, hi)) if hi > lo else float(lo))
    return np.round(np.array(out), 3)


def build_room(room_type: str, seed: int, size, textures: bool = True) -> Room:
    """A furnished procedural room (shell, furniture, lights); deterministic in (type, seed, size, textures)."""
    room = Room(room_type, size, seed, textures)
    room.make_openings()
    room.build_shell()
    FURNISH[room_type](room)
    room.ceiling_lights()
    return room


def make_scene(
    name: str, scene: dict, scene_gen: dict, out_mesh, out_yaml, out_free, mesh_path=None, checks: dict | None = None
) -> dict:
    """Build one scene (procedural room or user mesh) and write mesh.ply, scene.yaml and free_space.png.

    `scene` is the scene's config entry (with `seed` filled in), `scene_gen` the `scene_gen` block, `checks` the
    `checks` block (a user mesh's size, before its free space is sampled); `mesh_path` the resolved path of
    `scene["mesh"]` for user meshes; keys these leave out take the schema's defaults. Nothing is written before
    every check passed. Returns the scene.yaml content.
    """
    scene = slschema.complete({"name": name, **scene}, "scenes[]")
    scene_gen = slschema.complete(scene_gen, "scene_gen")
    res = float(scene_gen["free_space_resolution"])
    z_range = tuple(scene_gen["obstacle_heights"])
    if not z_range[0] < z_range[1]:
        raise SynthlocError(f"config key scene_gen.obstacle_heights: {list(z_range)} must be increasing")
    if "mesh" in scene:
        mesh, meta, fs = _user_scene(name, scene, mesh_path, res, z_range, Checks.from_config(checks))
    else:
        mesh, meta, fs = _procedural_scene(name, scene, scene_gen, res, z_range)
    if not fs.free.any():
        raise SynthlocError(f"scene {name}: no free floor space is left for a camera path")
    meta["n_vertices"], meta["n_faces"] = int(len(mesh.vertices)), int(len(mesh.faces))
    meta["bounds"] = _r(np.asarray(mesh.bounds).tolist())
    meta["free_space"] = fs.meta(Path(out_free).name)
    log.info(
        "scene %s: %d faces, bounds %s, free area %.1f m2",
        name,
        len(mesh.faces),
        meta["bounds"],
        meta["free_space"]["free_area_m2"],
    )
    save_mesh_ply(mesh, out_mesh)
    fs.save_png(out_free)
    write_scene_yaml(out_yaml, meta)
    return meta


def _procedural_scene(name: str, scene: dict, scene_gen: dict, res: float, z_range):
    size = room_size(name, scene, scene_gen)
    room = build_room(scene["type"], int(scene["seed"]), size, bool(scene_gen["textures"]))
    V, F, C = room.geo.arrays()
    mesh = make_trimesh(V, F, C)
    boxes = [(it.lo, it.hi) for it in room.items] + room.fixtures
    fs = free_space_boxes(room.W, room.D, boxes, res, z_range)
    obstacle = {it.name: bool(it.hi[2] > z_range[0] and it.lo[2] < z_range[1]) for it in room.items}
    meta = {
        "name": name,
        "type": scene["type"],
        "source": "procedural",
        "seed": int(scene["seed"]),
        "units": "m",
        "up_axis": "z",
        "input_up_axis": "z",
        "scale": 1.0,
        "mesh_to_world": np.eye(4).tolist(),
        "textures": bool(scene_gen["textures"]),
        "floor_z": 0.0,
        "ceiling_z": _r(room.H),
        "room": {
            "x": [0.0, _r(room.W)],
            "y": [0.0, _r(room.D)],
            "z": [0.0, _r(room.H)],
            "wall_thickness": WALL_T,
            "walls": "0: y = 0, 1: x = W, 2: y = D, 3: x = 0 (u runs counter-clockwise)",
        },
        "openings": [o.to_dict() for o in room.openings],
        "furniture": [dict(it.to_dict(), obstacle=obstacle[it.name]) for it in room.items],
        "lights": room.lights,
        "light_kinds": room.light_kinds,
    }
    return mesh, meta, fs


def _user_scene(name: str, scene: dict, mesh_path, res: float, z_range, checks: Checks):
    """A user mesh in metres, z up, checked for a plausible size (`check_mesh`) before its free space is sampled."""
    import hashlib

    if mesh_path is None:
        raise SynthlocError(f"scene {name}: a mesh scene needs the mesh file path")
    scale, up = float(scene["scale"]), scene["up_axis"]
    mesh = load_mesh(mesh_path, scale=scale, up_axis=up, colour=scene.get("colour"))
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    check_mesh(V, F, checks, f"scene {name} ({mesh_path})", scale, f"scenes[{name}].scale")
    fs = free_space_from_mesh(
        mesh, res, z_range, scene.get("floor_z"), checks.free_space_max_cells, checks.free_space_max_samples
    )
    bb = fs.bbox()
    meta = {
        "name": name,
        "type": scene.get("type"),
        "source": "file",
        "mesh": str(scene["mesh"]),
        "mesh_sha256": hashlib.sha256(Path(mesh_path).read_bytes()).hexdigest(),
        "seed": int(scene["seed"]),
        "units": "m",
        "up_axis": "z",
        "input_up_axis": up,
        "scale": scale,
        "mesh_to_world": _r(mesh_to_world(scale, up).tolist()),
        "floor_z": _r(fs.floor_z),
        "ceiling_z": _r(float(mesh.bounds[1, 2])),
        "room": {"x": _r(list(bb[:, 0])), "y": _r(list(bb[:, 1])), "z": _r([fs.floor_z, float(mesh.bounds[1, 2])])},
        "openings": [],
        "furniture": [],
        "lights": [],
    }
    return mesh, meta, fs


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule make_scene: the scene `conf["scene"]` from its config entry `spec` (procedural, or the user mesh given
    as the input `mesh`): mesh.ply, scene.yaml and free_space.png."""
    make_scene(
        conf["scene"],
        dict(conf["spec"]),
        dict(conf["scene_gen"]),
        outputs.mesh,
        outputs.yaml,
        outputs.free,
        mesh_path=inputs.get("mesh"),
        checks=dict(conf["checks"]),
    )
