"""Ground-truth 3D point overlap of all frame pairs of a sequence (Sizikova et al. 2016, section 3.2).

P_i are the valid noise-free depth pixels of frame i, sampled every `stride` pixels and closer than
`max_depth`, back-projected to world points. c_ij counts the points of P_i that have a point of P_j closer than
eps (strict), and

    O(i, j) = min(c_ij, c_ji) / max(|P_i|, |P_j|),

symmetric, 1 on the diagonal, 0 against a frame without points.

Two implementations:
- `exact`: the reference. One scipy cKDTree per frame j; every point of every frame is queried against it
  (nearest neighbour with distance bound eps), no pruning. N trees, N vectorised queries.
- `fast`: sparse voxel occupancy. Points fall into cubic voxels of edge h = eps * voxel_fraction (default 1/2).
  C (frames x voxels) counts points per voxel; B (frames x voxels) marks the voxels whose centre lies closer
  than eps to the centre of a voxel that frame j occupies (the 27-neighbourhood at h = eps / 2), with weight
  1/2 for centres exactly eps apart. c_ij ~ (C B^T)_ij: all pairs from one sparse product, and pairs that share
  no voxel neighbourhood (disjoint bounding boxes, in particular) cost nothing. The dilation is computed only
  on voxels some frame occupies (a sparse adjacency matrix), never on the empty grid.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from . import interrupt
from .contracts import overlap as overlap_file
from .geometry import backproject, transform
from .utils import SynthlocError, atomic_path, progress

log = logging.getLogger(__name__)

METHODS = ("fast", "exact")


# -- points ----------------------------------------------------------------------------------------------------
def frame_points(seq, stride: int = 4, max_depth: float = 8.0, threads: int = 1) -> list[np.ndarray]:
    """World points (M_i, 3) float64 of every frame of `seq` (a synthloc Sequence)."""
    K = seq.intrinsics

    def one(i: int) -> np.ndarray:
        pts, _ = backproject(seq.depth(i), K, stride=stride, max_depth=max_depth)
        return transform(seq.poses[i], pts)

    with interrupt.cancelling_pool(threads) as ex:
        return list(progress(ex.map(one, range(len(seq))), total=len(seq), desc="overlap: points"))


# -- counts ----------------------------------------------------------------------------------------------------
def _stack(points_list: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sizes = np.array([len(p) for p in points_list], dtype=np.int64)
    P = (
        np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in points_list])
        if sizes.sum()
        else np.zeros((0, 3))
    )
    frame = np.repeat(np.arange(len(points_list)), sizes)
    if not np.all(np.isfinite(P)):
        raise SynthlocError("overlap: points contain NaN or infinite values")
    return P, frame, sizes


def counts_exact(points_list: list[np.ndarray], eps: float, threads: int = 1, chunk: int = 2_000_000) -> np.ndarray:
    """c[i, j] = #points of P_i with a point of P_j at distance < eps, by KD-tree queries (the reference)."""
    from scipy.spatial import cKDTree

    P, frame, sizes = _stack(points_list)
    n = len(points_list)
    c = np.zeros((n, n), dtype=np.int64)
    for j in progress(range(n), desc="overlap: exact"):
        if sizes[j] == 0:
            continue
        tree = cKDTree(np.asarray(points_list[j], dtype=np.float64))
        for s in range(0, len(P), chunk):
            d, _ = tree.query(P[s : s + chunk], k=1, distance_upper_bound=eps, workers=max(1, int(threads)))
            hit = d < eps
            c[:, j] += np.bincount(frame[s : s + chunk][hit], minlength=n)
    return c


def neighbourhood(voxel_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Integer voxel offsets k with |k| h < eps (inner) and |k| h == eps (boundary), h = eps * voxel_fraction.

    At h = eps / 2: the 27-neighbourhood, and the 6 offsets two voxels away along an axis.
    """
    r2 = (1.0 / voxel_fraction) ** 2
    n = int(np.ceil(np.sqrt(r2)))
    ax = np.arange(-n, n + 1)
    k = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    d2 = (k**2).sum(axis=1)
    inner = d2 < r2 - 1e-9
    boundary = np.abs(d2 - r2) <= 1e-9
    return k[inner], k[boundary]


def _adjacency(U: np.ndarray, strides: np.ndarray, offsets: np.ndarray, weight: int):
    """Sparse |U| x |U| matrix with `weight` where voxel keys U[a] and U[b] differ by one of `offsets`."""
    import scipy.sparse as sp

    m = len(U)
    nb = (U[:, None] + (offsets @ strides)[None, :]).ravel()
    pos = np.minimum(np.searchsorted(U, nb), m - 1)
    ok = U[pos] == nb
    rows = np.repeat(np.arange(m), len(offsets))[ok]
    return sp.csr_matrix((np.full(int(ok.sum()), weight, dtype=np.int64), (rows, pos[ok])), shape=(m, m))


def _frame_voxels(points_list, h: float, reach: int):
    """Per frame its occupied voxel keys (sorted, unique) and point counts, and the key strides."""
    nonempty = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in points_list if len(p)]
    lo = np.floor(np.min([p.min(axis=0) for p in nonempty], axis=0) / h).astype(np.int64) - reach
    hi = np.floor(np.max([p.max(axis=0) for p in nonempty], axis=0) / h).astype(np.int64) + reach
    dims = hi - lo + 1
    if float(np.prod(dims.astype(np.float64))) > 2.0**62:
        raise SynthlocError(f"overlap: scene too large for voxel keys at {h:.4f} m ({dims.tolist()} voxels)")
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    keys, counts = [], []
    for p in points_list:
        if len(p) == 0:
            keys.append(np.zeros(0, dtype=np.int64))
            counts.append(np.zeros(0, dtype=np.int64))
            continue
        g = np.floor(np.asarray(p, dtype=np.float64) / h).astype(np.int64) - lo
        k, c = np.unique(g @ strides, return_counts=True)
        keys.append(k)
        counts.append(c)
    return keys, counts, strides


def counts_fast(points_list: list[np.ndarray], eps: float, voxel_fraction: float = 0.5) -> np.ndarray:
    """c[i, j] ~ #points of P_i whose voxel has a voxel occupied by P_j with centres closer than eps.

    Voxel edge h = eps * voxel_fraction. A voxel pair whose centres lie exactly eps apart (at h = eps / 2: two
    voxels along an axis) counts half: such a pair holds a match about as often as not, and counting it half
    removes the bias of either choice: on 300 7-Scenes frames mean |dO| 0.0015 against the exact counts and
    99.8-99.9 % label agreement at 0.3 / 0.75, where counting them fully or not at all gives a bias of +0.005 or
    -0.003 (bench/bench_overlap.py). Returns float64 counts (multiples of 1/2).
    """
    import scipy.sparse as sp

    if not 0 < voxel_fraction <= 1:
        raise SynthlocError(f"config key overlap.voxel_fraction: must be in (0, 1], got {voxel_fraction}")
    n = len(points_list)
    if sum(len(p) for p in points_list) == 0:
        return np.zeros((n, n))
    for p in points_list:
        if len(p) and not np.all(np.isfinite(p)):
            raise SynthlocError("overlap: points contain NaN or infinite values")
    h = eps * voxel_fraction
    inner, boundary = neighbourhood(voxel_fraction)
    reach = int(np.abs(np.concatenate([inner, boundary])).max())
    keys, counts, strides = _frame_voxels(points_list, h, reach)
    U = np.unique(np.concatenate(keys))
    indptr = np.concatenate([[0], np.cumsum([len(k) for k in keys])])
    cols = np.searchsorted(U, np.concatenate(keys))  # sorted within each row: canonical CSR
    C = sp.csr_matrix((np.concatenate(counts), cols, indptr), shape=(n, len(U)))
    occ = sp.csr_matrix((np.ones(len(cols), dtype=np.int64), cols, indptr), shape=(n, len(U)))
    # one product for both neighbourhoods: inner neighbours weigh more than all boundary ones together
    big = len(boundary) + 1
    A = _adjacency(U, strides, inner, big)
    if len(boundary):
        A = A + _adjacency(U, strides, boundary, 1)
    M = occ @ A
    if len(boundary):
        M.data = 1 + (M.data >= big).astype(np.int64)  # 2: inner, 1: boundary only
        return np.asarray((C @ M.T).toarray(), dtype=np.float64) / 2.0
    M.data[:] = 1
    return np.asarray((C @ M.T).toarray(), dtype=np.float64)


def overlap_from_counts(c: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """O(i, j) = min(c_ij, c_ji) / max(|P_i|, |P_j|), float32, symmetric, 1 on the diagonal."""
    sizes = np.asarray(sizes, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    denom = np.maximum(sizes[:, None], sizes[None, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        O = np.where(denom > 0, np.minimum(c, c.T) / np.where(denom > 0, denom, 1.0), 0.0)
    O = np.clip(O, 0.0, 1.0)
    np.fill_diagonal(O, 1.0)
    return O.astype(np.float32)


def overlap_from_points(
    points_list: list[np.ndarray],
    eps: float = 0.075,
    method: str = "fast",
    threads: int = 1,
    voxel_fraction: float = 0.5,
) -> np.ndarray:
    """The (N, N) float32 overlap matrix of N world point sets."""
    if method not in METHODS:
        raise SynthlocError(f"config key overlap.method: expected one of {METHODS}, got {method!r}")
    if not eps > 0:
        raise SynthlocError(f"config key overlap.eps: must be > 0, got {eps}")
    sizes = np.array([len(p) for p in points_list], dtype=np.int64)
    if method == "exact":
        c = counts_exact(points_list, eps, threads)
    else:
        c = counts_fast(points_list, eps, voxel_fraction)
    return overlap_from_counts(c, sizes)


def sequence_overlap(
    seq,
    stride: int = 4,
    max_depth: float = 8.0,
    eps: float = 0.075,
    method: str = "fast",
    threads: int = 1,
    voxel_fraction: float = 0.5,
) -> np.ndarray:
    """Overlap matrix of a Sequence in its frame order (pass a sequence read from depth_gt/ where it has one)."""
    if stride < 1:
        raise SynthlocError(f"config key overlap.stride: must be >= 1, got {stride}")
    pts = frame_points(seq, stride, max_depth, threads)
    return overlap_from_points(pts, eps, method, threads, voxel_fraction)


# -- the workflow step -----------------------------------------------------------------------------------------
def read_for_overlap(seq_dir: str | Path):
    """The sequence with its noise-free depth: `depth_gt/` when the folder has one, else `depth/`."""
    from .io.tum_folder import read_sequence

    seq_dir = Path(seq_dir)
    return read_sequence(seq_dir, depth_dir="depth_gt" if (seq_dir / "depth_gt").is_dir() else "depth")


def write_pairs(path: str | Path, O: np.ndarray) -> None:
    """Parquet table (i, j, O) of every pair i < j, written atomically (no pandas metadata: byte-stable)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    i, j = np.triu_indices(len(O), k=1)
    table = pa.table(
        {
            "i": pa.array(i.astype(np.int32)),
            "j": pa.array(j.astype(np.int32)),
            "O": pa.array(O[i, j].astype(np.float32)),
        }
    )
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def plot_overlap(path: str | Path, O: np.ndarray, title: str) -> None:
    """Heat map of the overlap matrix (matplotlib Agg), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.6), dpi=100)
    im = ax.imshow(O, vmin=0.0, vmax=1.0, cmap="viridis", interpolation="nearest")
    ax.set_xlabel("frame j")
    ax.set_ylabel("frame i")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="overlap O(i, j)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)


def compute_overlap(
    seq_dir: str | Path,
    out_npy: str | Path,
    out_pairs: str | Path,
    out_png: str | Path,
    *,
    stride: int,
    max_depth: float,
    eps: float,
    method: str,
    voxel_fraction: float,
    threads: int = 1,
    title: str | None = None,
    checks: dict | None = None,
) -> np.ndarray:
    """Overlap of the TUM folder `seq_dir`: overlap.npy (N x N float32), pairs.parquet, overlap.png.

    Frames without any 3D point within `max_depth` (their overlap is 0 with every frame) are warned about, and
    more than `checks.max_frames_without_points` of them stop the stage before anything is written."""
    import time

    from .io.checks import Checks, check_points

    seq = read_for_overlap(seq_dir)
    if len(seq) == 0:
        raise SynthlocError(f"{seq_dir}: the sequence has no frames with depth and pose")
    t0 = time.perf_counter()
    pts = frame_points(seq, stride, max_depth, threads)
    sizes = np.array([len(p) for p in pts])
    log.info(
        "%s: %d frames (%d dropped), %s depth, %d-%d points a frame at stride %d",
        seq_dir,
        len(seq),
        seq.dropped,
        seq.meta.get("depth_dir"),
        sizes.min(),
        sizes.max(),
        stride,
    )
    check_points(sizes, Checks.from_config(checks), f"overlap of {seq_dir} (max_depth {max_depth:g} m)")
    O = overlap_from_points(pts, eps, method, threads, voxel_fraction)
    log.info(
        "overlap (%s, eps %.3f m): %.1f s; pairs with O >= 0.3: %d, O > 0.75: %d",
        method,
        eps,
        time.perf_counter() - t0,
        int((np.triu(O, 1) >= 0.3).sum()),
        int((np.triu(O, 1) > 0.75).sum()),
    )
    overlap_file.write(out_npy, O)
    write_pairs(out_pairs, O)
    plot_overlap(out_png, O, title or f"{Path(seq_dir)} ({len(seq)} frames, {method})")
    return O


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule compute_overlap: the sequence `seq`'s N x N overlap (`contracts.overlap`), its pairs and figure."""
    compute_overlap(
        inputs.seq,
        outputs.overlap,
        outputs.pairs,
        outputs.plot,
        stride=int(conf["stride"]),
        max_depth=float(conf["max_depth"]),
        eps=float(conf["eps"]),
        method=conf["method"],
        voxel_fraction=float(conf["voxel_fraction"]),
        threads=threads,
        checks=dict(conf["checks"]),
        title=f"{conf['dataset']}/{conf['sequence']} ({conf['method']})",
    )
