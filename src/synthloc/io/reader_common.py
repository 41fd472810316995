"""Helpers every real-dataset reader shares: text matrices, rotation checks, camera and gravity options.

The readers (`icl`, `sevenscenes`, `sun3d`, `tum_rgbd`) parse their formats' pose and camera files with
`read_matrix`, check or repair the rotations they find (`check_rotations`, `orthonormalize`), turn a dataset
entry's `camera` and `gravity` options into an `Intrinsics` and a unit vector in one way for every format
(`camera_option`, `gravity_option`, `intrinsics_from_K`), and learn the image size from a first frame
(`image_size`). They live here, not in `datasets` (which dispatches to the readers), so that the readers depend on
this module and `datasets` on the readers, and nothing imports back: this module imports no reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import Intrinsics
from ..utils import SynthlocError

ORTHO_TOL = 1e-2  # |R R^T - I| allowed in a dataset's rotations (7-Scenes' KinectFusion poses reach 4e-4)


def read_matrix(
    path: str | Path, rows: int | None = None, cols: int | None = None, allow_nonfinite: bool = False
) -> np.ndarray:
    """A whitespace/comma separated matrix of numbers from a text file ('#' comments and blank lines skipped).

    `rows`/`cols` (when given) are required exactly; `rows=None` accepts any number of rows of `cols` values.
    Errors name the file and the offending line; inf/NaN values are errors unless `allow_nonfinite`.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read ({e})") from None
    out = []
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        parts = s.replace(",", " ").split()
        if cols is not None and len(parts) != cols:
            raise SynthlocError(f"{path}:{k}: expected {cols} numbers, got {len(parts)}: {s[:80]!r}")
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise SynthlocError(f"{path}:{k}: not a number in {s[:80]!r}") from None
        if out and len(vals) != len(out[0][1]):
            raise SynthlocError(f"{path}:{k}: {len(vals)} numbers, the rows before have {len(out[0][1])}")
        out.append((k, vals))
    if not out:
        raise SynthlocError(f"{path}: no numbers found")
    if rows is not None and len(out) != rows:
        raise SynthlocError(f"{path}: expected {rows} rows of numbers, found {len(out)}")
    M = np.array([v for _, v in out], dtype=np.float64)
    bad = ~np.isfinite(M).all(axis=1)
    if bad.any() and not allow_nonfinite:
        raise SynthlocError(f"{path}:{out[int(np.argmax(bad))][0]}: NaN or infinite value")
    return M


def check_rotations(R: np.ndarray, where: list[str]) -> None:
    """Raise naming the first entry of `where` whose 3x3 matrix is not a rotation (orthonormal, det +1)."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > ORTHO_TOL) | (np.abs(det - 1) > ORTHO_TOL)
    if bad.any():
        k = int(np.argmax(bad))
        raise SynthlocError(
            f"{where[k]}: rotation part is not a rotation matrix (|R R^T - I| = {err[k]:.2g}, det = {det[k]:.4f})"
        )


def orthonormalize(T: np.ndarray) -> tuple[np.ndarray, float]:
    """Poses (N, 4, 4) with each rotation replaced by the nearest rotation matrix (SVD); also the largest
    |R R^T - I| found, for the reader's meta. Datasets from tracking (7-Scenes, SUN3D) store slightly scaled
    rotations; the TUM files every stage reads store unit quaternions, so the in-memory sequence is made to agree.
    """
    T = np.array(T, dtype=np.float64, copy=True)
    if not len(T):
        return T, 0.0
    R = T[:, :3, :3]
    err = float(np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max())
    U, _, Vt = np.linalg.svd(R)
    T[:, :3, :3] = U @ Vt
    return T, err


def intrinsics_from_K(K: np.ndarray, width: int, height: int, source: str) -> Intrinsics:
    """A 3x3 camera matrix (fx 0 cx; 0 fy cy; 0 0 1, 0-based pixel centres) -> Intrinsics."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or abs(K[2, 2] - 1) > 1e-6 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise SynthlocError(
            f"{source}: expected a 3x3 camera matrix [fx 0 cx; 0 fy cy; 0 0 1] with positive "
            f"focal lengths, got {K.tolist()}"
        )
    return Intrinsics(int(width), int(height), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))


def camera_option(
    camera, width: int, height: int, presets: dict | None = None, source: str = "camera"
) -> Intrinsics | None:
    """The `camera` option of a dataset entry: None, a preset name, or a mapping fx, fy, cx, cy [, width, height].

    Missing width/height default to the image size the reader found.
    """
    if camera is None:
        return None
    if isinstance(camera, Intrinsics):
        return camera
    if isinstance(camera, str):
        if not presets or camera not in presets:
            raise SynthlocError(
                f"{source}: unknown camera preset {camera!r}{' (known: ' + ', '.join(presets) + ')' if presets else ''}"
            )
        d = dict(presets[camera])
    elif isinstance(camera, dict):
        d = dict(camera)
    else:
        raise SynthlocError(f"{source}: camera must be a preset name or a mapping fx, fy, cx, cy")
    d = {k: v for k, v in d.items() if k in ("width", "height", "fx", "fy", "cx", "cy")}
    d.setdefault("width", width)
    d.setdefault("height", height)
    K = Intrinsics.from_dict(d, source)
    if K.fx <= 0 or K.fy <= 0:
        raise SynthlocError(f"{source}: focal lengths must be positive (fx {K.fx}, fy {K.fy})")
    return K


def gravity_option(gravity, base: Path, default_file: str | None = None) -> tuple[np.ndarray | None, str]:
    """The `gravity` option: None (use `default_file` in `base` when it exists), 'none', a file, or 3 numbers.

    Returns (unit vector or None, the file/description it came from).
    """
    from .tum_folder import read_gravity

    if isinstance(gravity, str) and gravity.lower() == "none":
        return None, "none"
    if gravity is None:
        if default_file and (base / default_file).is_file():
            return read_gravity(base / default_file), str(base / default_file)
        return None, "none"
    if isinstance(gravity, (list, tuple)):
        g = np.asarray(gravity, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) < 1e-9:
            raise SynthlocError(f"gravity: expected three finite numbers, not all zero; got {gravity}")
        return g / np.linalg.norm(g), "config"
    p = Path(gravity).expanduser()
    p = p if p.is_absolute() else base / p
    if not p.is_file():
        raise SynthlocError(f"gravity: file {p} not found")
    return read_gravity(p), str(p)


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of an image file (decoded once, unchanged)."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SynthlocError(f"{path}: cannot decode image")
    return int(img.shape[1]), int(img.shape[0])
