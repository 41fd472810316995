"""TUM RGB-D sequence folders: the one reader every stage uses, and the writer of their file lists.

A TUM folder holds `rgb.txt`, `depth.txt` (rows `timestamp filename`, comments with `#`), `groundtruth.txt`
(rows `timestamp tx ty tz qx qy qz qw`, camera-to-world), optionally `associations.txt` (rows
`t_rgb rgb/.. t_depth depth/..`, as TUM's associate.py writes them), `camera.yaml` and `gravity.txt`.
Synthetic renders and imported real datasets share this layout, so overlap, shards, descriptors and PoseNet read
every sequence through `read_sequence`.

Association follows TUM's associate.py: candidate pairs closer than the tolerance, accepted greedily from the
closest, each entry used at most once. Depth frames are the reference (a frame's timestamp is its depth
timestamp); frames whose files are missing, or that find no pose (or no colour image when the folder lists
colour images), are dropped and counted in `Sequence.dropped` and `Sequence.meta["dropped_by"]`.

This is the folder *layout*, whoever wrote the folder (the renderer, `datasets.import_sequence`, or TUM itself).
Reading a sequence downloaded from the TUM RGB-D benchmark, with its fr1/fr2/fr3 Kinect cameras and lens
distortion, is `tum_rgbd`'s job (a dataset reader like `icl` or `sun3d`), built on this module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import TUM_DEPTH_SCALE, Intrinsics, read_camera_yaml
from ..utils import SynthlocError, atomic_write
from .sequence import Sequence

TOLERANCE = 0.02
ASSOCIATION_FILES = ("associations.txt", "associate.txt")


# -- file lists -----------------------------------------------------------------------------------------------
def read_list(path: str | Path) -> tuple[np.ndarray, list[str]]:
    """Rows `timestamp filename [...]` of a TUM list file, sorted by timestamp (stable); comments skipped.

    Two rows with one timestamp are an error naming both lines: association would keep one and drop the other
    as unmatched ("no rgb"), which names neither the file nor the cause."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read file list ({e})") from None
    stamps, names, rows = [], [], []
    for k, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) < 2:
            raise SynthlocError(f"{path}:{k}: expected 'timestamp filename', got {s!r}")
        try:
            stamps.append(float(parts[0]))
        except ValueError:
            raise SynthlocError(f"{path}:{k}: timestamp {parts[0]!r} is not a number") from None
        names.append(parts[1])
        rows.append(k)
    t = np.asarray(stamps, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise SynthlocError(f"{path}: non-finite timestamps")
    order = np.argsort(t, kind="stable")
    same = np.flatnonzero(t[order][1:] == t[order][:-1])
    if same.size:
        a, b = sorted((rows[order[same[0]]], rows[order[same[0] + 1]]))
        raise SynthlocError(
            f"{path}:{b}: timestamp {stamps[order[same[0]]]:.6f} repeats line {a}'s ({same.size} repeated in all): "
            f"each frame needs its own timestamp"
        )
    return t[order], [names[i] for i in order]


def read_associations(path: str | Path) -> tuple[np.ndarray, list[str], np.ndarray, list[str]]:
    """Rows `t_rgb rgb_file t_depth depth_file` of an associations file -> (t_rgb, rgb, t_depth, depth)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read associations ({e})") from None
    rows = []
    for k, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) < 4:
            raise SynthlocError(f"{path}:{k}: expected 't_rgb rgb_file t_depth depth_file', got {s!r}")
        try:
            rows.append((float(parts[0]), parts[1], float(parts[2]), parts[3]))
        except ValueError:
            raise SynthlocError(f"{path}:{k}: timestamps must be numbers, got {s!r}") from None
    rows.sort(key=lambda r: r[2])
    return (
        np.array([r[0] for r in rows], dtype=np.float64),
        [r[1] for r in rows],
        np.array([r[2] for r in rows], dtype=np.float64),
        [r[3] for r in rows],
    )


def associate(t_a: np.ndarray, t_b: np.ndarray, tolerance: float = TOLERANCE) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one timestamp matching as TUM's associate.py does it, vectorised.

    Candidate pairs (a, b) with |t_a - t_b| < tolerance are accepted greedily in order of increasing difference
    (ties: lower a, then lower b), skipping entries already used. The greedy result equals repeatedly accepting
    every "locally dominant" candidate (the best one left for both of its entries), which is what is computed,
    a handful of vectorised rounds instead of a Python loop over candidates. Returns index arrays (ia, ib),
    sorted by ia.
    """
    t_a = np.asarray(t_a, dtype=np.float64)
    t_b = np.asarray(t_b, dtype=np.float64)
    if len(t_a) == 0 or len(t_b) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ob = np.argsort(t_b, kind="stable")
    sb = t_b[ob]
    lo = np.searchsorted(sb, t_a - tolerance, side="left")
    hi = np.searchsorted(sb, t_a + tolerance, side="right")
    n = hi - lo
    ia = np.repeat(np.arange(len(t_a)), n)
    offs = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    ib = ob[np.repeat(lo, n) + offs]
    diff = np.abs(t_a[ia] - t_b[ib])
    keep = diff < tolerance
    ia, ib, diff = ia[keep], ib[keep], diff[keep]
    rank = np.empty(len(ia), dtype=np.int64)
    rank[np.lexsort((ib, ia, diff))] = np.arange(len(ia))
    used_a = np.zeros(len(t_a), dtype=bool)
    used_b = np.zeros(len(t_b), dtype=bool)
    alive = np.ones(len(ia), dtype=bool)
    big = np.iinfo(np.int64).max
    acc = []
    while alive.any():
        best_a = np.full(len(t_a), big)
        best_b = np.full(len(t_b), big)
        np.minimum.at(best_a, ia[alive], rank[alive])
        np.minimum.at(best_b, ib[alive], rank[alive])
        win = alive & (rank == best_a[ia]) & (rank == best_b[ib])
        used_a[ia[win]] = True
        used_b[ib[win]] = True
        alive &= ~(used_a[ia] | used_b[ib])
        alive[win] = False
        acc.append(np.flatnonzero(win))
    sel = np.concatenate(acc) if acc else np.zeros(0, dtype=np.int64)
    order = np.argsort(ia[sel], kind="stable")
    return ia[sel][order], ib[sel][order]


# -- reading a folder -------------------------------------------------------------------------------------------
def _camera(folder: Path, camera, depth_scale: float | None) -> tuple[Intrinsics, float, str]:
    yml = folder / "camera.yaml"
    if yml.exists():
        K, scale = read_camera_yaml(yml)
        return K, scale, "camera.yaml"
    if camera is None:
        raise SynthlocError(f"{folder}: no camera.yaml and no camera intrinsics given")
    K = camera if isinstance(camera, Intrinsics) else Intrinsics.from_dict(dict(camera), f"{folder} (camera)")
    return K, float(depth_scale if depth_scale is not None else TUM_DEPTH_SCALE), "argument"


def read_gravity(path: str | Path) -> np.ndarray:
    """A `gravity.txt`: three floats (the world's down direction), whitespace or newline separated."""
    path = Path(path)
    try:
        vals = [float(x) for x in path.read_text().replace(",", " ").split() if not x.startswith("#")]
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read gravity as three numbers ({e})") from None
    g = np.asarray(vals, dtype=np.float64)
    if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) < 1e-9:
        raise SynthlocError(f"{path}: gravity must be three finite numbers, not all zero; got {vals}")
    return g / np.linalg.norm(g)


def _lists(folder: Path) -> tuple[np.ndarray, list[str], np.ndarray | None, list[str] | None, str]:
    """(t_depth, depth names, t_rgb, rgb names, source) from depth.txt/rgb.txt, else from an associations file."""
    if (folder / "depth.txt").exists():
        td, dn = read_list(folder / "depth.txt")
        if (folder / "rgb.txt").exists():
            tr, rn = read_list(folder / "rgb.txt")
            return td, dn, tr, rn, "lists"
        return td, dn, None, None, "lists"
    for name in ASSOCIATION_FILES:
        if (folder / name).exists():
            tr, rn, td, dn = read_associations(folder / name)
            return td, dn, tr, rn, name
    raise SynthlocError(f"{folder}: not a TUM sequence folder (no depth.txt or {'/'.join(ASSOCIATION_FILES)})")


def _exists(folder: Path, names: list[str], subdir: str | None = None) -> np.ndarray:
    return np.array([_path(folder, n, subdir).is_file() for n in names], dtype=bool)


def _path(folder: Path, name: str, subdir: str | None = None) -> Path:
    if subdir is None:
        return folder / name
    return folder / subdir / Path(name).name


def read_sequence(
    path: str | Path,
    depth_dir: str = "depth",
    camera: Intrinsics | dict | None = None,
    depth_scale: float | None = None,
    tolerance: float = TOLERANCE,
    require_rgb: bool = True,
) -> Sequence:
    """Read a TUM-format RGB-D folder into a `Sequence`.

    Args:
        path: the folder.
        depth_dir: read depth images from this subfolder instead of the listed one (e.g. `depth_gt` for the
            noise-free depth of a noisy render); file names are kept.
        camera: intrinsics used when the folder has no `camera.yaml` (real-dataset readers pass defaults).
        depth_scale: stored units per metre when there is no `camera.yaml` (default 5000).
        tolerance: timestamp association tolerance in seconds (strict, TUM's 0.02).
        require_rgb: drop depth frames without a colour image when the folder lists colour images.
    """
    folder = Path(path)
    if folder.is_file():
        raise SynthlocError(f"{folder}: a file, not a sequence folder")
    if not folder.is_dir():
        raise SynthlocError(f"{folder}: sequence folder not found")
    K, scale, cam_src = _camera(folder, camera, depth_scale)
    sub = None if depth_dir == "depth" else depth_dir
    if sub is not None and not (folder / sub).is_dir():
        raise SynthlocError(f"{folder}: no {sub}/ folder")
    td, dn, tr, rn, src = _lists(folder)
    n_listed = len(dn)
    list_file = folder / ("depth.txt" if src == "lists" else src)
    if n_listed == 0:
        raise SynthlocError(f"{list_file}: lists no depth frames")
    dropped = {"missing_depth_file": 0, "rgb_entries_missing_file": 0, "no_rgb": 0, "no_pose": 0}

    ok = _exists(folder, dn, sub)
    dropped["missing_depth_file"] = int((~ok).sum())
    td, dn = td[ok], [n for n, k in zip(dn, ok) if k]

    if tr is not None:
        okr = _exists(folder, rn)
        dropped["rgb_entries_missing_file"] = int((~okr).sum())  # entries, not frames
        tr, rn = tr[okr], [n for n, k in zip(rn, okr) if k]
        idx, jr = associate(td, tr, tolerance)
        if require_rgb:
            dropped["no_rgb"] = len(td) - len(idx)
            td, dn = td[idx], [dn[i] for i in idx]
            rgb = [str(folder / rn[j]) for j in jr]
        else:
            rgb_of = dict(zip(idx.tolist(), jr.tolist()))
            rgb = [str(folder / rn[rgb_of[i]]) if i in rgb_of else None for i in range(len(td))]
    else:
        rgb = [None] * len(td)

    gt = folder / "groundtruth.txt"
    if not gt.exists():
        raise SynthlocError(f"{folder}: no groundtruth.txt (poses are needed for every sequence)")
    from .poses import read_tum_poses

    tp, T = read_tum_poses(gt)
    order = np.argsort(tp, kind="stable")
    tp, T = tp[order], T[order]
    idx, jp = associate(td, tp, tolerance)
    dropped["no_pose"] = len(td) - len(idx)

    gravity, g_src = None, "none"
    if (folder / "gravity.txt").exists():
        gravity, g_src = read_gravity(folder / "gravity.txt"), "dataset file"

    kept = len(idx)
    frames_dropped = n_listed - kept
    if kept == 0:
        why = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in dropped.items() if v)
        raise SynthlocError(f"{list_file}: none of its {n_listed} frames can be used ({why})")
    registered = True
    if cam_src == "camera.yaml":  # an importer records colour that is not registered to depth (7-Scenes)
        import yaml

        registered = bool((yaml.safe_load((folder / "camera.yaml").read_text()) or {}).get("rgb_registered", True))
    meta = {
        "format": "tum",
        "lists": src,
        "camera": cam_src,
        "listed": n_listed,
        "dropped_by": dropped,
        "depth_dir": depth_dir,
    }
    return Sequence(
        name=folder.name,
        timestamps=td[idx],
        rgb_paths=[rgb[i] for i in idx],
        depth_paths=[str(_path(folder, dn[i], sub)) for i in idx],
        poses=T[jp],
        intrinsics=K,
        depth_scale=scale,
        gravity=gravity,
        gravity_source=g_src,
        dropped=frames_dropped,
        rgb_registered=registered,
        meta=meta,
    )


# -- writing the lists ------------------------------------------------------------------------------------------
def _stamp(t: float) -> str:
    return f"{t:.6f}"


def write_list(path: str | Path, timestamps, names, title: str, source: str = "synthloc") -> None:
    """A TUM list file (`rgb.txt` / `depth.txt`) with the usual three header lines, atomically."""
    lines = [f"# {title}", f"# file: '{source}'", "# timestamp filename"]
    lines += [f"{_stamp(t)} {n}" for t, n in zip(timestamps, names)]
    with atomic_write(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def write_associations(path: str | Path, t_rgb, rgb_names, t_depth, depth_names) -> None:
    """`t_rgb rgb/.. t_depth depth/..` rows, as TUM's associate.py writes them, atomically."""
    rows = [f"{_stamp(a)} {b} {_stamp(c)} {d}" for a, b, c, d in zip(t_rgb, rgb_names, t_depth, depth_names)]
    with atomic_write(path, "w") as fh:
        fh.write("\n".join(rows) + ("\n" if rows else ""))


def frame_name(t: float, ext: str = ".png") -> str:
    """The file name of a frame taken at time t (TUM: the timestamp with six decimals)."""
    return f"{_stamp(t)}{ext}"


def write_sequence_lists(
    folder: str | Path,
    timestamps,
    depth_names,
    rgb_names=None,
    poses=None,
    rgb_timestamps=None,
    source: str = "synthloc",
) -> None:
    """Write `depth.txt`, `rgb.txt`, `associations.txt` and (given poses) `groundtruth.txt` into `folder`.

    Names are relative to `folder` (e.g. `depth/1.000000.png`). `rgb_timestamps` default to the depth
    timestamps (registered, simultaneous frames). Poses are (N, 4, 4) camera-to-world at `timestamps`.
    """
    folder = Path(folder)
    t = np.asarray(timestamps, dtype=np.float64)
    if len(depth_names) != len(t):
        raise SynthlocError(f"{folder}: {len(t)} timestamps but {len(depth_names)} depth files")
    write_list(folder / "depth.txt", t, depth_names, "depth maps", source)
    if rgb_names is not None:
        tr = t if rgb_timestamps is None else np.asarray(rgb_timestamps, dtype=np.float64)
        if len(rgb_names) != len(t) or len(tr) != len(t):
            raise SynthlocError(f"{folder}: {len(t)} depth frames but {len(rgb_names)} colour images")
        write_list(folder / "rgb.txt", tr, rgb_names, "color images", source)
        write_associations(folder / "associations.txt", tr, rgb_names, t, depth_names)
    if poses is not None:
        from .poses import write_tum_poses

        write_tum_poses(folder / "groundtruth.txt", t, np.asarray(poses, dtype=np.float64))


def write_gravity(path: str | Path, g=(0.0, 0.0, -1.0)) -> None:
    """A `gravity.txt` with the world's down direction."""
    g = np.asarray(g, dtype=np.float64)
    with atomic_write(path, "w") as fh:
        fh.write(" ".join(f"{x:.9g}" for x in g) + "\n")
