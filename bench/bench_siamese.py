"""Siamese training throughput: the real data path vs the same model fed in-memory tensors.

Real path: pair shards -> `PairSet` over memory-mapped uint8 frame files -> DataLoader (`--workers` processes,
the workflow's `siamese.workers`) -> `Trainer.step` (normalise on the device, forward both branches, backward,
SGD). Reference: the same `Trainer.step` fed `--steps` distinct batches of the same pairs that already sit in
memory as uint8 tensors (no loading at all). Both run in the same process, interleaved in rounds, and the
medians are compared: data loading should cost at most 10 % of the step.

    .venv/bin/python bench/bench_siamese.py                   # default-config network (112 px, width 0.5)
    .venv/bin/python bench/bench_siamese.py --size 64 --width 0.25 --workers 0
    .venv/bin/python bench/bench_siamese.py --frames-root results/shards/frames --pairs results/shards/pairs/train

Without --pairs it builds panorama trajectories (random textures, the test suite's generator) in a temporary
folder, at the requested size, so it runs anywhere.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from synthloc import shards, siamese  # noqa: E402
from synthloc.utils import set_threads  # noqa: E402


def synthetic_pairs(root: Path, size: int, n_traj: int = 4, n: int = 120) -> dict:
    from test_shards import panorama_trajectory

    train = {f"pano{k}/t00": panorama_trajectory(root, f"pano{k}/t00", n, size, seed=k)[1] for k in range(n_traj)}
    val = {"panoval/t00": panorama_trajectory(root, "panoval/t00", n, size, seed=99)[1]}
    shards.build_shards(
        {"train": train, "val": val},
        {"train": root / "train", "val": root / "val"},
        root / "summary.csv",
        root / "hist.png",
        0.75,
        seed=1,
    )
    return {
        "train": root / "train",
        "val": root / "val",
        "frames": shards.frames_paths(root / "frames", list(train) + list(val), "hha"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--width", type=float, default=0.5)
    ap.add_argument("--batch", type=int, default=32, help="pairs per step")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=10, help="steps per round and path")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--pairs", type=Path, help="a pair-shard folder (results/shards/pairs/train)")
    ap.add_argument("--frames-root", type=Path, help="results/shards/frames of the same run")
    ap.add_argument("--modality", default="hha")
    args = ap.parse_args()
    set_threads(args.threads)

    tmp = tempfile.TemporaryDirectory(prefix="bench_siamese_")
    if args.pairs:
        if args.frames_root is None:
            ap.error("--pairs needs --frames-root")
        df = shards.read_split(args.pairs)
        ids = sorted(df["trajectory"].unique())
        data = {
            "train": args.pairs,
            "val": args.pairs,
            "frames": shards.frames_paths(args.frames_root, ids, args.modality),
        }
    else:
        data = synthetic_pairs(Path(tmp.name), args.size)
    # the schema fills the keys not given (siamese.Settings)
    cfg = siamese.Settings.from_config(
        dict(
            input_size=args.size,
            width=args.width,
            embedding_dim=128,
            margin=1.0,
            positive_overlap=0.75,
            iterations=10**6,
            batch_size=args.batch,
            lr=0.001,
            momentum=0.9,
            weight_decay=5e-4,
            warmup=0,
            lr_steps=[],
            lr_gamma=0.1,
            lrn=True,
            dropout=0.5,
            augment=True,
            checkpoint_every=10**6,
            keep_checkpoints=1,
            val_every=10**6,
            val_pairs=10,
            threshold_pairs=10,
            workers=args.workers,
        )
    )
    train = shards.PairSet(data["train"], data["frames"], args.size)
    val = shards.PairSet(data["val"], data["frames"], args.size)
    trainer = siamese.Trainer("depth", cfg, train, val, Path(tmp.name) / "ckpt", seed=0, device="cpu")
    print(
        f"{len(train)} training pairs; {args.size} px, width {args.width}, batch {args.batch} pairs "
        f"({2 * args.batch} images), {args.workers} workers, {args.threads} threads, torch "
        f"{torch.__version__}"
    )

    # the reference: `steps` distinct batches of the same pairs, gathered into memory before timing starts
    ref_rows = siamese.IterationBatches(len(train), args.batch, 1, 0, args.steps)
    in_memory = [tuple(torch.from_numpy(v) for v in train.fetch(rows)) for rows in ref_rows]
    t_global = 0

    def run_memory() -> float:
        nonlocal t_global
        t0 = time.perf_counter()
        for a, b, y in in_memory:
            trainer.step(t_global, a, b, y)
            t_global += 1
        return (time.perf_counter() - t0) / args.steps

    # one loader for the whole run, as in training (worker start-up is paid once, before the first round)
    batches = siamese.IterationBatches(len(train), args.batch, 0, 0, (args.rounds + 1) * args.steps)
    stream = iter(siamese.make_loader(train, batches, args.workers, pin_memory=False))

    def run_real() -> tuple[float, float]:
        nonlocal t_global
        t0 = time.perf_counter()
        wait = 0.0
        for _ in range(args.steps):
            w0 = time.perf_counter()
            aa, bb, yy = next(stream)
            wait += time.perf_counter() - w0
            trainer.step(t_global, aa, bb, yy)
            t_global += 1
        return (time.perf_counter() - t0) / args.steps, wait / args.steps

    run_memory()  # warm-up (allocator, oneDNN primitives) ...
    run_real()  # ... and the workers
    mem, real, waits = [], [], []
    for r in range(args.rounds):
        mem.append(run_memory())
        t, w = run_real()
        real.append(t)
        waits.append(w)
        print(
            f"round {r + 1}: in-memory {mem[-1] * 1e3:.0f} ms/step, real data path {t * 1e3:.0f} ms/step "
            f"(waiting for data {w * 1e3:.1f} ms)"
        )
    m, rr, w = statistics.median(mem), statistics.median(real), statistics.median(waits)
    imgs = 2 * args.batch
    print(f"\nin-memory tensors : {m * 1e3:7.1f} ms/step  {imgs / m:7.1f} images/s")
    print(
        f"real data path    : {rr * 1e3:7.1f} ms/step  {imgs / rr:7.1f} images/s  (DataLoader wait "
        f"{w * 1e3:.1f} ms/step)"
    )
    overhead = (rr - m) / rr
    print(
        f"ratio real / in-memory step time: {rr / m:.3f}; data loading share of the step: {100 * overhead:.1f} %"
        f" (target <= 10 %) -> {'OK' if overhead <= 0.10 else 'OVER'}"
    )
    print(
        f"time the step waits for the DataLoader: {100 * w / rr:.1f} % of the real step (the part of the "
        f"difference that is not timing noise)"
    )
    tmp.cleanup()


if __name__ == "__main__":
    main()
