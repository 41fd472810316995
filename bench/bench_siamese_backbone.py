"""Cost of a Siamese training step by backbone and loss: AlexNet (the default-config net) against EfficientNet-Lite0,
the contrastive loss against the ranking losses with their in-batch mining.

Each subject is a `Trainer` fed the same in-memory uint8 batches (no data loading; `bench_siamese.py` measures the
data path), and `Trainer.step` (normalise, both branches, loss, backward, SGD) is timed; the subjects' steps
interleave one by one in a rotating order, so a burst of load from another process falls on all alike, and the
medians over `--rounds` runs are printed as ms per step, images/s and the ratio to AlexNet + contrastive, beside
CPU seconds of the process (the steadier figure on a shared machine) and what a default run's `iterations` would
take at that speed. The precision is `--precision` (default auto: what a default run resolves to here).

    .venv/bin/python bench/bench_siamese_backbone.py                       # 112 px, batch 32 pairs
    .venv/bin/python bench/bench_siamese_backbone.py --steps 4 --rounds 3 --precision fp32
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
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from bench_siamese import load, settings, synthetic_pairs  # noqa: E402

from synthloc import precision, siamese  # noqa: E402
from synthloc.contracts import shards as shard_files  # noqa: E402
from synthloc.utils import set_threads  # noqa: E402

SUBJECTS = {  # label -> siamese keys
    "alexnet contrastive": {},
    "alexnet triplet": {"loss": "triplet"},
    "alexnet multi-similarity": {"loss": "multi_similarity"},
    "efficientnet_lite0 contrastive": {"backbone": "efficientnet_lite0"},
    "efficientnet_lite0 imagenet triplet": {"backbone": "efficientnet_lite0", "init": "imagenet", "loss": "triplet"},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--width", type=float, default=0.5, help="AlexNet width (EfficientNet has none)")
    ap.add_argument("--batch", type=int, default=32, help="pairs per step")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=4, help="timed steps per run")
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--precision", choices=["auto", "fp32", "bf16"], default="auto")
    ap.add_argument("--iterations", type=int, default=2000, help="a run's iterations, for the minutes column")
    args = ap.parse_args()
    args.no_lrn, args.workers = False, 0
    set_threads(args.threads)
    tmp = tempfile.TemporaryDirectory(prefix="bench_backbone_")
    data = synthetic_pairs(Path(tmp.name), args.size)
    train = shard_files.PairSet(data["train"], data["frames"], args.size)
    val = shard_files.PairSet(data["val"], data["frames"], args.size)
    base = settings(args, args.precision, "auto").as_dict()
    trainers = {
        label: siamese.Trainer(
            "depth",
            siamese.Settings.from_config({**base, **keys}),
            train,
            val,
            Path(tmp.name) / "ckpt" / str(k),
            seed=0,
            device="cpu",
        )
        for k, (label, keys) in enumerate(SUBJECTS.items())
    }
    pol = precision.resolve("siamese", args.precision, "auto", "cpu")
    print(
        f"{args.size} px, batch {args.batch} pairs ({2 * args.batch} images), AlexNet width {args.width}, "
        f"{args.threads} threads, {pol.label()} ({pol.reason}), torch {torch.__version__}\n{load()} (start)"
    )
    rows = siamese.IterationBatches(len(train), args.batch, 1, 0, args.steps + args.warmup)
    batches = [tuple(torch.from_numpy(v) for v in train.fetch(r)) for r in rows]
    clock = dict.fromkeys(trainers, 0)

    def step(label: str, batch) -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        trainers[label].step(clock[label], *batch)
        clock[label] += 1
        return time.perf_counter() - t0, time.process_time() - c0

    for label in trainers:
        for b in batches[: args.warmup]:
            step(label, b)
    wall = {label: [] for label in trainers}
    cpu = {label: [] for label in trainers}
    for r in range(args.rounds):
        w, c = dict.fromkeys(trainers, 0.0), dict.fromkeys(trainers, 0.0)
        for k, b in enumerate(batches[args.warmup :]):
            labels = list(trainers)
            labels = labels[(r + k) % len(labels) :] + labels[: (r + k) % len(labels)]
            for label in labels:
                dw, dc = step(label, b)
                w[label] += dw
                c[label] += dc
        for label in trainers:
            wall[label].append(w[label] / args.steps)
            cpu[label].append(c[label] / args.steps)
        print(f"round {r + 1}: " + ", ".join(f"{x} {wall[x][-1] * 1e3:.0f} ms" for x in trainers) + f"; {load()}")
    ref = statistics.median(wall["alexnet contrastive"])
    print(f"\nmedians of {args.rounds} interleaved runs of {args.steps} steps:")
    for label in trainers:
        s, cs = statistics.median(wall[label]), statistics.median(cpu[label])
        print(
            f"  {label:36s} {s * 1e3:7.0f} ms/step  {2 * args.batch / s:6.1f} images/s  {s / ref:5.2f}x  "
            f"({cs * 1e3:.0f} ms CPU/step);  {args.iterations} iterations: {args.iterations * s / 60:5.1f} min"
        )
    print(load() + " (end)")


if __name__ == "__main__":
    main()
