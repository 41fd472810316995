"""Place-recognition evaluation (Sizikova et al. 2016, section 4): best F-scores of descriptor distances.

For each evaluated sequence every pair of frames with |i - j| > 1 is a candidate; the ground truth is the 3D
overlap, positive when O >= `positive_overlap` (0.3; the paper's "less than 30 %" is read as a slip). Each method
scores pairs with a similarity s (higher = more alike): minus the descriptor distance for Depth, Intensity and the
learning-free Thumbnail, the predicted overlap for the joint models. A pair is predicted positive when s >= t
(equivalently distance <= t); K thresholds equally spaced between the smallest and largest score give precision,
recall and F1, and the best F1 is the paper's number. Around it: the all-positive floor 2p / (1 + p), average
precision, F1 at the threshold chosen on the calibration sequences, a bootstrap interval of the best F1, the
largest recall at 100 % precision and Recall@N retrieval.

Everything is vectorised: scores are sorted once and counts at any threshold are cumulative sums read at
`searchsorted` positions; the bootstrap reweights the same sorted order.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from . import joint, pairs
from .utils import SynthlocError, atomic_path, atomic_write, stable_seed

log = logging.getLogger("synthloc.evaluate")

BASE_METHODS = ("Depth", "Intensity", "Thumbnail")


# -- curves ------------------------------------------------------------------------------------------------------
@dataclass
class Sorted:
    """Scores sorted descending with their labels, and cumulative true-positive counts."""

    scores: np.ndarray
    labels: np.ndarray
    order: np.ndarray
    tp_cum: np.ndarray

    @classmethod
    def of(cls, scores: np.ndarray, labels: np.ndarray) -> Sorted:
        s = np.asarray(scores, dtype=np.float64).ravel()
        y = np.asarray(labels, dtype=bool).ravel()
        if s.shape != y.shape:
            raise ValueError("scores and labels differ in length")
        order = np.argsort(-s, kind="stable")
        return cls(s[order], y[order], order, np.cumsum(y[order]))

    @property
    def n_pos(self) -> int:
        return int(self.tp_cum[-1]) if len(self.tp_cum) else 0

    def n_predicted(self, t: np.ndarray) -> np.ndarray:
        """Number of scores >= t for each threshold t."""
        asc = self.scores[::-1]
        return len(asc) - np.searchsorted(asc, np.asarray(t, dtype=np.float64), side="left")


def thresholds(scores: np.ndarray, k: int) -> np.ndarray:
    """K equally spaced thresholds between the smallest and the largest score (inclusive)."""
    s = np.asarray(scores, dtype=np.float64)
    return np.linspace(s.min(), s.max(), k)


def pr_at(scores: np.ndarray, labels: np.ndarray, t: np.ndarray) -> pd.DataFrame:
    """Precision, recall and F1 of 'positive when score >= t' at each threshold; thresholds predicting nothing
    positive are dropped. Columns: threshold, n_predicted, tp, precision, recall, f1."""
    srt = Sorted.of(scores, labels)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    npred = srt.n_predicted(t)
    keep = npred > 0
    t, npred = t[keep], npred[keep]
    tp = srt.tp_cum[npred - 1] if len(npred) else np.zeros(0, dtype=np.int64)
    P = srt.n_pos
    precision = tp / npred
    recall = tp / P if P > 0 else np.full(len(tp), np.nan)
    f1 = 2 * tp / (npred + P) if P > 0 else np.full(len(tp), np.nan)
    return pd.DataFrame(
        {"threshold": t, "n_predicted": npred, "tp": tp, "precision": precision, "recall": recall, "f1": f1}
    )


def best_f1(curve: pd.DataFrame) -> pd.Series:
    """The row of a `pr_at` curve with the highest F1 (the first of ties, i.e. the strictest threshold)."""
    if curve.empty or curve["f1"].isna().all():
        return pd.Series({c: np.nan for c in curve.columns})
    return curve.loc[curve["f1"].idxmax()]


def f1_at_threshold(scores: np.ndarray, labels: np.ndarray, t: float) -> float:
    """F1 of 'positive when score >= t' (0 when nothing is predicted positive, NaN without positives)."""
    curve = pr_at(scores, labels, np.array([t]))
    if curve.empty:
        return 0.0 if np.asarray(labels, dtype=bool).any() else np.nan
    return float(curve["f1"].iloc[0])


def _distinct_points(srt: Sorted) -> tuple[np.ndarray, np.ndarray]:
    """(tp, fp) at every distinct score taken as the threshold (ties grouped), descending score."""
    last = np.r_[np.diff(srt.scores) != 0, True]
    tp = srt.tp_cum[last]
    fp = np.flatnonzero(last) + 1 - tp
    return tp, fp


def average_precision(scores: np.ndarray, labels: np.ndarray) -> float:
    """Average precision sum_k (R_k - R_{k-1}) P_k over all distinct thresholds (scikit-learn's definition)."""
    srt = Sorted.of(scores, labels)
    if srt.n_pos == 0:
        return np.nan
    tp, fp = _distinct_points(srt)
    precision = tp / (tp + fp)
    recall = tp / srt.n_pos
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def recall_at_full_precision(scores: np.ndarray, labels: np.ndarray) -> float:
    """The largest recall among thresholds at distinct scores whose precision is exactly 1 (0 if none)."""
    srt = Sorted.of(scores, labels)
    if srt.n_pos == 0:
        return np.nan
    tp, fp = _distinct_points(srt)
    ok = (fp == 0) & (tp > 0)
    return float(tp[ok].max() / srt.n_pos) if ok.any() else 0.0


def bootstrap_best_f1(
    scores: np.ndarray,
    labels: np.ndarray,
    t: np.ndarray,
    n_bootstrap: int,
    seed: int,
    ci: float = 0.95,
    chunk_elems: int = 4_000_000,
) -> tuple[float, float, np.ndarray]:
    """Percentile interval of the best F1 (over the fixed thresholds `t`) when pairs are resampled.

    Each replicate draws n pairs with replacement (as multiplicities); counts at every threshold are weighted
    cumulative sums over the one sorted order. Returns (low, high, replicate values).
    """
    srt = Sorted.of(scores, labels)
    n = len(srt.scores)
    if n == 0 or srt.n_pos == 0 or n_bootstrap < 1:
        return np.nan, np.nan, np.zeros(0)
    npred = srt.n_predicted(np.asarray(t, dtype=np.float64))
    npred = npred[npred > 0]
    g = np.random.default_rng(seed)
    y = srt.labels.astype(np.float64)
    out = np.empty(n_bootstrap)
    step = max(1, chunk_elems // n)
    for b0 in range(0, n_bootstrap, step):
        m = min(step, n_bootstrap - b0)
        draws = g.integers(0, n, size=(m, n)) + (np.arange(m) * n)[:, None]
        w = np.bincount(draws.ravel(), minlength=m * n).reshape(m, n).astype(np.float64)
        cum_all = np.cumsum(w, axis=1)[:, npred - 1]
        cum_tp = np.cumsum(w * y, axis=1)[:, npred - 1]
        P = (w * y).sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            f1 = np.where(cum_all > 0, 2 * cum_tp / (cum_all + P), np.nan)
        f1[np.broadcast_to(P == 0, f1.shape)] = np.nan
        out[b0 : b0 + m] = np.nanmax(np.where(np.isnan(f1), -np.inf, f1), axis=1)
    out[~np.isfinite(out)] = np.nan
    lo, hi = np.nanquantile(out, [(1 - ci) / 2, 1 - (1 - ci) / 2])
    return float(lo), float(hi), out


def recall_at_n(S: np.ndarray, O: np.ndarray, ns: Sequence[int], window: int, positive: float) -> dict:
    """Retrieval: each frame queries all frames more than `window` frames away, ranked by similarity S.

    A hit at N: one of the N best-ranked frames has O >= positive. Queries without any positive outside the
    window are excluded (and counted). Returns {'recall_at_N': ..., 'n_queries': ..., 'n_queries_excluded': ...}.
    """
    S = np.asarray(S, dtype=np.float64)
    O = np.asarray(O, dtype=np.float64)
    n = S.shape[0]
    idx = np.arange(n)
    allowed = np.abs(idx[:, None] - idx[None, :]) > window
    positive_m = (O >= positive) & allowed
    valid = positive_m.any(axis=1)
    out = {"n_queries": int(valid.sum()), "n_queries_excluded": int((~valid).sum())}
    kmax = max(ns) if ns else 0
    if valid.sum() == 0 or kmax == 0:
        out.update({f"recall_at_{k}": np.nan for k in ns})
        return out
    masked = np.where(allowed, S, -np.inf)
    top = np.argsort(-masked, axis=1, kind="stable")[:, :kmax]
    hit = np.take_along_axis(positive_m, top, axis=1)  # positive_m is False where not allowed
    first_hit = np.cumsum(hit, axis=1) > 0
    for k in ns:
        kk = min(k, first_hit.shape[1])
        out[f"recall_at_{k}"] = float(first_hit[valid, kk - 1].mean())
    return out


# -- sequences and methods ---------------------------------------------------------------------------------------
@dataclass
class SequenceData:
    """One evaluated sequence: its distance matrices and the (symmetric) overlap matrix."""

    key: str
    role: str
    distances: dict  # method -> N x N distance
    overlap: np.ndarray
    network: str = "intensity network"
    n_frames: int = field(init=False)

    def __post_init__(self):
        self.n_frames = self.overlap.shape[0]


def read_meta(path: str | Path | None) -> dict:
    if not path:
        return {}
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read descriptor metadata ({e})") from None


def load_sequence(
    key: str, role: str, depth: str, intensity: str, thumbnail: str, overlap: str, meta: str | None = None
) -> SequenceData:
    """Read a sequence's descriptors and overlap, check they agree, and compute the distance matrices."""
    O = pairs.load_overlap(overlap)
    n = O.shape[0]
    dist = {
        name: pairs.distance_matrix(pairs.load_descriptors(p, n))
        for name, p in (("Depth", depth), ("Intensity", intensity), ("Thumbnail", thumbnail))
    }
    network = str(read_meta(meta).get("intensity_network", "intensity network"))
    return SequenceData(key, role, dist, O, network)


@dataclass(frozen=True)
class Method:
    """A scoring method: name (e.g. 'Joint-MM (I + D:I)'), kind ('distance' or 'overlap'), and its model."""

    name: str
    kind: str
    base: str = ""
    model: str = ""
    estimator: str = ""


def methods_for(models: dict | None) -> list[Method]:
    """Depth, Intensity, Thumbnail, then Joint-OLS and Joint-MM for every model of models.json."""
    out = [Method(m, "distance", base=m) for m in BASE_METHODS]
    for text, m in (models or {}).items():
        for est in joint.ESTIMATORS:
            if est in m:
                out.append(Method(f"Joint-{est} ({text})", "overlap", model=text, estimator=est))
    return out


def similarity(seq: SequenceData, method: Method, models: dict | None) -> np.ndarray:
    """The N x N similarity of a method: minus the distance, or the joint model's predicted overlap."""
    if method.kind == "distance":
        return -seq.distances[method.base]
    return joint.predict(models[method.model], method.estimator, seq.distances["Depth"], seq.distances["Intensity"])


def to_natural(method: Method, t: float) -> float:
    """A similarity threshold in the method's own units (a distance for distance methods)."""
    return -t if method.kind == "distance" else t


def label_of(method: Method, network: str) -> str:
    if method.name == "Intensity":
        return f"Intensity ({network})"
    if method.name == "Depth":
        return "Depth (Siamese HHA)"
    if method.name == "Thumbnail":
        return "Thumbnail (32x24 grey)"
    return method.name


# -- evaluation --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EvalSettings:
    positive_overlap: float = 0.3
    thresholds: int = 100
    exclude_window: int = 5
    n_bootstrap: int = 200
    ci: float = 0.95
    recall_at: tuple = (1, 5)
    seed: int = 0


def _pairs(seq: SequenceData) -> tuple[np.ndarray, np.ndarray]:
    return pairs.pair_index(seq.n_frames)


def calibration_thresholds(
    seqs: Sequence[SequenceData], methods: Sequence[Method], models: dict | None, st: EvalSettings
) -> dict:
    """method name -> the best-F1 similarity threshold on the pooled calibration pairs."""
    cal = [s for s in seqs if s.role == "calibration"]
    out = {}
    if not cal:
        return out
    for m in methods:
        scores, labels = [], []
        for s in cal:
            i, j = _pairs(s)
            scores.append(similarity(s, m, models)[i, j])
            labels.append(s.overlap[i, j] >= st.positive_overlap)
        sc, lb = np.concatenate(scores), np.concatenate(labels)
        if len(sc) == 0 or not lb.any():
            continue
        best = best_f1(pr_at(sc, lb, thresholds(sc, st.thresholds)))
        out[m.name] = float(best["threshold"])
    return out


def evaluate_sequence(
    seq: SequenceData, methods: Sequence[Method], models: dict | None, st: EvalSettings, cal_t: dict
) -> tuple[list[dict], list[pd.DataFrame]]:
    """Rows of fscores.csv and the PR curves of one sequence."""
    i, j = _pairs(seq)
    labels = seq.overlap[i, j] >= st.positive_overlap
    n_pairs, n_pos = len(labels), int(labels.sum())
    p = n_pos / n_pairs if n_pairs else np.nan
    if n_pos == 0:
        log.warning("%s: no pair has O >= %.2f; F-scores are undefined", seq.key, st.positive_overlap)
    rows, curves = [], []
    for m in methods:
        S = similarity(seq, m, models)
        sc = S[i, j]
        curve = pr_at(sc, labels, thresholds(sc, st.thresholds)) if n_pairs else pr_at(sc, labels, [])
        best = best_f1(curve)
        seed = stable_seed(st.seed, "eval", "bootstrap", seq.key, m.name)
        lo, hi, _ = (
            bootstrap_best_f1(sc, labels, thresholds(sc, st.thresholds) if n_pairs else [], st.n_bootstrap, seed, st.ci)
            if n_pairs
            else (np.nan, np.nan, None)
        )
        t_cal = cal_t.get(m.name)
        row = {
            "dataset": seq.key.split("/")[0],
            "sequence": seq.key.split("/")[1],
            "key": seq.key,
            "role": seq.role,
            "method": m.name,
            "label": label_of(m, seq.network),
            "kind": m.kind,
            "network": seq.network,
            "n_frames": seq.n_frames,
            "n_pairs": n_pairs,
            "n_positive": n_pos,
            "positive_rate": p,
            "floor_f1": 2 * p / (1 + p) if n_pairs else np.nan,
            "best_f1": best["f1"],
            "best_precision": best["precision"],
            "best_recall": best["recall"],
            "best_threshold": to_natural(m, best["threshold"]) if not np.isnan(best["threshold"]) else np.nan,
            "f1_ci_low": lo,
            "f1_ci_high": hi,
            "ci": st.ci,
            "average_precision": average_precision(sc, labels) if n_pairs else np.nan,
            "recall_at_full_precision": recall_at_full_precision(sc, labels) if n_pairs else np.nan,
            "calibration_threshold": to_natural(m, t_cal) if t_cal is not None else np.nan,
            "f1_at_calibration_threshold": f1_at_threshold(sc, labels, t_cal) if t_cal is not None else np.nan,
        }
        row.update(recall_at_n(S, seq.overlap, st.recall_at, st.exclude_window, st.positive_overlap))
        rows.append(row)
        c = curve.assign(key=seq.key, role=seq.role, method=m.name)
        c["threshold"] = c["threshold"].map(lambda t, m=m: to_natural(m, t))
        curves.append(c)
    return rows, curves


def evaluate(seqs: Sequence[SequenceData], models: dict | None, st: EvalSettings) -> tuple[pd.DataFrame, pd.DataFrame]:
    """fscores (one row per sequence and method) and long-form PR curves."""
    methods = methods_for(models)
    cal_t = calibration_thresholds(seqs, methods, models, st)
    rows, curves = [], []
    for s in seqs:
        r, c = evaluate_sequence(s, methods, models, st, cal_t)
        rows += r
        curves += c
        best = max(r, key=lambda x: -1 if np.isnan(x["best_f1"]) else x["best_f1"])
        log.info(
            "%s (%s): %d frames, positive rate %.3f, best method %s F1 %.3f",
            s.key,
            s.role,
            s.n_frames,
            r[0]["positive_rate"],
            best["method"],
            best["best_f1"],
        )
    return pd.DataFrame(rows), pd.concat(curves, ignore_index=True) if curves else pd.DataFrame()


# -- figures -----------------------------------------------------------------------------------------------------
def plot_fig2(fscores: pd.DataFrame, path: str | Path, title: str = "Best F-score per method (Fig. 2)") -> None:
    """Grouped bars of best F1 per method for each sequence; bootstrap intervals; the all-positive floor dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = fscores[fscores["role"] == "evaluation"]
    if df.empty:
        df = fscores
    keys = list(dict.fromkeys(df["key"]))
    methods = list(dict.fromkeys(df["method"]))
    labels = {m: df.loc[df["method"] == m, "label"].iloc[0] for m in methods}
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(min(20.0, max(6.0, 0.25 * len(keys) * len(methods) + 3.5)), 4.2))
    cmap = plt.get_cmap("tab10")
    x = np.arange(len(keys))
    for k, m in enumerate(methods):
        sub = df[df["method"] == m].set_index("key").reindex(keys)
        y = sub["best_f1"].to_numpy(dtype=float)
        err = np.vstack([y - sub["f1_ci_low"].to_numpy(float), sub["f1_ci_high"].to_numpy(float) - y])
        err = np.where(np.isfinite(err), np.maximum(err, 0), 0)
        ax.bar(
            x - 0.4 + width * (k + 0.5),
            np.nan_to_num(y),
            width,
            yerr=err,
            capsize=2,
            color=cmap(k % 10),
            label=labels[m],
            error_kw={"lw": 0.8},
        )
    floors = df.drop_duplicates("key").set_index("key").reindex(keys)["floor_f1"].to_numpy(float)
    for xi, f in zip(x, floors):
        ax.hlines(f, xi - 0.45, xi + 0.45, colors="k", linestyles="--", lw=1.2)
    ax.plot([], [], "k--", lw=1.2, label="all-positive floor 2p/(1+p)")
    ax.set_xticks(x)
    ax.set_xticklabels(keys, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("best F1")
    ax.set_ylim(0, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def plot_pr(curves: pd.DataFrame, fscores: pd.DataFrame, path: str | Path) -> None:
    """Precision-recall curves, one panel per sequence, one line per method (the best-F1 point marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(fscores["key"]))
    methods = list(dict.fromkeys(fscores["method"]))
    cols = min(4, max(1, len(keys)))
    rows = int(np.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.0 * rows), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for a, key in zip(axes.ravel(), keys):
        for k, m in enumerate(methods):
            c = curves[(curves["key"] == key) & (curves["method"] == m)].sort_values("recall")
            if c.empty:
                continue
            a.plot(c["recall"], c["precision"], color=cmap(k % 10), lw=1, label=m)
            r = fscores[(fscores["key"] == key) & (fscores["method"] == m)].iloc[0]
            a.plot([r["best_recall"]], [r["best_precision"]], "o", color=cmap(k % 10), ms=3)
        role = fscores.loc[fscores["key"] == key, "role"].iloc[0]
        p = fscores.loc[fscores["key"] == key, "positive_rate"].iloc[0]
        a.axhline(p, color="0.6", lw=0.8, ls=":")
        a.set_title(f"{key} ({role})", fontsize=8)
        a.set_xlim(0, 1)
        a.set_ylim(0, 1.02)
        a.set_xlabel("recall", fontsize=7)
        a.set_ylabel("precision", fontsize=7)
        a.tick_params(labelsize=6)
    for a in axes.ravel()[len(keys) :]:
        a.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(4, len(labels)))
    fig.tight_layout(rect=(0, 0.08 + 0.02 * (len(labels) // 4), 1, 1))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


# -- entry point -------------------------------------------------------------------------------------------------
def run_job(
    keys: Sequence[str],
    roles: Sequence[str],
    depth: Sequence[str],
    intensity: Sequence[str],
    thumbnail: Sequence[str],
    overlap: Sequence[str],
    meta: Sequence[str],
    models_json: str | None,
    fscores_csv: str,
    pr_csv: str,
    pr_png: str,
    fig2_png: str,
    st: EvalSettings,
) -> pd.DataFrame:
    """Rule evaluate_place_recognition: read every sequence, evaluate all methods, write tables and figures."""
    n = len(keys)
    if not n or not all(len(x) == n for x in (roles, depth, intensity, thumbnail, overlap, meta)):
        raise SynthlocError(
            "evaluate_place_recognition: need descriptors, overlap and metadata for every "
            "evaluated sequence (roles evaluation/calibration); none or mismatched lists given"
        )
    models = joint.load_models(models_json)["models"] if models_json else None
    seqs = [load_sequence(*a) for a in zip(keys, roles, depth, intensity, thumbnail, overlap, meta)]
    fscores, curves = evaluate(seqs, models, st)
    with atomic_write(fscores_csv, "w") as fh:
        fscores.to_csv(fh, index=False, float_format="%.8g")
    with atomic_write(pr_csv, "w") as fh:
        curves.to_csv(fh, index=False, float_format="%.8g")
    plot_pr(curves, fscores, pr_png)
    plot_fig2(fscores, fig2_png)
    return fscores
