"""HHA and the PoseNet depth encodings: golden reference images, an analytic box room, known values."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from synthloc import encodings as E
from synthloc.geometry import Intrinsics
from synthloc.utils import SynthlocError

# NYU v2 colour camera of the golden data, calibrated in MATLAB's 1-based pixel convention; the project's
# Intrinsics are 0-based, hence cx - 1, cy - 1 (the same X = (u - cx) Z / fx as the reference computes).
NYU = Intrinsics(640, 480, 518.85790117450188, 519.46961112127485, 325.58244941119034 - 1.0, 253.73616633400465 - 1.0)


@pytest.fixture(scope="module")
def golden(shared_data):
    d = shared_data / "hha"
    read = lambda name: cv2.imread(str(d / name), cv2.IMREAD_UNCHANGED)  # noqa: E731
    depth = read("0.png").astype(np.float64) / 10000.0
    raw = read("0_raw.png").astype(np.float64) / 10000.0
    return depth, raw, read("hha.png")[..., ::-1], read("hha_complete.png")[..., ::-1]


def collinear_windows(mask: np.ndarray, R: int) -> np.ndarray:
    """True where the valid pixels of the (2R+1)^2 window lie on one line (fewer than 3 included).

    The determinant of sum (du, dv, 1)(du, dv, 1)^T over the window's valid offsets, exact in integers.
    """
    from scipy.signal import correlate2d

    off = np.arange(-R, R + 1, dtype=np.float64)
    k = {0: np.ones_like(off), 1: off, 2: off * off}
    m = mask.astype(np.float64)
    s = {
        (i, j): correlate2d(m, np.outer(k[j], k[i]), mode="same")
        for i, j in [(2, 0), (1, 1), (1, 0), (0, 2), (0, 1), (0, 0)]
    }
    M = np.stack(
        [
            np.stack([s[2, 0], s[1, 1], s[1, 0]], -1),
            np.stack([s[1, 1], s[0, 2], s[0, 1]], -1),
            np.stack([s[1, 0], s[0, 1], s[0, 0]], -1),
        ],
        -2,
    )
    return np.abs(np.linalg.det(M)) < 0.5


def _agreement(ours: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    diff = np.abs(ours.astype(int) - ref.astype(int)).max(axis=-1)
    return float((diff <= 1).mean()), float((diff == 0).mean())


def test_golden_hha_with_raw_mask(golden):
    """hha.png (D = 0.png, RD = 0_raw.png): >= 99 % of pixels within 1 grey level (measured 99.2 %).

    What differs: pixels (in or beside raw-depth holes) whose 7x7 window holds only a few raw points, all on
    one line. Such a window defines no plane: the reference returns rounding noise there, this encoder NaN
    (angle 180). Every differing pixel is such a pixel; elsewhere the two agree.
    """
    depth, raw, ref, _ = golden
    ours = E.hha(depth, NYU, raw_depth_m=raw)
    assert ours.shape == (480, 640, 3) and ours.dtype == np.uint8
    within1, _ = _agreement(ours, ref)
    assert within1 >= 0.99
    diff = np.abs(ours.astype(int) - ref.astype(int)).max(axis=-1) > 1
    assert (collinear_windows(raw > 0, 3)[diff]).all(), "differences where the window defines a plane"
    # the disparity channel does not involve normals or gravity: identical everywhere
    assert np.array_equal(ours[..., 0], ref[..., 0])


def test_golden_hha_complete(golden):
    """hha_complete.png (D = RD = 0.png): every pixel within 1 level, >= 99.9 % identical (float32 rounding)."""
    depth, _, _, ref = golden
    ours = E.hha(depth, NYU, raw_depth_m=depth)
    within1, exact = _agreement(ours, ref)
    assert within1 == 1.0
    assert exact >= 0.999
    assert np.array_equal(E.hha(depth, NYU), ours)  # raw = depth is the default


def test_missing_depth_is_zero_everywhere(golden):
    depth, _, _, _ = golden
    d = depth.copy()
    d[100:150, 200:260] = 0.0
    d[300, 10] = np.nan
    out = E.hha(d, NYU)
    assert (out[100:150, 200:260] == 0).all() and (out[300, 10] == 0).all()
    assert (out[d > 0] > 0).any(axis=-1).all()


# ------------------------------------------------------------------------------------------- box room


def box_room(K: Intrinsics, pitch_deg: float, roll_deg: float = 0.0, cam_h: float = 1.5, ceiling: float = 2.7):
    """Analytic z-depth of a 4 x 2.7 x 7 m box room seen from inside; room frame y down, floor at y = cam_h.

    Returns depth, gravity in the camera frame, the room surface each pixel sees (0 x-walls, 1 floor,
    2 ceiling, 3 z-walls) and each pixel's true height above the floor in metres.
    """
    a = (np.arange(K.width) - K.cx) / K.fx
    b = (np.arange(K.height) - K.cy) / K.fy
    aa, bb = np.meshgrid(a, b)
    rays = np.stack([aa, bb, np.ones_like(aa)], axis=-1)
    p, r = np.deg2rad(pitch_deg), np.deg2rad(roll_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    R = rx @ rz  # camera -> room
    d = rays @ R.T
    lo = np.array([-2.0, -(ceiling - cam_h), -3.0])
    hi = np.array([2.0, cam_h, 4.0])
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, hi / d, np.where(d < 0, lo / d, np.inf))
    axis = t.argmin(axis=-1)
    depth = t.min(axis=-1)  # rays have camera z = 1: t is z-depth
    surface = np.select([axis == 0, (axis == 1) & (d[..., 1] > 0), axis == 1], [0, 1, 2], 3)
    height = cam_h - depth * d[..., 1]
    return depth, R.T @ np.array([0.0, 1.0, 0.0]), surface, height


BOX_K = Intrinsics(320, 240, 150.0, 150.0, 159.5, 119.5)


def _interior(mask: np.ndarray, r: int = 4) -> np.ndarray:
    """Pixels of `mask` at least r pixels away from its border (windows that see a single surface)."""
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)).astype(bool)


@pytest.mark.parametrize("known_gravity", [True, False])
def test_box_room_channels(known_gravity):
    """Walls map to 128, upward surfaces seen from above (the floor) to 38, the ceiling to 218.

    The reference orients normals away from the camera (n . p >= 0) and measures their angle with the downward
    gravity: a floor's normal points down into the floor (0 degrees, 38), a ceiling's up (180 degrees, 218). The
    golden image agrees: its B = 218 pixels are 2.2-2.6 m high, its B = 38 pixels below 1 m. (The issue text and
    hha.md's "floor about 218" have the two swapped.)
    """
    depth, g, surface, height = box_room(BOX_K, pitch_deg=-10.0, roll_deg=5.0)
    out = E.hha(depth, BOX_K, gravity_cam=g if known_gravity else None)
    Rch, G, B = (out[..., i].astype(int) for i in range(3))
    walls = _interior((surface == 0) | (surface == 3)) & ~_interior(surface == 1, 0) & ~_interior(surface == 2, 0)
    floor, ceil = _interior(surface == 1), _interior(surface == 2)
    assert floor.sum() > 1000 and ceil.sum() > 500 and walls.sum() > 5000
    for mask, level in ((walls, 128), (floor, 38), (ceil, 218)):
        assert np.abs(np.median(B[mask]) - level) <= 1
        assert (np.abs(B[mask] - level) <= 2).mean() > 0.98
    # height above the floor in cm (the floor is visible, so it is the lowest point), up to 2.55 m
    true_cm = np.clip(np.rint(height * 100), 0, 255)
    assert (np.abs(G - true_cm) <= 1).mean() > 0.99
    on_walls = walls & (height < 2.5)
    assert np.corrcoef(G[on_walls], height[on_walls])[0, 1] > 0.999
    # disparity: 31000 / max(z_cm, 100), rounded half to even
    assert np.array_equal(Rch, np.clip(np.rint(31000.0 / np.maximum(depth * 100, 100)), 0, 255))


def test_floor_rule():
    """A lowest point less than 90 cm below the camera: the floor is assumed 130 cm below it."""
    depth, g, surface, height = box_room(BOX_K, pitch_deg=35.0)  # looking up: no floor in view
    assert not (surface == 1).any()
    out = E.hha(depth, BOX_K, gravity_cam=g)
    lowest_drop = (1.5 - height.min()) * 100
    assert lowest_drop < 90
    expected = np.clip(np.rint((height - 1.5) * 100 + 130), 0, 255)
    assert (np.abs(out[..., 1].astype(int) - expected) <= 1).mean() > 0.99


@pytest.mark.parametrize("pitch, roll", [(-25.0, 10.0), (-5.0, -20.0), (-40.0, 0.0)])
def test_gravity_estimation_recovers_tilt(pitch, roll):
    depth, g, _, _ = box_room(BOX_K, pitch_deg=pitch, roll_deg=roll)
    est = E.estimate_gravity(depth, BOX_K)
    assert np.degrees(np.arccos(np.clip(est @ g, -1, 1))) < 0.5
    assert np.isclose(np.linalg.norm(est), 1.0)


def test_normals_of_planes():
    K = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    flat = np.full((48, 64), 2.0)
    n = E.normals(flat, K, R=3)
    assert np.allclose(n[5:-5, 5:-5], [0, 0, 1], atol=1e-5)  # away from the camera
    # plane through (0, 0, 2) tilted about x: z = 2 + 0.5 y  ->  normal ~ (0, -0.5, 1), oriented n . p >= 0
    b = (np.arange(48) - K.cy) / K.fy
    z = np.repeat((2.0 / (1 - 0.5 * b))[:, None], 64, axis=1)
    n = E.normals(z, K, R=3)
    expect = np.array([0, -0.5, 1]) / np.linalg.norm([0, -0.5, 1])
    assert np.allclose(n[5:-5, 5:-5], expect, atol=1e-4)
    with pytest.raises(SynthlocError, match="camera is 64x48"):
        E.normals(np.ones((10, 10)), K)


def test_hha_rejects_bad_gravity_and_shapes():
    K = Intrinsics(16, 12, 10.0, 10.0, 7.5, 5.5)
    with pytest.raises(SynthlocError, match="gravity"):
        E.hha(np.ones((12, 16)), K, gravity_cam=np.zeros(3))
    with pytest.raises(SynthlocError, match="raw depth"):
        E.hha(np.ones((12, 16)), K, raw_depth_m=np.ones((5, 5)))


# --------------------------------------------------------------------------------------- PoseNet encodings

KNOWN = np.array([[0.0, 0.01, 1.0, 5.0], [10.0, 12.0, np.nan, 3.3]])


def test_single_and_triple_values():
    K = Intrinsics(4, 2, 2.0, 2.0, 1.5, 0.5)
    single = E.encode_depth(KNOWN, "single", K)
    # 0.01 m -> 0.255 -> 0; 1 m -> 25.5 -> 26 (half to even); 5 m -> 127.5 -> 128; 10 and 12 m saturate
    assert single.dtype == np.uint8 and single.shape == (2, 4)
    assert single.tolist() == [[0, 0, 26, 128], [255, 255, 0, 84]]
    triple = E.encode_depth(KNOWN, "triple")
    assert triple.shape == (2, 4, 3) and (triple == single[..., None]).all()


def test_jet_is_rgb_and_zero_where_missing():
    jet = E.encode_depth(KNOWN, "jet")
    assert jet.shape == (2, 4, 3)
    assert (jet[0, 0] == 0).all() and (jet[1, 2] == 0).all()  # missing: 0 after colouring
    # a valid 1 cm depth encodes as 0 in `single`, yet is coloured (JET of 0 is dark blue: RGB (0, 0, 128))
    assert jet[0, 1].tolist() == [0, 0, 128]
    # JET of 255 is dark red: RGB (128, 0, 0), so channels are in RGB order
    assert jet[1, 0].tolist() == [128, 0, 0] and jet[1, 1].tolist() == [128, 0, 0]
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[None], cv2.COLORMAP_JET)[0, :, ::-1]
    assert jet[0, 3].tolist() == lut[128].tolist()


def test_normals_encoding():
    K = Intrinsics(40, 30, 40.0, 40.0, 19.5, 14.5)
    b = (np.arange(30) - K.cy) / K.fy
    z = np.repeat((2.0 / (1 - 0.5 * b))[:, None], 40, axis=1)  # normal (0, -0.5, 1) / |.|
    z[0:3, 0:3] = 0.0
    enc = E.encode_depth(z, "normals", K)
    assert enc.shape == (30, 40, 3) and enc.dtype == np.uint8
    expect = np.rint(np.abs(np.array([0, -0.5, 1]) / np.linalg.norm([0, -0.5, 1])) * 255)
    assert (np.abs(enc[8:-5, 8:-5].astype(int) - expect) <= 1).all()
    assert (enc[0:3, 0:3] == 0).all()
    with pytest.raises(SynthlocError, match="intrinsics"):
        E.encode_depth(z, "normals")
    with pytest.raises(SynthlocError, match="unknown depth encoding"):
        E.encode_depth(z, "hha")
    assert E.ENCODINGS == ("single", "triple", "normals", "jet")


def test_camera_gravity_from_pose():
    """A camera looking along world +x, z up (OpenCV axes: x right = -y_world, y down = -z_world)."""
    R_wc = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = R_wc
    assert np.allclose(E.camera_gravity(T), [0.0, 1.0, 0.0])
    depth, g, _, _ = box_room(BOX_K, pitch_deg=-20.0)
    assert np.allclose(E.camera_gravity(np.eye(4), gravity_world=g), g)
    with pytest.raises(SynthlocError, match="4x4"):
        E.camera_gravity(np.eye(3))
