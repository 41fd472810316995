"""Frame pairs of a sequence: which pairs count, descriptor distances, and the checked descriptor files (the overlap
file's reader is `synthloc.contracts.overlap`).

Shared by the joint model (`joint`, which regresses overlap on the distances of calibration pairs) and the
place-recognition evaluation (`evaluate`, which scores the same pairs), so that both read the files through
the same checks and use the same pairs: every i < j with |i - j| > 1, the value of pair i < j being O[i, j].
Nothing here knows about models or estimators.
"""

from __future__ import annotations

import numpy as np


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
