"""The plot_descriptor_distances stage: an evaluated sequence's descriptor distance matrices beside its ground-truth
overlap, each with the Spearman correlation between minus the distance and the overlap over the pairs the
evaluation scores (|i - j| >= 2): a descriptor that finds places looks like the overlap matrix. Written atomically
with matplotlib's Agg backend and no software tag (`previews`), so the same inputs give the same bytes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .previews import _pyplot, _save
from .utils import SynthlocError, progress


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation of two vectors (average ranks for ties); NaN when either is constant."""
    from scipy.stats import rankdata

    ra, rb = rankdata(a), rankdata(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def distance_sheet(overlap_npy: str | Path, descriptors: dict, out_png: str | Path, title: str = "") -> dict:
    """The overlap matrix and each descriptor's distance matrix (name -> N x F .npy) side by side; returns
    {name: Spearman correlation of minus the distance with the overlap over the pairs |i - j| >= 2}."""
    from .contracts import descriptors as descriptor_files
    from .contracts import overlap as overlap_file
    from .pairs import distance_matrix, pair_index

    O = overlap_file.read_pairs(overlap_npy)
    n = O.shape[0]
    i, j = pair_index(n)
    dist = {m: distance_matrix(descriptor_files.read_matrix(p, n)) for m, p in descriptors.items()}
    rho = {m: spearman(-D[i, j], O[i, j]) if len(i) > 2 else float("nan") for m, D in dist.items()}
    plt = _pyplot()
    panels = 1 + len(dist)
    cols = min(4, panels)
    rows = int(np.ceil(panels / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols, 2.8 * rows + 0.4), squeeze=False)
    ax = axes.ravel()
    ax[0].imshow(O, vmin=0, vmax=1, cmap="viridis", interpolation="nearest")
    ax[0].set_title("overlap O(i, j)", fontsize=8)
    for a, (m, D) in zip(ax[1:], dist.items()):
        lo, hi = np.percentile(D[i, j], [1, 99]) if len(i) else (0.0, float(D.max()))
        a.imshow(D, vmin=lo, vmax=hi if hi > lo else lo + 1.0, cmap="viridis_r", interpolation="nearest")
        a.set_title(f"{m} distance (rho {rho[m]:+.2f})", fontsize=8)
    for a in ax:
        a.set_xticks([])
        a.set_yticks([])
    for a in ax[panels:]:
        a.axis("off")
    fig.suptitle(f"{title} ({n} frames; bright = near / overlapping; colour range: 1st-99th percentile)", fontsize=8)
    fig.tight_layout()
    _save(fig, out_png)
    return rho


def distance_sheets(keys: list, methods: list, overlaps: list, descriptors: list, out_pngs: list) -> None:
    """`distance_sheet` of every sequence; `descriptors` lists, sequence by sequence, one file per method."""
    n, m = len(keys), len(methods)
    if not (len(overlaps) == len(out_pngs) == n and len(descriptors) == n * m):
        raise SynthlocError(
            f"descriptor distances: {n} sequences, {len(overlaps)} overlap files, {len(descriptors)} descriptor "
            f"files for {m} methods, {len(out_pngs)} figures"
        )
    for k in progress(range(n), desc="descriptor distances"):
        files = dict(zip(methods, descriptors[k * m : (k + 1) * m]))
        distance_sheet(overlaps[k], files, out_pngs[k], keys[k])


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule plot_descriptor_distances: each sequence's (`sequences`) distance matrices of `methods` beside its
    `overlap`, into `pngs`."""
    distance_sheets(
        list(conf["sequences"]),
        list(conf["methods"]),
        list(inputs.overlap),
        list(inputs.descriptors),
        list(outputs.pngs),
    )
