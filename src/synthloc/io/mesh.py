"""Mesh files: load OBJ/PLY/GLB (and what else trimesh reads) as one coloured triangle mesh; write binary PLY.

Every scene leaves `make_scene` as one PLY in metres with z up and one colour per face (face properties
`red green blue`, uint8), which is all the renderer needs. `load_mesh` flattens multi-part files (glTF scenes,
OBJ groups) into that form: scene-graph transforms applied, vertex / face / texture colours turned into face
colours, the up axis rotated onto +z and coordinates scaled to metres. `save_mesh_ply` writes it byte-identically
for identical input.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..utils import SynthlocError, atomic_write

log = logging.getLogger(__name__)

DEFAULT_COLOUR = (180, 180, 180)
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")

# Proper rotations taking each possible up axis onto +z (det +1, so handedness is kept).
_UP_ROTATIONS = {
    "z": np.eye(3),
    "-z": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),  # 180 deg about x
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # +90 deg about x: y -> z, z -> -y
    "-y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # -90 deg about x: -y -> z
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),  # -90 deg about y: x -> z
    "-x": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),  # +90 deg about y: -x -> z
}


def up_rotation(up_axis: str) -> np.ndarray:
    """The 3x3 rotation that maps the file's `up_axis` onto +z."""
    try:
        return _UP_ROTATIONS[up_axis].copy()
    except KeyError:
        raise SynthlocError(f"up_axis {up_axis!r}: expected one of {', '.join(UP_AXES)}") from None


def mesh_to_world(scale: float = 1.0, up_axis: str = "z") -> np.ndarray:
    """4x4 similarity transform from a file's coordinates to synthloc's (metres, z up): scale * rotation."""
    T = np.eye(4)
    T[:3, :3] = float(scale) * up_rotation(up_axis)
    return T


def load_mesh(path: str | Path, scale: float = 1.0, up_axis: str = "z", colour=None):
    """Load a mesh file as one `trimesh.Trimesh` in metres with z up and per-face colours (RGBA uint8).

    - Multi-part files are flattened with their scene-graph transforms.
    - Colours: face colours, else vertex colours (averaged per face), else texture colours sampled at each
      face's mean UV (times the material's base colour), else the material's colour; parts with none get
      `colour` (RGB 0-255) or a neutral grey.
    - `up_axis` (x, y, z, -x, -y, -z) is rotated onto +z, then coordinates are multiplied by `scale`.
    - Degenerate (zero-area) faces are dropped. Raises SynthlocError for a missing or unreadable file, a file
      without faces, or NaN / infinite vertices, naming the file.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise SynthlocError(f"{path}: mesh file not found")
    if not (np.isfinite(scale) and scale > 0):
        raise SynthlocError(f"{path}: mesh scale must be a positive number, got {scale!r}")
    R = up_rotation(up_axis)
    fallback = _fallback_colour(path, colour)
    try:
        loaded = trimesh.load(str(path), process=False, maintain_order=True)
    except Exception as e:  # trimesh raises many kinds (ValueError, KeyError, struct.error, ...)
        raise SynthlocError(f"{path}: cannot read mesh ({type(e).__name__}: {e})") from None
    parts = _parts(loaded, path)
    V, F, C = [], [], []
    offset = 0
    for verts, faces, cols in (_part_arrays(g, T, fallback) for g, T in parts):
        V.append(verts)
        F.append(faces + offset)
        C.append(cols)
        offset += len(verts)
    if not F or sum(len(f) for f in F) == 0:
        raise SynthlocError(f"{path}: the mesh has no faces (a point cloud or an empty file?)")
    verts = np.concatenate(V).astype(np.float64)
    faces = np.concatenate(F).astype(np.int64)
    cols = np.concatenate(C).astype(np.uint8)
    if not np.isfinite(verts).all():
        n = int((~np.isfinite(verts).all(axis=1)).sum())
        raise SynthlocError(f"{path}: {n} vertices are NaN or infinite")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise SynthlocError(f"{path}: face indices out of range (0..{len(verts) - 1})")
    verts = (verts @ R.T) * float(scale)
    return _clean(verts, faces, cols, path)


def _fallback_colour(path: Path, colour) -> np.ndarray:
    if colour is None:
        colour = DEFAULT_COLOUR
    c = np.asarray(colour)
    if c.shape != (3,) or np.any(c < 0) or np.any(c > 255):
        raise SynthlocError(f"{path}: colour must be three integers 0-255, got {colour!r}")
    return np.append(c.astype(np.uint8), 255).astype(np.uint8)


def _parts(loaded, path: Path) -> list:
    """(geometry, 4x4 transform) for every triangle mesh in what trimesh loaded, in the file's node order."""
    import trimesh

    if isinstance(loaded, trimesh.Trimesh):
        return [(loaded, np.eye(4))]
    if isinstance(loaded, trimesh.Scene):
        out = []
        for node in loaded.graph.nodes_geometry:
            T, name = loaded.graph[node]
            g = loaded.geometry.get(name)
            if isinstance(g, trimesh.Trimesh) and len(g.faces):
                out.append((g, np.asarray(T, dtype=np.float64)))
        return out
    raise SynthlocError(f"{path}: the file holds no triangle mesh ({type(loaded).__name__}; a point cloud?)")


def _part_arrays(g, T: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (transformed), faces and per-face RGBA colours of one part."""
    v = np.asarray(g.vertices, dtype=np.float64)
    v = v @ T[:3, :3].T + T[:3, 3]
    f = np.asarray(g.faces, dtype=np.int64)
    return v, f, _face_colours(g, fallback)


def _face_colours(g, fallback: np.ndarray) -> np.ndarray:
    """Per-face RGBA colours of a trimesh part from whatever colour information it carries."""
    n = len(g.faces)
    vis = g.visual
    kind = getattr(vis, "kind", None)
    if kind == "face":
        return np.asarray(vis.face_colors, dtype=np.uint8)[:, :4]
    if kind == "vertex":
        vc = np.asarray(vis.vertex_colors, dtype=np.float64)[:, :4]
        return np.round(vc[np.asarray(g.faces)].mean(axis=1)).astype(np.uint8)
    if kind == "texture":
        return _texture_face_colours(g, fallback)
    return np.tile(fallback, (n, 1))


def _texture_face_colours(g, fallback: np.ndarray) -> np.ndarray:
    """Texture colour at each face's mean UV (nearest texel, wrapped), times the material's base colour."""
    n = len(g.faces)
    mat = getattr(g.visual, "material", None)
    main = getattr(mat, "main_color", None) if mat is not None else None
    base = fallback.astype(np.float64) if main is None else np.asarray(main, dtype=np.float64)[:4]
    image = getattr(mat, "image", None) if mat is not None else None
    uv = getattr(g.visual, "uv", None)
    if image is None or uv is None or len(uv) != len(g.vertices):
        return np.tile(np.round(base).astype(np.uint8), (n, 1))
    img = np.asarray(image.convert("RGBA"), dtype=np.float64)
    h, w = img.shape[:2]
    fuv = np.asarray(uv, dtype=np.float64)[np.asarray(g.faces)].mean(axis=1)
    fuv = fuv - np.floor(fuv)  # wrap (GL_REPEAT)
    px = np.clip((fuv[:, 0] * w).astype(np.int64), 0, w - 1)
    py = np.clip(((1.0 - fuv[:, 1]) * h).astype(np.int64), 0, h - 1)
    tex = img[py, px]
    factor = getattr(mat, "baseColorFactor", None)
    if factor is not None:  # PBR: texture times base colour factor
        tex = tex * np.asarray(factor, dtype=np.float64)[:4] / 255.0
    return np.clip(np.round(tex), 0, 255).astype(np.uint8)


def _clean(verts: np.ndarray, faces: np.ndarray, cols: np.ndarray, path: Path):
    """Drop zero-area faces and unreferenced vertices; build the Trimesh without trimesh's reordering."""
    tri = verts[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area2 > 1e-14 * max(1.0, float(np.abs(verts).max()) ** 2)
    if not keep.any():
        raise SynthlocError(f"{path}: every face of the mesh has zero area")
    if not keep.all():
        log.info("%s: dropped %d zero-area faces", path, int((~keep).sum()))
    faces, cols = faces[keep], cols[keep]
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return make_trimesh(verts[used], remap[faces], cols)


def make_trimesh(verts: np.ndarray, faces: np.ndarray, face_colours: np.ndarray):
    """A `trimesh.Trimesh` with these arrays exactly (no merging or reordering) and per-face colours."""
    import trimesh

    fc = np.asarray(face_colours, dtype=np.uint8)
    if fc.shape[1] == 3:
        fc = np.concatenate([fc, np.full((len(fc), 1), 255, np.uint8)], axis=1)
    return trimesh.Trimesh(
        vertices=np.asarray(verts, dtype=np.float64),
        faces=np.asarray(faces, dtype=np.int64),
        face_colors=fc,
        process=False,
        validate=False,
    )


def ply_bytes(verts: np.ndarray, faces: np.ndarray, face_colours: np.ndarray) -> bytes:
    """Binary little-endian PLY: float32 x y z per vertex; per face a uchar-counted int list and red green blue."""
    verts = np.asarray(verts, dtype="<f4")
    faces = np.asarray(faces)
    fc = np.asarray(face_colours, dtype=np.uint8)[:, :3]
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment synthloc scene mesh (metres, z up)\n"
        f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,)), ("r", "u1"), ("g", "u1"), ("b", "u1")])
    rec["n"] = 3
    rec["v"] = faces
    rec["r"], rec["g"], rec["b"] = fc[:, 0], fc[:, 1], fc[:, 2]
    return header.encode("ascii") + np.ascontiguousarray(verts).tobytes() + rec.tobytes()


def save_mesh_ply(mesh, path: str | Path) -> None:
    """Write a Trimesh (vertices, faces, face colours) as binary PLY, atomically and byte-reproducibly."""
    verts = np.asarray(mesh.vertices)
    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        raise ValueError("save_mesh_ply: the mesh has no faces")
    if not np.isfinite(verts).all():
        raise ValueError("save_mesh_ply: NaN or infinite vertices")
    fc = np.asarray(mesh.visual.face_colors, dtype=np.uint8)
    data = ply_bytes(verts, faces, fc)
    with atomic_write(path, "wb") as fh:
        fh.write(data)
