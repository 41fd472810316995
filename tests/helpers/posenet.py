"""A tiny analytic box room for the PoseNet tests: exact ray-plane depth and coloured walls seen along circling
cameras, written as TUM folders (`make_room`: two lit training folders and one dim test folder), its encoded frames
(`encoded`), the tiny PoseNet settings (`TINY`, the schema's with a few overrides), and the fixtures `room` (the
box room, module scope) and `one_thread` (autouse where a test module binds it: torch on one thread for it)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from synthloc.geometry import Intrinsics, look_at
from synthloc.io.images import write_depth_png, write_rgb_png
from synthloc.io.tum_folder import frame_name, write_sequence_lists
from synthloc.plan_posenet import POSENET_NON_TRAINING_KEYS
from synthloc.schema import complete


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Tiny networks gain nothing from threads, and on a shared, loaded machine two OpenMP threads that wait for
    each other make a step 10-40x slower."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


ROOM = np.array([4.0, 3.5, 2.5])
WALL_RGB = np.array([[200, 60, 60], [60, 200, 60], [60, 60, 200], [200, 200, 60], [120, 120, 120], [230, 230, 230]])
# the schema's `posenet` training settings (what the workflow's train_posenet gets, `Plan.posenet_train_settings`)
# with only what a tiny test must change: small frames, a narrow net, a few full-batch epochs, no dropout
TINY_OVERRIDES = dict(
    resize=[64, 48],
    crop=48,
    width=0.125,
    channels_last=True,
    lr_schedule="constant",
    epochs=3,
    batch_size=8,
    dropout_aux=0.0,
    dropout_final=0.0,
    precision="fp32",  # the same numbers on a CPU with native bf16 (auto would pick bf16 there)
)
TINY = {k: v for k, v in complete(TINY_OVERRIDES, "posenet").items() if k not in POSENET_NON_TRAINING_KEYS}


def box_room_frame(T: np.ndarray, K: Intrinsics, dim: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Exact z-depth and wall colours seen from camera-to-world pose T inside the box [0, ROOM]."""
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, dtype=float)], -1)
    d = d_cam @ T[:3, :3].T
    p = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (0.0 - p) / d
        t_hi = (ROOM - p) / d
    t = np.where(t_lo > 0, t_lo, np.inf), np.where(t_hi > 0, t_hi, np.inf)
    cand = np.concatenate(t, axis=-1)  # (H, W, 6): x=0, y=0, z=0, x=L, y=D, z=H
    wall = np.argmin(cand, axis=-1)
    depth = np.min(cand, axis=-1)  # ray z in camera = 1, so t is z-depth
    hit = p + depth[..., None] * d
    stripes = (np.floor(hit.sum(-1) * 2) % 2)[..., None] * 40
    rgb = np.clip(WALL_RGB[wall] - stripes, 0, 255)
    if dim:
        rgb = rgb * 0.08 + np.random.default_rng(0).normal(0, 4, rgb.shape)
    return depth.astype(np.float32), np.clip(rgb, 0, 255).astype(np.uint8)


def tum_folder(path, poses: np.ndarray, K: Intrinsics, t0: float = 0.0, dim: bool = False):
    (path / "depth").mkdir(parents=True)
    (path / "rgb").mkdir()
    stamps = t0 + np.arange(len(poses)) / 10.0
    names = [frame_name(t) for t in stamps]
    for T, n in zip(poses, names):
        depth, rgb = box_room_frame(T, K, dim)
        write_depth_png(path / "depth" / n, depth)
        write_rgb_png(path / "rgb" / n, rgb)
    write_sequence_lists(path, stamps, [f"depth/{n}" for n in names], [f"rgb/{n}" for n in names], poses)
    (path / "camera.yaml").write_text(
        f"width: {K.width:d}\nheight: {K.height:d}\nfx: {K.fx:f}\nfy: {K.fy:f}\ncx: {K.cx:f}\ncy: {K.cy:f}\n"
        "depth_scale: 5000\n"
    )
    return str(path)


def circle_poses(n: int, phase: float = 0.0, radius: float = 0.8) -> np.ndarray:
    """A camera circling a point off the room centre (a box is symmetric), looking outwards, turning a full circle."""
    a = phase + np.linspace(0, 2 * np.pi, n, endpoint=False)
    c = np.array([1.5, 1.4])
    pos = np.stack([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a), 1.2 + 0.2 * np.sin(2 * a)], 1)
    target = pos + np.stack([np.cos(a + 0.6), np.sin(a + 0.6), np.full(n, -0.1)], 1)
    return look_at(pos, target)


K_TINY = Intrinsics(80, 60, 70.0, 70.0, 39.5, 29.5)


def make_room(root):
    """Two training folders (lights on) and one dim test folder of the box room under `root`."""
    train = [
        tum_folder(root / "t00", circle_poses(24), K_TINY),
        tum_folder(root / "t01", circle_poses(24, 0.13, 0.7), K_TINY, t0=0.0),
    ]
    test = [tum_folder(root / "t02", circle_poses(12, 0.07, 0.75), K_TINY, dim=True)]
    return root, train, test


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """The box room (`make_room`); `encoded` adds its encoded frames."""
    return make_room(tmp_path_factory.mktemp("posenet_room"))


def encoded(room, kind, split):
    root, train, test = room
    npy = root / "frames" / f"{split}_{kind}.npy"
    if not npy.exists():
        from synthloc import posenet

        posenet.encode(train if split == "train" else test, kind, TINY["resize"], None, npy, npy.with_suffix(".tsv"))
    return npy, npy.with_suffix(".tsv")
