"""The validate_siamese stage: the validation ROC-AUC of a run's Siamese nets with a block-bootstrap interval, and
paired differences between runs: the instrument that chooses a default on validation data.

The training log's `val_auc` is a point estimate on a few hundred pairs of one trajectory whose frames are
correlated in time, so a difference of 0.02 between two runs can be noise. Here both nets of a run (model.pt
and init.pt, the trained net and its seeded initialisation) embed the frames of the run's validation pairs
(results/shards/pairs/val) in fp32, whatever precision the run trained in, so that every run is measured the
same way; each validation trajectory gets the evaluation's moving-block frame bootstrap (its seed, block
length and minimum number of blocks), and two runs are compared on the same replicates when they drew the same
validation pairs (same frames, same labels). A run whose pair sampling differs (e.g. the paper's sampling)
has its own validation pairs: it gets its interval, not a paired difference.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .utils import SynthlocError, stable_seed

MODALITY = {"depth": "hha", "rgb": "rgb"}


@dataclass
class ValTrajectory:
    """One validation trajectory's pairs and both nets' embedding distances for them."""

    key: str
    i: np.ndarray
    j: np.ndarray
    label: np.ndarray
    timestamps: np.ndarray
    distance: dict  # "trained" / "untrained" -> distances, one per pair
    frames_digest: str  # what the frames were: two runs with other frames (clean vs noisy) are not paired

    def same_pairs(self, other: ValTrajectory) -> bool:
        return (
            self.frames_digest == other.frames_digest
            and np.array_equal(self.i, other.i)
            and np.array_equal(self.j, other.j)
            and np.array_equal(self.label, other.label)
        )


def _frames_digest(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def validation_distances(folder: Path, net: str = "depth", device: str = "cpu") -> list[ValTrajectory]:
    """Every validation trajectory of a finished run folder with the trained and the untrained net's distances."""
    from .contracts.frames import frames_paths
    from .contracts.shards import read_split

    res = Path(folder) / "results"
    split = res / "shards" / "pairs" / "val"
    trajectories = sorted(read_split(split)["trajectory"].unique().tolist())
    paths = frames_paths(res / "shards" / "frames", trajectories, MODALITY[net])
    model_dir = res / "models" / "siamese" / net
    return distances_of(split, paths, model_dir / "model.pt", model_dir / "init.pt", device)


def distances_of(split: Path, paths: dict, model: Path, init: Path, device: str = "cpu") -> list[ValTrajectory]:
    """The validation pairs of `split` (paths: trajectory -> frames file, with its .json of timestamps beside
    it) with the distances of the trained net `model` and its untrained initialisation `init`, in fp32."""
    import torch

    from .contracts.shards import PairSet
    from .siamese.outputs import load_model
    from .siamese.validation import pair_distances

    device = torch.device(device)
    pairs = PairSet(split, paths)
    nets = {"trained": load_model(model, device), "untrained": load_model(init, device)}
    out = []
    for k, t in enumerate(pairs.trajectories):
        rows = np.flatnonzero(pairs.traj_index == k)
        side = Path(paths[t]).with_suffix(".json")
        try:
            stamps = np.asarray(json.loads(side.read_text())["timestamps"], np.float64)
        except (OSError, KeyError, ValueError) as e:
            raise SynthlocError(f"{side}: cannot read the frames' timestamps ({e})") from None
        dist = {  # each net compared as its loss trained it (model.pt's meta "metric"; older files: euclidean)
            name: pair_distances(b, pairs, rows, device, metric=meta.get("metric", "euclidean"))
            for name, (b, meta) in nets.items()
        }
        out.append(
            ValTrajectory(
                t, pairs.i[rows], pairs.j[rows], pairs.label[rows] > 0.5, stamps, dist, _frames_digest(Path(paths[t]))
            )
        )
    return out


def _bootstrap(v: ValTrajectory, st):
    """The evaluation's moving-block replicates of one validation trajectory (its seed, blocks, minimum)."""
    from .blockboot import FrameBootstrap

    seed = stable_seed(st.seed, "eval", "blocks", v.key)
    return FrameBootstrap.from_timestamps(
        v.timestamps, st.block_s, st.n_bootstrap, seed, ci=st.ci, min_blocks=st.min_blocks
    )


def auc_estimates(v: ValTrajectory, st, boot=None) -> dict:
    """ROC-AUC Estimates of both nets on one trajectory's validation pairs (score: minus the distance)."""
    boot = _bootstrap(v, st) if boot is None else boot
    return {
        name: boot.pair_metrics(-d.astype(np.float64), v.label, v.i, v.j)["roc_auc"] for name, d in v.distance.items()
    }


def compare_validation(base: list[ValTrajectory], var: list[ValTrajectory], st) -> list[dict]:
    """Per validation trajectory and net state: the base's and the variant's AUC with intervals, the paired
    difference variant minus base where both drew the same validation pairs from the same frames, and (on the
    trained row) the variant's trained minus untrained AUC, paired on the same replicates."""
    by_key = {v.key: v for v in base}
    rows = []
    for v in var:
        b = by_key.get(v.key)
        boot = _bootstrap(v, st)  # one set of replicates per trajectory: both runs, both nets
        paired = b is not None and v.same_pairs(b)
        ev = auc_estimates(v, st, boot)
        eb = auc_estimates(b, st, boot if paired else None) if b is not None else {}
        gain = boot.difference(ev["trained"], ev["untrained"])  # does training help on validation?
        for state, e in ev.items():
            row = {
                "trajectory": v.key,
                "state": state,
                "pairs": len(v.i),
                "variant_auc": e.point,
                "variant_low": e.low,
                "variant_high": e.high,
                "base_auc": eb[state].point if state in eb else np.nan,
                "paired": paired,
                "diff": np.nan,
                "low": np.nan,
                "high": np.nan,
                "excludes_zero": False,
                "decided": False,
                "trained_minus_untrained": gain["diff"] if state == "trained" else np.nan,
                "tmu_low": gain["low"] if state == "trained" else np.nan,
                "tmu_high": gain["high"] if state == "trained" else np.nan,
                "tmu_low_mc": gain["low_mc"] if state == "trained" else np.nan,
                "tmu_high_mc": gain["high_mc"] if state == "trained" else np.nan,
                "tmu_decided": bool(gain["decided"]) if state == "trained" else False,
            }
            if paired:
                d = boot.difference(e, eb[state])
                row.update(diff=d["diff"], low=d["low"], high=d["high"])
                row["excludes_zero"] = bool(d["excludes_zero"] and np.isfinite(d["low"]))
                row["decided"] = bool(d["decided"])
            rows.append(row)
    return rows


VALIDATION_COLUMNS = (
    "trajectory",
    "state",
    "pairs",
    "auc",
    "low",
    "high",
    "trained_minus_untrained",
    "tmu_low",
    "tmu_high",
    "tmu_excludes_zero",
    "tmu_low_mc",
    "tmu_high_mc",
    "tmu_decided",
)


def validation_rows(vals: list[ValTrajectory], st) -> list[dict]:
    """One run's validation table (models/siamese/<net>/validation.csv): per validation trajectory the trained
    and the untrained net's ROC-AUC with their moving-block intervals, and on the trained row the paired
    difference trained minus untrained (the same replicates) with the Monte Carlo errors of its bounds and whether
    it is decided (the interval excludes 0 by more than two of them, the evaluation's rule): `compare_validation`
    without a base run. Why the errors: with the evaluation's 200 replicates a lower bound of +0.0002 carries a
    Monte Carlo error near 0.002, and with 10,000 replicates the same difference's interval reached below 0."""
    out = []
    for r in compare_validation([], vals, st):
        lo, hi = r["tmu_low"], r["tmu_high"]
        out.append(
            {
                "trajectory": r["trajectory"],
                "state": r["state"],
                "pairs": r["pairs"],
                "auc": r["variant_auc"],
                "low": r["variant_low"],
                "high": r["variant_high"],
                "trained_minus_untrained": r["trained_minus_untrained"],
                "tmu_low": lo,
                "tmu_high": hi,
                "tmu_excludes_zero": bool(np.isfinite(lo) and (lo > 0 or hi < 0)),
                "tmu_low_mc": r["tmu_low_mc"],
                "tmu_high_mc": r["tmu_high_mc"],
                "tmu_decided": r["tmu_decided"],
            }
        )
    return out


def write_validation(split, paths: dict, model, init, out_csv, eval_block: dict, gap_s: float, seed: int) -> list:
    """validation.csv of a trained net (`validation_rows`), with the evaluation's bootstrap settings
    (`eval` block, its revisit gap as the default block length, the run's seed), written atomically."""
    import csv

    from .protocols import EvalSettings
    from .utils import atomic_write

    st = EvalSettings.from_config(eval_block, gap_s, seed)
    rows = validation_rows(distances_of(Path(split), paths, Path(model), Path(init)), st)
    with atomic_write(out_csv, "w") as fh:
        w = csv.DictWriter(fh, fieldnames=list(VALIDATION_COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return rows


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule validate_siamese: the validation ROC-AUC of `model` and `init` on the validation shards `val` over the
    frames files `frames` (in the order of `ids`), with block-bootstrap intervals, into `csv`."""
    from .contracts import revisit_gap

    # the evaluation's block length defaults to the revisit gap; without a gap file (no stage reads one),
    # eval.revisit_gap_s, else 0 (one-frame blocks), stands in for it
    gap_s = revisit_gap.gap_s(inputs.gap) if inputs.get("gap") else float(conf["eval"]["revisit_gap_s"] or 0)
    write_validation(
        inputs.val,
        dict(zip(conf["ids"], inputs.frames)),
        inputs.model,
        inputs.init,
        outputs.csv,
        dict(conf["eval"]),
        gap_s,
        int(conf["seed"]),
    )
