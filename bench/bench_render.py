"""Benchmark: synthloc's Embree renderer vs Open3D's RaycastingScene, side by side on the same mesh and poses.

Prints per-frame times (median of interleaved repetitions), their ratio, the depth agreement, the cost that
colour adds on top of depth, and the full per-frame cost of the default config (cast, shading, both PNGs).

    .venv/bin/pip install open3d      # bench-only extra; needs `apt-get install -y libusb-1.0-0`
    nice .venv/bin/python bench/bench_render.py [--mesh results/scenes/living_00/mesh.ply] [--threads 1 2]

Default mesh: the fused 7-Scenes redkitchen mesh (112k triangles) at 7-Scenes ground-truth poses.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from synthloc import render
from synthloc.geometry import Intrinsics, camera_rays
from synthloc.io.images import write_depth_png, write_rgb_png
from synthloc.io.mesh import load_mesh

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()


def poses_7scenes(n: int) -> np.ndarray:
    files = sorted((DATA / "7scenes" / "redkitchen" / "seq-01-all-poses").glob("*.pose.txt"))
    return np.stack([np.loadtxt(f) for f in files[:: max(1, len(files) // n)][:n]])


def poses_in_bounds(bounds: np.ndarray, n: int) -> np.ndarray:
    """Cameras on a circle inside the bounds at 1.4 m, looking outward-ish across the room (z up)."""
    from synthloc.geometry import look_at

    lo, hi = bounds
    c = (lo + hi) / 2
    r = 0.25 * (hi - lo)[:2]
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = np.stack([c[0] + r[0] * np.cos(a), c[1] + r[1] * np.sin(a), np.full(n, lo[2] + 1.4)], 1)
    tgt = np.stack([c[0] + 3 * r[0] * np.cos(a + 1.0), c[1] + 3 * r[1] * np.sin(a + 1.0), np.full(n, lo[2] + 1.0)], 1)
    return look_at(pos, tgt)


class Open3DCaster:
    """The reference: Open3D's RaycastingScene with the same camera-frame rays (z = 1) and poses."""

    def __init__(self, vertices, faces, K: Intrinsics):
        import open3d as o3d

        self.o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.asarray(vertices, np.float32)), o3d.core.Tensor(np.asarray(faces, np.uint32))
        )
        self.rays = camera_rays(K).reshape(-1, 3).astype(np.float32)
        self.K = K

    def depth(self, T: np.ndarray, threads: int) -> np.ndarray:
        d = render._rotate(self.rays, T[:3, :3])
        rays = np.concatenate([np.broadcast_to(T[:3, 3].astype(np.float32), d.shape), d], axis=1)
        out = self.scene.cast_rays(self.o3d.core.Tensor(rays), nthreads=threads)
        t = out["t_hit"].numpy()
        return np.where(np.isfinite(t), t, 0.0).astype(np.float32).reshape(self.K.height, self.K.width)


def timed(f, reps: int) -> tuple[float, object]:
    ts, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def full_frame(r: render.Renderer, T, level, rng, tmp: Path) -> None:
    hits = r.cast(T)
    write_depth_png(tmp / "d.png", hits.depth.reshape(r.K.height, r.K.width))
    write_rgb_png(tmp / "c.png", r.rgb(hits, level, rng))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", type=Path, default=DATA / "meshes" / "7scenes_redkitchen_tsdf_3cm_200frames.ply")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()

    K = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    mesh = load_mesh(args.mesh)
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    colours = np.asarray(mesh.visual.face_colors)[:, :3]
    is_7scenes = "7scenes" in args.mesh.name
    T_all = poses_7scenes(args.frames) if is_7scenes else poses_in_bounds(mesh.bounds, args.frames)
    print(f"mesh {args.mesh.name}: {len(F)} triangles; {len(T_all)} poses; {K.width}x{K.height}")

    t0 = time.perf_counter()
    ours = render.Renderer(V, F, K, colour=False)
    t_build_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = Open3DCaster(V, F, K)
    ref.depth(T_all[0], 1)  # Open3D builds its BVH on the first cast
    t_build_ref = time.perf_counter() - t0
    print(f"scene build: synthloc {t_build_ours * 1e3:.0f} ms, Open3D {t_build_ref * 1e3:.0f} ms")

    diffs, mask_disagree = [], 0
    for T in T_all:
        a, b = ours.depth(T), ref.depth(T, 1)
        both = (a > 0) & (b > 0)
        diffs.append(np.abs(a - b)[both])
        mask_disagree += int(((a > 0) != (b > 0)).sum())
    diffs = np.concatenate(diffs)
    print(
        f"depth agreement: max |dz| {diffs.max():.2e} m, median {np.median(diffs):.2e} m, "
        f"hit/miss disagreements {mask_disagree} of {len(T_all) * K.width * K.height} px "
        f"({'OK' if diffs.max() <= 1e-4 else 'FAIL'} vs 1e-4 m)"
    )

    shaded = render.Renderer(
        V, F, K, colours, render.scene_lights({}, mesh.bounds, render.defaults().lights), render.defaults().lights
    )
    level = render.defaults().levels["on"]
    rng = np.random.default_rng(0)
    print(f"\n{'threads':>7} {'synthloc ms':>12} {'Open3D ms':>10} {'ratio O3D/ours':>15}")
    for th in args.threads:
        t_ours, t_ref = [], []
        for T in T_all:  # interleaved, so that load changes hit both alike
            t_ours.append(timed(lambda: ours.depth(T, th), args.reps)[0])
            t_ref.append(timed(lambda: ref.depth(T, th), args.reps)[0])
        mo, mr = statistics.median(t_ours), statistics.median(t_ref)
        print(f"{th:>7} {mo * 1e3:>12.1f} {mr * 1e3:>10.1f} {mr / mo:>15.2f}")

    t_cast, t_rgb = [], []
    for T in T_all:
        tc, hits = timed(lambda: shaded.cast(T), args.reps)
        tr, _ = timed(lambda: shaded.rgb(hits, level, rng), args.reps)
        t_cast.append(tc)
        t_rgb.append(tr)
    mc, mrgb = statistics.median(t_cast), statistics.median(t_rgb)
    print(
        f"\ncolour on top of depth (1 thread): cast {mc * 1e3:.1f} ms, shading + sensor {mrgb * 1e3:.1f} ms "
        f"= +{100 * mrgb / mc:.0f} % ({'OK' if mrgb <= 0.5 * mc else 'FAIL'} vs 50 %); "
        f"{shaded.grid.total} shading nodes, {len(shaded.lights)} lights"
    )
    dim = render.defaults().levels["dim"]
    hits = shaded.cast(T_all[0])
    t_dim = timed(lambda: shaded.rgb(hits, dim, rng), args.reps)[0]
    print(f"dim lighting (with sensor noise): shading + sensor {t_dim * 1e3:.1f} ms")

    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        tf = statistics.median(timed(lambda: full_frame(shaded, T, level, rng, Path(tmp)), args.reps)[0] for T in T_all)
    print(
        f"full frame, default config (cast + shading + depth PNG + RGB PNG, 1 thread): {tf * 1e3:.1f} ms "
        f"-> {1 / tf:.1f} frames/s per thread"
    )


if __name__ == "__main__":
    main()
