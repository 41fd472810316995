"""Benchmark: small_gicp against Open3D, multi-scale point-to-plane ICP of real depth frames against a fused mesh.

Queries: the shared 7-Scenes redkitchen seq-01 frames (every 10th of the first 1000), against the shared mesh
fused from 200 real redkitchen frames (`meshes/7scenes_redkitchen_tsdf_3cm_200frames.ply`, the 7-Scenes world
frame). Each frame starts from its ground-truth pose moved by a planted, seeded offset of 5 cm / 2 deg, 20 cm / 10
deg and 50 cm / 20 deg (random direction and axis). Both libraries get the same camera-frame points (stride and
depth range of the `scan` block), the same map points (sampled on the mesh once), the same levels (voxel sizes,
correspondence distances, iterations) and one thread; map preparation (downsampling, normals, KD-tree) is timed
apart. Per library and offset it prints the share of queries ending within 5 cm / 5 deg of the ground truth, the
median error, the time per query, and the ratios.

    nice .venv/bin/python bench/bench_icp.py [--frames 100] [--o3d-python /tmp/o3d-venv/bin/python]

Open3D is no dependency of the package (a 105 MB wheel): it is imported from this interpreter if it can be, else
run from `--o3d-python` (a separate venv with `pip install open3d-cpu numpy`; this file's worker mode needs only
numpy and open3d), else skipped with a message.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()
OFFSETS = ((0.05, 2.0), (0.20, 10.0), (0.50, 20.0))


# -- Open3D (worker mode: numpy and open3d only) ------------------------------------------------------------------
def open3d_icp(job: dict) -> dict:
    """Run Open3D's point-to-plane ICP on every query of `job` (arrays as in `small_gicp_icp`)."""
    import open3d as o3d

    reg = o3d.pipelines.registration

    def cloud(p):
        pc = o3d.geometry.PointCloud()
        pc.points = o3d.utility.Vector3dVector(np.asarray(p, np.float64))
        return pc

    t0 = time.perf_counter()
    full = cloud(job["map"])
    levels = []
    for v in job["voxels"]:
        t = full.voxel_down_sample(float(v))
        t.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(int(job["normal_neighbors"])))
        levels.append(t)
    prep = time.perf_counter() - t0
    out, times = [], []
    for pts, T0 in zip(job["queries"], job["starts"]):
        t0 = time.perf_counter()
        src = cloud(pts)
        T = np.asarray(T0, np.float64)
        for tgt, v, d in zip(levels, job["voxels"], job["dists"]):
            s = src.voxel_down_sample(float(v))
            r = reg.registration_icp(
                s,
                tgt,
                float(d),
                T,
                reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(max_iteration=int(job["iterations"])),
            )
            T = np.asarray(r.transformation)
        times.append(time.perf_counter() - t0)
        out.append(T)
    return {"T": np.array(out), "times": np.array(times), "prep_s": prep, "version": o3d.__version__}


def _worker(job_path: str, out_path: str) -> None:
    with np.load(job_path, allow_pickle=False) as z:
        job = {k: z[k] for k in z.files}
    n = int(job["n"])
    job["queries"] = [job[f"q{i}"] for i in range(n)]
    res = open3d_icp(job)
    np.savez(out_path, T=res["T"], times=res["times"], prep_s=res["prep_s"], version=res["version"])


def run_open3d(job: dict, python: str | None) -> dict | None:
    """Open3D's results here if it imports, else from `python` in a subprocess, else None (with a message)."""
    try:
        import open3d  # noqa: F401

        return open3d_icp(job)
    except ImportError:
        pass
    if not python or not Path(python).exists():
        print("Open3D: not importable here and no --o3d-python given: skipped (pip install open3d-cpu in a venv)")
        return None
    with tempfile.TemporaryDirectory() as tmp:
        arrays = {k: v for k, v in job.items() if k != "queries"}
        arrays.update({f"q{i}": q for i, q in enumerate(job["queries"])}, n=len(job["queries"]))
        np.savez(Path(tmp) / "job.npz", **arrays)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        cmd = [python, __file__, "--o3d-worker", str(Path(tmp) / "job.npz"), str(Path(tmp) / "out.npz")]
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if p.returncode != 0:
            print(f"Open3D: the worker failed, skipped ({p.stderr.strip().splitlines()[-1:]})")
            return None
        with np.load(Path(tmp) / "out.npz") as z:
            return {"T": z["T"], "times": z["times"], "prep_s": float(z["prep_s"]), "version": str(z["version"])}


# -- small_gicp (the package's own ICP) ------------------------------------------------------------------------------
def small_gicp_icp(job: dict, settings) -> dict:
    """synthloc.scan.refine on every query of `job` (the map prepared once, timed apart)."""
    import importlib.metadata

    from synthloc.scan.refine import MapTarget, refine

    t0 = time.perf_counter()
    target = MapTarget(job["map"], settings, threads=1)
    prep = time.perf_counter() - t0
    out, times = [], []
    for pts, T0 in zip(job["queries"], job["starts"]):
        t0 = time.perf_counter()
        out.append(refine(target, pts, T0).T_wc)
        times.append(time.perf_counter() - t0)
    version = importlib.metadata.version("small-gicp")
    return {"T": np.array(out), "times": np.array(times), "prep_s": prep, "version": version}


def planted_start(T: np.ndarray, metres: float, degrees: float, rng) -> np.ndarray:
    """T moved by `metres` along a random direction and turned by `degrees` about a random axis."""
    from scipy.spatial.transform import Rotation

    u, w = rng.normal(size=3), rng.normal(size=3)
    out = T.copy()
    out[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * w / np.linalg.norm(w)).as_matrix() @ T[:3, :3]
    out[:3, 3] += metres * u / np.linalg.norm(u)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100, help="the first N shared frames (of 100)")
    ap.add_argument("--o3d-python", default="/tmp/o3d-venv/bin/python", help="a Python that imports open3d")
    ap.add_argument("--o3d-worker", nargs=2, metavar=("JOB", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.o3d_worker:
        _worker(*args.o3d_worker)
        return
    from synthloc.io.datasets import read_dataset
    from synthloc.io.mesh import load_mesh
    from synthloc.scan.evaluate import pose_errors
    from synthloc.scan.refine import ICPSettings, query_points, sample_mesh
    from synthloc.schema import complete
    from synthloc.utils import stable_seed

    block = complete({}, "scan")
    settings = ICPSettings.from_block(block)
    seq = read_dataset("7scenes", DATA / "7scenes" / "redkitchen" / "seq-01")
    mesh = load_mesh(DATA / "meshes" / "7scenes_redkitchen_tsdf_3cm_200frames.ply", 1.0, "z")
    n = min(args.frames, len(seq))
    pts = [query_points(seq.depth(i), seq.intrinsics, settings) for i in range(n)]
    mpts = sample_mesh(mesh.vertices, mesh.faces, settings.map_points, stable_seed(block["seed"], "bench_icp"))
    print(
        f"{n} redkitchen frames, {len(mesh.faces)} mesh faces, {len(mpts)} map points; levels {settings.voxels} m, "
        f"distances {settings.max_distances} m, {settings.max_iterations} iterations, 1 thread"
    )
    rows = []
    for k, (tm, rd) in enumerate(OFFSETS):
        rng = np.random.default_rng(stable_seed(block["seed"], "bench_icp", k))
        starts = np.array([planted_start(seq.poses[i], tm, rd, rng) for i in range(n)])
        job = {
            "map": mpts,
            "queries": pts,
            "starts": starts,
            "voxels": np.array(settings.voxels),
            "dists": np.array(settings.max_distances),
            "iterations": settings.max_iterations,
            "normal_neighbors": settings.normal_neighbors,
        }
        for name, res in (("small_gicp", small_gicp_icp(job, settings)), ("open3d", run_open3d(job, args.o3d_python))):
            if res is None:
                continue
            t, r = pose_errors(res["T"], seq.poses[:n])
            rows.append(
                {
                    "offset": f"{round(tm * 100)} cm / {rd:g} deg",
                    "library": f"{name} {res['version']}",
                    "within_5cm_5deg": float(((t <= 0.05) & (r <= 5)).mean()),
                    "median_t_cm": 100 * np.median(t),
                    "median_r_deg": float(np.median(r)),
                    "s_per_query": float(np.median(res["times"])),
                    "map_prep_s": res["prep_s"],
                }
            )
    for r in rows:
        print(
            f"{r['offset']:>16}  {r['library']:<18} within 5 cm/5 deg {100 * r['within_5cm_5deg']:5.1f} %  "
            f"median {r['median_t_cm']:.2f} cm / {r['median_r_deg']:.2f} deg  {r['s_per_query']:.3f} s/query  "
            f"(map prep {r['map_prep_s']:.2f} s)"
        )
    by = {(r["offset"], r["library"].split()[0]): r for r in rows}
    for off in dict.fromkeys(r["offset"] for r in rows):
        a, b = by.get((off, "small_gicp")), by.get((off, "open3d"))
        if a and b:
            share = a["within_5cm_5deg"] / max(b["within_5cm_5deg"], 1e-9)
            speed = a["s_per_query"] / b["s_per_query"]
            print(f"{off:>16}  small_gicp / open3d: within 5/5 {share:.2f}x, time {speed:.2f}x")
    print(json.dumps(rows))


if __name__ == "__main__":
    sys.exit(main())
