"""Moving-block bootstrap over frames for the place-recognition metrics (intervals that respect frame dependence).

Evaluation scores every pair (i, j), i < j, of a sequence's N frames. The ~N^2/2 pairs are far from independent:
pairs sharing a frame share its descriptor error, and consecutive frames of a video look alike, so a bootstrap
that resamples pairs (`evaluate.bootstrap_best_f1`) gives intervals that are much too narrow. The unit that is
(approximately) exchangeable is a run of consecutive frames. The moving-block bootstrap (Kunsch 1989, Ann.
Statist. 17:1217; Lahiri 2003, "Resampling Methods for Dependent Data", ch. 2) draws ceil(N / L) blocks of L
consecutive frames with starts uniform on 0..N-L, concatenates them and truncates to N frames. A replicate is
summarised by the multiplicity m_i of each frame; pairs keep their original indices and protocol masks and
weigh w_ij = m_i m_j, how often the pair occurs in the resampled sequence (a frame never pairs with its own
copy: only the original pairs i < j exist). Because m_i m_j roughly doubles the weight of pairs closer than a
block, the default weights (`lag_balanced_weights`) count those within blocks instead, keeping every lag's share
of the pairs. Every weighted metric below is exact for integer weights (a pair of weight w counts as w copies;
scikit-learn's sample weights otherwise), vectorised over replicates, and sorts the scores once. With fewer than
`MIN_BLOCKS` blocks the resampling distribution is too coarse to give an interval: intervals are NaN with a reason.

Retrieval (Recall@N) ranks a query's gallery by similarity, which the weights do not change: hits are computed
once, and a replicate weighs query q by m_q (the gallery stays the whole sequence, the map a system searches).

`FrameBootstrap` draws the multiplicities once per sequence, so that every method and metric is evaluated on
the same replicates and two methods' replicate differences give a paired interval (`paired_difference`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .utils import SynthlocError

MIN_BLOCKS = 8
CHUNK_BYTES = 32 * 2**20  # each (replicate x pair) float array of a chunk of replicates stays under this


# -- resampling frames -------------------------------------------------------------------------------------------
def n_blocks(n: int, L: int) -> int:
    """Blocks of L frames a replicate concatenates to cover n frames: ceil(n / L)."""
    return -(-int(n) // int(L))


@dataclass(frozen=True)
class Feasibility:
    """Whether a sequence can be block-bootstrapped; false values carry the reason. Truthy when `ok`."""

    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


def can_bootstrap(n: int, L: int, min_blocks: int = MIN_BLOCKS) -> Feasibility:
    """At least `min_blocks` blocks (n / L >= min_blocks): fewer leave too few distinct replicates to trust."""
    if L < 1 or n < 1:
        return Feasibility(False, f"no frames or block length {L} < 1")
    if n / L < min_blocks:
        return Feasibility(False, f"{n} frames / block length {L} = {n / L:.1f} < {min_blocks} blocks")
    return Feasibility(True)


def block_starts(n_frames: int, block_len: int, n_boot: int, rng) -> np.ndarray:
    """(n_boot, ceil(n / L)) int: each replicate's block starts, uniform on 0..n-L (the last block truncated)."""
    n, L = int(n_frames), int(block_len)
    if not 1 <= L <= n:
        raise ValueError(f"block length {L} must be in 1..{n} (the number of frames)")
    return np.random.default_rng(rng).integers(0, n - L + 1, size=(int(n_boot), n_blocks(n, L)))


def multiplicities(starts: np.ndarray, n_frames: int, block_len: int) -> np.ndarray:
    """(B, n_frames) int: how often each frame appears when the blocks at `starts` are concatenated and cut to n."""
    B, k = starts.shape
    n = int(n_frames)
    frames = (starts[:, :, None] + np.arange(int(block_len))).reshape(B, k * int(block_len))[:, :n]
    return np.bincount((frames + (np.arange(B) * n)[:, None]).ravel(), minlength=B * n).reshape(B, n)


def block_multiplicities(n_frames: int, block_len: int, n_boot: int, rng) -> np.ndarray:
    """(n_boot, n_frames) int: how often each frame appears in each moving-block replicate (rows sum to n)."""
    return multiplicities(block_starts(n_frames, block_len, n_boot, rng), n_frames, block_len)


def pair_weights(M: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(B, n_pairs) float weights w_ij = m_i m_j of the original pairs (i, j) under multiplicities M (B, N): how
    often the pair occurs among the position pairs of the resampled sequence."""
    M = np.asarray(M, dtype=np.float64)
    return M[:, i] * M[:, j]


def within_block_counts(starts: np.ndarray, n_frames: int, block_len: int, i: np.ndarray, j: np.ndarray):
    """(B, n_pairs) float: in how many blocks of each replicate both frames of pair (i, j) lie (0 at lags >= L).

    Block a (of length L, the last one r = n - (k-1) L) holds frames s_a..s_a+len_a-1, so it holds i < j when
    j - len_a < s_a <= i: counted from the cumulative histogram of the full blocks' starts, plus the last block."""
    n, L = int(n_frames), int(block_len)
    B, k = starts.shape
    r = n - (k - 1) * L
    hist = np.bincount((starts[:, :-1] + (np.arange(B) * (n - L + 1))[:, None]).ravel(), minlength=B * (n - L + 1))
    H = np.zeros((B, n - L + 2))
    np.cumsum(hist.reshape(B, n - L + 1), axis=1, out=H[:, 1:])  # H[:, x + 1] = #full-block starts <= x
    c = H[:, np.minimum(i, n - L) + 1] - H[:, np.maximum(j - L, -1) + 1]
    last = starts[:, -1:]
    c += (last > j - r) & (last <= i)
    return np.where(j - i < L, c, 0.0)


def lag_balanced_weights(starts: np.ndarray, M: np.ndarray, block_len: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(B, n_pairs) pair weights that keep each lag's share of the pairs: m_i m_j at lags d = j - i >= L, and
    (L / (L - d)) x the within-block count at lags d < L.

    Why: m_i m_j also counts a near pair (d < L) once per pair of *different* blocks that both cover it, which
    two overlapping blocks often do; on average it doubles the weight of lag-1 pairs (E ~ 2.0 against ~1.07 far
    away for n = 120, L = 10) and the near pairs, the easy positives of a video, inflate every replicate's AP and
    F1 (by half a standard error in the tests' simulation). Counting near pairs only within a block, where they
    keep their original neighbours, and dividing by the chance (L - d) / L that a block holding i also holds
    j gives E[w] ~ n / (n - L + 1) at every lag, as for far pairs."""
    W = pair_weights(M, i, j)
    near = np.flatnonzero(j - i < block_len)
    c = within_block_counts(starts, M.shape[1], block_len, i[near], j[near])
    W[:, near] = c * (block_len / (block_len - (j[near] - i[near])))
    return W


def block_length_frames(timestamps: np.ndarray, block_s: float) -> int:
    """A block length in seconds as frames, from the median frame interval (at least 1 frame)."""
    t = np.asarray(timestamps, dtype=np.float64).ravel()
    dt = np.median(np.diff(t)) if len(t) > 1 else np.nan
    if not np.isfinite(dt) or dt <= 0:
        raise SynthlocError(f"block bootstrap: need increasing timestamps (median frame interval {dt})")
    return max(1, int(round(float(block_s) / dt)))


# -- weighted pair metrics ---------------------------------------------------------------------------------------
@dataclass
class Ranked:
    """Pairs sorted once by descending score, with their tie groups (`starts`: first index of each group)."""

    scores: np.ndarray
    labels: np.ndarray
    order: np.ndarray
    starts: np.ndarray

    @classmethod
    def of(cls, scores: np.ndarray, labels: np.ndarray) -> Ranked:
        s = np.asarray(scores, dtype=np.float64).ravel()
        y = np.asarray(labels, dtype=bool).ravel()
        if s.shape != y.shape:
            raise ValueError("scores and labels differ in length")
        if not np.isfinite(s).all():
            raise ValueError("scores must be finite")
        order = np.argsort(-s, kind="stable")
        s = s[order]
        return cls(s, y[order], order, np.flatnonzero(np.r_[True, np.diff(s) != 0]))

    def groups_at(self, t: np.ndarray) -> np.ndarray:
        """How many tie groups have score >= t, for each threshold t."""
        g = self.scores[self.starts][::-1]  # distinct scores, ascending
        return len(g) - np.searchsorted(g, np.atleast_1d(np.asarray(t, dtype=np.float64)), side="left")

    def counts(self, W: np.ndarray, in_order: bool = False) -> Counts:
        """Weighted counts per tie group of (B, n) weights W, given in the original pair order (or already in
        descending-score order when `in_order`)."""
        Ws = np.atleast_2d(np.asarray(W, dtype=np.float64))
        Ws = Ws if in_order else Ws[:, self.order]
        pos, al = Ws * self.labels, Ws
        if len(self.starts) < Ws.shape[1]:  # ties: sum each group
            pos, al = np.add.reduceat(pos, self.starts, axis=1), np.add.reduceat(al, self.starts, axis=1)
        return Counts(self, pos, al)


class Counts:
    """Per tie group (descending score) the weighted positives `dtp` and totals `dal` (B, G), and their
    cumulative sums with a leading 0 column, `tp` and `al` (B, G+1: column g = the g highest-scoring groups)."""

    def __init__(self, ranked: Ranked, dtp: np.ndarray, dal: np.ndarray):
        self.ranked, self.dtp, self.dal = ranked, dtp, dal
        b = dtp.shape[0]
        self.tp, self.al = np.zeros((b, dtp.shape[1] + 1)), np.zeros((b, dtp.shape[1] + 1))
        np.cumsum(dtp, axis=1, out=self.tp[:, 1:])
        np.cumsum(dal, axis=1, out=self.al[:, 1:])
        self.P = self.tp[:, -1]
        self.N = self.al[:, -1] - self.P

    def f1_at(self, t: np.ndarray | None = None) -> np.ndarray:
        """(B, K) F1 of 'positive when score >= t' for each threshold t (every distinct score when None); 0 when
        nothing is predicted, NaN without positives."""
        k = np.arange(1, self.tp.shape[1]) if t is None else self.ranked.groups_at(t)
        P = self.P[:, None]
        f1 = np.divide(2 * self.tp[:, k], self.al[:, k] + P, out=np.zeros((len(P), len(k))), where=P > 0)
        f1[self.P <= 0] = np.nan
        return f1

    def best_f1(self, t: np.ndarray | None = None) -> np.ndarray:
        """(B,) the largest F1 over the thresholds t (every distinct score when None)."""
        return self.f1_at(t).max(axis=1)

    def average_precision(self) -> np.ndarray:
        """(B,) sum_k (R_k - R_{k-1}) P_k over distinct scores, ties grouped (scikit-learn's step definition)."""
        tp, al = self.tp[:, 1:], self.al[:, 1:]
        prec = np.divide(tp, al, out=np.zeros_like(tp), where=al > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.einsum("bg,bg->b", self.dtp, prec) / self.P

    def roc_auc(self) -> np.ndarray:
        """(B,) P(s_pos > s_neg) + P(s_pos = s_neg) / 2: the trapezoid ROC over tie groups."""
        below = self.tp[:, 1:] - self.dtp / 2  # positives ranked above a group's negatives, its ties counting 1/2
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.einsum("bg,bg->b", self.dal - self.dtp, below) / (self.P * self.N)


# -- retrieval ---------------------------------------------------------------------------------------------------
def causal_allowed(timestamps: np.ndarray, gap: float) -> np.ndarray:
    """(N, N) bool: query q may retrieve frame r when t_q - t_r > gap (older than the gap, as loop closing)."""
    t = np.asarray(timestamps, dtype=np.float64).ravel()
    return (t[:, None] - t[None, :]) > gap


def window_allowed(n: int, window: int) -> np.ndarray:
    """(N, N) bool: all frames more than `window` frames away, before or after (`evaluate.recall_at_n`)."""
    idx = np.arange(n)
    return np.abs(idx[:, None] - idx[None, :]) > window


def retrieval_hits(
    S: np.ndarray, O: np.ndarray, ns, positive: float, allowed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(hits (N, len(ns)) bool, valid (N,) bool): query q hits at N when one of its N best-ranked allowed frames
    has O >= positive; queries without any positive allowed frame are not valid. Ties rank the lower index first.
    """
    S = np.asarray(S, dtype=np.float64)
    positive_m = (np.asarray(O, dtype=np.float64) >= positive) & allowed
    valid = positive_m.any(axis=1)
    ns = [int(k) for k in ns]
    kmax = min(max(ns, default=0), S.shape[1])
    if kmax == 0:
        return np.zeros((S.shape[0], len(ns)), bool), valid
    top = np.argsort(-np.where(allowed, S, -np.inf), axis=1, kind="stable")[:, :kmax]
    first = np.cumsum(np.take_along_axis(positive_m, top, axis=1), axis=1) > 0  # False where not allowed
    return first[:, [min(k, kmax) - 1 for k in ns]], valid


def weighted_recall(hits: np.ndarray, valid: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(B, K) recall sum_q m_q hit_q / sum_q m_q over valid queries (NaN when a replicate has none)."""
    Mv = np.asarray(M, dtype=np.float64)[:, valid]
    with np.errstate(invalid="ignore", divide="ignore"):
        return (Mv @ hits[valid].astype(np.float64)) / Mv.sum(axis=1, keepdims=True)


# -- intervals ---------------------------------------------------------------------------------------------------
def percentile_interval(reps: np.ndarray, ci: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the finite replicates (NaN, NaN when there are none)."""
    r = np.asarray(reps, dtype=np.float64).ravel()
    r = r[np.isfinite(r)]
    if len(r) == 0:
        return np.nan, np.nan
    lo, hi = np.quantile(r, [(1 - ci) / 2, 1 - (1 - ci) / 2])
    return float(lo), float(hi)


def bound_mc_error(reps: np.ndarray, ci: float = 0.95) -> tuple[float, float]:
    """Monte Carlo standard error of each percentile bound: how much the low and high ends of the interval would
    move if the same bootstrap were drawn again with another seed, from the replicates alone.

    The q-quantile of B replicates is an order statistic whose rank is Binomial(B, q) in repeated bootstraps
    (sd sqrt(B q (1 - q))): the bound's spread is half the distance between the order statistics one binomial
    sd below and above it (the distribution-free interval for a quantile, e.g. Conover 1999, sec. 3.2). With B =
    200 and a replicate sd of 0.05 this is about 0.01, the size of the margins some wins hang on; it falls as
    1 / sqrt(B). NaN where there are fewer than 20 finite replicates."""
    r = np.sort(np.asarray(reps, dtype=np.float64).ravel())
    r = r[np.isfinite(r)]
    B = len(r)
    if B < 20:
        return np.nan, np.nan
    out = []
    for q in ((1 - ci) / 2, 1 - (1 - ci) / 2):
        sd = np.sqrt(q * (1 - q) / B)  # of the rank, as a share of B
        lo, hi = np.quantile(r, np.clip([q - sd, q + sd], 0.0, 1.0))
        out.append(float(hi - lo) / 2)
    return out[0], out[1]


def decided(low: float, high: float, low_mc: float, high_mc: float, k: float = 2.0) -> bool:
    """Does an interval exclude 0 by more than `k` Monte Carlo errors of the bound that does so? A verdict that
    another seed of the same bootstrap could flip is not a verdict (issue 24 part 4)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return False
    lm = low_mc if np.isfinite(low_mc) else 0.0
    hm = high_mc if np.isfinite(high_mc) else 0.0
    return bool(low - k * lm > 0 or high + k * hm < 0)


@dataclass(frozen=True)
class Estimate:
    """A metric's point estimate (all weights 1), its replicates and percentile interval; `reason` says why the
    interval (or the point) is NaN, empty otherwise."""

    point: float
    low: float
    high: float
    replicates: np.ndarray = field(repr=False)
    reason: str = ""

    def as_row(self, name: str) -> dict:
        """Columns name, name_ci_low, name_ci_high, name_ci_note for a results table."""
        return {
            name: self.point,
            f"{name}_ci_low": self.low,
            f"{name}_ci_high": self.high,
            f"{name}_ci_note": self.reason,
        }


def _estimate(point: float, reps: np.ndarray, ci: float, reason: str = "") -> Estimate:
    point = float(point)
    if not reason and not np.isfinite(point):
        reason = "undefined on the sequence"
    n_ok = int(np.isfinite(reps).sum())
    if not reason and n_ok < max(1, len(reps) / 2):
        reason = f"defined in only {n_ok} of {len(reps)} replicates"
    lo, hi = percentile_interval(reps, ci) if not reason else (np.nan, np.nan)
    return Estimate(point, lo, hi, reps, reason)


def paired_difference(point_a: float, reps_a: np.ndarray, point_b: float, reps_b: np.ndarray, ci: float = 0.95) -> dict:
    """A - B with the percentile interval of the replicate differences; the replicates must come from the same
    multiplicities (one `FrameBootstrap`), so the frames' shared variation cancels. Returns dict(diff, low, high,
    excludes_zero, low_mc, high_mc (the bounds' Monte Carlo errors), decided (excludes 0 by more than two))."""
    a, b = np.asarray(reps_a, dtype=np.float64), np.asarray(reps_b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired difference needs replicates of the same draws, got {a.shape} and {b.shape}")
    lo, hi = percentile_interval(a - b, ci)
    lo_mc, hi_mc = bound_mc_error(a - b, ci)
    return {
        "diff": float(point_a) - float(point_b),
        "low": lo,
        "high": hi,
        "low_mc": lo_mc,
        "high_mc": hi_mc,
        "excludes_zero": bool(lo > 0 or hi < 0),
        "decided": decided(lo, hi, lo_mc, hi_mc),
    }


# -- one sequence's bootstrap ------------------------------------------------------------------------------------
class FrameBootstrap:
    """The moving-block replicates of one sequence, drawn once from `seed` (block `starts` (n_boot, k) and frame
    multiplicities `M` (n_boot, n_frames)), and every metric's point estimate and replicates on them: the same
    draws for every method and metric. Pairs weigh `lag_balanced_weights` (`lag_balanced`, the default) or the
    plain m_i m_j (`pair_weights`)."""

    def __init__(
        self,
        n_frames: int,
        block_len: int,
        n_boot: int,
        seed,
        ci: float = 0.95,
        min_blocks: int = MIN_BLOCKS,
        chunk_bytes: int = CHUNK_BYTES,
        lag_balanced: bool = True,
    ):
        self.n_frames, self.block_len, self.n_boot, self.ci = int(n_frames), int(block_len), int(n_boot), ci
        self.chunk_bytes, self.lag_balanced = int(chunk_bytes), bool(lag_balanced)
        self.feasible = can_bootstrap(self.n_frames, self.block_len, min_blocks)
        if self.feasible and self.n_boot < 1:
            self.feasible = Feasibility(False, "no bootstrap replicates requested")
        if self.feasible:
            self.starts = block_starts(self.n_frames, self.block_len, self.n_boot, np.random.default_rng(seed))
        else:
            self.starts = np.zeros((0, n_blocks(self.n_frames, max(1, self.block_len))), dtype=np.int64)
        self.M = multiplicities(self.starts, self.n_frames, self.block_len)

    @classmethod
    def from_timestamps(cls, timestamps: np.ndarray, block_s: float, n_boot: int, seed, **kw) -> FrameBootstrap:
        """Blocks of `block_s` seconds (`block_length_frames`)."""
        return cls(len(timestamps), block_length_frames(timestamps, block_s), n_boot, seed, **kw)

    def weights(self, i: np.ndarray, j: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
        """(B, n_pairs) pair weights of the replicates `rows` (all by default)."""
        i, j = np.asarray(i, dtype=np.intp), np.asarray(j, dtype=np.intp)
        if self.lag_balanced:
            return lag_balanced_weights(self.starts[rows], self.M[rows], self.block_len, i, j)
        return pair_weights(self.M[rows], i, j)

    def chunks(self, n_pairs: int):
        """Slices of replicates whose (replicate x pair) float arrays stay under `chunk_bytes`."""
        step = max(1, self.chunk_bytes // (8 * max(1, n_pairs)))
        for b0 in range(0, len(self.M), step):
            yield slice(b0, b0 + step)

    def _check_pairs(self, n: int, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i, j = np.asarray(i, dtype=np.intp).ravel(), np.asarray(j, dtype=np.intp).ravel()
        if len(i) != n or len(j) != n:
            raise ValueError(f"{n} scores but {len(i)} / {len(j)} pair indices")
        if n and (i.min() < 0 or j.max() >= self.n_frames or not (i < j).all()):
            raise ValueError(f"pairs must be original frame pairs 0 <= i < j < {self.n_frames}")
        return i, j

    def pair_metrics(
        self,
        scores: np.ndarray,
        labels: np.ndarray,
        i: np.ndarray,
        j: np.ndarray,
        t_grid: np.ndarray | None = None,
        t_fixed: float | None = None,
    ) -> dict[str, Estimate]:
        """best_f1 (over `t_grid`; every distinct score when None), f1_at_threshold (when `t_fixed` is given),
        average_precision and roc_auc of one method's pair scores, as Estimates."""
        rk = Ranked.of(scores, labels)
        i, j = self._check_pairs(len(rk.scores), i, j)
        names = ["best_f1", "average_precision", "roc_auc"] + (["f1_at_threshold"] if t_fixed is not None else [])

        def metrics(c: Counts) -> list[np.ndarray]:
            out = [c.best_f1(t_grid), c.average_precision(), c.roc_auc()]
            return out + ([c.f1_at(np.array([t_fixed]))[:, 0]] if t_fixed is not None else [])

        n = len(rk.scores)
        if n == 0:
            empty = np.zeros(0)
            return {m: Estimate(np.nan, np.nan, np.nan, empty, "no pairs") for m in names}
        point = [v[0] for v in metrics(rk.counts(np.ones((1, n))))]
        io, jo = i[rk.order], j[rk.order]
        reps = [[] for _ in names]
        for rows in self.chunks(n):
            for acc, v in zip(reps, metrics(rk.counts(self.weights(io, jo, rows), in_order=True))):
                acc.append(v)
        n_pos = int(rk.labels.sum())
        why = {m: self.feasible.reason for m in names}
        for m in names:
            if n_pos == 0:
                why[m] = "no positive pair"
            elif m == "roc_auc" and n_pos == n:
                why[m] = "no negative pair"
        return {
            m: _estimate(p, np.concatenate(r) if r else np.zeros(0), self.ci, why[m])
            for m, p, r in zip(names, point, reps)
        }

    def recall(self, hits: np.ndarray, valid: np.ndarray, ns) -> dict[str, Estimate]:
        """recall_at_N Estimates from `retrieval_hits` (queries weighted by their multiplicity)."""
        point = weighted_recall(hits, valid, np.ones((1, len(valid))))[0]
        reps = weighted_recall(hits, valid, self.M) if len(self.M) else np.zeros((0, len(ns)))
        reason = "no valid query" if not valid.any() else self.feasible.reason
        return {f"recall_at_{k}": _estimate(point[c], reps[:, c], self.ci, reason) for c, k in enumerate(ns)}

    def recall_at_n(
        self,
        S: np.ndarray,
        O: np.ndarray,
        ns,
        positive: float,
        timestamps: np.ndarray | None = None,
        gap: float | None = None,
        window: int | None = None,
    ) -> dict:
        """Recall@N, causal (t_q - t_r > gap; frame indices when no timestamps) or, given `window` instead, over
        all frames more than `window` frames away; also n_queries (the valid queries) as a plain count."""
        if (gap is None) == (window is None):
            raise ValueError("give either gap (causal retrieval) or window (all frames outside the window)")
        if window is not None:
            allowed = window_allowed(self.n_frames, window)
        else:
            allowed = causal_allowed(np.arange(self.n_frames) if timestamps is None else timestamps, gap)
        hits, valid = retrieval_hits(S, O, ns, positive, allowed)
        return {**self.recall(hits, valid, ns), "n_queries": int(valid.sum())}

    def difference(self, a: Estimate, b: Estimate) -> dict:
        """`paired_difference` of two Estimates of this bootstrap (NaN interval when it had none)."""
        return paired_difference(a.point, a.replicates, b.point, b.replicates, self.ci)


# -- the joint model's balanced bootstrap ------------------------------------------------------------------------
def weighted_pair_sample(weights_row: np.ndarray, n_pairs_wanted: int, balance_mask: np.ndarray, rng) -> np.ndarray:
    """Indices of `n_pairs_wanted` pairs drawn with replacement with probability proportional to w_ij, the first
    n // 2 among balance_mask True (overlapping), the rest among False: the joint model's balanced bootstrap
    sample (`joint.bootstrap_indices`) that follows the frames' block resampling. For several calibration
    sequences, concatenate each one's `FrameBootstrap.weights` row (one bootstrap per sequence)."""
    w = np.asarray(weights_row, dtype=np.float64).ravel()
    mask = np.asarray(balance_mask, dtype=bool).ravel()
    if w.shape != mask.shape or (w < 0).any():
        raise ValueError("weights_row and balance_mask must have the same length, weights >= 0")
    g = np.random.default_rng(rng)
    n_true = int(n_pairs_wanted) // 2
    out = []
    for sel, k, what in ((mask, n_true, "overlapping"), (~mask, int(n_pairs_wanted) - n_true, "other")):
        idx = np.flatnonzero(sel)
        total = w[idx].sum()
        if total <= 0:
            raise SynthlocError(
                f"balanced bootstrap: the replicate gives weight 0 to every {what} pair; the balanced sample needs both"
            )
        out.append(g.choice(idx, size=k, replace=True, p=w[idx] / total))
    return np.concatenate(out)
