"""The preview_sequences stage: small figures for the Snakemake HTML report of the folders the stages write.

`render_sheet`: a contact sheet of a rendered (or imported) TUM folder: a few evenly spaced frames as colour,
depth (turbo, missing depth black) and HHA (what the depth Siamese net sees), so that a wrong camera, an empty room
or a black render shows at a glance. The descriptor distance figures are `distance_figures` (the same plotting
helpers).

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


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule preview_sequences: a contact sheet of each sequence `seqs` into `pngs`, titled by `titles`."""
    render_sheets(list(inputs.seqs), list(outputs.pngs), list(conf["titles"]))
