"""Scenes: procedural rooms (bathroom, living room, office) and user meshes, with the free space for planning.

`make_scene` writes, per scene, `mesh.ply` (metres, z up, floor at z = 0 for procedural rooms, per-face colours),
`scene.yaml` (type, seed, source, bounds, room, furniture, lights, free-space metadata) and `free_space.png`
(the occupancy grid the trajectory planner keeps its clearance against).

Procedural rooms (Sizikova et al. 2016 use SceneNet's; SceneNet cannot be redistributed) are built from boxes,
cylinders and spheres: a shell of random size with a door (frame, closed leaf) and window openings (frame,
mullion, sill; the window is open, so depth there has no return, as with a real sensor looking outside),
skirting boards, floor and ceiling; then furniture placed against walls or in the open, each item's 3D bounding
box disjoint from the others', from the door's swing zone and from windows (for items taller than the sill).
Appearance: one colour per part, drawn from per-type palettes, and (scene_gen.textures) procedural albedo
(wood planks, tiles, stripes, value noise, "paintings") baked into the face colours of subdivided panels.
Everything is a function of (room type, seed, size ranges): rerunning gives the same bytes.

Free space (one format for procedural and user scenes): a boolean grid, row i / column j covering
y in [y0 + i r, y0 + (i+1) r), x in [x0 + j r, x0 + (j+1) r), True where the camera's carrier may be: inside
the room and clear of everything between `z_range` above the floor. Procedural rooms rasterise the room's
inner rectangle and the furniture boxes exactly (a cell is blocked when any part of an obstacle overlaps it);
user meshes rasterise samples of their triangles (see `free_space_from_mesh`).

Modules, each importing only modules listed above it (in brackets), so the package has no import cycle:

    palette      colours the parts are drawn from
    albedo       procedural albedo patterns                     (palette)
    shapes       Geo: triangles with face colours; rot          (albedo)
    furniture    Kit and the furniture builders                 (palette, albedo, shapes)
    rounding     floats rounded for stable scene.yaml text
    room         Room: shell, openings, placement               (palette, shapes, furniture, rounding)
    furnish      what each room type holds: FURNISH             (palette, shapes, furniture, room)
    free_space   FreeSpace and its rasterisers                  (rounding)
    scene_file   write_scene_yaml, read_scene                   (free_space)
    make         room_size, build_room, make_scene: the stage   (room, furnish, rounding, free_space, scene_file)

Every name the single module `scenes.py` had (but its logger) stays reachable as `scenes.X`. They are
resolved lazily (PEP 562 `__getattr__`): the first access imports the module that defines the name. So
`import synthloc.scenes.free_space` or `synthloc.scenes.scene_file` (what the trajectory planner uses) does
not load the room generator.
"""

from __future__ import annotations

import importlib

# the module (in this package) that defines each name
_MODULES = {
    "palette": (
        "WOODS",
        "FABRICS",
        "PAINTS",
        "ACCENTS",
        "TILES",
        "CARPETS",
        "BOOKS",
        "METAL",
        "DARK",
        "WHITE",
        "CERAMIC",
        "SCREEN",
        "LEAF",
        "POT",
    ),
    "albedo": ("_hash01", "Pattern", "_in_plane", "pattern_colours"),
    "shapes": (
        "MAX_QUADS_PER_BOX",
        "_BOX_CORNERS",
        "_BOX_FACES",
        "_unit_cylinder",
        "_unit_sphere",
        "grid_box",
        "_lattice",
        "Geo",
        "rot",
    ),
    "furniture": (
        "Kit",
        "_legs",
        "sofa",
        "table",
        "_table_objects",
        "cabinet",
        "tv_unit",
        "bookshelf",
        "lamp",
        "plant",
        "rug",
        "picture",
        "radiator",
        "desk",
        "office_chair",
        "chair",
        "filing_cabinet",
        "whiteboard",
        "bathtub",
        "toilet",
        "vanity",
        "mirror",
        "shower",
        "wall_shelf",
        "basket",
    ),
    "room": (
        "ROOM_TYPES",
        "WALL_T",
        "GAP",
        "WALL_OFF",
        "DOOR_W",
        "DOOR_H",
        "SKIRT_H",
        "SKIRT_D",
        "Item",
        "Opening",
        "_overlap",
        "Room",
    ),
    "furnish": (
        "_pictures",
        "_plants",
        "_radiators",
        "_chairs_around",
        "furnish_living_room",
        "furnish_office",
        "furnish_bathroom",
        "_chain",
        "FURNISH",
    ),
    "rounding": ("_r",),
    "free_space": ("FreeSpace", "free_space_boxes", "estimate_floor_z", "surface_samples", "free_space_from_mesh"),
    "scene_file": ("write_scene_yaml", "read_scene"),
    "make": ("room_size", "build_room", "make_scene", "_procedural_scene", "_user_scene"),
}
_MODULE_OF = {name: module for module, names in _MODULES.items() for name in names}

__all__ = sorted(name for name in _MODULE_OF if not name.startswith("_"))


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later accesses are plain attribute look-ups
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))
