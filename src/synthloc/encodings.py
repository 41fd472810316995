"""Depth encodings: HHA (Gupta et al., ECCV 2014) and the four depth images of Li et al.'s PoseNet study.

HHA follows `shared/design/hha.md`, i.e. Gupta's `saveHHA.m` / `processDepthImage.m` and the Python port whose
output is the golden test image, but vectorised: the window sums of every pixel's least-squares plane come from
nine separable image correlations, the 3x3 normal equations are solved in closed form for all pixels at once,
and gravity estimation is a handful of 3x3 eigen-problems (about 20x faster than the reference port's ~4 s a
640x480 frame; `bench/bench_hha.py`). Conventions of the reference kept:

- geometry in centimetres; a least-squares plane n . p = 1 per pixel over a (2R+1)^2 window, zero outside the
  image (MATLAB `filter2`), solved with the adjugate of the normal matrix; normals oriented so that n . p >= 0
  (away from the camera); R = 3 for the angle channel, R = 10 for gravity estimation;
- pixels whose *raw* depth is missing take no part in any fit, but they are encoded from the (possibly filled)
  depth like any other pixel, as the reference does; pixels whose depth itself is missing (0 or not finite)
  are 0 in every channel;
- gravity, when not given, starts at camera y and is refined in two stages (45 then 15 degrees, 5 iterations
  each); the height channel measures along it from the lowest point of the frame, or from 130 cm below the
  camera when that lowest point is less than 90 cm below it;
- channels rounded half to even (numpy `rint`) and clipped to 0..255.

With normals pointing away from the camera and gravity pointing down, walls map to 128, surfaces facing up (the
floor, seen from above) to 38 and surfaces facing down (the ceiling) to 218, as in the reference's output.
The one departure: a window whose valid pixels are collinear defines no plane; the reference returns rounding
noise there, this module NaN (angle 180). Golden test: 99.2 % of pixels within one grey level of the reference
with raw-depth holes, 100 % without.

Pixel coordinates: the reference uses 1-based pixel numbers with a MATLAB (1-based) principal point. Here `K`
is the project's `Intrinsics`, 0-based (architecture.md); X = (u - cx) Z / fx with 0-based u and cx is the same
number. A camera calibrated in MATLAB's convention (like the NYU camera of the golden test) needs cx - 1, cy - 1.
"""

from __future__ import annotations

import cv2
import numpy as np

from .geometry import Intrinsics
from .utils import SynthlocError

ENCODINGS = ("single", "triple", "normals", "jet")
MAX_DEPTH_M = 10.0  # PoseNet encodings saturate here (Li et al. 2016)
NORMAL_R_ANGLE = 3  # window half-size of the normals of the angle channel
NORMAL_R_GRAVITY = 10  # window half-size of the smoother normals used to estimate gravity
GRAVITY_THRESHOLDS_DEG = (45.0, 15.0)
GRAVITY_ITERATIONS = (5, 5)
FLOOR_MIN_DROP_CM = 90.0  # a lowest point nearer than this below the camera is not taken as the floor ...
FLOOR_DEFAULT_DROP_CM = 130.0  # ... and the floor is assumed this far below the camera instead


def _as_depth(depth_m: np.ndarray, K: Intrinsics | None, name: str = "depth") -> np.ndarray:
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise SynthlocError(f"{name} image must be 2-D (H, W), got shape {d.shape}")
    if K is not None and d.shape != (K.height, K.width):
        raise SynthlocError(f"{name} image is {d.shape[1]}x{d.shape[0]}, camera is {K.width}x{K.height}")
    return d


def valid_mask(depth_m: np.ndarray) -> np.ndarray:
    """True where a depth value exists (finite and > 0)."""
    return np.isfinite(depth_m) & (depth_m > 0)


def _ray_slopes(K: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """X/Z and Y/Z of every pixel: ((u - cx) / fx as a (1, W) row, (v - cy) / fy as an (H, 1) column)."""
    a = (np.arange(K.width, dtype=np.float64) - K.cx) / K.fx
    b = (np.arange(K.height, dtype=np.float64) - K.cy) / K.fy
    return a[None, :], b[:, None]


class _WindowSums:
    """Per-window sums of the plane fit of every pixel, in coordinates centred on the window's pixel.

    The reference fits n . (a, b, 1) = 1/z (a = x/z, b = y/z, z in cm) over the window's valid pixels by
    summing the products of a, b and 1. Written in window-centred pixel offsets (du, dv) the same fit is
    m . (du, dv, 1) = 1/z with m = (n_x / fx, n_y / fy, n . (a0, b0, 1)); its normal matrix is then a correlation
    of the 0/1 validity mask with small integer kernels du^i dv^j (exact in float32, zero outside the image as
    MATLAB's `filter2`), and it is well conditioned (the reference's is not: a, b vary by ~1 % over a window),
    so the whole solve runs in float32. Nine separable correlations per window size.
    """

    def __init__(self, depth_m: np.ndarray, K: Intrinsics, fit_mask: np.ndarray):
        self.mask = fit_mask.astype(np.float32)
        self.inv_z = np.zeros(depth_m.shape, dtype=np.float32)
        np.divide(0.01, depth_m, out=self.inv_z, where=fit_mask, casting="unsafe")

    def sums(self, R: int) -> list[np.ndarray]:
        """[S(du^2), S(du dv), S(du), S(dv^2), S(dv), S(1)] of the mask and [S(du/z), S(dv/z), S(1/z)], (H, W)."""
        R = int(R)
        off = np.arange(-R, R + 1, dtype=np.float32)
        k = {0: np.ones_like(off), 1: off, 2: off * off}

        def corr(img, i, j):
            return cv2.sepFilter2D(img, cv2.CV_32F, k[i], k[j], borderType=cv2.BORDER_CONSTANT)

        m, w = self.mask, self.inv_z
        return [
            corr(m, 2, 0),
            corr(m, 1, 1),
            corr(m, 1, 0),
            corr(m, 0, 2),
            corr(m, 0, 1),
            corr(m, 0, 0),
            corr(w, 1, 0),
            corr(w, 0, 1),
            corr(w, 0, 0),
        ]


def _solve_band(
    s: list[np.ndarray], a: np.ndarray, b: np.ndarray, fx: float, fy: float, valid: np.ndarray, n: np.ndarray
) -> None:
    """Unit normals into n (3, h, W) float32 from the window sums `s` of a band of rows (a, b: its ray slopes).

    Solved, like the reference, with the adjugate of the 3x3 normal matrix (its 1/det is a positive factor that
    the normalisation removes). Oriented as the reference orients them: n . p >= 0 (away from the camera), and
    n_z >= 0 where n . p is 0. A window whose valid pixels are collinear in the image (fewer than three points
    included) defines no plane: its determinant is an integer, exactly 0, and the reference returns NaN (for an
    empty window) or rounding noise there; here it is NaN, which the angle channel maps to 180 degrees.
    Windows conditioned worse than 1e6 (det below 1e-6 of the product of the diagonal) count as collinear.
    """
    s0, s1, s2, s3, s4, s5, t0, t1, t2 = s
    c0 = s3 * s5 - s4 * s4
    c1 = s2 * s4 - s1 * s5
    c2 = s1 * s4 - s2 * s3
    c3 = s0 * s5 - s2 * s2
    c4 = s1 * s2 - s0 * s4
    c5 = s0 * s3 - s1 * s1
    det = s0 * c0 + s1 * c1 + s2 * c2
    diag = s0 * s3
    diag *= s5
    degenerate = det <= np.maximum(0.5, 1e-6 * diag)
    m0 = c0 * t0 + c1 * t1 + c2 * t2
    m1 = c1 * t0 + c3 * t1 + c4 * t2
    m2 = c2 * t0 + c4 * t1 + c5 * t2
    n0, n1, n2 = n
    np.multiply(m0, np.float32(fx), out=n0)
    np.multiply(m1, np.float32(fy), out=n1)
    np.subtract(m2, n0 * a, out=n2)
    n2 -= n1 * b
    # n . p = z * m2 at the window's own pixel: orientation needs only the sign of m2 (n_z's where it is 0)
    m2[~valid] = 0.0
    flip = np.sign(m2)
    zero = flip == 0
    flip[zero] = np.where(n2[zero] < 0, np.float32(-1), np.float32(1))
    norm = n0 * n0
    norm += n1 * n1
    norm += n2 * n2
    np.sqrt(norm, out=norm)
    with np.errstate(divide="ignore", invalid="ignore"):
        flip /= norm
    flip[degenerate] = np.nan
    n *= flip


BAND_ROWS = 64  # rows per band: the per-pixel arithmetic runs band by band so its temporaries stay in cache


def _bands(h: int):
    return (slice(r, min(r + BAND_ROWS, h)) for r in range(0, h, BAND_ROWS))


def _solve_normals(s: list[np.ndarray], K: Intrinsics, valid: np.ndarray) -> np.ndarray:
    """Unit normals (3, H, W) float32 from the window sums `s` of `_WindowSums`; NaN where no plane is defined."""
    a, b = (x.astype(np.float32) for x in _ray_slopes(K))
    n = np.empty((3,) + valid.shape, dtype=np.float32)
    for rows in _bands(valid.shape[0]):
        _solve_band([x[rows] for x in s], a, b[rows], K.fx, K.fy, valid[rows], n[:, rows])
    return n


def _fit_mask(depth: np.ndarray, raw_depth_m: np.ndarray | None) -> np.ndarray:
    """Pixels that take part in plane fits: valid raw depth (or valid depth without a raw image)."""
    ok = valid_mask(depth)
    if raw_depth_m is None:
        return ok
    raw = np.asarray(raw_depth_m, dtype=np.float64)
    if raw.shape != depth.shape:
        raise SynthlocError(
            f"raw depth image is {raw.shape[1]}x{raw.shape[0]}, depth is {depth.shape[1]}x{depth.shape[0]}"
        )
    return ok & valid_mask(raw)


def normals(
    depth_m: np.ndarray, K: Intrinsics, R: int = NORMAL_R_ANGLE, raw_depth_m: np.ndarray | None = None
) -> np.ndarray:
    """Least-squares surface normals over (2R+1)^2 windows, (H, W, 3) float64 unit vectors, NaN where undefined.

    Normals point away from the camera (n . p >= 0), as in the reference. Pixels whose depth (or raw depth, when
    given) is missing are left out of every window; a pixel gets a normal whenever its window holds enough
    valid points, as in the reference (use `valid_mask` to blank missing pixels).
    """
    d = _as_depth(depth_m, K)
    R = int(R)
    if R < 1:
        raise ValueError(f"normal window half-size R must be >= 1, got {R}")
    sums = _WindowSums(d, K, _fit_mask(d, raw_depth_m)).sums(R)
    return np.moveaxis(_solve_normals(sums, K, valid_mask(d)), 0, -1).astype(np.float64)


def gravity_from_normals(
    n: np.ndarray,
    thresholds_deg=GRAVITY_THRESHOLDS_DEG,
    iterations=GRAVITY_ITERATIONS,
    y0=(0.0, 1.0, 0.0),
    channels_first: bool = False,
) -> np.ndarray:
    """Gupta's iterative gravity estimate from a normal field (NaN normals ignored): a unit 3-vector.

    n: (..., 3), or (3, ...) with channels_first. Per iteration: floor-like normals (|n . g| > cos t) and
    wall-like ones (|n . g| < sin t); the new g is the eigenvector of sum_wall n n^T - sum_floor n n^T with the
    smallest eigenvalue, signed to agree with the old g. When an iteration selects the same floor and wall sets
    as the one before, the rest of its stage would repeat it exactly, so the stage ends there.
    """
    nn = n.reshape(3, -1) if channels_first else n.reshape(-1, 3).T
    keep = np.isfinite(nn).all(axis=0)
    x, y, z = (np.ascontiguousarray(c[keep], dtype=np.float32) for c in nn)
    prods = np.stack([x * x, x * y, x * z, y * y, y * z, z * z])
    g = np.asarray(y0, dtype=np.float64)
    g = g / np.linalg.norm(g)
    if x.size == 0:
        return g
    for t_deg, iters in zip(thresholds_deg, iterations):
        t = np.deg2rad(t_deg)
        sin_t, cos_t = float(np.sin(t)), float(np.cos(t))
        prev = None
        for _ in range(int(iters)):
            c = x * float(g[0])
            c += y * float(g[1])
            c += z * float(g[2])
            np.abs(c, out=c)
            wall, floor = c < sin_t, c > cos_t
            if prev is not None and np.array_equal(wall, prev[0]) and np.array_equal(floor, prev[1]):
                break  # same floor and wall sets as the last iteration: the rest would repeat it
            prev = (wall, floor)
            wgt = wall.astype(np.float32)
            wgt -= floor
            a = np.einsum("km,m->k", prods, wgt).astype(np.float64)
            A = np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]])
            vals, vecs = np.linalg.eigh(A)
            new = vecs[:, np.argmin(vals)]
            g = new * (1.0 if new @ g >= 0 else -1.0)
    return g


def estimate_gravity(
    depth_m: np.ndarray, K: Intrinsics, raw_depth_m: np.ndarray | None = None, R: int = NORMAL_R_GRAVITY
) -> np.ndarray:
    """Gravity (pointing down) in the camera frame estimated from the depth image alone (R = 10 normals)."""
    d = _as_depth(depth_m, K)
    sums = _WindowSums(d, K, _fit_mask(d, raw_depth_m)).sums(R)
    return gravity_from_normals(_solve_normals(sums, K, valid_mask(d)), channels_first=True)


def _rotation_y_to(g: np.ndarray) -> np.ndarray:
    """Rodrigues rotation taking camera y (0, 1, 0) onto `g`; identity below 0.1 degree (as the reference)."""
    y0 = np.array([0.0, 1.0, 0.0])
    phi = np.degrees(np.arccos(np.clip(y0 @ g, -1.0, 1.0)))
    if abs(phi) <= 0.1:
        return np.eye(3)
    ax = np.cross(y0, g)
    norm = np.linalg.norm(ax)
    ax = np.array([1.0, 0.0, 0.0]) if norm < 1e-12 else ax / norm  # g = -y: any axis perpendicular to y
    s = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
    p = np.deg2rad(phi)
    return np.eye(3) + np.sin(p) * s + (1.0 - np.cos(p)) * (s @ s)


def camera_gravity(T_wc: np.ndarray, gravity_world=(0.0, 0.0, -1.0)) -> np.ndarray:
    """Gravity (down) in the camera frame of a camera-to-world pose: R_wc^T g_world, unit length.

    Synthetic scenes are z-up, so their gravity is (0, 0, -1); real sequences carry theirs in `gravity.txt`.
    """
    T = np.asarray(T_wc, dtype=np.float64)
    if T.shape != (4, 4):
        raise SynthlocError(f"camera pose must be a 4x4 matrix, got shape {T.shape}")
    return _check_gravity(T[:3, :3].T @ _check_gravity(gravity_world))


def _check_gravity(gravity_cam) -> np.ndarray:
    g = np.asarray(gravity_cam, dtype=np.float64).reshape(-1)
    if g.shape != (3,) or not np.isfinite(g).all() or np.linalg.norm(g) < 1e-9:
        raise SynthlocError(f"gravity must be a finite non-zero 3-vector, got {gravity_cam!r}")
    return g / np.linalg.norm(g)


def height_cm(z_cm: np.ndarray, K: Intrinsics, gravity_cam: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Height above the floor (cm) of every pixel's point: along -gravity, from the lowest valid point.

    Floor rule of the reference: when the lowest point lies less than 90 cm below the camera, the floor is
    assumed 130 cm below the camera instead.
    """
    r = _rotation_y_to(gravity_cam)[:, 1]  # height = -(R^T p)_y = -p . R[:, 1]
    a, b = _ray_slopes(K)
    h = a * (-r[0]) + (b * (-r[1]) - r[2])
    h *= z_cm
    lowest = h[valid].min() if valid.any() else 0.0
    if lowest > -FLOOR_MIN_DROP_CM:
        lowest = -FLOOR_DEFAULT_DROP_CM
    h -= lowest
    return h


def _to_uint8(x: np.ndarray) -> np.ndarray:
    """Round half to even and clip to 0..255."""
    np.rint(x, out=x)
    np.clip(x, 0, 255, out=x)
    return x.astype(np.uint8)


def hha(
    depth_m: np.ndarray, K: Intrinsics, gravity_cam: np.ndarray | None = None, raw_depth_m: np.ndarray | None = None
) -> np.ndarray:
    """HHA image (H, W, 3) uint8 of a z-depth image in metres: R = disparity, G = height, B = angle.

    gravity_cam: the down direction in the camera frame (`R_wc.T @ g_world`); None estimates it from the depth
    (two-stage iterative method on R = 10 normals). raw_depth_m: the raw depth whose holes are left out of the
    normal fits (e.g. NYU's raw depth beside the filled one); None uses `depth_m` itself. Pixels without depth
    are 0 in all three channels.
    """
    d = _as_depth(depth_m, K)
    valid = valid_mask(d)
    z = np.where(valid, d, 0.0) * 100.0
    known = gravity_cam is not None
    ws = _WindowSums(d, K, _fit_mask(d, raw_depth_m))
    if known:
        g = _check_gravity(gravity_cam)
    else:
        g = gravity_from_normals(_solve_normals(ws.sums(NORMAL_R_GRAVITY), K, valid), channels_first=True)
    n = _solve_normals(ws.sums(NORMAL_R_ANGLE), K, valid)
    img = np.empty(d.shape + (3,), dtype=np.uint8)
    img[..., 0] = _to_uint8(31000.0 / np.maximum(z, 100.0))
    img[..., 1] = _to_uint8(height_cm(z, K, g, valid))
    for rows in _bands(d.shape[0]):
        img[rows, :, 2] = _to_uint8(_angle_channel(n[:, rows], g))
    img[~valid] = 0
    return img


def _angle_channel(n: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Angle of normals (3, ...) with gravity in degrees, + 128 - 90; NaN normals count as 180 degrees."""
    n0, n1, n2 = n
    cos = n0 * float(g[0])
    cos += n1 * float(g[1])
    cos += n2 * float(g[2])
    np.clip(cos, -1.0, 1.0, out=cos)
    angle = np.arccos(cos, out=cos)
    angle *= 180.0 / np.pi
    angle[np.isnan(angle)] = 180.0
    angle += 128.0 - 90.0
    return angle


def _single(d: np.ndarray) -> np.ndarray:
    v = np.clip(np.where(valid_mask(d), d, 0.0), 0.0, MAX_DEPTH_M)
    return np.rint(v * (255.0 / MAX_DEPTH_M)).astype(np.uint8)


def encode_depth(depth_m: np.ndarray, kind: str, K: Intrinsics | None = None) -> np.ndarray:
    """One of the PoseNet paper's depth encodings (uint8), saturating above 10 m; missing depth is 0 everywhere.

    single: depth 0..10 m scaled to 0..255, (H, W). triple: the same in three channels. normals: the HHA
    module's R = 3 normals, |n| x 255 per component (needs K). jet: OpenCV COLORMAP_JET of `single`, in RGB
    order, with missing pixels set to 0 after colouring.
    """
    if kind not in ENCODINGS:
        raise SynthlocError(f"unknown depth encoding {kind!r}; expected one of {ENCODINGS}")
    d = _as_depth(depth_m, K)
    valid = valid_mask(d)
    if kind == "single":
        return _single(d)
    if kind == "triple":
        return np.repeat(_single(d)[..., None], 3, axis=2)
    if kind == "jet":
        rgb = cv2.applyColorMap(_single(d), cv2.COLORMAP_JET)[..., ::-1].copy()
        rgb[~valid] = 0
        return rgb
    if K is None:
        raise SynthlocError("the 'normals' depth encoding needs the camera intrinsics")
    n = _solve_normals(_WindowSums(d, K, valid).sums(NORMAL_R_ANGLE), K, valid)
    np.abs(n, out=n)
    n *= 255.0
    out = np.moveaxis(_to_uint8(np.nan_to_num(n, nan=0.0, copy=False)), 0, -1).copy()
    out[~valid] = 0
    return out
