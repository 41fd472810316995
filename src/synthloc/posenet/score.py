"""The score_posenet_set stage (one job per room and test set): the test set's ground truth, the nearest-neighbour
and mean-pose baseline predictions, each frame's errors by every method with its distance to the nearest training
position (`errors.tsv`), the test set's rows of Table II (`TABLE_COLUMNS`) and their times.

Table II gives, per method, the median errors with block-bootstrap intervals and the median of the paired
per-frame differences to nearest neighbour (method minus nearest neighbour, with its interval: below 0 = better
than retrieval), beside the other statistics of `evaluation.error_summary` and the test set's median distance to
training (`stats`). Wall-clock times go to timing.csv, never into the table.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from ..contracts.posenet import read_poses, write_poses
from ..utils import SynthlocError, atomic_write, stable_seed
from . import data
from .evaluation import TIMING, baselines, error_summary, pose_errors, read_timing
from .stats import MedianBootstrap

log = logging.getLogger("synthloc.posenet")

STATS = ["mean_t_m", "mean_r_deg", "p75_t_m", "p75_r_deg", "p95_t_m", "p95_r_deg", "within_025m_5deg"]
TABLE_COLUMNS = [
    "test_set",
    "method",
    "input",
    "n_test",
    "median_train_dist_m",
    "median_t_m",
    "median_t_m_ci_low",
    "median_t_m_ci_high",
    "median_r_deg",
    "median_r_deg_ci_low",
    "median_r_deg_ci_high",
    *STATS,
    "dt_vs_nn_m",
    "dt_vs_nn_m_ci_low",
    "dt_vs_nn_m_ci_high",
    "dr_vs_nn_deg",
    "dr_vs_nn_deg_ci_low",
    "dr_vs_nn_deg_ci_high",
    "block_frames",
    "ci_note",
]
ERROR_COLUMNS = ["test_set", "frame", "stamp", "train_dist_m", "method", "input", "t_err_m", "r_err_deg"]
TIMING_TABLE = "timing.csv"  # the room's, beside table2.csv
TIMING_COLUMNS = ["test_set", "method", "input", "train_s", "infer_ms"]
NN = "nearest_neighbour"


def train_distances(train_xyz: np.ndarray, test_xyz: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Distance (m) of each test position to the nearest training position (exact; chunks of test frames)."""
    a, b = np.asarray(train_xyz, dtype=np.float64), np.asarray(test_xyz, dtype=np.float64)
    out = np.empty(len(b))
    for s in range(0, len(b), chunk):
        d2 = ((b[s : s + chunk, None, :] - a[None, :, :]) ** 2).sum(axis=2)
        out[s : s + chunk] = np.sqrt(d2.min(axis=1))
    return out


def table_rows(test_set: str, errors: dict, dist: np.ndarray, boot: MedianBootstrap) -> list[dict]:
    """Table II's rows of one test set: `errors` maps (method, input) to per-frame (t_err, r_err)."""
    if (NN, "depth") not in errors:
        raise SynthlocError("PoseNet summary: the nearest-neighbour errors are missing")
    t_nn, r_nn = errors[(NN, "depth")]
    rows = []
    for (method, kind), (t, r) in errors.items():
        row = {"test_set": test_set, "method": method, "input": kind, **error_summary(t, r)}
        row["median_train_dist_m"] = float(np.median(dist))
        for name, v in (("median_t_m", t), ("median_r_deg", r)):
            row[name], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = boot.median(v)
        for name, a, b in (("dt_vs_nn_m", t, t_nn), ("dr_vs_nn_deg", r, r_nn)):
            row[name], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = (
                boot.paired(a, b) if method != NN else (np.nan, np.nan, np.nan)
            )
        row["block_frames"] = boot.block_frames
        row["ci_note"] = boot.reason
        rows.append(row)
    return rows


def score_set(
    inputs: list[str],
    metrics_paths: list[str],
    prediction_paths: list[str],
    train_tsv: str | Path,
    test_tsv: str | Path,
    *,
    test_set: str,
    gt_out: str | Path,
    baseline_dir: str | Path,
    table_out: str | Path,
    errors_out: str | Path,
    timing_out: str | Path,
    nn_size=(32, 24),
    scene: str = "",
    threads: int = 1,
    timing_paths: list[str] | None = None,
    seed: int = 0,
    block_s: float = 3.0,
    n_boot: int = 1000,
    ci: float = 0.95,
) -> pd.DataFrame:
    """One test set of a room: ground truth, baselines, per-frame errors and distances, its Table II rows and times.

    The bootstrap's draws come from (seed, room, test set): every method of the set is scored on the same ones."""
    train, test = data.read_table(train_tsv), data.read_table(test_tsv)
    gt = data.targets(test).astype(np.float64)
    stamps = test["stamp"].to_numpy()
    write_poses(gt_out, stamps, gt, f"PoseNet {test_set} test ground truth of {scene}, camera-to-world")
    dist = train_distances(data.targets(train)[:, :3], gt[:, :3])
    if timing_paths is None:
        timing_paths = [str(Path(mp).with_name(TIMING)) for mp in metrics_paths]
    errors, times = {}, []
    for kind, mp, pp, tp in zip(inputs, metrics_paths, prediction_paths, timing_paths):
        meta = json.loads(Path(mp).read_text())
        if meta.get("input") != kind or meta.get("test_set", test_set) != test_set:
            raise SynthlocError(f"{mp}: not the metrics of PoseNet input {kind!r} on test set {test_set!r}")
        t_pred, pred = read_poses(pp)
        if len(t_pred) != len(stamps) or not np.allclose(t_pred, stamps, atol=1e-6):
            raise SynthlocError(f"{pp}: predictions do not match the test frames of {test_tsv}")
        errors[("PoseNet", kind)] = pose_errors(gt, pred)
        t = read_timing(tp, f"the PoseNet {kind} times are left empty in timing.csv")
        times.append({"method": "PoseNet", "input": kind, "train_s": t.get("train_s"), "infer_ms": t.get("infer_ms")})
    for name, (pred, train_s, infer_ms) in baselines(train, test, tuple(nn_size), threads).items():
        write_poses(Path(baseline_dir) / f"{name}.txt", stamps, pred, f"{name} baseline predictions ({test_set})")
        kind = "depth" if name == NN else "none"
        errors[(name, kind)] = pose_errors(gt, pred)
        times.append({"method": name, "input": kind, "train_s": train_s, "infer_ms": infer_ms})
    boot = MedianBootstrap(stamps, block_s, n_boot, stable_seed(seed, "posenet_bootstrap", scene, test_set), ci)
    table = pd.DataFrame(table_rows(test_set, errors, dist, boot), columns=TABLE_COLUMNS)
    with atomic_write(table_out, "w") as fh:
        table.to_csv(fh, index=False, float_format="%.6g")
    long = pd.concat(
        [
            pd.DataFrame(
                {"test_set": test_set, "frame": np.arange(len(t)), "stamp": stamps, "train_dist_m": dist}
                | {"method": m, "input": k, "t_err_m": t, "r_err_deg": r}
            )
            for (m, k), (t, r) in errors.items()
        ],
        ignore_index=True,
    )[ERROR_COLUMNS]
    with atomic_write(errors_out, "w") as fh:
        long.to_csv(fh, sep="\t", index=False, float_format="%.6g")
    with atomic_write(timing_out, "w") as fh:
        pd.DataFrame([{"test_set": test_set, **t} for t in times], columns=TIMING_COLUMNS).to_csv(
            fh, index=False, float_format="%.6g"
        )
    if boot.reason:
        log.warning("PoseNet %s/%s: no intervals (%s)", scene, test_set, boot.reason)
    return table


def main(conf, inputs, outputs, threads: int = 1):
    """Rule score_posenet_set: the test set `conf["testset"]` of room `conf["scene"]` scored for every input
    (`inputs`; their `metrics`, `predictions`, `timings`) beside the baselines, from the `train` and `test` tables."""
    return score_set(
        list(conf["inputs"]),
        list(inputs.metrics),
        list(inputs.predictions),
        inputs.train,
        inputs.test,
        test_set=conf["testset"],
        gt_out=outputs.groundtruth,
        baseline_dir=Path(outputs.nn).parent,
        table_out=outputs.table,
        errors_out=outputs.errors,
        timing_out=outputs.timing,
        nn_size=conf["nn_size"],
        scene=conf["scene"],
        threads=threads,
        timing_paths=list(inputs.timings),
        seed=int(conf["seed"]),
        block_s=float(conf["block_s"]),
        n_boot=int(conf["n_bootstrap"]),
        ci=float(conf["ci"]),
    )
