"""Frame pairs of a sequence: which pairs count, descriptor distances, and the checked overlap/descriptor files.

Shared by the joint model (`joint`, which regresses overlap on the distances of calibration pairs) and the
place-recognition evaluation (`evaluate`, which scores the same pairs), so that both read the files through
the same checks and use the same pairs: every i < j with |i - j| > 1, the value of pair i < j being O[i, j].
Nothing here knows about models or estimators.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .utils import SynthlocError

log = logging.getLogger("synthloc.pairs")


def distance_matrix(X: np.ndarray) -> np.ndarray:
    """All-pairs Euclidean distances of the rows of X (float64, through the Gram matrix; diagonal exactly 0)."""
    X = np.asarray(X, dtype=np.float64)
    sq = np.einsum("ij,ij->i", X, X)
    d2 = sq[:, None] + sq[None, :] - 2.0 * (X @ X.T)
    np.maximum(d2, 0.0, out=d2)
    np.fill_diagonal(d2, 0.0)
    return np.sqrt(d2)


def pair_index(n: int, min_gap: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j), i < j, of all pairs with j - i >= min_gap (the paper's non-consecutive pairs: gap 2)."""
    i, j = np.triu_indices(n, k=min_gap)
    return i, j


def symmetric_overlap(O: np.ndarray, path: str | Path = "overlap") -> np.ndarray:
    """The overlap matrix with its upper triangle mirrored (the value of pair i < j is O[i, j])."""
    O = np.asarray(O, dtype=np.float64)
    if O.ndim != 2 or O.shape[0] != O.shape[1]:
        raise SynthlocError(f"{path}: overlap matrix must be square N x N, got shape {O.shape}")
    if not np.isfinite(O).all() or O.min() < -1e-6 or O.max() > 1 + 1e-6:
        raise SynthlocError(f"{path}: overlap values must be finite and in [0, 1]")
    asym = np.abs(O - O.T).max() if O.size else 0.0
    if asym > 1e-6:
        log.warning("%s: overlap matrix is not symmetric (max |O - O^T| = %.3g); using O[i, j] for i < j", path, asym)
    U = np.triu(O, 1)
    S = U + U.T
    np.fill_diagonal(S, np.diag(O))
    return S


def load_descriptors(path: str | Path, n: int | None = None) -> np.ndarray:
    """A descriptor matrix (N x F float) from .npy, checked: 2-D, finite, `n` rows if given."""
    try:
        X = np.load(path, mmap_mode="r")
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read descriptors ({e})") from None
    if X.ndim != 2 or X.shape[1] < 1:
        raise SynthlocError(f"{path}: descriptors must be an N x F matrix, got shape {X.shape}")
    if n is not None and X.shape[0] != n:
        raise SynthlocError(f"{path}: {X.shape[0]} descriptor rows but the overlap matrix has {n} frames")
    X = np.asarray(X, dtype=np.float64)
    if not np.isfinite(X).all():
        raise SynthlocError(f"{path}: descriptors contain NaN or infinite values")
    return X


def load_overlap(path: str | Path) -> np.ndarray:
    try:
        O = np.load(path)
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read the overlap matrix ({e})") from None
    return symmetric_overlap(O, path)
