"""Place-recognition evaluation (Sizikova et al. 2016, section 4) that tells a useful method from a trivial one.

Every method scores the frame pairs of a sequence with a similarity s (higher = more alike): minus a descriptor
distance (Depth, Depth-untrained, HHA-thumbnail, Thumbnail, Intensity, Intensity-ImageNet, ORB-BoW), minus the time
between the frames (`Time`: no image at all, the bar every method must clear), or a joint model's predicted
overlap. The ground truth is the 3D overlap, positive when O >= `positive_overlap`. Two protocols
(`synthloc.protocols`): `revisit`, the headline, judges only pairs more than the revisit gap apart, with causal
retrieval; `all_pairs` is the paper's (|i - j| >= 2). Per protocol, sequence and method: best F1 over K
thresholds, the all-positive floor 2p/(1+p), average precision, Recall@N, F1 at the calibration threshold.

Intervals respect how the data were drawn: a moving-block bootstrap over frames (`synthloc.blockboot`) draws
the same frame multiplicities for every method and measure of a sequence, so paired differences (each method
minus Time, Depth minus Depth-untrained, each joint model minus its intensity; see `comparisons`) have intervals
too. A win counts only when its interval excludes 0 on a sequence that can rank methods (floor <= `max_floor`);
the summary counts
procedural synthetic and benchmark / real sequences apart and says how many wins chance alone would give.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import joint, pairs
from .blockboot import FrameBootstrap, causal_allowed, retrieval_hits, window_allowed
from .contracts import descriptors as descriptor_files
from .contracts import joint_models
from .contracts import overlap as overlap_file
from .contracts.descriptors import FILES
from .metrics import best_f1, f1_at_threshold, pr_at, recall_at_full_precision, thresholds
from .protocols import PROTOCOLS, TIME_EPS, EvalSettings, check_timestamps, pair_index, pair_mask, path_length
from .utils import SynthlocError, atomic_write, stable_seed

log = logging.getLogger("synthloc.evaluate")

# method -> descriptor file stem (extract_descriptors); Time needs none
DESCRIPTORS = FILES
BASE_METHODS = (*DESCRIPTORS, "Time")
LABELS = {
    "Depth": "Depth (Siamese HHA)",
    "Depth-untrained": "Depth-untrained (same net at its seeded init)",
    "HHA-thumbnail": "HHA-thumbnail (no learning)",
    "Thumbnail": "Thumbnail (32x24 grey, no learning)",
    "ORB-BoW": "ORB-BoW (DBoW2-style TF-IDF)",
    "Intensity-ImageNet": "Intensity-ImageNet (EfficientNet-Lite0, ImageNet weights)",
    "Time": "Time (-|t_i - t_j|, no image)",
}


# -- sequences and methods ---------------------------------------------------------------------------------------
@dataclass
class SequenceData:
    """One evaluated sequence: distance matrices per descriptor, overlap, timestamps (s) and camera positions."""

    key: str
    role: str
    kind: str
    distances: dict
    overlap: np.ndarray
    timestamps: np.ndarray
    positions: np.ndarray | None = None
    network: str = "intensity network"
    scores: dict = field(default_factory=dict)  # method -> N x N similarity given as is (higher = more alike)
    n_frames: int = field(init=False)

    def __post_init__(self):
        self.n_frames = self.overlap.shape[0]
        if len(self.timestamps) != self.n_frames:
            raise SynthlocError(f"{self.key}: {len(self.timestamps)} timestamps for {self.n_frames} frames")


def load_scores(path: str | Path, n: int) -> np.ndarray:
    """A score matrix (N x N similarities, higher = more alike; pair i < j reads S[i, j]) from .npy, checked."""
    try:
        S = np.load(path)
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read the score matrix ({e})") from None
    if S.ndim != 2 or S.shape != (n, n):
        raise SynthlocError(f"{path}: a score matrix must be N x N for the overlap's {n} frames, got shape {S.shape}")
    S = np.asarray(S, dtype=np.float64)
    if not np.isfinite(S).all():
        raise SynthlocError(f"{path}: scores contain NaN or infinite values")
    return S


def load_sequence(
    key: str,
    role: str,
    kind: str,
    descriptors: dict,
    overlap: str,
    frames_csv: str | None,
    meta: str | None = None,
    seq_dir: str | None = None,
    scores: dict | None = None,
) -> SequenceData:
    """Read a sequence's descriptors (method -> .npy), overlap and timestamps; check they agree; make distances.

    scores: method -> an N x N similarity .npy used as is (a method of your own). Without `frames_csv` the
    timestamps are the TUM folder `seq_dir`'s."""
    O = overlap_file.read_pairs(overlap)
    n = O.shape[0]
    dist = {m: pairs.distance_matrix(descriptor_files.read_matrix(p, n)) for m, p in descriptors.items()}
    sc = {m: load_scores(p, n) for m, p in (scores or {}).items()}
    positions, seq = None, None
    if seq_dir:
        from .io.tum_folder import read_sequence

        seq = read_sequence(seq_dir)
        if len(seq) == n:
            positions = seq.poses[:, :3, 3]
    if frames_csv:
        t = descriptor_files.read_timestamps(frames_csv, n)
    elif seq is not None and len(seq) == n:
        t = check_timestamps(seq.timestamps, str(seq_dir))
    else:
        where = f"{seq_dir} has {len(seq)} frames" if seq is not None else "no frames.csv or TUM folder given"
        raise SynthlocError(f"{key}: the frames' timestamps are needed ({where}; the overlap matrix has {n})")
    network = str(descriptor_files.read_meta(meta).get("intensity_network", "intensity network"))
    return SequenceData(key, role, kind, dist, O, t, positions, network, sc)


@dataclass(frozen=True)
class Method:
    """A scoring method: name (e.g. 'Joint-MM (I + D:I)'), kind ('distance', 'time' or 'overlap'), its model, and
    for a joint model the intensity method whose distances its I term reads (models.json `intensity`)."""

    name: str
    kind: str
    model: str = ""
    estimator: str = ""
    intensity: str = ""


# The paper's claim in its own form: depth (alone, and joined in the joint model) against a pretrained intensity
# net that never saw the rooms (PlacesNet there; Intensity-ImageNet here)
CLAIM_BASELINE = "Intensity-ImageNet"


def model_intensity(model: dict) -> str:
    """The intensity method a models.json entry's I term was fitted on (`contracts.joint_models` checks it is there)."""
    return str(model.get("intensity", "Intensity"))


def methods_for(seq: SequenceData, models: dict | None) -> list[Method]:
    """The descriptor methods the sequence has (the workflow's, then any others), its own score methods, Time,
    then Joint-OLS and Joint-MM of every model of models.json (each reading Depth and the intensity method its I
    term was fitted on: a sequence without that descriptor is an error naming both, not a silent other file)."""
    out = [Method(m, "distance") for m in DESCRIPTORS if m in seq.distances]
    out += [Method(m, "distance") for m in seq.distances if m not in DESCRIPTORS]
    out += [Method(m, "score") for m in seq.scores]
    out.append(Method("Time", "time"))
    for text, m in (models or {}).items():
        inten = model_intensity(m)
        missing = [x for x in ("Depth", inten) if x not in seq.distances]
        if missing:
            raise SynthlocError(
                f"{seq.key}: joint model {text} scores with Depth and {inten} distances (models.json intensity), "
                f"but the sequence has no {' or '.join(missing)} descriptor"
            )
        for est in joint_models.ESTIMATORS:
            if est in m:
                out.append(Method(f"Joint-{est} ({text})", "overlap", model=text, estimator=est, intensity=inten))
    return out


def similarity(seq: SequenceData, method: Method, models: dict | None) -> np.ndarray:
    """The N x N similarity of a method: minus the distance or the time apart, a given score, or the predicted
    overlap."""
    if method.kind == "distance":
        return -seq.distances[method.name]
    if method.kind == "score":
        return seq.scores[method.name]
    if method.kind == "time":
        t = seq.timestamps
        return -np.abs(t[:, None] - t[None, :])
    D, I = seq.distances["Depth"], seq.distances[method.intensity or model_intensity(models[method.model])]
    return joint.predict(models[method.model], method.estimator, D, I)


def to_natural(method: Method, t: float) -> float:
    """A similarity threshold in the method's own units (a distance or seconds for distance and time methods)."""
    return t if method.kind in ("overlap", "score") else -t


def label_of(method: Method, network: str) -> str:
    """The method's name as tables and figures show it; a joint model's says which intensity its I term reads."""
    if method.name == "Intensity":
        return f"Intensity ({network})"
    if method.kind == "overlap" and method.intensity:
        return f"{method.name}, I = {method.intensity}"
    return LABELS.get(method.name, method.name)


def comparisons(methods: Sequence[Method]) -> list[tuple[str, str]]:
    """The paired differences a sceptic asks for: each method minus Time, Depth minus Depth-untrained and minus
    HHA-thumbnail, each joint model minus the intensity method its I term reads (what depth adds to that
    intensity); with Intensity-ImageNet, it minus Intensity (a generic pretrained net against the one trained on
    the synthetic rooms) and minus Thumbnail, and Depth minus it. With joint.intensity intensity_imagenet,
    Joint - Intensity-ImageNet and Depth - Intensity-ImageNet are the paper's claim in its own form (`is_claim`)."""
    names = [m.name for m in methods]
    out = [(m, "Time") for m in names if m != "Time"]
    out += [("Depth", b) for b in ("Depth-untrained", "HHA-thumbnail") if "Depth" in names and b in names]
    if "Intensity-ImageNet" in names:
        out += [("Intensity-ImageNet", b) for b in ("Intensity", "Thumbnail") if b in names]
        out += [("Depth", "Intensity-ImageNet")] if "Depth" in names else []
    out += [(m.name, m.intensity) for m in methods if m.kind == "overlap" and m.intensity in names]
    return out


def is_claim(method: str, baseline: str) -> bool:
    """Whether a comparison is the paper's claim in its own form: Depth, or a joint model, minus the pretrained
    intensity net (`CLAIM_BASELINE`)."""
    return baseline == CLAIM_BASELINE and (method == "Depth" or method.startswith("Joint-"))


# -- evaluation --------------------------------------------------------------------------------------------------


def calibration_thresholds(seqs, methods_of, models, st: EvalSettings) -> dict:
    """(protocol, method name) -> the best-F1 similarity threshold on the pooled calibration pairs."""
    cal = [s for s in seqs if s.role == "calibration"]
    out = {}
    for protocol in PROTOCOLS:
        for m in methods_of(cal[0]) if cal else []:
            scores, labels = [], []
            for s in cal:
                i, j = pair_index(s.n_frames)
                keep = pair_mask(protocol, i, j, s.timestamps, st.gap_s)
                scores.append(similarity(s, m, models)[i[keep], j[keep]])
                labels.append(s.overlap[i[keep], j[keep]] >= st.positive_overlap)
            sc, lb = np.concatenate(scores), np.concatenate(labels)
            if len(sc) and lb.any():
                out[(protocol, m.name)] = float(best_f1(pr_at(sc, lb, thresholds(sc, st.thresholds)))["threshold"])
    return out


def evaluate_sequence(seq: SequenceData, methods, sims: dict, st: EvalSettings, cal_t: dict):
    """Rows of fscores.csv, PR curves and paired-difference rows of one sequence, both protocols.

    sims: method name -> its N x N similarity (`similarity`), computed once per sequence."""
    n = seq.n_frames
    i, j = pair_index(n)
    dt = np.median(np.diff(seq.timestamps)) if n > 1 else 1.0
    block = max(1, int(round(st.block_s / dt)))
    boot = FrameBootstrap(
        n, block, st.n_bootstrap, stable_seed(st.seed, "eval", "blocks", seq.key), ci=st.ci, min_blocks=st.min_blocks
    )
    O = seq.overlap
    gap_m = path_length(seq.positions, seq.timestamps, st.gap_s) if seq.positions is not None else np.nan
    rows, curves, diffs = [], [], []
    for protocol in PROTOCOLS:
        keep = pair_mask(protocol, i, j, seq.timestamps, st.gap_s)
        pi, pj = i[keep], j[keep]
        labels = O[pi, pj] >= st.positive_overlap
        n_pairs, n_pos = int(len(labels)), int(labels.sum())
        p = n_pos / n_pairs if n_pairs else np.nan
        floor = 2 * p / (1 + p) if n_pairs else np.nan
        counted = bool(np.isfinite(floor) and floor <= st.max_floor and seq.role == "evaluation")
        if protocol == "revisit":
            allowed = causal_allowed(seq.timestamps, st.gap_s + TIME_EPS)
        else:
            allowed = window_allowed(n, st.exclude_window)
        estimates = {}
        for m in methods:
            S = sims[m.name]
            sc = S[pi, pj]
            grid = thresholds(sc, st.thresholds) if n_pairs else np.zeros(0)
            curve = pr_at(sc, labels, grid)
            best = best_f1(curve)
            est = boot.pair_metrics(sc, labels, pi, pj, t_grid=grid)
            hits, valid = retrieval_hits(S, O, st.recall_at, st.positive_overlap, allowed)
            est.update(boot.recall(hits, valid, st.recall_at))
            estimates[m.name] = est
            t_cal = cal_t.get((protocol, m.name))
            row = {
                "dataset": seq.key.split("/")[0],
                "sequence": seq.key.split("/")[1],
                "key": seq.key,
                "kind": seq.kind,
                "role": seq.role,
                "protocol": protocol,
                "method": m.name,
                "label": label_of(m, seq.network),
                "network": seq.network,
                "n_frames": n,
                "n_pairs": n_pairs,
                "n_positive": n_pos,
                "positive_rate": p,
                "floor_f1": floor,
                "counted": counted,
                "best_precision": best["precision"],
                "best_recall": best["recall"],
                "best_threshold": to_natural(m, best["threshold"]) if np.isfinite(best["threshold"]) else np.nan,
                "recall_at_full_precision": recall_at_full_precision(sc, labels) if n_pos else np.nan,
                "calibration_threshold": to_natural(m, t_cal) if t_cal is not None else np.nan,
                "f1_at_calibration_threshold": f1_at_threshold(sc, labels, t_cal) if t_cal is not None else np.nan,
                "n_queries": int(valid.sum()),
                "gap_s": st.gap_s,
                "gap_m": gap_m,
                "block_s": st.block_s,
                "block_frames": block,
                "n_blocks": n / block,
                "ci": st.ci,
            }
            for name, e in est.items():
                row.update({name: e.point, f"{name}_low": e.low, f"{name}_high": e.high, f"{name}_note": e.reason})
            rows.append(row)
            c = curve.assign(key=seq.key, role=seq.role, protocol=protocol, method=m.name)
            c["threshold"] = c["threshold"].map(lambda t, m=m: to_natural(m, t))
            curves.append(c)
        for a, b in comparisons(methods):
            for name in ("best_f1", "average_precision", "roc_auc", *(f"recall_at_{k}" for k in st.recall_at)):
                d = boot.difference(estimates[a][name], estimates[b][name])
                ok = bool(d["excludes_zero"]) and bool(np.isfinite(d["low"]))
                sure = ok and bool(d["decided"])  # clear of 0 by two Monte Carlo errors of the bound
                diffs.append(
                    {
                        "key": seq.key,
                        "kind": seq.kind,
                        "role": seq.role,
                        "protocol": protocol,
                        "comparison": f"{a} - {b}",
                        "method": a,
                        "baseline": b,
                        "claim": is_claim(a, b),
                        "metric": name,
                        "diff": d["diff"],
                        "low": d["low"],
                        "high": d["high"],
                        "low_mc": d["low_mc"],
                        "high_mc": d["high_mc"],
                        "excludes_zero": ok,
                        "decided": sure,
                        "counted": counted,
                        "win": sure and d["diff"] > 0 and counted,
                        "loss": sure and d["diff"] < 0 and counted,
                        "too_close": ok and not sure and counted,
                    }
                )
    return rows, curves, diffs


def group_of(kind: str) -> str:
    return "synthetic" if kind == "procedural synthetic" else "benchmark / real"


def summarise(diffs: pd.DataFrame, ci: float) -> pd.DataFrame:
    """Wins and losses per protocol, comparison, measure and group of sequences, with the number of wins that
    chance alone would give: under no difference a two-sided interval excludes 0 on the winning side with
    probability (1 - ci) / 2, so n sequences give n (1 - ci) / 2 false wins in expectation."""
    if diffs.empty:
        return pd.DataFrame()
    d = diffs[diffs["counted"]].assign(group=lambda x: x["kind"].map(group_of))
    g = d.groupby(["protocol", "comparison", "metric", "group"], sort=False)
    out = g.agg(
        sequences=("key", "size"),
        wins=("win", "sum"),
        losses=("loss", "sum"),
        too_close=("too_close", "sum"),
        median_diff=("diff", "median"),
        with_interval=("low", lambda x: int(np.isfinite(x).sum())),
    ).reset_index()
    out["expected_false_wins"] = out["with_interval"] * (1 - ci) / 2
    return out


def gap_curve(seq: SequenceData, sims: dict, st: EvalSettings, gaps: np.ndarray) -> pd.DataFrame:
    """Best F1 of every method against the revisit gap (point estimates): the pairs a method gets for free
    are taken away as the gap grows."""
    i, j = pair_index(seq.n_frames)
    dt = np.abs(seq.timestamps[j] - seq.timestamps[i])
    labels_all = seq.overlap[i, j] >= st.positive_overlap
    rows = []
    pair_sims = {name: S[i, j] for name, S in sims.items()}
    for g in gaps:
        keep = dt > g + TIME_EPS
        lb = labels_all[keep]
        if lb.sum() == 0 or keep.sum() < 10:
            continue
        p = lb.mean()
        for name, s in pair_sims.items():
            sc = s[keep]
            f = best_f1(pr_at(sc, lb, thresholds(sc, st.thresholds)))["f1"]
            rows.append(
                {
                    "key": seq.key,
                    "method": name,
                    "gap_s": float(g),
                    "best_f1": float(f),
                    "positive_rate": float(p),
                    "floor_f1": 2 * p / (1 + p),
                    "n_pairs": int(keep.sum()),
                }
            )
    return pd.DataFrame(rows)


def evaluate(seqs: Sequence[SequenceData], models: dict | None, st: EvalSettings):
    """fscores, PR curves, paired differences, their summary and the gap curves of every sequence."""
    cal_t = calibration_thresholds(seqs, lambda s: methods_for(s, models), models, st)
    rows, curves, diffs, gaps = [], [], [], []
    for s in seqs:
        methods = methods_for(s, models)
        sims = {m.name: similarity(s, m, models) for m in methods}
        r, c, d = evaluate_sequence(s, methods, sims, st, cal_t)
        rows += r
        curves += c
        diffs += d
        span = float(s.timestamps[-1] - s.timestamps[0]) if s.n_frames > 1 else 0.0
        grid = np.linspace(0.0, max(st.gap_s * 3, 1e-6), 13)[:-1] if span > 0 else np.zeros(1)
        gaps.append(gap_curve(s, sims, st, grid))
        head = [x for x in r if x["protocol"] == "revisit"]
        best = max(head, key=lambda x: -1 if not np.isfinite(x["best_f1"]) else x["best_f1"])
        log.info(
            "%s (%s, %s): %d frames, revisit p %.3f, best %s F1 %.3f; intervals: %s",
            s.key,
            s.role,
            s.kind,
            s.n_frames,
            head[0]["positive_rate"],
            best["method"],
            best["best_f1"],
            head[0]["best_f1_note"] or "block bootstrap",
        )
    fscores = pd.DataFrame(rows)
    diff = pd.DataFrame(diffs)
    return (
        fscores,
        pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(),
        diff,
        summarise(diff, st.ci),
        pd.concat(gaps, ignore_index=True) if gaps else pd.DataFrame(),
    )


# -- entry point -------------------------------------------------------------------------------------------------
def _say_empty_protocols(fscores: pd.DataFrame, gap: float) -> None:
    """One warning line per sequence and protocol without a single pair (a revisit gap longer than the sequence,
    a 1-frame sequence): its rows stay in the tables, blank and noted "no pairs", and the figures say so.

    Why: the evaluation used to crash in matplotlib after writing the tables, which named nothing."""
    rows = fscores.groupby(["key", "protocol"], sort=False).agg(
        n_pairs=("n_pairs", "max"), n_frames=("n_frames", "max")
    )
    for (key, protocol), r in rows[rows["n_pairs"] == 0].iterrows():
        why = f"farther apart than the revisit gap ({gap:g} s)" if protocol == "revisit" else "at least 2 frames apart"
        log.warning(
            "%s: no pair of its %d frames is %s: its %s rows are blank (noted 'no pairs') and the figures show no "
            "curve for it",
            key,
            int(r["n_frames"]),
            why,
            protocol,
        )


def run_job(
    keys: Sequence[str],
    roles: Sequence[str],
    kinds: Sequence[str],
    descriptors: dict[str, Sequence[str]],
    overlap: Sequence[str],
    frames: Sequence[str | None],
    meta: Sequence[str | None],
    seq_dirs: Sequence[str | None],
    models_json: str | None,
    gap_json: str | float,
    eval_config: dict,
    seed: int,
    out: dict,
    scores: dict[str, Sequence[str]] | None = None,
) -> pd.DataFrame:
    """Rule evaluate_place_recognition: read every sequence, evaluate all methods in both protocols, write the
    tables (fscores, differences, summary, gap curve, PR curves) and figures (Fig. 2, PR curves, gap curve).

    descriptors: method -> one file per sequence; scores (`synthloc evaluate`): method -> one N x N similarity
    file per sequence; gap_json: choose_revisit_gap's file, or the gap in seconds; a sequence without frames.csv
    takes its timestamps from its TUM folder. out: fscores, differences, summary, gap_curve, pr (CSVs),
    pr_png, fig2, fig2_all, gap_png.
    """
    from .contracts import revisit_gap
    from .eval_figures import plot_fig2, plot_gap_curve, plot_pr

    n = len(keys)
    scores = scores or {}
    lists = (roles, kinds, overlap, frames, meta, seq_dirs, *descriptors.values(), *scores.values())
    if not n or not all(len(x) == n for x in lists):
        raise SynthlocError(
            "evaluate_place_recognition: need descriptors, overlap, frames and metadata for every evaluated "
            "sequence (roles evaluation/calibration); none or mismatched lists given"
        )
    gap = float(gap_json) if isinstance(gap_json, (int, float)) else revisit_gap.gap_s(gap_json)
    st = EvalSettings.from_config(eval_config, gap, seed)
    models = joint_models.read(models_json)["models"] if models_json else None
    seqs = [
        load_sequence(
            keys[k],
            roles[k],
            kinds[k],
            {m: files[k] for m, files in descriptors.items()},
            overlap[k],
            frames[k],
            meta[k],
            seq_dirs[k],
            {m: files[k] for m, files in scores.items()},
        )
        for k in range(n)
    ]
    fscores, curves, diffs, summary, gaps = evaluate(seqs, models, st)
    for name, table in (
        ("fscores", fscores),
        ("differences", diffs),
        ("summary", summary),
        ("gap_curve", gaps),
        ("pr", curves),
    ):
        with atomic_write(out[name], "w") as fh:
            table.to_csv(fh, index=False, float_format="%.8g")
    _say_empty_protocols(fscores, gap)
    plot_pr(curves, fscores, out["pr_png"])
    plot_fig2(fscores, out["fig2"], "Best F-score per method, revisit protocol", protocol="revisit", diffs=diffs)
    title = "Best F-score per method, all pairs |i - j| >= 2 (Fig. 2)"
    plot_fig2(fscores, out["fig2_all"], title, "all_pairs", diffs=diffs)
    plot_gap_curve(gaps, gap, out["gap_png"])
    return fscores


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule evaluate_place_recognition: every method on every evaluated sequence (`sequences`, with their `roles`
    and `kinds`; one input list a method, `overlap`, `frames`, `meta`, `seqs`, the joint `models` when fitted, the
    revisit `gap`), into the tables and figures named by the outputs."""
    return run_job(
        list(conf["sequences"]),
        list(conf["roles"]),
        list(conf["kinds"]),
        {m: list(inputs[m]) for m in conf["methods"]},
        list(inputs.overlap),
        list(inputs.frames),
        list(inputs.meta),
        list(inputs.seqs),
        inputs.get("models"),
        inputs.gap,
        dict(conf["eval"]),
        int(conf["seed"]),
        {k: outputs[k] for k in outputs.keys()},
    )
