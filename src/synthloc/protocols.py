"""Evaluation protocols: which frame pairs a place-recognition score is judged on, and the revisit gap.

- `all_pairs` (Sizikova et al. 2016): every pair with |i - j| >= 2. Pairs a few frames apart are nearly all
  positive and every method, even the frame-index distance, gets them for free; they dominate this protocol.
- `revisit` (the headline): only pairs more than `gap_s` seconds apart, so that a match must come from
  recognising a place the camera comes back to, not from being the next frame. Retrieval in this protocol is
  causal, as a loop-closing SLAM system's: a query searches only frames older than the gap.

The default gap is chosen on calibration and validation sequences, never on evaluation ones: per sequence, the
smallest lag at which the per-lag positive rate drops below the sequence's overall positive rate (the time it
takes the camera to leave the place it is in; `revisit_gap`), then the median over those sequences.
`EvalSettings` is the `eval` config block as every stage that scores pairs reads it (the evaluation, the Siamese
validation, the studies), so none of them imports the evaluation stage for it.
On looping trajectories the positive rate comes back at every loop, so a frame-index score (`Time`) never falls
to the all-positive floor in the revisit protocol: it stays the bar every method must clear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .utils import SynthlocError

PROTOCOLS = ("revisit", "all_pairs")
MIN_INDEX_GAP = 2  # the paper's non-consecutive pairs
# pairs exactly `gap` apart count as within it: timestamps carry rounding (TUM's microseconds, CSV round trips)
TIME_EPS = 1e-3  # 1 ms: below any frame interval, above the 2 us two rounded timestamps can be off


def pair_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i, j), i < j, of n frames."""
    return np.triu_indices(n, k=1)


def pair_mask(protocol: str, i: np.ndarray, j: np.ndarray, t: np.ndarray, gap_s: float) -> np.ndarray:
    """Which pairs (i, j) a protocol judges: `all_pairs` |i - j| >= 2, `revisit` |t_i - t_j| > gap_s."""
    if protocol == "all_pairs":
        return np.abs(j - i) >= MIN_INDEX_GAP
    if protocol == "revisit":
        t = np.asarray(t, dtype=np.float64)
        return np.abs(t[j] - t[i]) > float(gap_s) + TIME_EPS
    raise SynthlocError(f"unknown evaluation protocol {protocol!r} (expected one of {', '.join(PROTOCOLS)})")


def check_timestamps(t: np.ndarray, where: str) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or not np.isfinite(t).all():
        raise SynthlocError(f"{where}: timestamps must be finite numbers (seconds)")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise SynthlocError(f"{where}: timestamps must increase strictly (seconds, one per frame)")
    return t


def lag_rates(O: np.ndarray, t: np.ndarray, positive: float) -> pd.DataFrame:
    """Positive rate of the pairs at each frame lag k >= 2: columns lag, lag_s (median |dt|), rate, n."""
    n = O.shape[0]
    i, j = pair_index(n)
    lag = j - i
    keep = lag >= MIN_INDEX_GAP
    i, j, lag = i[keep], j[keep], lag[keep]
    if not len(lag):
        return pd.DataFrame(columns=["lag", "lag_s", "rate", "n"])
    pos = (O[i, j] >= positive).astype(np.float64)
    dt = np.abs(t[j] - t[i])
    counts = np.bincount(lag)
    rate = np.bincount(lag, weights=pos) / np.maximum(counts, 1)
    ks = np.flatnonzero(counts)
    order = np.argsort(lag, kind="stable")
    # median |dt| per lag: split the lag-sorted dt at the lag boundaries
    bounds = np.cumsum(counts[ks])[:-1]
    med = np.array([np.median(part) for part in np.split(dt[order], bounds)])
    return pd.DataFrame({"lag": ks, "lag_s": med, "rate": rate[ks], "n": counts[ks]})


def revisit_gap(O: np.ndarray, t: np.ndarray, positive: float) -> dict:
    """The smallest lag (s) at which the per-lag positive rate drops below the overall positive rate.

    Returns {gap_s, gap_frames, overall_rate}; gap_s is NaN when the rate never drops below (a sequence that never
    leaves its place), which the caller reports and leaves out of the median.
    """
    O = np.asarray(O, dtype=np.float64)
    t = check_timestamps(t, "revisit gap")
    rates = lag_rates(O, t, positive)
    i, j = pair_index(O.shape[0])
    far = (j - i) >= MIN_INDEX_GAP
    overall = float((O[i[far], j[far]] >= positive).mean()) if far.any() else float("nan")
    below = rates[rates["rate"] < overall]
    if below.empty:
        return {"gap_s": float("nan"), "gap_frames": -1, "overall_rate": overall}
    first = below.iloc[0]
    return {"gap_s": float(first["lag_s"]), "gap_frames": int(first["lag"]), "overall_rate": overall}


def choose_gap(sequences: dict[str, tuple[np.ndarray, np.ndarray]], positive: float) -> tuple[float, pd.DataFrame]:
    """The default revisit gap: the median of `revisit_gap` over the given (calibration, validation) sequences.

    sequences: key -> (overlap matrix, timestamps). Returns (gap_s, one row per sequence).
    """
    rows = []
    for key, (O, t) in sequences.items():
        r = revisit_gap(O, t, positive)
        rows.append({"sequence": key, **r, "n_frames": int(np.asarray(O).shape[0])})
    table = pd.DataFrame(rows, columns=["sequence", "gap_s", "gap_frames", "overall_rate", "n_frames"])
    ok = table["gap_s"].dropna()
    if ok.empty:
        raise SynthlocError(
            "evaluate: no calibration or validation sequence leaves its place (the per-lag positive rate never drops "
            "below the overall rate), so no revisit gap can be chosen from data; set eval.revisit_gap_s"
        )
    return float(np.median(ok)), table


def path_length(positions: np.ndarray, t: np.ndarray, gap_s: float) -> float:
    """The median camera path length (m) travelled in `gap_s` seconds: the revisit gap in metres."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if len(p) < 2:
        return float("nan")
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    end = np.searchsorted(t, t + gap_s, side="right") - 1
    ok = t + gap_s <= t[-1]
    return float(np.median(cum[end[ok]] - cum[ok])) if ok.any() else float("nan")


@dataclass(frozen=True)
class EvalSettings:
    """The `eval` config block as the evaluation uses it (gap and block length resolved to seconds)."""

    positive_overlap: float
    thresholds: int
    exclude_window: int
    gap_s: float
    block_s: float
    min_blocks: int
    n_bootstrap: int
    ci: float
    recall_at: tuple
    max_floor: float
    seed: int

    @classmethod
    def from_config(cls, block: dict, gap_s: float, seed: int) -> EvalSettings:
        from .schema import complete

        e = complete(block, "eval")
        block_s = float(e["block_s"]) if e["block_s"] is not None else float(gap_s)
        return cls(
            float(e["positive_overlap"]),
            int(e["thresholds"]),
            int(e["exclude_window"]),
            float(gap_s),
            block_s,
            int(e["min_blocks"]),
            int(e["n_bootstrap"]),
            float(e["ci"]),
            tuple(int(k) for k in e["recall_at"]),
            float(e["max_floor"]),
            int(seed),
        )
