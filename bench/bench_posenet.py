"""PoseNet training and inference speed: the real data path against in-memory tensors, in one run.

Reference: training steps on a batch already sitting on the device as a normalised float tensor (no data
loading at all). Measured beside it, with the same network, batch size and number of steps:

- "real data path": what `synthloc.posenet.training.train` does, a memory-mapped uint8 `.npy` of encoded
  frames -> seeded batch indices -> one vectorised random-crop gather in a prefetch thread -> device ->
  float + per-channel normalisation -> step. The share of the step spent waiting for data should stay
  at or below 10 %;
- inference: single-image latency (ms, what relocalisation needs) and batched throughput (ms/image);
- switches the CPU default relies on: LRN on vs off, channels_last vs contiguous (training images/s).

Frames are random uint8 images (speed does not depend on content) written to a temporary `.npy`, or a real
encoded split: `--frames results/posenet/living_00/frames/train_jet.npy`.

    nice .venv/bin/python bench/bench_posenet.py                 # the CPU default (85x64, crop 56, width 0.25)
    nice .venv/bin/python bench/bench_posenet.py --paper          # 341x256, crop 224, width 1, LRN (GPU)
    nice .venv/bin/python bench/bench_posenet.py --threads 2 --steps 40
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from synthloc.nets.googlenet import PoseNet
from synthloc.posenet import data
from synthloc.posenet.training import amp_context, posenet_loss
from synthloc.utils import resolve_device


def make_model(args, lrn=None, channels_last=None, device="cpu"):
    m = PoseNet(3, args.crop, width=args.width, lrn=args.lrn if lrn is None else lrn)
    cl = args.channels_last if channels_last is None else channels_last
    return m.to(device, memory_format=torch.channels_last if cl else torch.contiguous_format).train(), cl


def step(model, opt, x, y, device, amp):
    with amp_context(device, amp):
        heads = model(x)
    loss, _ = posenet_loss(heads, y[:, :3], y[:, 3:])
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()


def sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize()


def in_memory(args, device, lrn=None, channels_last=None) -> float:
    """Training images/s on one device-resident batch (the reference)."""
    model, cl = make_model(args, lrn, channels_last, device)
    opt = torch.optim.Adam(model.parameters(), 1e-4)
    x = torch.randn(args.batch, 3, args.crop, args.crop, device=device)
    x = x.contiguous(memory_format=torch.channels_last) if cl else x
    y = torch.randn(args.batch, 7, device=device)
    for _ in range(args.warmup):
        step(model, opt, x, y, device, args.amp)
    sync(device)
    t = time.perf_counter()
    for _ in range(args.steps):
        step(model, opt, x, y, device, args.amp)
    sync(device)
    return args.steps * args.batch / (time.perf_counter() - t)


def real_path(args, frames, device) -> tuple[float, float]:
    """Training images/s through the memory-mapped frames, crops and prefetching; share of time waiting for data."""
    model, cl = make_model(args, device=device)
    opt = torch.optim.Adam(model.parameters(), 1e-4)
    norm = data.normalisation(frames, "dataset")
    y = np.random.default_rng(0).normal(size=(len(frames), 7)).astype(np.float32)
    n = args.warmup + args.steps
    batches = data.Batches(frames, y, args.batch, args.crop, n, seed=0)
    wait, t0, t_wait = 0.0, None, time.perf_counter()
    for k, (xb, yb) in enumerate(batches):
        if k == args.warmup:
            sync(device)
            t0, wait = time.perf_counter(), 0.0
        wait += time.perf_counter() - t_wait
        step(model, opt, data.to_input(xb, norm, device, cl), yb.to(device), device, args.amp)
        t_wait = time.perf_counter()
    sync(device)
    total = time.perf_counter() - t0
    return args.steps * args.batch / total, wait / total


@torch.no_grad()
def inference(args, device) -> tuple[float, float]:
    model, cl = make_model(args, device=device)
    model.eval()
    x1 = torch.randn(1, 3, args.crop, args.crop, device=device)
    xb = torch.randn(args.batch, 3, args.crop, args.crop, device=device)
    if cl:
        x1, xb = x1.contiguous(memory_format=torch.channels_last), xb.contiguous(memory_format=torch.channels_last)
    times = []
    for k in range(args.warmup + 20):
        t = time.perf_counter()
        with amp_context(device, args.amp):
            model(x1)[-1][0].cpu()
        sync(device)
        if k >= args.warmup:
            times.append(time.perf_counter() - t)
    t = time.perf_counter()
    for _ in range(5):
        with amp_context(device, args.amp):
            model(xb)[-1][0].cpu()
    sync(device)
    return 1000 * statistics.median(times), 1000 * (time.perf_counter() - t) / (5 * args.batch)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper", action="store_true", help="the paper's sizes: 341x256, crop 224, width 1, LRN")
    ap.add_argument("--resize", type=int, nargs=2, default=[85, 64])
    ap.add_argument("--crop", type=int, default=56)
    ap.add_argument("--width", type=float, default=0.25)
    ap.add_argument("--lrn", action="store_true")
    ap.add_argument("--no-channels-last", dest="channels_last", action="store_false")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--frames", type=Path, help="an encoded split (.npy); default: random frames")
    ap.add_argument("--n-frames", type=int, default=600)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--no-amp", dest="amp", action="store_false")
    ap.add_argument("--skip-switches", action="store_true", help="do not time LRN / channels_last variants")
    args = ap.parse_args()
    if args.paper:
        args.resize, args.crop, args.width, args.lrn, args.batch = [341, 256], 224, 1.0, True, 75
    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    args.amp = args.amp and device.type == "cuda"
    with tempfile.TemporaryDirectory() as tmp:
        if args.frames:
            frames = data.load_frames(args.frames)
            if frames.shape[3] != 3:
                raise SystemExit("bench: use a 3-channel split")
        else:
            path = Path(tmp) / "frames.npy"
            w, h = args.resize
            arr = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(args.n_frames, h, w, 3))
            arr[:] = np.random.default_rng(0).integers(0, 256, arr.shape, dtype=np.uint8)
            arr.flush()
            del arr
            frames = data.load_frames(path)
        print(
            f"PoseNet bench: device {device}, {args.threads} threads, frames {frames.shape[2]}x{frames.shape[1]} "
            f"({len(frames)}), crop {args.crop}, width {args.width}, LRN {args.lrn}, channels_last "
            f"{args.channels_last}, batch {args.batch}, {args.steps} steps, AMP {args.amp}"
        )
        ref = in_memory(args, device)
        real, wait = real_path(args, frames, device)
        print(f"train, in-memory tensors (reference): {ref:8.1f} images/s")
        print(
            f"train, real data path:                {real:8.1f} images/s  ratio {real / ref:.2f}  "
            f"data wait {100 * wait:.1f} % of the step ({'ok' if wait <= 0.10 else 'OVER the 10 % target'})"
        )
        lat, thr = inference(args, device)
        print(f"inference: {lat:.2f} ms an image (batch 1), {thr:.2f} ms an image batched ({args.batch})")
        if not args.skip_switches:
            other_lrn = in_memory(args, device, lrn=not args.lrn)
            other_cl = in_memory(args, device, channels_last=not args.channels_last)
            print(
                f"switch: LRN {'off' if args.lrn else 'on'}: {other_lrn:8.1f} images/s  ratio to this config "
                f"{other_lrn / ref:.2f}"
            )
            print(
                f"switch: channels_last {'off' if args.channels_last else 'on'}: {other_cl:8.1f} images/s  "
                f"ratio to this config {other_cl / ref:.2f}"
            )


if __name__ == "__main__":
    main()
