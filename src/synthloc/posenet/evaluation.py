"""PoseNet evaluation: test predictions (TUM files evo reads), error statistics, and the two baselines.

Errors: translation ||x_hat - x|| (m); rotation 2 arccos |<q, q_hat>| (degrees) after normalising q_hat, so q and
-q count as one rotation (`synthloc.geometry.rotation_error_deg`). Baselines beside PoseNet:

- nearest neighbour: the pose of the training frame whose depth thumbnail (depth in metres clipped to 0-10 m,
  missing 0, area-downsampled to `nn_size`) is nearest (Euclidean) to the test frame's;
- mean pose: the training-set mean position and chordal-mean rotation, predicted for every test frame.

`evaluate` predicts one test set with one trained model (one job per input and test set); Table II, its intervals
and the figures are `summary`'s. Timings stay out of the artefacts (metrics.json, the predictions), which a rerun
with the same seed on the CPU writes byte for byte again: `evaluate` writes the timing.json beside them (its
training time from train_timing.json, its inference times).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ..contracts.posenet import write_poses
from ..geometry import canonical_quat, rotation_error_deg
from ..utils import SynthlocError, atomic_json, atomic_write, progress, resolve_device
from . import data
from .training import TRAIN_TIMING, chordal_mean_quat, inference_policy, load_model, precision_record

log = logging.getLogger("synthloc.posenet")

TIMING = "timing.json"  # an input's on one test set, beside its metrics.json
PAPER_TABLE2 = {
    "rgb": (1.24, 29.10),
    "single": (0.58, 10.52),
    "triple": (0.51, 8.66),
    "normals": (0.41, 7.15),
    "jet": (0.40, 7.49),
}  # Li et al. 2016, Table II: median translation (m), rotation (deg)


# -- errors and statistics ----------------------------------------------------------------------------------------
def pose_errors(gt: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation error (m), rotation error (deg)) per row of (N, 7) `tx ty tz qx qy qz qw` arrays."""
    gt, pred = np.asarray(gt, dtype=np.float64), np.asarray(pred, dtype=np.float64)
    return np.linalg.norm(pred[:, :3] - gt[:, :3], axis=1), rotation_error_deg(gt[:, 3:], pred[:, 3:])


def error_summary(t_err: np.ndarray, r_err: np.ndarray, t_thresh: float = 0.25, r_thresh: float = 5.0) -> dict:
    """Median, mean, 75th and 95th percentiles of both errors and the share within 0.25 m and 5 degrees."""
    t, r = np.asarray(t_err, dtype=np.float64), np.asarray(r_err, dtype=np.float64)
    if t.size == 0:
        raise SynthlocError("PoseNet evaluation: no test frames")
    return {
        "n_test": int(t.size),
        "median_t_m": float(np.median(t)),
        "median_r_deg": float(np.median(r)),
        "mean_t_m": float(t.mean()),
        "mean_r_deg": float(r.mean()),
        "p75_t_m": float(np.percentile(t, 75)),
        "p75_r_deg": float(np.percentile(r, 75)),
        "p95_t_m": float(np.percentile(t, 95)),
        "p95_r_deg": float(np.percentile(r, 95)),
        "within_025m_5deg": float(np.mean((t <= t_thresh) & (r <= r_thresh))),
    }


def as_prediction(xyz: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Network outputs -> (N, 7) poses with unit, canonical (qw >= 0) quaternions."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(n > 1e-12, q / np.maximum(n, 1e-12), np.array([0.0, 0.0, 0.0, 1.0]))
    return np.concatenate([np.asarray(xyz, dtype=np.float64), canonical_quat(q)], axis=1)


# -- PoseNet inference --------------------------------------------------------------------------------------------
@torch.no_grad()
def predict(model, meta: dict, frames: np.ndarray, device: torch.device, batch: int = 32) -> np.ndarray:
    """Centre-crop inference over all frames: (N, 7) poses."""
    crop = int(meta["net"]["input_size"])
    cy, cx = data.centre_offsets(frames.shape[1:3], crop)
    policy = inference_policy(meta, device)
    cl = policy.channels_last
    out_x, out_q = [], []
    for s in range(0, len(frames), batch):
        x = data.to_input(np.array(frames[s : s + batch, cy : cy + crop, cx : cx + crop]), meta["norm"], device, cl)
        with policy.autocast():
            xyz, q = model(x)[-1]
        out_x.append(xyz.float().cpu().numpy())
        out_q.append(q.float().cpu().numpy())
    return as_prediction(np.concatenate(out_x), np.concatenate(out_q))


@torch.no_grad()
def time_inference(model, meta: dict, frames: np.ndarray, device: torch.device, n: int = 30, warmup: int = 3) -> dict:
    """Single-image latency (median ms over up to n frames, after warm-up) and batched throughput (ms/image)."""
    crop = int(meta["net"]["input_size"])
    cy, cx = data.centre_offsets(frames.shape[1:3], crop)
    policy = inference_policy(meta, device)
    cl = policy.channels_last
    k = min(n, len(frames))
    imgs = np.array(frames[:k, cy : cy + crop, cx : cx + crop])
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    times = []
    for i in range(-warmup, k):
        t = time.perf_counter()
        with policy.autocast():
            model(data.to_input(imgs[max(i, 0) : max(i, 0) + 1], meta["norm"], device, cl))[-1][0].cpu()
        sync()
        if i >= 0:
            times.append(time.perf_counter() - t)
    t = time.perf_counter()
    with policy.autocast():
        model(data.to_input(imgs, meta["norm"], device, cl))[-1][0].cpu()
    sync()
    batched = (time.perf_counter() - t) / k
    return {"infer_ms": 1000 * float(np.median(times)), "infer_ms_batched": 1000 * batched, "timed_frames": k}


def evaluate(
    kind: str,
    model_path: str | Path,
    frames_npy: str | Path,
    table_tsv: str | Path,
    predictions_out: str | Path,
    metrics_out: str | Path,
    device: str = "auto",
    threads: int = 1,
    train_timing: str | Path | None = None,
    timing_out: str | Path | None = None,
    test_set: str = "test",
) -> dict:
    """Predict one test set with a trained model; write its TUM predictions, metrics.json and timing.json;
    return metrics.

    train_timing: the training's timings (default: train_timing.json beside `model_path`; when it is missing the
    training time is recorded as null, with a warning); timing_out: default timing.json beside `metrics_out`:
    {"input", "device", "threads", "train_s", "images_per_s" (training), "data_wait_s", "infer_ms" (median
    single-image latency), "infer_ms_batched" (ms an image in one batch), "timed_frames"}."""
    dev = resolve_device(device)
    model, meta = load_model(model_path, dev)
    if meta["input"] != kind:
        raise SynthlocError(f"{model_path}: model was trained on input {meta['input']!r}, not {kind!r}")
    frames = data.load_frames(frames_npy, kind)
    table = data.read_table(table_tsv)
    if len(table) != len(frames):
        raise SynthlocError(f"{frames_npy}: {len(frames)} frames but {table_tsv} lists {len(table)}")
    pred = predict(model, meta, frames, dev)
    t_err, r_err = pose_errors(data.targets(table), pred)
    metrics = {
        "method": "PoseNet",
        "input": kind,
        "test_set": test_set,
        **error_summary(t_err, r_err),
        "n_train": meta["n_train"],
        "iterations": meta["iterations"],
        "epochs": meta["epochs"],
        "device": str(dev),
        "threads": int(threads),
        "net": meta["net"],
        "frame_size": meta["frame_size"],
        "init_weights": meta["init_weights"],
        "precision": precision_record(meta, dev),
        "paper_median_t_m": PAPER_TABLE2[kind][0],
        "paper_median_r_deg": PAPER_TABLE2[kind][1],
    }
    write_poses(
        predictions_out,
        table["stamp"].to_numpy(),
        pred,
        f"PoseNet ({kind}) predictions of a test set's frames, camera-to-world; ground truth: the test set's "
        "groundtruth.txt (sets/<test set>/ of the room)",
    )
    with atomic_write(metrics_out, "w") as fh:
        json.dump(metrics, fh, indent=2)
    trained = read_timing(
        Path(model_path).with_name(TRAIN_TIMING) if train_timing is None else train_timing,
        "the training time is not recorded in this input's timing.json",
    )
    timing = {
        "input": kind,
        "test_set": test_set,
        "device": str(dev),
        "threads": int(threads),
        **{k: trained.get(k) for k in ("train_s", "images_per_s", "data_wait_s")},
        **time_inference(model, meta, frames, dev),
    }
    atomic_json(timing, Path(metrics_out).with_name(TIMING) if timing_out is None else timing_out)
    log.info(
        "PoseNet %s on %s: median %.3f m / %.2f deg over %d test frames; %.2f ms an image",
        kind,
        test_set,
        metrics["median_t_m"],
        metrics["median_r_deg"],
        metrics["n_test"],
        timing["infer_ms"],
    )
    return metrics


def read_timing(path: str | Path, if_missing: str) -> dict:
    """A timings side file (train_timing.json, timing.json), or {} with the warning "<path> missing:
    <if_missing>" when there is none (an older run); a damaged one is an error."""
    path = Path(path)
    if not path.exists():
        log.warning("%s missing: %s", path, if_missing)
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read timings ({e})") from None


# -- baselines ----------------------------------------------------------------------------------------------------
def depth_thumbnail(depth_m: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A frame's descriptor: depth in metres (clipped to 0-10, missing 0), area-resized to size, flattened.

    Absolute depth is kept on purpose: zero-mean / unit-norm thumbnails make views of flat walls from different
    places look alike.
    """
    import cv2

    d = np.clip(np.nan_to_num(np.asarray(depth_m, dtype=np.float32)), 0.0, 10.0)
    return cv2.resize(d, tuple(int(s) for s in size), interpolation=cv2.INTER_AREA).ravel().astype(np.float32)


def thumbnails(table: pd.DataFrame, size: tuple[int, int], threads: int = 1) -> np.ndarray:
    """Depth thumbnails (N, w*h) of the frames of a split table."""
    from concurrent.futures import ThreadPoolExecutor

    from ..io.tum_folder import read_sequence

    seqs = {f: read_sequence(f) for f in table["folder"].unique()}
    jobs = list(zip(table["folder"], table["frame"].astype(int)))
    with ThreadPoolExecutor(max(1, threads)) as pool:
        out = list(
            progress(
                pool.map(lambda j: depth_thumbnail(seqs[j[0]].depth(j[1]), size), jobs),
                total=len(jobs),
                desc="depth thumbnails",
            )
        )
    return np.stack(out)


def nearest_neighbour(train_desc: np.ndarray, test_desc: np.ndarray) -> np.ndarray:
    """Index of the nearest (Euclidean) training descriptor for every test descriptor."""
    a = np.asarray(train_desc, dtype=np.float64)
    b = np.asarray(test_desc, dtype=np.float64)
    d2 = (b * b).sum(1)[:, None] + (a * a).sum(1)[None, :] - 2.0 * b @ a.T
    return np.argmin(d2, axis=1)


def mean_pose(train_y: np.ndarray) -> np.ndarray:
    """(7,) the training set's mean position and chordal-mean rotation."""
    y = np.asarray(train_y, dtype=np.float64)
    return np.concatenate([y[:, :3].mean(axis=0), canonical_quat(chordal_mean_quat(y[:, 3:]))])


def baselines(train: pd.DataFrame, test: pd.DataFrame, nn_size: tuple[int, int], threads: int = 1) -> dict:
    """Predictions and timings of the nearest-neighbour and mean-pose baselines: {name: (pred, train_s, infer_ms)}."""
    y_train = data.targets(train).astype(np.float64)
    t0 = time.perf_counter()
    d_train = thumbnails(train, nn_size, threads)
    nn_train_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    d_test = thumbnails(test, nn_size, threads)
    idx = nearest_neighbour(d_train, d_test)
    nn_ms = 1000 * (time.perf_counter() - t0) / len(test)
    t0 = time.perf_counter()
    m = mean_pose(y_train)
    mean_s = time.perf_counter() - t0
    return {
        "nearest_neighbour": (y_train[idx], nn_train_s, nn_ms),
        "mean_pose": (np.tile(m, (len(test), 1)), mean_s, 0.0),
    }


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule evaluate_posenet: the trained `model`'s predictions of the test set `conf["testset"]` (`frames`,
    `table`): TUM predictions, metrics.json and timing.json."""
    evaluate(
        conf["input"],
        inputs.model,
        inputs.frames,
        inputs.table,
        outputs.predictions,
        outputs.metrics,
        device=conf["device"],
        threads=threads,
        train_timing=inputs.train_timing,
        timing_out=outputs.timing,
        test_set=conf["testset"],
    )
