"""CPU cost per frame of the Intensity-ImageNet descriptor (EfficientNet-Lite0, 224 px, pooled 1280-D), against
named references timed in the same run, interleaved round by round:

- "AlexNet default": the project's Siamese AlexNet branch at the default config (width 0.5, 112 px, no LRN
  unless --lrn; fc6), the net behind the Intensity (RGB Siamese) and Depth descriptors, seeded weights;
- "AlexNet CaffeNet": the paper's full-width CaffeNet at 227 px with LRN (fc6: the Places descriptor);
- "reference impl.": efficientnet-lite-pytorch 0.1.0's forward on the same weights, when it is importable.

    python bench/bench_efficientnet.py [--threads 2] [--rounds 5] [--frames 32]

Frames are shared-data 7-Scenes colour frames (640 x 480) preprocessed once (the preprocessing is timed apart).
Batch 1 and batch 16, fp32; bf16 autocast + channels-last as well where the CPU runs bf16 natively (the
precision policy's `auto` for Siamese inference there; `synthloc.precision`). Prints milliseconds per frame
(wall and CPU, medians of the rounds) and each row's ratio to the AlexNet default in the same precision.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from synthloc import precision  # noqa: E402
from synthloc.nets import efficientnet as effnet  # noqa: E402
from synthloc.nets.alexnet import AlexNet  # noqa: E402

FRAMES = ROOT.parent / "shared" / "data" / "7scenes" / "redkitchen" / "seq-01"


def read_frames(n: int) -> np.ndarray:
    import cv2

    paths = sorted(FRAMES.glob("frame-*.color.jpg"))[:n]
    if not paths:
        raise SystemExit(f"{FRAMES}: no colour frames")
    return np.stack([cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in paths])


def nets(args) -> dict:
    """{label: (model, fn(model, x), input size, channels-last in fp32)} of the timed networks: EfficientNet-Lite0
    as the descriptor stage runs it (BatchNorm folded, channels-last), the others as the project runs them."""
    import torch

    torch.manual_seed(0)
    out = {
        "EfficientNet-Lite0": (effnet.inference_model(effnet.load_efficientnet_lite0()[0]), effnet_fn, 224, True),
        "AlexNet default": (
            AlexNet(width=0.5, input_size=112, lrn=args.lrn).eval(),
            lambda m, x: m.features(x, "fc6"),
            112,
            False,
        ),
        "AlexNet CaffeNet": (
            AlexNet(embedding_dim=None, num_classes=205, input_size=227).eval(),
            lambda m, x: m.features(x, "fc6"),
            227,
            False,
        ),
    }
    try:
        from efficientnet_lite_pytorch import EfficientNet

        ref = EfficientNet.from_pretrained("efficientnet-lite0", weights_path=str(effnet.weights_path())).eval()
        out["reference impl."] = (ref, lambda m, x: m.extract_features(x).mean(dim=(2, 3)), 224, False)
    except ImportError:
        print("(efficientnet_lite_pytorch not importable: no reference-implementation row)")
    return out


def effnet_fn(m, x):
    return m.features(x)


def time_one(model, fn, x, policy) -> tuple[float, float]:
    import torch

    with torch.no_grad(), policy.autocast() if policy is not None else contextlib.nullcontext():
        t0, c0 = time.perf_counter(), time.process_time()
        fn(model, x).float()
        return time.perf_counter() - t0, time.process_time() - c0


def main() -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=32, help="frames per round (batch-1 timing uses 8 of them)")
    ap.add_argument("--lrn", action="store_true", help="the default AlexNet with LRN (siamese.lrn: true)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rgb = read_frames(args.frames)
    x224 = effnet.preprocess(rgb)  # warm-up (OpenCV's thread pool), then the median of the rounds
    prep = []
    for _ in range(args.rounds):
        c0 = time.process_time()
        effnet.preprocess(rgb)
        prep.append((time.process_time() - c0) / len(rgb) * 1e3)
    prep_ms = statistics.median(prep)
    models = nets(args)
    inputs = {s: torch.nn.functional.interpolate(x224, size=(s, s), mode="bilinear") for s in (112, 224, 227)}
    policies = {"fp32": None}
    if precision.cpu_bf16_native():
        cpu_dev = torch.device("cpu")
        policies["bf16 + channels-last"] = precision.resolve("siamese", "bf16", True, cpu_dev, phase="inference")
    cases = [(b, p) for p in policies for b in (1, 16)]
    wall = {(lab, b, p): [] for lab in models for b, p in cases}
    cpu = {k: [] for k in wall}
    for pol in policies.values():  # warm-up (and channels-last weights) per precision
        for m, fn, s, cl in models.values():
            nhwc = pol is not None or cl
            m.to(memory_format=torch.channels_last if nhwc else torch.contiguous_format)
            x = inputs[s][:2]
            time_one(m, fn, x.contiguous(memory_format=torch.channels_last) if nhwc else x, pol)
    for r in range(args.rounds):
        for b, p in cases:
            pol = policies[p]
            labels = list(models)
            labels = labels[r % len(labels) :] + labels[: r % len(labels)]
            for lab in labels:
                m, fn, s, cl = models[lab]
                nhwc = pol is not None or cl
                m.to(memory_format=torch.channels_last if nhwc else torch.contiguous_format)
                x = inputs[s].contiguous(memory_format=torch.channels_last) if nhwc else inputs[s]
                n = 8 if b == 1 else (len(x) // b) * b
                w = c = 0.0
                for i in range(0, n, b):
                    dw, dc = time_one(m, fn, x[i : i + b], pol)
                    w, c = w + dw, c + dc
                wall[(lab, b, p)].append(w / n * 1e3)
                cpu[(lab, b, p)].append(c / n * 1e3)
    print(f"{torch.__version__}, {args.threads} threads, {precision.cpu_description()}")
    print(f"preprocessing (640x480 -> 256 -> crop 224, ImageNet mean/std): {prep_ms:.2f} ms CPU/frame")
    print(f"ms per frame, medians of {args.rounds} rounds; ratio: this net / AlexNet default (same batch, precision)")
    for b, p in cases:
        ref = statistics.median(wall[("AlexNet default", b, p)])
        for lab in models:
            mw, mc = statistics.median(wall[(lab, b, p)]), statistics.median(cpu[(lab, b, p)])
            print(f"  batch {b:2d} {p:22s} {lab:20s} {mw:8.2f} ms wall {mc:8.2f} ms CPU  {mw / ref:6.2f}x")


if __name__ == "__main__":
    main()
