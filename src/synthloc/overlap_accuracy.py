"""The check_overlap_accuracy stage: how far the fast overlap is from the exact one on this run's own data, so the
report quotes a measured figure rather than a fixed one (`overlap` computes both)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .overlap import frame_points, overlap_from_points, read_for_overlap
from .utils import atomic_write

log = logging.getLogger("synthloc.overlap")


def accuracy_job(
    seq_dir: str | Path,
    out_csv: str | Path,
    *,
    n_frames: int = 24,
    stride: int = 4,
    max_depth: float = 8.0,
    eps: float = 0.075,
    voxel_fraction: float = 0.5,
    threads: int = 1,
) -> dict:
    """How far the fast overlap is from the exact one on this run's data: `n_frames` evenly spaced frames of one
    sequence, both methods at the run's settings; writes one row (mean and max |dO|, label agreement at the
    evaluation's O >= 0.3 and the Siamese O > 0.75), so the report quotes a measured figure, not a fixed one."""
    import pandas as pd

    seq = read_for_overlap(seq_dir)
    keep = np.unique(np.linspace(0, len(seq) - 1, min(n_frames, len(seq))).round().astype(int))
    pts_all = frame_points(seq, stride, max_depth, threads)
    pts = [pts_all[k] for k in keep]
    exact = overlap_from_points(pts, eps, "exact", threads, voxel_fraction)
    fast = overlap_from_points(pts, eps, "fast", threads, voxel_fraction)
    i, j = np.triu_indices(len(keep), k=1)
    d = np.abs(fast[i, j] - exact[i, j])
    row = {
        "sequence": str(seq_dir),
        "frames": int(len(keep)),
        "pairs": int(len(i)),
        "stride": int(stride),
        "eps": float(eps),
        "mean_abs_diff": float(d.mean()) if len(d) else np.nan,
        "max_abs_diff": float(d.max()) if len(d) else np.nan,
        "agree_at_0.3": float(((fast[i, j] >= 0.3) == (exact[i, j] >= 0.3)).mean()) if len(d) else np.nan,
        "agree_at_0.75": float(((fast[i, j] > 0.75) == (exact[i, j] > 0.75)).mean()) if len(d) else np.nan,
    }
    log.info("fast vs exact overlap on %d frames of %s: mean |dO| %.4f", len(keep), seq_dir, row["mean_abs_diff"])
    with atomic_write(out_csv, "w") as fh:
        pd.DataFrame([row]).to_csv(fh, index=False, float_format="%.6g")
    return row


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule check_overlap_accuracy: fast against exact overlap on `n_frames` frames of `seq`, one row in `table`."""
    accuracy_job(
        inputs.seq,
        outputs.table,
        n_frames=int(conf["n_frames"]),
        stride=int(conf["stride"]),
        max_depth=float(conf["max_depth"]),
        eps=float(conf["eps"]),
        voxel_fraction=float(conf["voxel_fraction"]),
        threads=threads,
    )
