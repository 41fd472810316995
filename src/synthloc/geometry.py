"""Cameras, quaternions, poses and back-projection: the conventions every stage shares.

Camera frame is OpenCV's (x right, y down, z forward); poses are 4x4 camera-to-world matrices; quaternions are
Hamilton, stored scalar-last (qx, qy, qz, qw) as in TUM files.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .utils import SynthlocError

TUM_DEPTH_SCALE = 5000.0  # the TUM RGB-D format's stored depth units per metre: the one place it is spelled

UP = np.array([0.0, 0.0, 1.0])  # the synthetic world's up (z); never modified in place
DOWN = np.array([0.0, 0.0, -1.0])  # gravity of the synthetic world


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: image size in pixels and focal lengths / principal point in pixels (0-based)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera for an image resized (aspect not kept) to width x height."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5
        )

    def strided(self, stride: int) -> Intrinsics:
        """The camera of `depth[::stride, ::stride]`: pixel (u, v) of it is pixel (stride u, stride v) of this one's."""
        s = int(stride)
        return Intrinsics(-(-self.width // s), -(-self.height // s), self.fx / s, self.fy / s, self.cx / s, self.cy / s)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["width"], d["height"] = int(self.width), int(self.height)
        return {k: (float(v) if k not in ("width", "height") else v) for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict, source: str = "camera") -> Intrinsics:
        try:
            return cls(
                int(d["width"]), int(d["height"]), float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"])
            )
        except (KeyError, TypeError, ValueError) as e:
            raise SynthlocError(f"{source}: needs width, height, fx, fy, cx, cy as numbers ({e})") from None


def camera_rays(K: Intrinsics) -> np.ndarray:
    """Camera-frame ray directions with z = 1 for every pixel, shape (H, W, 3), float64."""
    u = np.arange(K.width, dtype=np.float64)
    v = np.arange(K.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones_like(uu)], axis=-1)


def backproject(
    depth: np.ndarray,
    K: Intrinsics,
    stride: int = 1,
    max_depth: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points of the valid pixels of a z-depth image (metres) sampled every `stride` pixels.

    Returns (points (M, 3) float64, flat pixel indices (M,) into the full image). Valid: finite, > 0 and, if
    given, < max_depth.
    """
    if depth.shape != (K.height, K.width):
        raise SynthlocError(f"depth image is {depth.shape[1]}x{depth.shape[0]}, camera is {K.width}x{K.height}")
    vs = np.arange(0, K.height, stride)
    us = np.arange(0, K.width, stride)
    z = depth[np.ix_(vs, us)].astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    if max_depth is not None:
        valid &= z < max_depth
    vv, uu = np.nonzero(valid)
    zz = z[vv, uu]
    u = us[uu].astype(np.float64)
    v = vs[vv].astype(np.float64)
    pts = np.stack([(u - K.cx) * zz / K.fx, (v - K.cy) * zz / K.fy, zz], axis=1)
    return pts, vs[vv] * K.width + us[uu]


def transform(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a 4x4 rigid transform to (M, 3) points."""
    return pts @ T[:3, :3].T + T[:3, 3]


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrices from quaternions (..., 4) in (qx, qy, qz, qw) order; normalises them first."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    R = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - z * w),
            2 * (x * z + y * w),
            2 * (x * y + z * w),
            1 - 2 * (x * x + z * z),
            2 * (y * z - x * w),
            2 * (x * z - y * w),
            2 * (y * z + x * w),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return R.reshape(q.shape[:-1] + (3, 3))


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) in (qx, qy, qz, qw) order, qw >= 0, from rotation matrices (..., 3, 3)."""
    R = np.asarray(R, dtype=np.float64)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    # per matrix, the numerically best of the four classic branches (largest diagonal term), vectorised
    tr = np.trace(flat, axis1=1, axis2=2)
    d = np.stack([flat[:, 0, 0], flat[:, 1, 1], flat[:, 2, 2], tr], axis=1)
    best = np.argmax(d, axis=1)
    for b in range(4):
        m = best == b
        if not m.any():
            continue
        M = flat[m]
        if b == 3:
            s = np.sqrt(1.0 + tr[m]) * 2
            q = np.stack(
                [(M[:, 2, 1] - M[:, 1, 2]) / s, (M[:, 0, 2] - M[:, 2, 0]) / s, (M[:, 1, 0] - M[:, 0, 1]) / s, 0.25 * s],
                axis=1,
            )
        elif b == 0:
            s = np.sqrt(1.0 + M[:, 0, 0] - M[:, 1, 1] - M[:, 2, 2]) * 2
            q = np.stack(
                [0.25 * s, (M[:, 0, 1] + M[:, 1, 0]) / s, (M[:, 0, 2] + M[:, 2, 0]) / s, (M[:, 2, 1] - M[:, 1, 2]) / s],
                axis=1,
            )
        elif b == 1:
            s = np.sqrt(1.0 + M[:, 1, 1] - M[:, 0, 0] - M[:, 2, 2]) * 2
            q = np.stack(
                [(M[:, 0, 1] + M[:, 1, 0]) / s, 0.25 * s, (M[:, 1, 2] + M[:, 2, 1]) / s, (M[:, 0, 2] - M[:, 2, 0]) / s],
                axis=1,
            )
        else:
            s = np.sqrt(1.0 + M[:, 2, 2] - M[:, 0, 0] - M[:, 1, 1]) * 2
            q = np.stack(
                [(M[:, 0, 2] + M[:, 2, 0]) / s, (M[:, 1, 2] + M[:, 2, 1]) / s, 0.25 * s, (M[:, 1, 0] - M[:, 0, 1]) / s],
                axis=1,
            )
        out[m] = q
    out = canonical_quat(out / np.linalg.norm(out, axis=1, keepdims=True))
    return out.reshape(R.shape[:-2] + (4,))


def canonical_quat(q: np.ndarray) -> np.ndarray:
    """q with its sign chosen so that qw >= 0 (q and -q are the same rotation)."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., 3:4] < 0, -q, q)


def rotation_error_deg(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """Angle in degrees between rotations: 2 arccos |<q, q_hat>| after normalising both (q ~ -q)."""
    a = np.asarray(q_true, dtype=np.float64)
    b = np.asarray(q_est, dtype=np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    d = np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(d))


def poses_from_tum(rows: np.ndarray) -> np.ndarray:
    """(N, 7) rows `tx ty tz qx qy qz qw` -> (N, 4, 4) camera-to-world matrices."""
    rows = np.asarray(rows, dtype=np.float64)
    T = np.tile(np.eye(4), (rows.shape[0], 1, 1))
    T[:, :3, :3] = quat_to_rot(rows[:, 3:7])
    T[:, :3, 3] = rows[:, :3]
    return T


def poses_to_tum(T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) camera-to-world matrices -> (N, 7) rows `tx ty tz qx qy qz qw` with qw >= 0."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[:, :3, 3], rot_to_quat(T[:, :3, :3])], axis=1)


def look_at(position: np.ndarray, target: np.ndarray, up: np.ndarray = UP) -> np.ndarray:
    """Camera-to-world poses (N, 4, 4) at `position` (N, 3) looking at `target` (N, 3), image 'up' towards `up`.

    Camera z points to the target, x to the right, y down (OpenCV). Raises if a view direction is parallel to up.
    """
    position = np.atleast_2d(np.asarray(position, dtype=np.float64))
    target = np.atleast_2d(np.asarray(target, dtype=np.float64))
    z = target - position
    n = np.linalg.norm(z, axis=1, keepdims=True)
    if np.any(n < 1e-9):
        raise ValueError("look_at: target coincides with position")
    z = z / n
    x = np.cross(z, up[None, :])
    nx = np.linalg.norm(x, axis=1, keepdims=True)
    if np.any(nx < 1e-6):
        raise ValueError("look_at: view direction parallel to the up vector")
    x = x / nx
    y = np.cross(z, x)
    T = np.tile(np.eye(4), (position.shape[0], 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x, y, z, position
    return T


def gravity_in_camera(T_wc: np.ndarray, g_world: np.ndarray = DOWN) -> np.ndarray:
    """The world's down direction expressed in the camera frame of pose(s) T_wc: R_wc^T g."""
    T_wc = np.asarray(T_wc)
    return np.einsum("...ji,j->...i", T_wc[..., :3, :3], np.asarray(g_world, dtype=np.float64))


def read_camera_yaml(path: str | Path) -> tuple[Intrinsics, float]:
    """Read a `camera.yaml` (width, height, fx, fy, cx, cy, depth_scale) -> (Intrinsics, depth_scale)."""
    from .utils import read_yaml

    path = Path(path)
    d = read_yaml(path, "camera file")
    if not isinstance(d, dict):
        raise SynthlocError(f"{path}: expected a mapping of camera parameters")
    scale = d.get("depth_scale", TUM_DEPTH_SCALE)  # the TUM convention when a camera file does not say
    if not isinstance(scale, (int, float)) or isinstance(scale, bool) or not scale > 0:
        raise SynthlocError(f"{path}: depth_scale must be a number of stored units per metre > 0, got {scale!r}")
    return Intrinsics.from_dict(d, str(path)), float(scale)


def write_camera_yaml(path: str | Path, K: Intrinsics, depth_scale: float = TUM_DEPTH_SCALE, **extra) -> None:
    import yaml

    from .utils import atomic_write

    d = K.to_dict()
    d["depth_scale"] = float(depth_scale)
    d.update(extra)
    with atomic_write(path, "w") as fh:
        yaml.safe_dump(d, fh, sort_keys=False)
