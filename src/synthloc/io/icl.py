"""ICL-NUIM (Handa et al., ICRA 2014): the TUM-compatible PNG release and the original POV-Ray release.

ICL's own convention. ICL-NUIM renders with POV-Ray, whose world is left-handed; its camera frame is x right,
y UP, z forward, which is why its published camera has fy < 0 (fx 481.20, fy -480.0, cx 319.5, cy 239.5 for the
PNG release): a point of pixel (u, v) at z-depth Z is p_icl = ((u - cx) Z / fx, (v - cy) Z / fy, Z) and world
points are T_icl p_icl. (On the shared 5-frame living-room sample only this reading makes frames agree: median
nearest-neighbour distance 1-4 cm between overlapping frames, against 6-28 cm with fy = +480.)

Conversion to the project's convention (OpenCV camera, positive fy, proper rotations). With F = diag(1, -1, 1):
the OpenCV point of the same pixel is p = F p_icl (positive fy, same pixel grid), so world points are
T_icl F p. The rotation R_icl F has determinant -1 (the left-handed world shows up here), so the world is mirrored
as well, W' = F W:

    T' = F4 T_icl F4,   F4 = diag(1, -1, 1, 1),

a proper camera-to-world pose whose back-projection of every frame is exactly F applied to ICL's. Relative
geometry (distances, overlaps, the shape of the room) is unchanged. ICL's world y axis is the POV-Ray sky
(up), so in the converted world gravity (down) is +y: the reader sets gravity (0, 1, 0) (source "dataset
convention"; checked against the floor of the sample in tests/test_icl.py).

PNG release layout: `depth/` and `rgb/` (or `color/`) with numbered PNGs (depth 5000 = 1 m, z-depth), a pose
file (`pose.txt`, `groundtruth.txt` or `*.gt.freiburg`) with rows `tx ty tz qx qy qz qw` or
`id tx ty tz qx qy qz qw`; row k belongs to the k-th image in numeric order.

POV-Ray release layout: per frame `scene_XX_NNNN.png` (colour), `scene_XX_NNNN.depth` (text: W x H numbers, row
after row, the distance from the camera centre along each pixel's ray) and `scene_XX_NNNN.txt` (POV-Ray camera:
`cam_pos`, `cam_dir`, `cam_up`, `cam_right` as `name = [x, y, z]';`). Following ICL's getcamK.m /
compute3Dpositions.m: fx = W |cam_dir| / |cam_right|, fy = H |cam_dir| / |cam_up|, principal point at the image
centre ((W - 1) / 2, (H - 1) / 2 with 0-based pixels), z = distance / sqrt(((u - cx) / fx)^2 + ((v - cy) / fy)^2
+ 1); camera axes z = cam_dir, x = cam_up x z, y = z x x (ICL's y-up frame), position cam_pos; then the same
conversion as above.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..geometry import TUM_DEPTH_SCALE, Intrinsics, camera_rays, poses_from_tum
from ..utils import SynthlocError
from .reader_common import camera_option, check_rotations, gravity_option, image_size, read_matrix
from .sequence import Sequence

RATE_HZ = 30.0
DEFAULT_K = {"fx": 481.20, "fy": 480.0, "cx": 319.5, "cy": 239.5}  # fy after conversion (ICL publishes -480)
F4 = np.diag([1.0, -1.0, 1.0, 1.0])
GRAVITY = np.array([0.0, 1.0, 0.0])  # ICL's world y is up; after the mirror, down is +y
POSE_FILES = ("pose.txt", "groundtruth.txt")
_NUM = re.compile(r"(\d+)")


def icl_to_opencv(T_icl: np.ndarray) -> np.ndarray:
    """ICL camera-to-world poses (camera y up, left-handed world) -> proper OpenCV ones: F4 T F4 (see module)."""
    return F4 @ np.asarray(T_icl, dtype=np.float64) @ F4


def _numbered(folder: Path, pattern: str) -> list[Path]:
    files = [p for p in folder.glob(pattern) if _NUM.search(p.stem)]
    return sorted(files, key=lambda p: (int(_NUM.findall(p.stem)[-1]), p.name))


def frame_times(files: list[Path]) -> np.ndarray:
    """Timestamps (s) from the frames' original numbers at ICL-NUIM's 30 Hz: a subsampled copy (every 10th
    frame, numbers 2, 12, 22, ...) keeps its real time axis, so gaps in seconds mean the same as in any sequence."""
    return np.array([int(_NUM.findall(p.stem)[-1]) for p in files], dtype=np.float64) / RATE_HZ


def _pose_file(path: Path) -> Path:
    for n in POSE_FILES:
        if (path / n).is_file():
            return path / n
    found = sorted(path.glob("*.gt.freiburg")) + sorted(path.glob("*.freiburg"))
    if found:
        return found[0]
    raise SynthlocError(f"{path}: no ICL-NUIM pose file ({', '.join(POSE_FILES)} or *.gt.freiburg)")


def read_icl_poses(path: Path) -> tuple[np.ndarray | None, np.ndarray]:
    """ICL pose rows (7 or 8 columns) -> (ids or None, T_icl (N, 4, 4) in ICL's own convention)."""
    M = read_matrix(path)
    if M.shape[1] not in (7, 8):
        raise SynthlocError(
            f"{path}: expected rows 'tx ty tz qx qy qz qw' (or with a leading id), got {M.shape[1]} columns"
        )
    ids = M[:, 0] if M.shape[1] == 8 else None
    q = M[:, -4:]
    qn = np.linalg.norm(q, axis=1)
    bad = np.abs(qn - 1) > 1e-3
    if bad.any():
        raise SynthlocError(
            f"{path}: pose row {int(np.argmax(bad)) + 1} has a quaternion of norm "
            f"{qn[int(np.argmax(bad))]:.5f}, not 1 (columns must be tx ty tz qx qy qz qw)"
        )
    return ids, poses_from_tum(M[:, -7:])


def read_icl_nuim(path: str | Path, camera=None, depth_scale: float = TUM_DEPTH_SCALE, gravity=None) -> Sequence:
    """Read the TUM-compatible PNG release of ICL-NUIM, converted to positive fy and OpenCV poses.

    Args:
        camera: override the intrinsics (mapping fx, fy, cx, cy; fy may be given as ICL's negative value).
        depth_scale: stored depth units per metre (5000).
        gravity: a gravity file in the converted world, three numbers, or 'none'; default (0, 1, 0).
    """
    path = Path(path)
    ddir = path / "depth"
    cdir = next((path / n for n in ("rgb", "color", "colour") if (path / n).is_dir()), None)
    if not ddir.is_dir():
        raise SynthlocError(f"{path}: not an ICL-NUIM PNG folder (no depth/)")
    depth = _numbered(ddir, "*.png")
    rgb = _numbered(cdir, "*.png") if cdir is not None else []
    pose_file = _pose_file(path)
    ids, T = read_icl_poses(pose_file)
    if not depth:
        raise SynthlocError(f"{ddir}: no numbered depth PNGs")
    if len(T) != len(depth) or (rgb and len(rgb) != len(depth)):
        raise SynthlocError(
            f"{path}: {len(depth)} depth images, {len(rgb)} colour images and {len(T)} poses in "
            f"{pose_file.name}; ICL frames pair by order, so the counts must match"
        )
    w, h = image_size(depth[0])
    K = _camera(camera, w, h, path)
    g, g_src, g_kind = _gravity(gravity, path)
    n = len(depth)
    return Sequence(
        name=path.name,
        timestamps=frame_times(depth),
        rgb_paths=[str(p) for p in rgb] or [None] * n,
        depth_paths=[str(p) for p in depth],
        poses=icl_to_opencv(T),
        intrinsics=K,
        depth_scale=float(depth_scale),
        gravity=g,
        gravity_source=g_kind,
        dropped=0,
        meta={
            "format": "icl_nuim",
            "pose_file": str(pose_file),
            "gravity_file": g_src,
            "frames": [p.stem for p in depth],
            "notes": [
                "ICL-NUIM poses converted from ICL's convention (fy < 0, y-up camera, left-handed world) "
                "to OpenCV with positive fy: T' = F T F, F = diag(1,-1,1,1) (the world mirrored in y)",
                f"timestamps = the original frame number / {RATE_HZ:g} Hz",
            ],
        },
    )


def _camera(camera, w: int, h: int, path: Path) -> Intrinsics:
    if isinstance(camera, dict) and "fy" in camera:
        camera = dict(camera, fy=abs(float(camera["fy"])))
    return camera_option(camera, w, h, source=f"{path} (camera)") or Intrinsics(w, h, **DEFAULT_K)


def _gravity(gravity, path: Path) -> tuple[np.ndarray | None, str, str]:
    if gravity is None:
        return GRAVITY.copy(), "ICL world y is up (POV-Ray sky)", "dataset convention"
    g, src = gravity_option(gravity, path)
    return g, src, ("dataset file" if g is not None else "none")


# -- POV-Ray release ----------------------------------------------------------------------------------------------
_VEC = re.compile(r"^\s*([A-Za-z_]+)\s*=\s*\[([^\]]*)\]")
POVRAY_KEYS = ("cam_pos", "cam_dir", "cam_up", "cam_right")


def read_povray_camera(path: str | Path) -> dict:
    """The vectors of an ICL POV-Ray camera file (`cam_pos = [x, y, z]';` lines) as float arrays."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read camera file ({e})") from None
    out = {}
    for k, line in enumerate(lines, 1):
        m = _VEC.match(line)
        if not m:
            continue
        try:
            v = np.array([float(x) for x in m.group(2).replace(",", " ").split()])
        except ValueError:
            raise SynthlocError(f"{path}:{k}: {m.group(1)} is not a vector of numbers: {line.strip()[:80]!r}") from None
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise SynthlocError(f"{path}:{k}: {m.group(1)} must be three finite numbers, got {line.strip()!r}")
        out[m.group(1)] = v
    missing = [k for k in POVRAY_KEYS if k not in out]
    if missing:
        raise SynthlocError(f'{path}: camera file lacks {", ".join(missing)} (lines like "cam_pos = [x, y, z]\';")')
    return out


def povray_intrinsics(cam: dict, width: int, height: int) -> Intrinsics:
    """getcamK.m: fx = W |dir| / |right|, fy = H |dir| / |up| (positive: OpenCV y down), centre of the image."""
    f = np.linalg.norm(cam["cam_dir"])
    return Intrinsics(
        width,
        height,
        float(width * f / np.linalg.norm(cam["cam_right"])),
        float(height * f / np.linalg.norm(cam["cam_up"])),
        (width - 1) / 2.0,
        (height - 1) / 2.0,
    )


def povray_pose_icl(cam: dict, source: str = "camera") -> np.ndarray:
    """ICL camera-to-world (y-up camera) from a POV-Ray camera: z = dir, x = up x z, y = z x x, t = cam_pos."""
    z = cam["cam_dir"] / np.linalg.norm(cam["cam_dir"])
    x = np.cross(cam["cam_up"], z)
    if np.linalg.norm(x) < 1e-9:
        raise SynthlocError(f"{source}: cam_up is parallel to cam_dir")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = cam["cam_right"] / np.linalg.norm(cam["cam_right"])
    if r @ x < 0.999:
        raise SynthlocError(
            f"{source}: cam_right {cam['cam_right'].tolist()} is not along cam_up x cam_dir "
            f"{x.tolist()} (a mirrored or skewed POV-Ray camera is not supported)"
        )
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, cam["cam_pos"]
    return T


class PovraySequence(Sequence):
    """ICL-NUIM POV-Ray depth: text files of ray distances, converted to z-depth (in the file's units)."""

    def _decode_depth(self, path: Path) -> np.ndarray:
        K = self.intrinsics
        try:
            d = np.array(path.read_text().split(), dtype=np.float64)
        except (OSError, ValueError) as e:
            raise SynthlocError(f"{path}: cannot read POV-Ray depth as numbers ({e})") from None
        if d.size != K.width * K.height:
            raise SynthlocError(
                f"{path}: {d.size} depth values, expected {K.width} x {K.height} = {K.width * K.height}"
            )
        rays = getattr(self, "_ray_norm", None)
        if rays is None:
            rays = self._ray_norm = np.linalg.norm(camera_rays(K), axis=-1)
        z = d.reshape(K.height, K.width) / rays
        z[~np.isfinite(z) | (z < 0)] = 0
        return z


def read_icl_povray(path: str | Path, depth_scale: float = 1.0, gravity=None) -> Sequence:
    """Read the original POV-Ray release of ICL-NUIM (`scene_XX_NNNN.{png,depth,txt}`).

    Args:
        depth_scale: file units per metre, for the depth values and `cam_pos` alike (1: metres; 100: cm).
        gravity: as for the PNG release (default (0, 1, 0) in the converted world).
    """
    path = Path(path)
    depth = _numbered(path, "*.depth")
    if not depth:
        raise SynthlocError(f"{path}: not an ICL-NUIM POV-Ray folder (no *.depth files)")
    dropped = {"no_camera": 0, "no_color": 0}
    keep, cams, rgb = [], [], []
    for p in depth:
        txt, png = p.with_suffix(".txt"), p.with_suffix(".png")
        if not txt.is_file():
            dropped["no_camera"] += 1
            continue
        if not png.is_file():
            dropped["no_color"] += 1
            continue
        keep.append(p)
        cams.append(read_povray_camera(txt))
        rgb.append(str(png))
    if not keep:
        raise SynthlocError(f"{path}: no POV-Ray frame has its .txt camera and .png colour image")
    w, h = image_size(rgb[0])
    K = povray_intrinsics(cams[0], w, h)
    for p, c in zip(keep, cams):
        Kc = povray_intrinsics(c, w, h)
        if max(abs(Kc.fx - K.fx), abs(Kc.fy - K.fy)) > 1e-3 * K.fx:
            raise SynthlocError(
                f"{p.with_suffix('.txt')}: focal length {Kc.fx:.2f}/{Kc.fy:.2f} differs from the "
                f"first frame's {K.fx:.2f}/{K.fy:.2f}; one camera per sequence is supported"
            )
    T = np.stack([povray_pose_icl(c, str(p.with_suffix(".txt"))) for p, c in zip(keep, cams)])
    T[:, :3, 3] /= float(depth_scale)
    check_rotations(T[:, :3, :3], [str(p.with_suffix(".txt")) for p in keep])
    g, g_src, g_kind = _gravity(gravity, path)
    return PovraySequence(
        name=path.name,
        timestamps=frame_times(keep),
        rgb_paths=rgb,
        depth_paths=[str(p) for p in keep],
        poses=icl_to_opencv(T),
        intrinsics=K,
        depth_scale=float(depth_scale),
        gravity=g,
        gravity_source=g_kind,
        dropped=int(sum(dropped.values())),
        meta={
            "format": "icl_nuim_povray",
            "dropped_by": dropped,
            "gravity_file": g_src,
            "frames": [p.stem for p in keep],
            "notes": [
                "POV-Ray depth (distance along the ray) converted to z-depth",
                "poses from cam_dir/cam_up/cam_pos, converted from ICL's y-up camera and left-handed world "
                "to OpenCV: T' = F T F, F = diag(1,-1,1,1)",
                f"timestamps = the original frame number / {RATE_HZ:g} Hz",
            ],
        },
    )
