"""Place-recognition measures of one score over a set of pairs: precision-recall at thresholds, best F1, average
precision, recall at full precision, Recall@N retrieval. Vectorised: scores are sorted once and counts at any
threshold are cumulative sums read at `searchsorted` positions. Intervals come from `synthloc.blockboot`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd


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


def recall_at_n(S: np.ndarray, O: np.ndarray, ns: Sequence[int], window: int, positive: float) -> dict:
    """Recall@N when each frame queries all frames more than `window` frames away (the all-pairs protocol).

    A hit at N: one of the N best-ranked frames has O >= positive. Queries without any positive outside the
    window are excluded (and counted). Returns {'recall_at_N': ..., 'n_queries': ..., 'n_queries_excluded': ...}.
    """
    from .blockboot import retrieval_hits, window_allowed

    O = np.asarray(O, dtype=np.float64)
    hits, valid = retrieval_hits(S, O, ns, positive, window_allowed(O.shape[0], window))
    out = {"n_queries": int(valid.sum()), "n_queries_excluded": int((~valid).sum())}
    for c, k in enumerate(ns):
        out[f"recall_at_{k}"] = float(hits[valid, c].mean()) if valid.any() else np.nan
    return out
