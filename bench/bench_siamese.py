"""Siamese training throughput: the four precision policies, and the real data path at the chosen one.

1. Precision (`siamese.precision`, `siamese.channels_last`; `synthloc.precision`): `Trainer.step` (normalise on
   the device, forward both branches, contrastive loss, backward, SGD) of fp32, bf16, fp32 + channels-last and
   bf16 + channels-last trainers, each fed the same `--steps` in-memory uint8 batches (no loading at all), in one
   process: a round is one run of `--steps` steps of every policy, their steps interleaved one by one in a
   rotating order (a burst of load from another process then falls on every policy alike); the medians over
   the rounds and their ratios to fp32 are what `precision: auto` was decided by. Images per CPU second of the
   process are printed beside images/s: on a shared machine they are the steadier figure.
   The fc6 inference of validation and the descriptors (`--steps` batches of 2 x `--batch` frames a run, eval
   mode) likewise, per policy: `auto` decides training and inference apart.
2. Data loading at that speed: the `--policy` trainer (default: what `auto` resolves to here) fed by the real
   data path (pair shards -> `PairSet` over memory-mapped uint8 frame files -> DataLoader with `--workers`
   processes, the workflow's `siamese.workers`) against the same in-memory batches, interleaved with the
   rounds above: data loading should cost at most 10 % of the step.

    .venv/bin/python bench/bench_siamese.py                   # default-config network (112 px, width 0.5)
    .venv/bin/python bench/bench_siamese.py --size 64 --width 0.25 --workers 0
    .venv/bin/python bench/bench_siamese.py --frames-root results/shards/frames --pairs results/shards/pairs/train

Without --pairs it builds panorama trajectories (random textures, the test suite's generator) in a temporary
folder, at the requested size, so it runs anywhere. The load average is printed before and after: the machine
may be shared.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from synthloc import precision, shards, siamese  # noqa: E402
from synthloc.contracts import frames as frames_file  # noqa: E402
from synthloc.contracts import shards as shard_files  # noqa: E402
from synthloc.pair_sampling import Sampling  # noqa: E402
from synthloc.schema import complete  # noqa: E402
from synthloc.utils import set_threads  # noqa: E402

POLICIES = {  # label -> (siamese.precision, siamese.channels_last)
    "fp32": ("fp32", False),
    "bf16": ("bf16", False),
    "fp32 + channels-last": ("fp32", True),
    "bf16 + channels-last": ("bf16", True),
}


def synthetic_pairs(root: Path, size: int, n_traj: int = 4, n: int = 120) -> dict:
    from helpers.shards import panorama_trajectory

    train = {f"pano{k}/t00": panorama_trajectory(root, f"pano{k}/t00", n, size, seed=k)[1] for k in range(n_traj)}
    val = {"panoval/t00": panorama_trajectory(root, "panoval/t00", n, size, seed=99)[1]}
    shards.build_shards(
        {"train": train, "val": val},
        {"train": root / "train", "val": root / "val"},
        root / "summary.csv",
        root / "hist.png",
        # the paper's sampling, not the workflow's default: the bench's panoramas carry no camera poses, which hard
        # negatives and the positives' time gap need; T and the cap are the schema's
        sampling=Sampling.defaults(hard_share=0.0, positive_min_gap_s=0.0),
        seed=1,
        pairs_per_shard=complete({}, "shards")["pairs_per_shard"],
    )
    return {
        "train": root / "train",
        "val": root / "val",
        "frames": frames_file.frames_paths(root / "frames", list(train) + list(val), "hha"),
    }


def settings(args, prec: str, channels_last) -> siamese.Settings:
    """The bench's `siamese` block (the schema fills the keys not given)."""
    return siamese.Settings.from_config(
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
            lrn=not args.no_lrn,
            dropout=0.0,
            augment=True,
            checkpoint_every=10**6,
            keep_checkpoints=1,
            val_every=10**6,
            val_pairs=10,
            threshold_pairs=10,
            workers=args.workers,
            precision=prec,
            channels_last=channels_last,
        )
    )


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--width", type=float, default=0.5)
    ap.add_argument("--batch", type=int, default=32, help="pairs per step")
    ap.add_argument("--no-lrn", action="store_true", help="drop the LRN layers (siamese.lrn: false)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=8, help="steps per run (a round has one run of each policy)")
    ap.add_argument("--warmup", type=int, default=2, help="warm-up steps per policy")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--policy", choices=["auto", *POLICIES], default="auto", help="policy of the data-path check")
    ap.add_argument("--pairs", type=Path, help="a pair-shard folder (results/shards/pairs/train)")
    ap.add_argument("--frames-root", type=Path, help="results/shards/frames of the same run")
    ap.add_argument("--modality", default="hha")
    args = ap.parse_args()
    if args.rounds < 3:
        ap.error("--rounds: at least 3 (medians of alternating runs)")
    set_threads(args.threads)

    tmp = tempfile.TemporaryDirectory(prefix="bench_siamese_")
    if args.pairs:
        if args.frames_root is None:
            ap.error("--pairs needs --frames-root")
        df = shard_files.read_split(args.pairs)
        ids = sorted(df["trajectory"].unique())
        data = {
            "train": args.pairs,
            "val": args.pairs,
            "frames": frames_file.frames_paths(args.frames_root, ids, args.modality),
        }
    else:
        data = synthetic_pairs(Path(tmp.name), args.size)
    train = shard_files.PairSet(data["train"], data["frames"], args.size)
    val = shard_files.PairSet(data["val"], data["frames"], args.size)
    trainers = {
        label: siamese.Trainer(
            "depth", settings(args, p, cl), train, val, Path(tmp.name) / "ckpt" / label, seed=0, device="cpu"
        )
        for label, (p, cl) in POLICIES.items()
    }
    auto = precision.resolve("siamese", "auto", "auto", "cpu")
    chosen = auto.label() if args.policy == "auto" else args.policy
    print(
        f"{len(train)} training pairs; {args.size} px, width {args.width}, LRN {not args.no_lrn}, batch "
        f"{args.batch} pairs ({2 * args.batch} images), {args.workers} workers, {args.threads} threads, torch "
        f"{torch.__version__}\nCPU: {precision.cpu_description()}; native bf16: {precision.cpu_bf16_native()}; "
        f"auto -> {auto.label()} ({auto.reason})\n{load()} (start)"
    )

    # `steps` distinct batches of the same pairs, gathered into memory before timing starts
    rows = siamese.IterationBatches(len(train), args.batch, 1, 0, args.steps + args.warmup)
    in_memory = [tuple(torch.from_numpy(v) for v in train.fetch(r)) for r in rows]
    clock = {label: 0 for label in trainers}

    def memory_step(label: str, batch) -> tuple[float, float]:
        """(wall seconds, CPU seconds of this process) of one step of `label`'s trainer on an in-memory batch."""
        t0, c0 = time.perf_counter(), time.process_time()
        trainers[label].step(clock[label], *batch)
        clock[label] += 1
        return time.perf_counter() - t0, time.process_time() - c0

    # one loader for the whole run, as in training (worker start-up is paid once, before the first round)
    batches = siamese.IterationBatches(len(train), args.batch, 0, 0, (args.rounds + 1) * args.steps + args.warmup)
    stream = iter(siamese.make_loader(train, batches, args.workers, pin_memory=False))

    def real_step() -> tuple[float, float]:
        """(wall seconds, seconds waiting for the DataLoader) of one step of the chosen trainer on the real path."""
        t0 = time.perf_counter()
        aa, bb, yy = next(stream)
        wait = time.perf_counter() - t0
        trainers[chosen].step(clock[chosen], aa, bb, yy)
        clock[chosen] += 1
        return time.perf_counter() - t0, wait

    for label in trainers:  # warm-up (allocator, oneDNN primitives of each format and dtype) ...
        for batch in in_memory[: args.warmup]:
            memory_step(label, batch)
    for _ in range(args.warmup):  # ... and the workers
        real_step()
    timed = in_memory[args.warmup :]
    step_s = {label: [] for label in trainers}
    cpu_s = {label: [] for label in trainers}
    real, waits, ref = [], [], []
    for r in range(args.rounds):
        # a run is `steps` steps of each policy; the policies' steps interleave one by one (in an order that
        # rotates), so a burst of load from another process falls on every policy alike
        wall = dict.fromkeys(trainers, 0.0)
        cpu = dict.fromkeys(trainers, 0.0)
        t_real = t_wait = 0.0
        for k, batch in enumerate(timed):
            labels = list(trainers)
            labels = labels[(r + k) % len(labels) :] + labels[: (r + k) % len(labels)]
            for label in labels:
                w, c = memory_step(label, batch)
                wall[label] += w
                cpu[label] += c
            w, wt = real_step()
            t_real += w
            t_wait += wt
        for label in trainers:
            step_s[label].append(wall[label] / len(timed))
            cpu_s[label].append(cpu[label] / len(timed))
        ref.append(step_s[chosen][-1])
        real.append(t_real / len(timed))
        waits.append(t_wait / len(timed))
        print(
            f"round {r + 1}: "
            + ", ".join(f"{label} {2 * args.batch / step_s[label][-1]:.0f}" for label in trainers)
            + f" images/s; real data path ({chosen}) {2 * args.batch / real[-1]:.0f} images/s (waiting "
            f"{waits[-1] * 1e3:.1f} ms); {load()}"
        )
    imgs = 2 * args.batch
    med = {label: statistics.median(v) for label, v in step_s.items()}
    cpu = {label: statistics.median(v) for label, v in cpu_s.items()}
    print(
        f"\nimages/s, medians of {args.rounds} alternating runs of {args.steps} steps (ratio to fp32); per CPU "
        f"second of this process (less sensitive to other processes sharing the cores):"
    )
    best = {label: min(v) for label, v in step_s.items()}
    for label, s in med.items():
        mark = "  <- auto" if label == auto.label() else ""
        print(
            f"  {label:22s} {imgs / s:8.1f} images/s  {med['fp32'] / s:5.2f}x  ({s * 1e3:.1f} ms/step);  "
            f"{imgs / cpu[label]:7.1f} images/CPU-s  {cpu['fp32'] / cpu[label]:5.2f}x;  best round "
            f"{imgs / best[label]:7.1f} images/s  {best['fp32'] / best[label]:5.2f}x{mark}"
        )

    # inference (validation, descriptors: `descriptors.siamese_features`), batches of 2 x `batch` frames
    auto_inf = precision.resolve("siamese", "auto", "auto", "cpu", phase="inference")
    frames = torch.cat([in_memory[0][0], in_memory[0][1]])
    pols = {label: precision.resolve("siamese", p, cl, "cpu", phase="inference") for label, (p, cl) in POLICIES.items()}

    @torch.no_grad()
    def infer(label: str) -> tuple[float, float]:
        branch, pol = trainers[label].branch, pols[label]
        branch.eval()
        t0, c0 = time.perf_counter(), time.process_time()
        with pol.autocast():
            branch.features(siamese.normalise(frames, pol.channels_last), "fc6").float()
        out = time.perf_counter() - t0, time.process_time() - c0
        branch.train()
        return out

    for label in trainers:
        infer(label)
    inf_s = {label: [] for label in trainers}
    inf_cpu = {label: [] for label in trainers}
    for r in range(args.rounds):
        wall, cpu_ = dict.fromkeys(trainers, 0.0), dict.fromkeys(trainers, 0.0)
        for k in range(args.steps):
            labels = list(trainers)
            labels = labels[(r + k) % len(labels) :] + labels[: (r + k) % len(labels)]
            for label in labels:
                w, c = infer(label)
                wall[label] += w
                cpu_[label] += c
        for label in trainers:
            inf_s[label].append(wall[label] / args.steps)
            inf_cpu[label].append(cpu_[label] / args.steps)
    med = {label: statistics.median(v) for label, v in inf_s.items()}
    cpu = {label: statistics.median(v) for label, v in inf_cpu.items()}
    print(f"\nfc6 inference (validation, descriptors), batches of {imgs}: images/s, medians of {args.rounds} runs:")
    for label, s in med.items():
        mark = "  <- auto" if label == auto_inf.label() else ""
        print(
            f"  {label:22s} {imgs / s:8.1f} images/s  {med['fp32'] / s:5.2f}x;  "
            f"{imgs / cpu[label]:7.1f} images/CPU-s  {cpu['fp32'] / cpu[label]:5.2f}x{mark}"
        )

    m, rr, w = statistics.median(ref), statistics.median(real), statistics.median(waits)
    print(f"\ndata path at {chosen}:")
    print(f"  in-memory tensors : {m * 1e3:7.1f} ms/step  {imgs / m:7.1f} images/s")
    print(
        f"  real data path    : {rr * 1e3:7.1f} ms/step  {imgs / rr:7.1f} images/s  (DataLoader wait {w * 1e3:.1f} ms)"
    )
    overhead = (rr - m) / rr
    print(
        f"  ratio real / in-memory step time: {rr / m:.3f}; data loading share of the step: {100 * overhead:.1f} %"
        f" (target <= 10 %) -> {'OK' if overhead <= 0.10 else 'OVER'}"
    )
    print(
        f"  time the step waits for the DataLoader: {100 * w / rr:.1f} % of the real step (the part of the "
        f"difference that is not timing noise)"
    )
    print(load() + " (end)")
    tmp.cleanup()


if __name__ == "__main__":
    main()
