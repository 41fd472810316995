"""Tiny pair-shard data (synthloc.shards): the paper's sampling, panorama trajectories and their shards, a tiny TUM
folder. Used by test_shards and the learning tests (Siamese, descriptors, baselines, interruptions, precision)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synthloc import shards
from synthloc.contracts import frames as frames_file
from synthloc.geometry import Intrinsics, write_camera_yaml
from synthloc.io.images import write_depth_png, write_rgb_png
from synthloc.io.tum_folder import write_gravity, write_sequence_lists
from synthloc.pair_sampling import Sampling
from synthloc.schema import complete

PAIRS_PER_SHARD = complete({}, "shards")["pairs_per_shard"]


def paper_sampling(**fields) -> Sampling:
    """The paper's balanced sampling (no hard negatives, positives at any lag; the schema's other defaults)."""
    return Sampling.defaults(**{"hard_share": 0.0, "positive_min_gap_s": 0.0, **fields})


PAPER_BUILD = {"sampling": paper_sampling(), "pairs_per_shard": PAIRS_PER_SHARD}


def panorama_trajectory(
    root: Path, tid: str, n: int = 40, size: int = 48, seed: int = 0, modality: str = "hha"
) -> tuple[Path, Path]:
    """A camera panning along a random smooth panorama: frames (uint8 n x size x size x 3) and an overlap
    matrix O_ij = max(0, 1 - |x_i - x_j| / size) (x = crop offset), as the frames and overlap stages write them.
    The task is learnable (overlapping crops share texture), so training on it must make progress."""
    import cv2

    r = np.random.default_rng(seed)
    width = size * 4
    pano = r.integers(0, 256, (size // 4, width // 4, 3)).astype(np.uint8)
    pano = cv2.GaussianBlur(cv2.resize(pano, (width, size), interpolation=cv2.INTER_CUBIC), (0, 0), 1.5)
    x = np.linspace(0, width - size, n).astype(int)
    frames = np.stack([pano[:, xi : xi + size] for xi in x])
    O = np.clip(1 - np.abs(x[:, None] - x[None, :]) / size, 0, 1).astype(np.float32)
    fpath = root / "frames" / tid / f"{modality}.npy"
    opath = root / "overlap" / tid / "overlap.npy"
    fpath.parent.mkdir(parents=True, exist_ok=True)
    opath.parent.mkdir(parents=True, exist_ok=True)
    np.save(fpath, frames)
    np.save(opath, O)
    return fpath, opath


def panorama_shards(root: Path, n_train: int = 3, n: int = 40, size: int = 48) -> dict:
    """Train/val pair shards over panorama trajectories; returns the paths a Siamese run needs."""
    train = {f"pano{k}/t00": panorama_trajectory(root, f"pano{k}/t00", n, size, seed=k)[1] for k in range(n_train)}
    val = {"panoval/t00": panorama_trajectory(root, "panoval/t00", n, size, seed=100)[1]}
    dirs = {"train": root / "pairs" / "train", "val": root / "pairs" / "val"}
    shards.build_shards(
        {"train": train, "val": val}, dirs, root / "summary.csv", root / "hist.png", **PAPER_BUILD, seed=3
    )
    frames = frames_file.frames_paths(root / "frames", list(train) + list(val), "hha")
    return {"train_dir": dirs["train"], "val_dir": dirs["val"], "frames": frames}


def tum_folder(root: Path, n: int = 4, w: int = 80, h: int = 60, gravity: bool = True, seed: int = 0) -> Path:
    """A tiny TUM RGB-D folder: a tilted plane in front of the camera plus a box, random colour images."""
    root.mkdir(parents=True, exist_ok=True)
    K = Intrinsics(w, h, 0.8 * w, 0.8 * w, (w - 1) / 2, (h - 1) / 2)
    r = np.random.default_rng(seed)
    t = 1.0 + np.arange(n) / 30.0
    dn, rn, poses = [], [], []
    vv, uu = np.mgrid[0:h, 0:w]
    for k in range(n):
        depth = 1.5 + 0.01 * vv + 0.1 * k
        depth[h // 3 : h // 2, w // 3 : w // 2] -= 0.4
        depth[0, 0] = 0.0
        d_name, r_name = f"depth/{t[k]:.6f}.png", f"rgb/{t[k]:.6f}.png"
        write_depth_png(root / d_name, depth)
        write_rgb_png(root / r_name, r.integers(0, 256, (h, w, 3), dtype=np.uint8))
        T = np.eye(4)
        T[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)  # camera looking along world +y
        T[0, 3] = 0.05 * k
        T[2, 3] = 1.3
        dn.append(d_name)
        rn.append(r_name)
        poses.append(T)
    write_sequence_lists(root, t, dn, rn, np.stack(poses))
    write_camera_yaml(root / "camera.yaml", K)
    if gravity:
        write_gravity(root / "gravity.txt")
    return root
