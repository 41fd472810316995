"""The reference runs of tests/test_precision.py: a few steps of a tiny Siamese net and a tiny PoseNet, hashed.

`siamese_run` builds a `Trainer` on panorama pair shards and calls `Trainer.step` on seeded in-memory uint8
batches (no DataLoader, no pair sampling: the weights depend on the trainer alone, not on how a data helper
draws pairs); `posenet_run` trains `posenet.training.train` on seeded random frames for two epochs. Both run on
one thread (reductions split over threads round differently) and return (SHA-256 of the weights, losses).

The fp32 checksums in test_precision.py were recorded by running these functions on main's code before the
precision policy existed (commit d17443d, torch 2.13.0+cpu, AVX512 capability, x86_64; PoseNet's again on 3ccec6c,
whose loss changed on purpose): `precision: fp32` must be that unchanged code path, bit for bit. Run this file to print
the figures of the current code (`fp32` as the argument passes `precision: fp32`):

    PYTHONPATH=src .venv/bin/python tests/precision_reference.py
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from helpers.shards import panorama_shards
from helpers.siamese import TINY

SIAMESE = TINY  # the learning tests' tiny Siamese settings (tests/helpers/siamese.py)
POSENET = dict(
    resize=[64, 56],
    crop=48,
    width=0.125,
    lrn=False,
    channels_last=True,
    amp=True,
    optimizer="adam",
    lr=1e-3,
    momentum=0.9,
    weight_decay=0.0,
    lr_schedule="constant",
    lr_step_epochs=80,
    lr_gamma=0.94,
    epochs=2,
    batch_size=8,
    beta=300.0,
    head_weights=[0.3, 0.3, 1.0],
    dropout_aux=0.5,
    dropout_final=0.5,
    input_norm="dataset",
    init_pose_bias=True,
)
SIAMESE_STEPS = 4


def weights_sha256(state: dict) -> str:
    """SHA-256 (16 hex digits) of a state_dict's tensors in key order, as contiguous fp32 CPU bytes."""
    h = hashlib.sha256()
    for k in sorted(state):
        v = state[k]
        if not torch.is_tensor(v) or not v.is_floating_point():
            continue
        h.update(k.encode())
        h.update(v.detach().float().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


@contextlib.contextmanager
def one_thread():
    """One intra-op thread and the caller's deterministic-algorithms flag back afterwards (the trainers set it)."""
    n, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)
        torch.use_deterministic_algorithms(det)


def siamese_batches(steps: int = SIAMESE_STEPS, n: int = 16, size: int = 48) -> list:
    """`steps` seeded (a, b, y) batches: uint8 N x S x S x 3 frames and float labels, half positive."""
    g = torch.Generator().manual_seed(0)
    out = []
    for t in range(steps):
        a = torch.randint(0, 256, (n, size, size, 3), generator=g, dtype=torch.uint8)
        b = torch.randint(0, 256, (n, size, size, 3), generator=g, dtype=torch.uint8)
        y = ((torch.arange(n) + t) % 2).float()
        out.append((a, b, y))
    return out


def siamese_pairs(root: Path):
    """Train and validation `PairSet`s over panorama shards (the trainer needs them to exist; the weights of
    `siamese_run` do not depend on them)."""
    from synthloc.contracts.shards import PairSet

    p = panorama_shards(root, n_train=2, n=24, size=48)
    return PairSet(p["train_dir"], p["frames"], 48), PairSet(p["val_dir"], p["frames"], 48)


def siamese_trainer(root: Path, pairs=None, **extra):
    """A `Trainer` of the tiny depth net (seed 11, CPU) with `extra` siamese keys."""
    from synthloc import siamese

    train, val = pairs or siamese_pairs(root)
    cfg = siamese.Settings.from_config(dict(SIAMESE, **extra))
    return siamese.Trainer("depth", cfg, train, val, Path(root) / "ckpt", seed=11, device="cpu")


def siamese_run(root: Path, pairs=None, **extra) -> tuple[str, list]:
    """(weights SHA-256, losses) after `SIAMESE_STEPS` `Trainer.step`s on `siamese_batches`."""
    with one_thread():
        trainer = siamese_trainer(root, pairs, **extra)
        losses = [trainer.step(t, a, b, y) for t, (a, b, y) in enumerate(siamese_batches())]
        return weights_sha256(trainer.branch.state_dict()), losses


def posenet_frames(root: Path, n: int = 24) -> tuple[Path, Path]:
    """Seeded random uint8 (n, 56, 64, 3) frames and a frame table of random poses (unit quaternions, qw >= 0)."""
    r = np.random.default_rng(0)
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    npy, tsv = root / "frames.npy", root / "frames.tsv"
    np.save(npy, r.integers(0, 256, (n, 56, 64, 3), dtype=np.uint8))
    q = r.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, 3:])
    xyz = r.normal(size=(n, 3))
    t = np.arange(n) / 10.0
    table = pd.DataFrame({"folder": "box", "frame": np.arange(n), "timestamp": t, "stamp": t})
    for k, c in enumerate(["tx", "ty", "tz"]):
        table[c] = xyz[:, k]
    for k, c in enumerate(["qx", "qy", "qz", "qw"]):
        table[c] = q[:, k]
    table.to_csv(tsv, sep="\t", index=False, float_format="%.9f")
    return npy, tsv


def posenet_run(root: Path, **extra) -> tuple[str, dict]:
    """(weights SHA-256, meta) of `training.train` on `posenet_frames` ("triple", seed 5, CPU) with `extra` keys."""
    from synthloc.posenet import training

    root = Path(root)
    npy, tsv = posenet_frames(root)
    with one_thread():
        meta = training.train(
            "triple", npy, tsv, root / "model.pt", root / "log.csv", dict(POSENET, **extra), 5, "box", "cpu"
        )
    state = torch.load(root / "model.pt", map_location="cpu", weights_only=True)["state_dict"]
    return weights_sha256(state), meta


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        extra = {"precision": "fp32"} if len(sys.argv) > 1 and sys.argv[1] == "fp32" else {}
        s, losses = siamese_run(Path(tmp) / "s", **extra)
        p, meta = posenet_run(Path(tmp) / "p", **extra)
        print(f"torch {torch.__version__}, capability {torch.backends.cpu.get_cpu_capability()}")
        print(f"siamese {s} losses {[round(v, 6) for v in losses]}")
        print(f"posenet {p} final loss {meta['final_loss']}")
