"""Small figures for the Snakemake HTML report of the stages whose outputs are folders or arrays.

- `render_sheet`: a contact sheet of a rendered (or imported) TUM folder: a few evenly spaced frames as colour,
  depth (turbo, missing depth black) and HHA (what the depth Siamese net sees), so that a wrong camera, an empty
  room or a black render shows at a glance.
- `distance_sheet`: an evaluated sequence's descriptor distance matrices beside its ground-truth overlap, each
  with the Spearman correlation between minus the distance and the overlap over the pairs the evaluation scores
  (|i - j| >= 2): a descriptor that finds places looks like the overlap matrix.

Nothing downstream reads these files; they are written atomically with matplotlib's Agg backend and no software
tag, so the same inputs give the same bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .utils import SynthlocError, atomic_path, progress

DEPTH_MAX_M = 6.0  # colour scale of the depth row (indoor rooms)


def _pyplot():
    """matplotlib's pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path, dpi: int = 90) -> None:
    """Write a figure as PNG atomically, without matplotlib's software tag, and close it."""
    plt = _pyplot()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)


def frame_picks(n: int, k: int) -> np.ndarray:
    """At most k evenly spaced frame indices of n (first and last included)."""
    if n <= 0:
        raise SynthlocError("a preview needs at least one frame")
    return np.unique(np.round(np.linspace(0, n - 1, min(k, n))).astype(int))


def depth_colour(depth_m: np.ndarray, max_m: float = DEPTH_MAX_M) -> np.ndarray:
    """Depth as an RGB image: turbo over 0..max_m, missing depth (0 or not finite) black."""
    plt = _pyplot()
    d = np.asarray(depth_m, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    rgb = plt.get_cmap("turbo")(np.clip(np.where(valid, d, 0.0) / max_m, 0.0, 1.0))[..., :3]
    rgb[~valid] = 0.0
    return (rgb * 255).round().astype(np.uint8)


def render_sheet(seq_dir: str | Path, out_png: str | Path, n_frames: int = 4, title: str | None = None) -> None:
    """Contact sheet of `n_frames` frames of the TUM folder `seq_dir`: colour (when the folder has it), depth, HHA."""
    from .encodings import hha
    from .io.tum_folder import read_sequence

    seq = read_sequence(seq_dir)
    idx = frame_picks(len(seq), n_frames)
    has_rgb = all(seq.rgb_paths[i] is not None for i in idx)
    rows = (["colour"] if has_rgb else []) + ["depth", "HHA"]
    plt = _pyplot()
    aspect = seq.intrinsics.height / seq.intrinsics.width
    fig, axes = plt.subplots(
        len(rows), len(idx), figsize=(2.4 * len(idx), 2.4 * aspect * len(rows) + 0.5), squeeze=False
    )
    for c, i in enumerate(idx):
        d = seq.depth(i)
        images = {"depth": depth_colour(d), "HHA": hha(d, seq.intrinsics, gravity_cam=seq.gravity_camera(i))}
        if has_rgb:
            images["colour"] = seq.rgb(i)
        for r, name in enumerate(rows):
            ax = axes[r, c]
            ax.imshow(images[name], interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"frame {i} (t = {seq.timestamps[i] - seq.timestamps[0]:.1f} s)", fontsize=7)
            if c == 0:
                ax.set_ylabel(name if name != "depth" else f"depth 0-{DEPTH_MAX_M:g} m", fontsize=7)
    fig.suptitle(title or str(seq_dir), fontsize=8)
    fig.tight_layout()
    _save(fig, out_png)


def render_sheets(seq_dirs: list, out_pngs: list, titles: list | None = None, n_frames: int = 4) -> None:
    """`render_sheet` of every folder, one after the other (pyplot is not thread-safe)."""
    if len(seq_dirs) != len(out_pngs):
        raise SynthlocError(f"render previews: {len(seq_dirs)} folders for {len(out_pngs)} figures")
    titles = titles or [str(s) for s in seq_dirs]
    for seq_dir, png, title in progress(list(zip(seq_dirs, out_pngs, titles)), desc="render previews"):
        render_sheet(seq_dir, png, n_frames, title)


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
