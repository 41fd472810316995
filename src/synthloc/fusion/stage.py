"""The fusion stage: a scene fused from a real RGB-D sequence (TSDF), and its held-out frames as a TUM folder.

`fuse_scene` reads a dataset sequence (any format `io.datasets` reads; the default config's is 7-Scenes
redkitchen), splits its frames by their number k (a 7-Scenes file's frame number, else the index in the
sequence): k = offset (mod every) are fused, k = test_offset (mod every) are held out for testing, the rest are
not used. It then

- turns the dataset's world z-up: the rotation that maps the dataset's gravity onto -z (`gravity_rotation`),
  then a shift that puts the fused floor at z = 0, as in the synthetic rooms (`mesh_to_world` of scene.yaml,
  the 4x4 map from the dataset's world to the scene's);
- integrates the fused frames into a TSDF (`tsdf.TSDFVolume`) and extracts its mesh (marching cubes);
- derives the free space the trajectory planner keeps to from the TSDF's observed-free voxels and the mesh: a
  fused scan is no closed room, so a cell is free only where every voxel of its column within the camera height
  band (`camera_heights`, default the fused frames' own camera heights) was seen in front of a surface by some
  frame, and no mesh surface crosses that band (`free_space_from_tsdf`);
- writes the scene as every scene is written (`results/scenes/{scene}/mesh.ply`, `scene.yaml` listing the fused
  and held-out frames, `free_space.png`), the voxel states (`observed.npy`: 0 unobserved, 1 observed free,
  2 observed behind a surface) and the held-out frames as a TUM folder whose poses are in the scene's z-up frame
  (`io.datasets.import_sequence`), so that renders of the fused mesh at those poses match their real depth.
"""

from __future__ import annotations

import copy
import logging
import re
import time
from pathlib import Path

import numpy as np

from ..io.sevenscenes import gravity_rotation
from ..scenes.free_space import FreeSpace, estimate_floor_z, surface_samples
from ..scenes.rounding import _r
from ..utils import SynthlocError, atomic_path
from .tsdf import TSDFVolume

log = logging.getLogger(__name__)

UNOBSERVED, FREE, BEHIND = 0, 1, 2  # voxel states in observed.npy
SCENE_COLOUR = (180, 180, 180)  # 7-Scenes colour is not registered to depth: the fused mesh is one grey


# -- frames ----------------------------------------------------------------------------------------------------------
def frame_numbers(seq) -> np.ndarray:
    """Each frame's number k: the trailing digits of the reader's frame id (7-Scenes `seq-01/frame-000020` -> 20)
    when every frame has one, else its index in the sequence."""
    ids = seq.meta.get("frames")
    if ids is not None and len(ids) == len(seq):
        found = [re.search(r"(\d+)$", str(f)) for f in ids]
        if all(found):
            return np.array([int(m.group(1)) for m in found], dtype=np.int64)
    return np.arange(len(seq), dtype=np.int64)


def split_frames(numbers: np.ndarray, every: int, offset: int, test_offset: int) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the fused frames, indices of the held-out test frames): k = offset and k = test_offset
    (mod every). The two sets are disjoint by construction; the same residue for both is an error."""
    if every < 1 or not (0 <= offset < every) or not (0 <= test_offset < every):
        raise SynthlocError(
            f"fusion: offset ({offset}) and test_offset ({test_offset}) must lie in [0, every = {every})"
        )
    if offset == test_offset:
        raise SynthlocError(f"fusion: offset and test_offset are both {offset}: the test frames would be fused")
    k = np.asarray(numbers, dtype=np.int64)
    return np.flatnonzero(k % every == offset), np.flatnonzero(k % every == test_offset)


def frame_ids(seq, idx: np.ndarray) -> list[str]:
    """The reader's id of each selected frame (the 7-Scenes `seq-01/frame-000020`), else `index N`."""
    ids = seq.meta.get("frames")
    if ids is not None and len(ids) == len(seq):
        return [str(ids[i]) for i in idx]
    return [f"index {int(i)}" for i in idx]


def select(seq, idx: np.ndarray, poses: np.ndarray, gravity) -> object:
    """A copy of the sequence holding only frames `idx`, with new poses (N, 4, 4) and gravity."""
    sub = copy.copy(seq)
    sub.timestamps = seq.timestamps[idx]
    sub.rgb_paths = [seq.rgb_paths[i] for i in idx]
    sub.depth_paths = [seq.depth_paths[i] for i in idx]
    sub.poses = np.asarray(poses, dtype=np.float64)
    sub.gravity = None if gravity is None else np.asarray(gravity, dtype=np.float64)
    sub.meta = dict(seq.meta, frames=frame_ids(seq, idx))
    return sub


# -- geometry --------------------------------------------------------------------------------------------------------
def backprojected_bounds(depths, K, poses, depth_range, step: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) around every `step`-th pixel's 3D point with depth in range, and the camera centres."""
    v, u = np.mgrid[0 : K.height : step, 0 : K.width : step]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], axis=-1)
    lo, hi = poses[:, :3, 3].min(axis=0), poses[:, :3, 3].max(axis=0)
    for d, T in zip(depths, poses):
        z = d[::step, ::step].astype(np.float64)
        ok = (z >= depth_range[0]) & (z <= depth_range[1])
        if ok.any():
            p = (rays[ok] * z[ok][:, None]) @ T[:3, :3].T + T[:3, 3]
            lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
    return lo, hi


def voxel_states(vol: TSDFVolume) -> np.ndarray:
    """uint8 per voxel: 0 unobserved, 1 observed in front of the surface (free), 2 observed behind it."""
    seen = vol.weight > 0
    return np.where(seen, np.where(vol.tsdf > 0, FREE, BEHIND), UNOBSERVED).astype(np.uint8)


def free_space_from_tsdf(
    states: np.ndarray,
    origin: np.ndarray,
    voxel: float,
    verts,
    faces,
    floor_z: float,
    heights,
    z_range,
    cameras_xy: np.ndarray | None = None,
    free_radius: float = 0.0,
) -> FreeSpace:
    """The planning grid of a fused scene, one cell a voxel column (cell (i, j) = voxels (j, i, :)).

    A cell is free when every voxel whose height cell meets [floor_z + heights[0], floor_z + heights[1]] is
    observed free and no mesh surface sample falls in the column within those heights; the largest connected free
    region is kept. So a camera anywhere in a free cell at a height within `heights` sits in space some frame saw
    empty: never inside unobserved space, behind a surface or in a wall. `z_range` is only recorded.

    `cameras_xy` (N, 2), the fused frames' camera centres, with `free_radius` > 0: cells whose centre lies within
    free_radius of one are free too (a handheld camera was there, but it rarely looked back at where it was held,
    so the TSDF leaves that space unobserved); mesh surfaces in the height band still block them.
    Only the fused frames' centres may be passed: a held-out (test) camera's place must not become training space.
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    zc = origin[2] + voxel * np.arange(states.shape[2]) - floor_z
    band = (zc + voxel / 2 >= heights[0]) & (zc - voxel / 2 <= heights[1])
    if not band.any():
        raise SynthlocError(f"fusion: the camera heights {list(heights)} m lie outside the fused volume")
    free = (states[:, :, band] == FREE).all(axis=2).T  # (ny, nx)
    lo = np.asarray(origin[:2], np.float64) - voxel / 2
    if cameras_xy is not None and len(cameras_xy) and free_radius > 0:
        jj, ii = np.meshgrid(np.arange(free.shape[1]), np.arange(free.shape[0]))
        centres = lo + (np.stack([jj.ravel(), ii.ravel()], axis=1) + 0.5) * voxel
        dist = cKDTree(np.asarray(cameras_xy, np.float64)[:, :2]).query(centres)[0].reshape(free.shape)
        free |= dist <= free_radius
    for pts in surface_samples(np.asarray(verts, np.float64), np.asarray(faces), voxel / 2):
        h = pts[:, 2] - floor_z
        c = np.floor((pts[(h >= heights[0]) & (h <= heights[1]), :2] - lo) / voxel).astype(np.int64)
        ok = (c >= 0).all(axis=1) & (c[:, 0] < free.shape[1]) & (c[:, 1] < free.shape[0])
        free[c[ok, 1], c[ok, 0]] = False
    lab, n = ndimage.label(free)
    if n == 0:
        raise SynthlocError(
            f"fusion: no voxel column is observed free at every camera height {list(heights)} m above the floor; "
            "fuse more frames or narrow camera_heights"
        )
    sizes = np.bincount(lab.ravel())[1:]
    free = lab == 1 + int(np.argmax(sizes))
    return FreeSpace(free, lo, float(voxel), float(floor_z), tuple(float(z) for z in z_range))


def camera_height_band(heights: np.ndarray) -> list[float]:
    """The fused frames' camera heights above the floor, [min, max] rounded inwards to the centimetre."""
    lo, hi = float(np.min(heights)), float(np.max(heights))
    lo, hi = np.ceil(lo * 100 - 1e-6) / 100, np.floor(hi * 100 + 1e-6) / 100
    return [float(lo), float(max(hi, lo))]


# -- the stage -------------------------------------------------------------------------------------------------------
def check_volume(lo, hi, voxel: float, max_voxels: int, where: str) -> None:
    """Raise before the TSDF is allocated when the box [lo, hi] holds more than `max_voxels` voxels
    (checks.fusion_max_voxels): poses in millimetres, or a whole building at 1 cm, would not fit in memory."""
    n = int(np.prod(np.ceil((np.asarray(hi, np.float64) - lo) / voxel) + 1))
    if n > max_voxels:
        size = " x ".join(f"{x:,.1f}" for x in np.asarray(hi) - np.asarray(lo))
        raise SynthlocError(
            f"{where}: the fused frames span {size} m, {n:,} voxels of {voxel:g} m, more than "
            f"checks.fusion_max_voxels ({max_voxels:,}): are the poses in metres? Else raise voxel or narrow "
            f"depth_range"
        )


def fuse_frames(seq, idx, T_wc, settings: dict, max_voxels: int | None = None, where: str = "fusion") -> tuple:
    """Integrate frames `idx` of `seq` seen from poses T_wc (N, 4, 4, the aligned frame) into a new volume
    (TSDFVolume, timings); a volume of more than `max_voxels` voxels is an error before anything is allocated."""
    K = seq.intrinsics
    rng = tuple(float(x) for x in settings["depth_range"])
    t0 = time.perf_counter()
    depths = [seq.depth(int(i)) for i in idx]
    t_read = time.perf_counter() - t0
    lo, hi = backprojected_bounds(depths, K, T_wc, rng)
    pad = float(settings["truncation"]) + float(settings["voxel"])
    if max_voxels is not None:
        check_volume(lo - pad, hi + pad, float(settings["voxel"]), max_voxels, where)
    vol = TSDFVolume.empty(lo - pad, hi + pad, float(settings["voxel"]), float(settings["truncation"]))
    log.info(
        "TSDF %s voxels of %.3f m (%.1f M), truncation %.3f m, depth %s m",
        "x".join(map(str, vol.shape)),
        vol.voxel,
        np.prod(vol.shape) / 1e6,
        vol.truncation,
        list(rng),
    )
    t1 = time.perf_counter()
    for n, (d, T) in enumerate(zip(depths, T_wc), 1):
        vol.integrate(d, K, T, rng)
        if n % 10 == 0 or n == len(depths):
            log.info("integrated %d/%d frames (%.1f s)", n, len(depths), time.perf_counter() - t1)
    return vol, {"read_s": t_read, "integrate_s": time.perf_counter() - t1}


def fuse_scene(
    name: str,
    entry: dict,
    source: str | Path,
    out_mesh,
    out_yaml,
    out_free,
    out_observed,
    out_test,
    z_range=(0.2, 2.0),
    seed: int = 0,
    checks: dict | None = None,
) -> dict:
    """Fuse the config `fusion:` entry `entry` (schema defaults filled in) read from `source`; write the scene
    (mesh.ply, scene.yaml, free_space.png), the voxel states (observed.npy) and the held-out TUM folder.

    Returns the scene.yaml content. `z_range` (scene_gen.obstacle_heights) is recorded in the free-space block
    like every scene's; `seed` is the scene's seed (recorded; fusion draws nothing at random); `checks` the config's
    `checks` block (the TSDF's size, `fusion_max_voxels`).
    """
    from .. import schema as slschema
    from ..io.checks import Checks
    from ..io.datasets import import_sequence, read_dataset
    from ..io.mesh import make_trimesh, save_mesh_ply
    from ..scenes.scene_file import write_scene_yaml

    e = slschema.complete(entry, "fusion[]")
    where = f"fusion entry {name}"
    t_start = time.perf_counter()
    try:
        seq = read_dataset(e["format"], source, **(e.get("reader") or {}))
    except SynthlocError as err:
        raise SynthlocError(f"{where}: {err}") from None
    if seq.gravity is None:
        raise SynthlocError(
            f"{where}: the dataset at {source} has no gravity direction; give one with reader: {{gravity: [x, y, z]}}"
        )
    fuse_idx, test_idx = split_frames(frame_numbers(seq), int(e["every"]), int(e["offset"]), int(e["test_offset"]))
    if len(fuse_idx) < 2:
        raise SynthlocError(f"{where}: only {len(fuse_idx)} frames have k = {e['offset']} (mod {e['every']})")
    if len(test_idx) == 0:
        raise SynthlocError(f"{where}: no frame has k = {e['test_offset']} (mod {e['every']}) to hold out")
    log.info("%s: %d frames read; fusing %d, holding out %d", where, len(seq), len(fuse_idx), len(test_idx))

    R = gravity_rotation(seq.gravity)
    A = np.eye(4)
    A[:3, :3] = R
    max_voxels = Checks.from_config(checks).fusion_max_voxels
    vol, timing = fuse_frames(seq, fuse_idx, A @ seq.poses[fuse_idx], e, max_voxels, where)
    t_mesh = time.perf_counter()
    verts, faces = vol.extract_mesh(int(e["min_component_faces"]))
    floor = round(estimate_floor_z(verts, faces), 4)
    A[2, 3] = -floor  # the fused floor at z = 0
    verts = verts - [0.0, 0.0, floor]
    vol.origin = vol.origin - [0.0, 0.0, floor]
    timing["mesh_s"] = time.perf_counter() - t_mesh

    T_fuse = A @ seq.poses[fuse_idx]
    heights = e["camera_heights"] or camera_height_band(T_fuse[:, 2, 3])
    if not heights[0] <= heights[1]:
        raise SynthlocError(f"config key fusion[{name}].camera_heights: {heights} is not increasing")
    states = voxel_states(vol)
    fs = free_space_from_tsdf(
        states,
        vol.origin,
        vol.voxel,
        verts,
        faces,
        0.0,
        heights,
        z_range,
        cameras_xy=T_fuse[:, :2, 3],  # the fused frames only: never a held-out camera
        free_radius=float(e["free_radius_at_cameras"]),
    )
    mesh = make_trimesh(verts, faces, np.tile(np.array([*SCENE_COLOUR, 255], np.uint8), (len(faces), 1)))

    ids_fused, ids_test = frame_ids(seq, fuse_idx), frame_ids(seq, test_idx)
    outs = {"free": out_free, "observed": out_observed, "test": out_test}
    meta = _scene_meta(name, e, seed, A, mesh, fs, heights, vol, (ids_fused, ids_test), outs)
    save_mesh_ply(mesh, out_mesh)
    fs.save_png(out_free)
    with atomic_path(out_observed) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, states)
    write_scene_yaml(out_yaml, meta)

    gravity = np.array([0.0, 0.0, -1.0])  # R maps the dataset's gravity onto -z exactly, up to rounding
    test = select(seq, test_idx, A @ seq.poses[test_idx], gravity)
    import_sequence(
        test,
        out_test,
        1,
        source=str(e["path"]),
        format=e["format"],
        notes=[
            f"held-out frames of the fused scene {name} (k = {e['test_offset']} mod {e['every']}; none was fused)",
            f"poses in the fused scene's z-up frame: the dataset's camera-to-world poses times scene.yaml's "
            f"mesh_to_world {_r(A.tolist())}",
        ],
        source_root=str(Path(source).resolve()),
        where=where,
    )
    log.info(
        "%s: %d faces, floor at %.4f m in the gravity-aligned frame, free area %.2f m2 at camera heights %s m; "
        "read %.1f s, integrate %.1f s, mesh %.1f s, total %.1f s",
        where,
        len(faces),
        floor,
        meta["free_space"]["free_area_m2"],
        heights,
        timing["read_s"],
        timing["integrate_s"],
        timing["mesh_s"],
        time.perf_counter() - t_start,
    )
    return meta


def _scene_meta(name, e, seed, A, mesh, fs, heights, vol, frames, outs) -> dict:
    """scene.yaml of a fused scene: the keys every scene has, the camera heights and the fusion record."""
    bb = fs.bbox()
    bounds = np.asarray(mesh.bounds)
    ids_fused, ids_test = frames
    return {
        "name": name,
        "type": "fused",
        "source": "fusion",
        "dataset": {"format": e["format"], "path": str(e["path"]), "reader": e.get("reader") or {}},
        "seed": int(seed),
        "units": "m",
        "up_axis": "z",
        "input_up_axis": "gravity",
        "scale": 1.0,
        "mesh_to_world": _r(A.tolist(), 9),
        "floor_z": 0.0,
        "ceiling_z": _r(float(bounds[1, 2])),
        "room": {"x": _r(list(bb[:, 0])), "y": _r(list(bb[:, 1])), "z": [0.0, _r(float(bounds[1, 2]))]},
        "openings": [],
        "furniture": [],
        "lights": [],
        "camera_heights": _r([float(h) for h in heights]),
        "fusion": {
            "voxel": float(e["voxel"]),
            "truncation": float(e["truncation"]),
            "depth_range": [float(x) for x in e["depth_range"]],
            "every": int(e["every"]),
            "offset": int(e["offset"]),
            "test_offset": int(e["test_offset"]),
            "min_component_faces": int(e["min_component_faces"]),
            "free_radius_at_cameras": float(e["free_radius_at_cameras"]),
            "gravity_alignment": "mesh_to_world maps the dataset's world to this scene's: R g = -z, floor at z = 0",
            "n_fused": len(ids_fused),
            "n_held_out": len(ids_test),
            "fused_frames": ids_fused,
            "held_out_frames": ids_test,
            "held_out_folder": str(outs["test"]),
            "observed": {
                "file": Path(outs["observed"]).name,
                "origin": _r(list(vol.origin), 6),
                "voxel": float(vol.voxel),
                "shape": [int(n) for n in vol.shape],
                "states": "uint8 array [x, y, z], voxel centre origin + voxel * (i, j, k): "
                "0 unobserved, 1 observed free, 2 observed behind a surface",
            },
        },
        "n_vertices": int(len(mesh.vertices)),
        "n_faces": int(len(mesh.faces)),
        "bounds": _r(bounds.tolist()),
        "free_space": fs.meta(Path(outs["free"]).name),
    }


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule fuse_scene: the `fusion:` entry `entry` fused from its sequence `source` into the scene `conf["scene"]`
    (the scene files, observed.npy and the held-out TUM folder `test`)."""
    fuse_scene(
        conf["scene"],
        dict(conf["entry"]),
        inputs.source,
        outputs.mesh,
        outputs.yaml,
        outputs.free,
        outputs.observed,
        outputs.test,
        z_range=tuple(conf["z_range"]),
        seed=int(conf["seed"]),
        checks=dict(conf["checks"]),
    )
