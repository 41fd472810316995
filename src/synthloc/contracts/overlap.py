"""`overlap/<dataset>/<sequence>/overlap.npy`: the 3D point overlap of every frame pair of one sequence, the ground
truth of the Siamese pairs, the joint model, the revisit gap and the evaluation.

Layout: an N x N floating-point `.npy` (float32 as `overlap.compute_overlap` writes it), frames in the order of
the sequence's depth.txt, values in [0, 1], O[i, j] the share of frame i's points that frame j sees (so not
symmetric in general). Readers: `read` (as stored, optionally memory-mapped: the pair shards and the report's
statistics) and `read_pairs` (float64 with the upper triangle mirrored, what every pair-wise consumer uses: the
value of the pair i < j is O[i, j]).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..utils import SynthlocError, atomic_path

log = logging.getLogger(__name__)

NAME = "overlap.npy"  # in the sequence's overlap folder; common.smk spells it from here


def relpath(key: str) -> str:
    """The file of the sequence `key` ("dataset/sequence") relative to the results folder."""
    return f"overlap/{key}/{NAME}"


def check(O: np.ndarray, path: str | Path) -> np.ndarray:
    """O itself when it is a square floating matrix of finite values in [0, 1]; one line naming `path` else."""
    if O.ndim != 2 or O.shape[0] != O.shape[1]:
        raise SynthlocError(f"{path}: the overlap matrix must be square N x N, found shape {O.shape}")
    if not np.issubdtype(O.dtype, np.floating):
        raise SynthlocError(f"{path}: the overlap matrix must be floating point, found {O.dtype}")
    if O.size and (not np.isfinite(O).all() or O.min() < -1e-6 or O.max() > 1 + 1e-6):
        raise SynthlocError(f"{path}: overlap values must be finite and in [0, 1]")
    return O


def write(path: str | Path, O: np.ndarray) -> None:
    """Write O (checked) atomically: a reader never sees half a matrix."""
    check(np.asarray(O), path)
    with atomic_path(path) as tmp:
        np.save(tmp, O)


def read(path: str | Path, mmap: bool = False) -> np.ndarray:
    """The matrix as stored (memory-mapped with `mmap`), checked; one line naming the file otherwise."""
    try:
        O = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise SynthlocError(f"{path}: cannot read the overlap matrix ({e})") from None
    return check(O, path)


def mirrored(O: np.ndarray, path: str | Path = "overlap") -> np.ndarray:
    """O as float64 with its upper triangle mirrored (the value of pair i < j is O[i, j]); warns if O was not
    symmetric, which the point overlap never is exactly."""
    O = check(np.asarray(O, dtype=np.float64), path)
    asym = np.abs(O - O.T).max() if O.size else 0.0
    if asym > 1e-6:
        log.warning("%s: overlap matrix is not symmetric (max |O - O^T| = %.3g); using O[i, j] for i < j", path, asym)
    U = np.triu(O, 1)
    S = U + U.T
    np.fill_diagonal(S, np.diag(O))
    return S


def read_pairs(path: str | Path) -> np.ndarray:
    """The file's matrix, checked, as float64 with the upper triangle mirrored (`mirrored`)."""
    return mirrored(read(path), path)
