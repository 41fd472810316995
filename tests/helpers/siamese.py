"""A tiny Siamese net's settings and a short training run of it (synthloc.siamese).

`TINY` is the schema's `siamese` block (`synthloc.schema.complete`) with only what a tiny test must change: small
sizes, few iterations, frequent checkpoints and validations, no DataLoader workers. Every other key is the schema's
default, so a key the schema gains reaches the tests without an edit here. `dropout` differs from the schema's
(0.0) on purpose: the tests and the recorded checksums of test_precision were made with dropout on.
"""

from __future__ import annotations

from pathlib import Path

from synthloc import siamese
from synthloc.schema import complete

# what a tiny run changes from the schema's defaults, and only that
TINY_OVERRIDES = dict(
    input_size=48,
    width=0.125,
    embedding_dim=16,
    iterations=8,
    batch_size=16,
    warmup=2,
    dropout=0.5,
    checkpoint_every=3,
    val_every=4,
    val_pairs=60,
    threshold_pairs=60,
    workers=0,
)
TINY = complete(TINY_OVERRIDES, "siamese")


def train_tiny(pano: dict, out: Path, cfg: dict | None = None, **kw):
    """Train the tiny depth net (`TINY` updated with `cfg`; seed 11, CPU) on `panorama_shards` output into `out`:
    model.pt, train_log.csv, loss.png and the checkpoints in out/ckpt. Returns (final metrics, out)."""
    cfg = dict(TINY, **(cfg or {}))
    out.mkdir(parents=True, exist_ok=True)
    res = siamese.train(
        "depth",
        cfg,
        pano["train_dir"],
        pano["val_dir"],
        pano["frames"],
        out / "model.pt",
        out / "train_log.csv",
        out / "loss.png",
        out / "ckpt",
        seed=11,
        device="cpu",
        **kw,
    )
    return res, out
