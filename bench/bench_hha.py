"""HHA encoding speed: synthloc.encodings.hha per 640x480 frame, beside a per-pixel reference, in one run.

References:
- the reference Python port of Gupta's HHA code (Depth2HHA-python, the source of the golden images in
  shared/data/hha/): about 4 s a 640x480 frame on this kind of machine (shared/design/hha.md,
  bench-notes.md); it is not vendored here, so that figure is quoted, not re-measured;
- a naive per-pixel implementation of the same algorithm written below (a Python loop over pixels, each
  gathering its window, building the 3x3 normal equations and solving them; the same gravity iterations;
  math.acos per pixel), timed on a crop and extrapolated to the full frame. It is also checked against
  encodings.hha on that crop, so the comparison is between two implementations that agree.

Usage: .venv/bin/python bench/bench_hha.py [--repeats 15] [--crop 48]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from synthloc import encodings as E
from synthloc.geometry import Intrinsics

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / ".." / "shared" / "data" / "hha"
# NYU v2 colour camera (MATLAB 1-based principal point, hence -1 for the project's 0-based Intrinsics)
NYU = Intrinsics(640, 480, 518.85790117450188, 519.46961112127485, 325.58244941119034 - 1, 253.73616633400465 - 1)
REFERENCE_PORT_S = 4.0


def load_frame() -> tuple[np.ndarray, np.ndarray]:
    d = cv2.imread(str(DATA / "0.png"), cv2.IMREAD_UNCHANGED)
    rd = cv2.imread(str(DATA / "0_raw.png"), cv2.IMREAD_UNCHANGED)
    if d is None or rd is None:
        raise SystemExit(f"golden HHA frame not found under {DATA}")
    return d / 10000.0, rd / 10000.0


def timed(fn, repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time (all threads) of fn() in milliseconds, after one warm-up call.

    On a loaded machine the wall time mostly measures the load; the CPU time is what the work costs.
    """
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall) * 1000.0, statistics.median(cpu) * 1000.0


# ----------------------------------------------------------------------------- naive per-pixel reference


def naive_normals(z_cm: np.ndarray, fit: np.ndarray, K: Intrinsics, R: int, rows, cols) -> np.ndarray:
    """Per-pixel least-squares normals (the reference's maths, one pixel at a time) at pixels rows x cols."""
    h, w = z_cm.shape
    out = np.full((len(rows), len(cols), 3), np.nan)
    for i, v in enumerate(rows):
        for j, u in enumerate(cols):
            v0, v1, u0, u1 = max(0, v - R), min(h, v + R + 1), max(0, u - R), min(w, u + R + 1)
            A, b = np.zeros((3, 3)), np.zeros(3)
            for vv in range(v0, v1):
                for uu in range(u0, u1):
                    if not fit[vv, uu]:
                        continue
                    z = z_cm[vv, uu]
                    q = np.array([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, 1.0])
                    A += np.outer(q, q)
                    b += q / z
            if abs(np.linalg.det(A)) < 1e-30:
                continue
            n = np.linalg.solve(A, b)
            n /= np.linalg.norm(n)
            p = np.array([(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0]) * z_cm[v, u]
            if n @ p < 0 or (n @ p == 0 and n[2] < 0):
                n = -n
            out[i, j] = n
    return out


def naive_hha(depth: np.ndarray, raw: np.ndarray, K: Intrinsics, rows, cols) -> np.ndarray:
    """Disparity and angle of the pixels rows x cols, pixel by pixel, with gravity from the same pixels' R = 10
    normals (the height channel, a frame-wide minimum, is left out: it is cheap in any implementation)."""
    z = depth * 100.0
    fit = (raw > 0) & (depth > 0)
    n3 = naive_normals(z, fit, K, 3, rows, cols)
    n10 = naive_normals(z, fit, K, 10, rows, cols)
    g = np.array([0.0, 1.0, 0.0])
    normals = [n for n in n10.reshape(-1, 3) if np.isfinite(n).all()]
    for t_deg in (45.0, 15.0):
        t = math.radians(t_deg)
        for _ in range(5):
            A = np.zeros((3, 3))
            for n in normals:
                c = abs(n @ g)
                if c < math.sin(t):
                    A += np.outer(n, n)
                elif c > math.cos(t):
                    A -= np.outer(n, n)
            vals, vecs = np.linalg.eigh(A)
            new = vecs[:, np.argmin(vals)]
            g = new if new @ g >= 0 else -new
    out = np.zeros((len(rows), len(cols), 3))
    for i, v in enumerate(rows):
        for j, u in enumerate(cols):
            n = n3[i, j]
            cosang = max(-1.0, min(1.0, float(n @ g))) if np.isfinite(n).all() else float("nan")
            out[i, j, 0] = 31000.0 / max(z[v, u], 100.0)
            out[i, j, 2] = (180.0 if math.isnan(cosang) else math.degrees(math.acos(cosang))) + 38.0
    return np.clip(np.rint(out), 0, 255).astype(np.uint8), g


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--crop", type=int, default=48, help="side of the crop the naive reference is timed on")
    args = ap.parse_args()
    depth, raw = load_frame()
    K = NYU
    g = E.estimate_gravity(depth, K, raw)
    rows = []
    rows.append(
        ("hha, gravity estimated (R=3 and R=10 normals)", timed(lambda: E.hha(depth, K, raw_depth_m=raw), args.repeats))
    )
    rows.append(("hha, gravity known (R=3 normals only)", timed(lambda: E.hha(depth, K, g, raw), args.repeats)))
    for kind in E.ENCODINGS:
        rows.append((f"encode_depth {kind}", timed(lambda k=kind: E.encode_depth(depth, k, K), args.repeats)))

    # naive per-pixel reference on a crop in the frame's middle, extrapolated by pixel count (CPU time)
    c = args.crop
    r0, q0 = 240 - c // 2, 320 - c // 2
    pr, pc = list(range(r0, r0 + c)), list(range(q0, q0 + c))
    t0 = time.process_time()
    naive, g_crop = naive_hha(depth, raw, K, pr, pc)
    naive_ms = (time.process_time() - t0) * 1000.0 * (640 * 480) / (c * c)
    ours = E.hha(depth, K, g_crop, raw)[r0 : r0 + c, q0 : q0 + c]  # same gravity as the naive one
    agree_r = float((ours[..., 0] == naive[..., 0]).mean())
    agree_b = float((np.abs(ours[..., 2].astype(int) - naive[..., 2]) <= 1).mean())

    wall_ms, ours_ms = rows[0][1]
    print(
        f"HHA per 640x480 frame (NYU golden frame, {args.repeats} repeats, medians; "
        f"OpenCV threads {cv2.getNumThreads()})"
    )
    print(f"  {'':52s} {'wall':>8s}    {'CPU':>8s}")
    for name, (wall, cpu) in rows:
        print(f"  {name:52s} {wall:8.1f} ms {cpu:8.1f} ms")
    print(
        f"  {'naive per-pixel Python (crop ' + f'{c}x{c}, extrapolated)':52s} {'':11s} {naive_ms:8.0f} ms"
        f"   ratio {naive_ms / ours_ms:7.0f}x"
    )
    print(
        f"  {'reference Python port (quoted, ~4 s wall)':52s} {REFERENCE_PORT_S * 1000:8.0f} ms {'':11s}"
        f"   ratio {REFERENCE_PORT_S * 1000 / wall_ms:7.0f}x (wall) {REFERENCE_PORT_S * 1000 / ours_ms:5.0f}x (CPU)"
    )
    print(
        f"  naive vs vectorised on the crop: disparity identical on {agree_r:.1%}, "
        f"angle within 1 level on {agree_b:.1%} (both with the naive run's gravity, from the crop)"
    )


if __name__ == "__main__":
    main()
