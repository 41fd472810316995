"""Per-frame place descriptors of an RGB-D sequence: depth (Siamese fc6), intensity (Places or Siamese RGB fc6)
and a learning-free thumbnail baseline (Sizikova et al. 2016, sec. 3.2-3.3).

- depth: `descriptors.layer` (default fc6: after its ReLU, before dropout) of the depth-trained Siamese branch
  applied to the sequence's HHA frames (the `encode_frames` output at the training input size).
- intensity: the same layer of a Places AlexNet when `intensity.weights` names a file (the paper's choice,
  loaded by `nets.places`), otherwise of the Siamese branch trained on the synthetic RGB renders.
- thumbnail: the RGB frame as a 32 x 24 grey image, zero-mean and unit-norm (a classic global-appearance
  baseline that learns nothing).

`descriptors.l2_normalise` (default true) L2-normalises depth and intensity descriptors; the paper compared raw
fc6 distances, so this is recorded as a departure in `meta.yaml`. Inference is in eval mode in fixed batches, so
the same model and frames give byte-identical descriptors (on the CPU, same threads and versions).
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np

from .utils import SynthlocError, atomic_path, atomic_write, progress, resolve_device

log = logging.getLogger("synthloc.descriptors")

THUMB_SIZE = (32, 24)  # width, height
NAME_SIAMESE_DEPTH = "Siamese depth (synthetic HHA)"
NAME_SIAMESE_RGB = "Siamese RGB (synthetic)"
NAME_PLACES = "Places205 AlexNet"
METHODS = ("depth", "intensity", "thumbnail")
L2_DEPARTURE = (
    "depth and intensity descriptors are L2-normalised (descriptors.l2_normalise: true); the paper "
    "compares raw fc6 distances"
)


def rule_inputs(
    key: str, seq_dir: str, results: str, places_weights: str | None = None, places_mean: str | None = None
) -> dict:
    """Named inputs of the extract_descriptors rule for sequence `key` ("dataset/sequence"): its TUM folder,
    HHA frames and the depth model, plus the Places weights (and mean image) when given, else its RGB frames
    and the RGB Siamese model."""
    d = {
        "seq": seq_dir,
        "hha": f"{results}/shards/frames/{key}/hha.npy",
        "depth_model": f"{results}/models/siamese/depth/model.pt",
    }
    if places_weights:
        d["places"] = places_weights
        if places_mean:
            d["places_mean"] = places_mean
    else:
        d["rgb"] = f"{results}/shards/frames/{key}/rgb.npy"
        d["rgb_model"] = f"{results}/models/siamese/rgb/model.pt"
    return d


def file_sha256(path: str | Path) -> str:
    """SHA-256 (first 16 hex digits) of a file's bytes, streamed."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def thumbnail(rgb: np.ndarray, size: tuple[int, int] = THUMB_SIZE) -> np.ndarray:
    """A uint8 RGB frame as a `size` (width, height) grey thumbnail, zero-mean and unit-norm, flattened float32.

    A constant image (zero norm after removing the mean) gives the zero vector.
    """
    import cv2

    grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32)
    v = cv2.resize(grey, size, interpolation=cv2.INTER_AREA).astype(np.float64).ravel()
    v -= v.mean()
    n = np.linalg.norm(v)
    return (v / n if n > 1e-12 else np.zeros_like(v)).astype(np.float32)


def l2_normalise(x: np.ndarray) -> np.ndarray:
    """Rows of `x` scaled to unit L2 norm (zero rows stay zero), float32."""
    x = np.asarray(x, np.float64)
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return (x / np.where(n > 1e-12, n, 1.0)).astype(np.float32)


def siamese_features(branch, frames: np.ndarray, layer: str, device, batch: int = 64, desc: str = "") -> np.ndarray:
    """`layer` activations (flattened, float32) of a Siamese branch for uint8 N x S x S x 3 frames."""
    import torch

    from .siamese import normalise

    out = []
    branch.eval()
    with torch.no_grad():
        for s in progress(range(0, len(frames), batch), desc=desc):
            x = normalise(torch.from_numpy(np.array(frames[s : s + batch])).to(device))
            out.append(torch.flatten(branch.features(x, layer), 1).float().cpu().numpy())
    return np.concatenate(out).astype(np.float32)


def places_features(model, info: dict, seq, layer: str, device, batch: int = 32, mean=None) -> np.ndarray:
    """`layer` activations of a Places AlexNet for every RGB frame of `seq` (preprocessed as its layout needs;
    `mean`: the Places205 mean image that Caffe-layout weights need)."""
    import torch

    from .nets.places import preprocess

    out = []
    model.eval()
    with torch.no_grad():
        for s in progress(range(0, len(seq), batch), desc="intensity (Places)"):
            rgb = np.stack([seq.rgb(i) for i in range(s, min(s + batch, len(seq)))])
            x = preprocess(rgb, info["layout"], mean).to(device)
            out.append(torch.flatten(model.features(x, layer), 1).float().cpu().numpy())
    return np.concatenate(out).astype(np.float32)


def _check_frames(path: str | Path, n: int, size: int, seq_dir) -> np.ndarray:
    from .shards import open_frames

    arr = open_frames(path, size)
    if arr.shape[0] != n:
        raise SynthlocError(
            f"{path}: holds {arr.shape[0]} frames but the sequence {seq_dir} has {n} "
            f"(frames encoded from another version of the sequence? rerun encode_frames)"
        )
    return arr


def _siamese_descriptor(model_path, frames_path, n, seq_dir, layer, device, batch, expect_modality, name):
    from .siamese import load_model

    branch, meta = load_model(model_path, device)
    if meta.get("modality") != expect_modality:
        raise SynthlocError(
            f"{model_path}: a Siamese net trained on {meta.get('modality')!r} frames, expected {expect_modality!r}"
        )
    frames = _check_frames(frames_path, n, int(meta["input_size"]), seq_dir)
    x = siamese_features(branch, frames, layer, device, batch, desc=name)
    info = {
        "network": name,
        "model": str(model_path),
        "sha256": file_sha256(model_path),
        "layer": layer,
        "input_size": int(meta["input_size"]),
        "modality": meta["modality"],
        "iterations": int(meta.get("iterations", 0)),
        "val_auc": float(meta.get("final", {}).get("val_auc", float("nan"))),
        "frames": str(frames_path),
    }
    return x, info


def places_name(info: dict) -> str:
    """The intensity network's name for logs and meta: "Places205 AlexNet" (or Places365) by its classes."""
    n = info.get("num_classes")
    return f"Places{n} AlexNet" if n in (205, 365) else f"Places AlexNet ({info.get('layout')} layout, {n} classes)"


def _places_descriptor(weights, seq, layer, device, batch, layout="auto", mean=None, allow_pickle=False):
    from .nets.places import load_places_alexnet

    model, pinfo = load_places_alexnet(weights, device, layout, allow_pickle=allow_pickle)
    if pinfo["layout"] == "caffe" and not mean:
        raise SynthlocError(
            f"{weights}: Caffe-layout Places weights need the Places205 mean image: set config "
            f"key intensity.mean (e.g. places205_mean.npy)"
        )
    x = places_features(model, pinfo, seq, layer, device, batch, mean)
    info = {
        "network": places_name(pinfo),
        "weights": str(weights),
        "sha256": file_sha256(weights),
        "layer": layer,
        "mean": str(mean) if mean else None,
        "loader": {k: v for k, v in pinfo.items() if isinstance(v, (str, int, float, bool))},
    }
    return x, info


def _save_npy(path, x: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        np.save(tmp, np.ascontiguousarray(x, dtype=np.float32))


def _frames_table(seq, seq_dir: Path):
    import pandas as pd

    def rel(p):
        if p is None:
            return ""
        p = Path(p)
        try:
            return p.resolve().relative_to(seq_dir.resolve()).as_posix()
        except ValueError:
            return str(p)

    return pd.DataFrame(
        {
            "index": np.arange(len(seq)),
            "timestamp": seq.timestamps,
            "rgb": [rel(p) for p in seq.rgb_paths],
            "depth": [rel(p) for p in seq.depth_paths],
        }
    )


def extract(
    sequence_id: str,
    seq_dir,
    hha_frames,
    depth_model,
    out: dict,
    frames_csv,
    meta_yaml,
    layer: str = "fc6",
    l2: bool = True,
    batch_size: int = 64,
    device: str = "auto",
    intensity_weights=None,
    rgb_frames=None,
    rgb_model=None,
    intensity_layout: str = "auto",
    intensity_mean=None,
    intensity_allow_pickle: bool = False,
) -> dict:
    """Write the depth, intensity and thumbnail descriptors (float32 N x F .npy), frames.csv and meta.yaml.

    Args:
        sequence_id: "dataset/sequence", for messages and meta.
        seq_dir: the sequence's TUM folder (frame list, timestamps, RGB for thumbnails / Places).
        hha_frames: its HHA frames file (`encode_frames`, hha); depth_model: the depth Siamese `model.pt`.
        out: {"depth": path, "intensity": path, "thumbnail": path}.
        intensity_weights: a Places AlexNet weights file (`intensity_layout`, `intensity_mean` as in the config's
            intensity block), or None to use `rgb_model` on `rgb_frames`.
        intensity_allow_pickle: unpickle fully a weights file the safe reader refuses (config
            intensity.allow_pickle; unsafe, it runs code from the file).
    Returns the meta dict (also written to `meta_yaml`).
    """
    import torch

    previous = torch.are_deterministic_algorithms_enabled()
    dev = resolve_device(device)
    torch.use_deterministic_algorithms(dev.type == "cpu", warn_only=True)
    try:
        return _extract(
            sequence_id,
            Path(seq_dir),
            hha_frames,
            depth_model,
            out,
            frames_csv,
            meta_yaml,
            layer,
            l2,
            batch_size,
            dev,
            intensity_weights,
            rgb_frames,
            rgb_model,
            intensity_layout,
            intensity_mean,
            intensity_allow_pickle,
        )
    finally:
        torch.use_deterministic_algorithms(previous)


def _extract(
    sequence_id,
    seq_dir,
    hha_frames,
    depth_model,
    out,
    frames_csv,
    meta_yaml,
    layer,
    l2,
    batch_size,
    dev,
    intensity_weights,
    rgb_frames,
    rgb_model,
    intensity_layout,
    intensity_mean,
    intensity_allow_pickle,
) -> dict:
    import torch
    import yaml

    from .io.tum_folder import read_sequence

    seq = read_sequence(seq_dir)
    n = len(seq)
    if n == 0:
        raise SynthlocError(f"{seq_dir}: sequence has no frames")

    depth, depth_info = _siamese_descriptor(
        depth_model, hha_frames, n, seq_dir, layer, dev, batch_size, "hha", NAME_SIAMESE_DEPTH
    )
    if intensity_weights:
        if not Path(intensity_weights).exists():
            raise SynthlocError(f"config key intensity.weights: {intensity_weights}: file not found")
        intensity, int_info = _places_descriptor(
            intensity_weights, seq, layer, dev, batch_size, intensity_layout, intensity_mean, intensity_allow_pickle
        )
    else:
        if rgb_model is None or rgb_frames is None:
            raise SynthlocError("descriptors: no intensity.weights and no RGB Siamese model/frames given")
        intensity, int_info = _siamese_descriptor(
            rgb_model, rgb_frames, n, seq_dir, layer, dev, batch_size, "rgb", NAME_SIAMESE_RGB
        )
    log.info("%s: intensity network: %s", sequence_id, int_info["network"])
    thumbs = np.stack([thumbnail(seq.rgb(i)) for i in progress(range(n), desc="thumbnail")])
    if l2:
        depth, intensity = l2_normalise(depth), l2_normalise(intensity)

    _save_npy(out["depth"], depth)
    _save_npy(out["intensity"], intensity)
    _save_npy(out["thumbnail"], thumbs)
    with atomic_write(frames_csv, "w") as fh:
        _frames_table(seq, seq_dir).to_csv(fh, index=False, lineterminator="\n")
    meta = {
        "sequence": sequence_id,
        "source": str(seq_dir),
        "frames": int(n),
        "layer": layer,
        "l2_normalise": bool(l2),
        "departures": [L2_DEPARTURE] if l2 else [],
        "intensity_network": int_info["network"],
        "methods": {
            "depth": {**depth_info, "dim": int(depth.shape[1])},
            "intensity": {**int_info, "dim": int(intensity.shape[1])},
            "thumbnail": {
                "network": "none (learning-free)",
                "size": list(THUMB_SIZE),
                "dim": int(thumbs.shape[1]),
                "definition": "grey RGB frame, area-resized to 32x24, zero-mean, unit-norm",
            },
        },
        "device": dev.type,
        "torch": str(torch.__version__),
    }
    with atomic_write(meta_yaml, "w") as fh:
        yaml.safe_dump(meta, fh, sort_keys=False)
    log.info(
        "%s: %d frames; depth %d-D, intensity %d-D (%s), thumbnail %d-D",
        sequence_id,
        n,
        depth.shape[1],
        intensity.shape[1],
        int_info["network"],
        thumbs.shape[1],
    )
    return meta
