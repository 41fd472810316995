"""The report's figures of a scan run: a top-down view of the fused map with the query cameras coloured by error,
and the cumulative distribution of the errors (refined against coarse and, when the run has it, the baseline).

Top-down means looking along gravity: the folder's `gravity.txt` (the world's down direction, as the importers
write it) when the mapping folder has one, else the camera path's direction of least spread (a handheld camera
moves in a roughly horizontal band). Refused queries are drawn as crosses at their predicted position.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..utils import atomic_write


def plane_axes(down: np.ndarray | None, centres: np.ndarray) -> np.ndarray:
    """(2, 3): two orthonormal axes of the plane perpendicular to `down` (or to the path's least-spread axis)."""
    if down is None or not np.isfinite(down).all() or np.linalg.norm(down) == 0:
        c = centres - centres.mean(axis=0)
        down = np.linalg.svd(c, full_matrices=False)[2][-1] if len(c) > 2 else np.array([0.0, 0.0, 1.0])
    n = np.asarray(down, np.float64) / np.linalg.norm(down)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(n, a)])


def plot_scan(run_dir: str | Path, top_png: str | Path, cdf_png: str | Path, down=None, title: str = "") -> None:
    """Both figures of the scan run in `run_dir` (mesh.ply, mapping.txt, predictions.txt, predictions.csv)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    import trimesh

    from ..io.poses import read_tum_poses

    run = Path(run_dir)
    mesh = trimesh.load(run / "mesh.ply", process=False)
    _, T_map = read_tum_poses(run / "mapping.txt")
    _, T_pred = read_tum_poses(run / "predictions.txt")
    tab = pd.read_csv(run / "predictions.csv")
    A = plane_axes(down, T_map[:, :3, 3])
    rng = np.random.default_rng(0)  # a fixed subsample of the mesh's vertices, for the drawing only
    V = np.asarray(mesh.vertices)
    V = V[rng.choice(len(V), min(len(V), 40000), replace=False)] if len(V) else V
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    ax.scatter(*(V @ A.T).T, s=0.2, c="0.8", rasterized=True)
    m = T_map[:, :3, 3] @ A.T
    ax.plot(m[:, 0], m[:, 1], "-", c="0.3", lw=1, label="mapping cameras")
    p = T_pred[:, :3, 3] @ A.T
    acc = (tab["status"] == "relocalised").to_numpy()
    if "t_m" in tab:
        err = np.maximum(tab["t_m"].to_numpy(), 1e-3)
        sc = ax.scatter(*p[acc].T, c=err[acc], cmap="viridis", norm=matplotlib.colors.LogNorm(1e-2, 1.0), s=18)
        fig.colorbar(sc, ax=ax, label="translation error (m), relocalised queries")
    else:
        ax.scatter(*p[acc].T, c="tab:green", s=18, label="relocalised (no ground truth)")
    ax.scatter(*p[~acc].T, marker="x", c="tab:red", s=22, label="not relocalised (predicted position)")
    ax.set_aspect("equal")
    ax.set_xlabel("m")
    ax.set_ylabel("m")
    ax.legend(loc="best", fontsize=7)
    ax.set_title(title or "scan: top-down view along gravity")
    _save(fig, top_png)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    if "t_m" in tab:
        curves = [("t_m", "refined (ICP)"), ("coarse_t_m", "coarse (retrieval, ranked)")]
        if "nearest_icp_t_err_m" in tab:
            curves.append(("nearest_icp_t_err_m", "baseline: ICP from the top-1 retrieved pose"))
        if "real_only_t_err_m" in tab:
            curves.append(("real_only_t_err_m", "baseline: the chain over the real mapping frames only"))
        for col, lab in curves:
            e = np.sort(tab[col].to_numpy())
            ax.step(e, np.arange(1, len(e) + 1) / len(e), where="post", label=lab)
        for x in (0.05, 0.10):
            ax.axvline(x, ls=":", c="0.5")
        ax.set_xscale("log")
        ax.set_xlabel("translation error (m), every query (refused ones included)")
        ax.set_ylabel("share of queries")
        ax.legend(loc="lower right")
    else:
        ax.text(0.5, 0.5, "no ground truth: no errors", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    _save(fig, cdf_png)


def plot_from_folders(run_dir, map_dir, top_png, cdf_png, name: str = "") -> None:
    """Rule plot_scan: both figures, looking along the mapping folder's gravity.txt when it has one."""
    from ..io.tum_folder import read_gravity

    g = Path(map_dir) / "gravity.txt"
    down = read_gravity(g) if g.is_file() else None
    plot_scan(run_dir, top_png, cdf_png, down, f"scan {name}: top-down view along gravity" if name else "")


def _save(fig, path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule plot_scan: the top-down view and error CDF of scan `conf["scan"]` from its `run` and `map` folders."""
    plot_from_folders(inputs.run, inputs.map, outputs.top, outputs.cdf, conf["scan"])
