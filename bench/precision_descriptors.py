"""Is bf16 descriptor *inference* harmless? The depth descriptors of one run's net extracted in fp32 against the
bf16 autocast the run used, scored on every evaluated sequence's revisit pairs with the evaluation's paired
block bootstrap (issue 16: it separates what bf16 inference does from what bf16 training does).

    python bench/precision_descriptors.py config/study_depth.yaml default

Prints, per sequence, the run's Depth best F1 / AP (bf16 features, checked equal to its saved depth.npy), the
same with fp32 features, the paired difference with its interval, and the largest feature difference.
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from synthloc import pairs, precision, study  # noqa: E402
from synthloc.config import load  # noqa: E402
from synthloc.contracts import revisit_gap  # noqa: E402
from synthloc.descriptors import l2_normalise, siamese_features  # noqa: E402
from synthloc.protocols import EvalSettings  # noqa: E402
from synthloc.siamese import load_model  # noqa: E402


def main(study_file: str, variant: str) -> None:
    import torch

    s = study.load_study(study_file)
    run = s.folder(variant)
    overlay = run / "overlay.yaml"
    cfg = load(s.base[0], (*s.base[1:], *([overlay] if overlay.exists() else [])))
    gap = revisit_gap.gap_s(revisit_gap.under(run / "results"))
    st = EvalSettings.from_config(cfg["eval"], gap, int(cfg["seed"]))
    dev = torch.device("cpu")
    branch, meta = load_model(run / "results" / "models" / "siamese" / "depth" / "model.pt", dev)
    policy = precision.from_settings("siamese", meta.get("siamese", {}), dev)
    layer = cfg["descriptors"]["layer"]
    print(f"{run}: net trained in {meta.get('precision', {}).get('label', 'fp32')}; run's inference {policy.label()}")
    for r in study.sequences_of(run).itertuples():
        frames = np.load(run / "results" / "shards" / "frames" / r.key / "hha.npy", mmap_mode="r")
        saved = np.load(run / "results" / "descriptors" / r.key / "depth.npy")
        as_run = l2_normalise(siamese_features(branch, frames, layer, dev, policy=policy))
        fp32 = l2_normalise(siamese_features(branch, frames, layer, dev, policy=None))
        if not np.allclose(saved, as_run, atol=1e-6):
            raise SystemExit(f"{r.key}: recomputed features differ from the run's depth.npy (another machine?)")
        base = study.load_run_sequence(run, r.key, r.role, r.kind)
        var = copy.copy(base)
        var.distances = dict(base.distances, Depth=pairs.distance_matrix(fp32))
        for o in study.compare_sequence(base, var, {}, {}, st):
            mark = " *" if o["excludes_zero"] else ""
            print(
                f"{r.key:22s} {o['metric']:18s} run {o['reference']:.3f}  fp32 {o['variant_value']:.3f}  "
                f"{o['diff']:+.3f} [{o['low']:+.3f}, {o['high']:+.3f}]{mark}  max|feature diff| "
                f"{np.abs(fp32 - as_run).max():.1e}"
            )


if __name__ == "__main__":
    main(*(sys.argv[1:3] if len(sys.argv) >= 3 else ("config/study_depth.yaml", "default")))
