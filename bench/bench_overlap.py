"""Benchmark: the fast voxel overlap against the exact KD-tree reference, side by side, same points and threads.

Default data: 300 frames rendered (noise-free, 640x480) from the fused 7-Scenes redkitchen mesh at every third
of the 1000 ground-truth poses of seq-01 (a real hand-held trajectory with a loop), stride 4 (about 19,000
points a frame). Or any TUM folder: `--sequence results/render/living_00/t00/on`.

    nice .venv/bin/python bench/bench_overlap.py [--frames 300] [--threads 1] [--sequence DIR]

Prints both times and their ratio (target >= 50x), mean and max |dO| (target mean <= 0.005) and label agreement
at O > 0.75 and O >= 0.3 (target >= 99.5 %), over all pairs i < j.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from synthloc import overlap, render
from synthloc.geometry import Intrinsics, backproject, transform
from synthloc.io.mesh import load_mesh

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()


def points_7scenes(frames: int, stride: int, max_depth: float) -> list[np.ndarray]:
    root = DATA / "7scenes" / "redkitchen"
    Kmat = np.loadtxt(root / "camera-intrinsics.txt")
    K = Intrinsics(640, 480, Kmat[0, 0], Kmat[1, 1], Kmat[0, 2], Kmat[1, 2])
    files = sorted((root / "seq-01-all-poses").glob("*.pose.txt"))
    step = max(1, len(files) // frames)
    T = np.stack([np.loadtxt(f) for f in files[::step][:frames]])
    mesh = load_mesh(DATA / "meshes" / "7scenes_redkitchen_tsdf_3cm_200frames.ply")
    r = render.Renderer(mesh.vertices, mesh.faces, K, colour=False)
    return [transform(t, backproject(r.depth(t), K, stride=stride, max_depth=max_depth)[0]) for t in T]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--max-depth", type=float, default=8.0)
    ap.add_argument("--eps", type=float, default=0.075)
    ap.add_argument("--voxel-fraction", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sequence", type=Path, help="a TUM folder instead of the 7-Scenes renders")
    args = ap.parse_args()

    t0 = time.perf_counter()
    if args.sequence:
        seq = overlap.read_for_overlap(args.sequence)
        pts = overlap.frame_points(seq, args.stride, args.max_depth, args.threads)[: args.frames]
        source = str(args.sequence)
    else:
        pts = points_7scenes(args.frames, args.stride, args.max_depth)
        source = "7-Scenes redkitchen renders"
    sizes = np.array([len(p) for p in pts])
    print(
        f"{source}: {len(pts)} frames, {sizes.mean():.0f} points a frame (stride {args.stride}), "
        f"eps {args.eps} m, threads {args.threads}; points in {time.perf_counter() - t0:.1f} s"
    )

    t0 = time.perf_counter()
    Of = overlap.overlap_from_points(pts, args.eps, "fast", args.threads, args.voxel_fraction)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    Oe = overlap.overlap_from_points(pts, args.eps, "exact", args.threads)
    t_exact = time.perf_counter() - t0

    iu = np.triu_indices(len(pts), 1)
    d = (Of - Oe)[iu]
    print(f"\n{'method':>8} {'time s':>9}")
    print(f"{'exact':>8} {t_exact:>9.2f}")
    print(f"{'fast':>8} {t_fast:>9.2f}")
    ratio = t_exact / t_fast
    print(f"speed ratio exact / fast: {ratio:.0f}x ({'OK' if ratio >= 50 else 'FAIL'} vs 50x)")
    print(
        f"mean |dO| {np.abs(d).mean():.4f} ({'OK' if np.abs(d).mean() <= 0.005 else 'FAIL'} vs 0.005), "
        f"mean dO {d.mean():+.4f}, max |dO| {np.abs(d).max():.4f}"
    )
    for name, e, f in (("O > 0.75", Oe[iu] > 0.75, Of[iu] > 0.75), ("O >= 0.3", Oe[iu] >= 0.3, Of[iu] >= 0.3)):
        agree = (e == f).mean()
        print(
            f"labels {name}: {100 * agree:.2f} % agree ({'OK' if agree >= 0.995 else 'FAIL'} vs 99.5 %); "
            f"exact positives {int(e.sum())}, fast {int(f.sum())}, disagreements {int((e != f).sum())} "
            f"of {len(d)} pairs"
        )
    near = Oe[iu] > 0.05
    print(
        f"over the {int(near.sum())} pairs with exact O > 0.05: mean |dO| {np.abs(d[near]).mean():.4f}, "
        f"agreement at 0.3 {100 * ((Oe[iu] >= 0.3) == (Of[iu] >= 0.3))[near].mean():.2f} %"
    )


if __name__ == "__main__":
    main()
