"""Validation of a Siamese branch: pair distances, the best-accuracy threshold, accuracy and ROC-AUC.

`Evaluator` draws its balanced pair rows once per run (seeded by the run's seed): threshold pairs from the
training set, on which `best_threshold` picks the distance below which a pair is called positive, and validation
pairs, on which it reports the contrastive loss, the accuracy at that threshold and the ROC-AUC. The trainer calls
it every `val_every` iterations; its metrics are the rows of train_log.csv. The metrics are plain numpy functions
of distances and labels, kept apart from the loop so they can be tested on their own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contracts.shards import PairSet
from ..pair_sampling import balanced_indices
from ..utils import SynthlocError, rng
from .model import autocast, contrastive_loss_from_distances, normalise


def embed_frames(
    branch,
    pairs: PairSet,
    traj: np.ndarray,
    idx: np.ndarray,
    device,
    batch: int = 128,
    layer: str | None = None,
    policy=None,
) -> np.ndarray:
    """Embeddings (or `layer` features) of frames (trajectory index, frame index), in eval mode, float32.

    policy: the run's `synthloc.precision.Policy` (autocast and memory format); None: as before the policy."""
    import torch

    cl = bool(policy is not None and policy.channels_last)

    was_training = branch.training
    branch.eval()
    out = []
    with torch.no_grad():
        for s in range(0, len(idx), batch):
            x = torch.from_numpy(pairs.gather(traj[s : s + batch], idx[s : s + batch])).to(device)
            x = normalise(x, cl)
            with autocast(device, policy):
                e = branch(x) if layer is None else torch.flatten(branch.features(x, layer), 1)
            out.append(e.float().cpu().numpy())
    branch.train(was_training)
    return np.concatenate(out) if out else np.zeros((0, 0), np.float32)


def pair_distances(
    branch, pairs: PairSet, rows: np.ndarray, device, batch: int = 128, policy=None, metric: str = "euclidean"
) -> np.ndarray:
    """Embedding distances of pair rows, embedding every distinct frame once (the distances in fp32 from the
    float32 embeddings, whatever the forward passes ran in). metric "cosine": distances of the L2-normalised
    embeddings, as the ranking losses train them (`model.embedding_metric`)."""
    t, f, pos = pairs.unique_frames(rows)
    e = embed_frames(branch, pairs, t, f, device, batch, policy=policy)
    if metric == "cosine":
        e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
    elif metric != "euclidean":
        raise ValueError(f"unknown embedding metric {metric!r}")
    return np.linalg.norm(e[pos[:, 0]] - e[pos[:, 1]], axis=1)


def best_threshold(d: np.ndarray, y: np.ndarray) -> float:
    """The distance threshold (predict positive when d <= threshold) with the highest accuracy on (d, y)."""
    order = np.argsort(d, kind="stable")
    ds, ys = d[order], y[order].astype(np.int64)
    # predicting the first k sorted pairs positive: correct = positives among them + negatives after them
    tp = np.concatenate([[0], np.cumsum(ys)])
    neg_after = (len(ys) - ys.sum()) - (np.arange(len(ys) + 1) - tp)
    acc = tp + neg_after
    k = int(np.argmax(acc))
    if k == 0:
        return float(ds[0]) - 1e-6 if len(ds) else 0.0
    if k == len(ds):
        return float(ds[-1])
    return float(0.5 * (ds[k - 1] + ds[k]))


def roc_auc(d: np.ndarray, y: np.ndarray) -> float:
    """ROC-AUC of the score -d for labels y (ties counted half), via the rank statistic."""
    y = np.asarray(y).astype(bool)
    npos, nneg = int(y.sum()), int((~y).sum())
    if npos == 0 or nneg == 0:
        return float("nan")
    _, inv, counts = np.unique(-np.asarray(d, np.float64), return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    r = ((ends - counts + 1 + ends) / 2.0)[inv]  # average rank of tied scores
    return float((r[y].sum() - npos * (npos + 1) / 2) / (npos * nneg))


@dataclass
class Evaluator:
    """Validation of the current branch: threshold from training pairs, metrics on balanced validation pairs."""

    train: PairSet
    val: PairSet
    thr_rows: np.ndarray
    val_rows: np.ndarray
    margin: float
    device: object
    policy: object = None  # the run's synthloc.precision.Policy: validation runs as training does
    metric: str = "euclidean"  # how the loss compares embeddings (model.embedding_metric)

    @classmethod
    def create(
        cls,
        train: PairSet,
        val: PairSet,
        n_thr: int,
        n_val: int,
        seed: int,
        margin: float,
        device,
        policy=None,
        metric: str = "euclidean",
    ):
        thr_rows = balanced_indices(train.label.astype(np.int8), rng(seed, "siamese-threshold-pairs"), n_thr)
        val_rows = balanced_indices(val.label.astype(np.int8), rng(seed, "siamese-val-pairs"), n_val)
        if len(val_rows) == 0:
            raise SynthlocError(f"{val.split_dir}: no balanced validation pairs")
        return cls(train, val, thr_rows, val_rows, margin, device, policy, metric)

    def __call__(self, branch) -> dict:
        thr = best_threshold(
            pair_distances(branch, self.train, self.thr_rows, self.device, policy=self.policy, metric=self.metric),
            self.train.label[self.thr_rows],
        )
        d = pair_distances(branch, self.val, self.val_rows, self.device, policy=self.policy, metric=self.metric)
        y = self.val.label[self.val_rows]
        return {
            "val_loss": contrastive_loss_from_distances(d, y, self.margin),
            "val_accuracy": float(((d <= thr) == (y == 1)).mean()),
            "val_threshold": thr,
            "val_auc": roc_auc(d, y),
        }
