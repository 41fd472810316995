"""Does the precision change what the Siamese net learns? Validation ROC-AUC of bf16 against fp32 and seeds.

Trains the configured Siamese net (`train_siamese`'s settings, `synthloc.siamese.train`) on the pair shards of an
existing run once per (precision, seed), each from scratch in its own folder, and prints the final validation
ROC-AUC and accuracy of each run, then |AUC(precision) - AUC(fp32)| at every seed beside |AUC(fp32, seed a) -
AUC(fp32, seed b)|: the precision changes nothing that matters when the first stays within the second. Only the
training seed varies (the data, i.e. the rooms, pairs and shards, stays the run's); the runs use no checkpoints
of the workflow's and write nothing under results/.

    # after `snakemake --cores 2 shards --configfile config/smoke.yaml` in a folder (about 1 minute a run):
    .venv/bin/python bench/precision_auc.py --results results --configfile config/smoke.yaml
    # the default config (about 5 minutes a run on an idle 2-core machine, 4 runs):
    .venv/bin/python bench/precision_auc.py --results results --precisions fp32 auto --seeds 1 2
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def weights_sha256(path: Path) -> str:
    """A digest of a model.pt's weights (read without running code from the file)."""
    from synthloc.nets.weights_io import load_torch_file

    sd = load_torch_file(path, "synthloc Siamese model")["state_dict"]
    h = hashlib.sha256()
    for k in sorted(sd):
        h.update(k.encode())
        h.update(sd[k].float().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=Path("results"), help="a run's results folder (its shards)")
    ap.add_argument("--configfile", nargs="*", default=[], help="overlays on config/config.yaml, as the run had")
    ap.add_argument("--net", default="depth", choices=["depth", "rgb"])
    ap.add_argument("--precisions", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16", "auto"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2], help="training seeds (at least two)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, help="where the runs go (default: a temporary folder)")
    args = ap.parse_args()
    if len(args.seeds) < 2 or "fp32" not in args.precisions:
        ap.error("need fp32 among --precisions and at least two --seeds")

    from synthloc import config as slconfig
    from synthloc import siamese
    from synthloc.plan import Plan
    from synthloc.utils import set_threads

    set_threads(args.threads)
    cfg = slconfig.load(ROOT / "config" / "config.yaml", tuple(args.configfile))
    plan = Plan(cfg, ROOT)
    block = siamese.net_config(cfg["siamese"], args.net)
    mod = siamese.MODALITY_OF_NET[args.net]
    keys = [k.id for k in plan.siamese_train() + plan.siamese_val()]
    frames = {k: args.results / "shards" / "frames" / k / f"{mod}.npy" for k in keys}
    tmp = tempfile.TemporaryDirectory(prefix="precision_auc_")
    out = args.out or Path(tmp.name)
    runs = {}
    for seed, prec in itertools.product(args.seeds, args.precisions):
        d = out / f"{args.net}_{prec}_seed{seed}"
        d.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        final = siamese.train(
            args.net,
            dict(block, precision=prec),
            args.results / "shards" / "pairs" / "train",
            args.results / "shards" / "pairs" / "val",
            frames,
            d / "model.pt",
            d / "train_log.csv",
            d / "loss.png",
            d / "ckpt",
            seed=seed,
            device="cpu",
        )
        timing = json.loads((d / siamese.TIMING_FILE).read_text())
        runs[(prec, seed)] = final["val_auc"]
        print(
            f"{args.net} {prec:5s} ({timing['precision']}) seed {seed}: val ROC-AUC {final['val_auc']:.4f}, "
            f"accuracy {final['val_accuracy']:.4f}, {timing['images_per_s']} images/s, "
            f"{time.perf_counter() - t0:.0f} s, weights {weights_sha256(d / 'model.pt')}",
            flush=True,
        )
    fp32 = [runs[("fp32", s)] for s in args.seeds]
    seed_gap = max(abs(a - b) for a, b in itertools.combinations(fp32, 2))
    print(f"\n|AUC(fp32, seed a) - AUC(fp32, seed b)|, largest over the seeds: {seed_gap:.4f}")
    for prec in args.precisions:
        if prec == "fp32":
            continue
        gaps = [abs(runs[(prec, s)] - runs[("fp32", s)]) for s in args.seeds]
        verdict = "within" if max(gaps) <= seed_gap else "LARGER than"
        print(
            f"|AUC({prec}) - AUC(fp32)| per seed: {', '.join(f'{g:.4f}' for g in gaps)}; largest {max(gaps):.4f}, "
            f"{verdict} the seed-to-seed difference"
        )
    tmp.cleanup()


if __name__ == "__main__":
    main()
