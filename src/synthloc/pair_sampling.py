"""Which pairs of a trajectory the Siamese nets train and validate on: labels, hard negatives, time gap, band.

The paper's labels are kept: a pair is positive when O > T (`siamese.positive_overlap`, 0.75) and negative
otherwise (the paper's "otherwise a negative label": its T_neg is T), balanced per trajectory. On looping
handheld trajectories that makes an easy task: most positives are a few frames apart and most negatives have
O near 0, so even random weights separate them. `Sampling` adds, all seeded and vectorised:

- `positive_min_gap_s`: positives only from pairs more than this many seconds apart (the evaluation's revisit
  gap by default, the same seconds and the same 1 ms tolerance as `protocols.pair_mask`), so that a positive is
  a place the camera comes back to; closer positive pairs are left out (not turned into negatives).
- hard negatives: a share `hard_share` of the negatives drawn from pairs with O < `eval_positive` (the
  evaluation's positive overlap, 0.3) whose cameras are close: centres within `hard_max_distance_m` and optical
  axes within `hard_max_angle_deg` of each other. Never from eval_positive <= O <= T, which the evaluation counts
  as positives. A trajectory with fewer such pairs gives all it has, and random negatives fill the rest.
- `ignore_band`: leave the pairs with eval_positive <= O <= T out of training altogether (default false: the
  paper trains on them as negatives).

`sample_pairs` returns the chosen pairs with the counts and distributions `summary.csv` records;
`plot_sample` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .protocols import TIME_EPS
from .utils import SynthlocError, atomic_path

LAG_BINS = ((1, 3), (4, 10), (11, 30), (31, None))  # frame lags of the positives, as summary.csv reports them
EASY_O = 0.1  # negatives below this overlap share almost nothing: their share is reported


@dataclass(frozen=True)
class Sampling:
    """How a trajectory's pairs are drawn (the `shards` block, T and the evaluation's positive overlap).

    threshold: T, positive when O > T. eval_positive: the evaluation's positive overlap (hard negatives lie
    below it; `ignore_band` drops [eval_positive, T]). positive_min_gap_s: positives only from pairs more than
    this many seconds apart (0 = all). hard_share: share of the negatives drawn as hard negatives (0 = none).
    hard_max_distance_m / hard_max_angle_deg: how close two cameras must be for a hard negative. max_pairs: cap
    of pairs per trajectory (half positive), None = all eligible positives.
    """

    threshold: float
    eval_positive: float
    ignore_band: bool
    positive_min_gap_s: float
    hard_share: float
    hard_max_distance_m: float
    hard_max_angle_deg: float
    max_pairs: int | None

    def __post_init__(self) -> None:
        if (self.hard_share > 0 or self.ignore_band) and not 0 <= self.eval_positive <= self.threshold:
            raise SynthlocError(
                f"config keys eval.positive_overlap ({self.eval_positive}) and siamese.positive_overlap "
                f"({self.threshold}): the evaluation's positive overlap must not exceed T"
            )
        if not 0 <= self.hard_share <= 1:
            raise SynthlocError(f"config key shards.hard_negative_share: {self.hard_share} is not in [0, 1]")

    @property
    def needs_cameras(self) -> bool:
        """Whether sampling needs the trajectory's timestamps and poses (a time gap or hard negatives)."""
        return self.positive_min_gap_s > 0 or self.hard_share > 0

    @classmethod
    def defaults(cls, gap_s: float | None = None, **fields) -> Sampling:
        """The workflow's sampling with the schema's defaults (the `shards` block, siamese.positive_overlap and
        eval.positive_overlap), `gap_s` standing for a null positive_min_gap_s, then `fields` replaced: how a test
        or a bench asks for "the default, but ..." without restating a default."""
        from .schema import complete

        shards = complete({}, "shards")
        if "positive_min_gap_s" in fields:
            shards["positive_min_gap_s"] = fields.pop("positive_min_gap_s")
        s = cls.from_blocks(
            shards, complete({}, "siamese")["positive_overlap"], complete({}, "eval")["positive_overlap"], gap_s
        )
        return replace(s, **fields)

    @classmethod
    def from_blocks(cls, shards: dict, threshold: float, eval_positive: float, gap_s: float | None = None) -> Sampling:
        """From the `shards` block, T (siamese.positive_overlap) and eval.positive_overlap; `gap_s` is the
        evaluation's revisit gap, which a null `shards.positive_min_gap_s` stands for."""
        gap = shards["positive_min_gap_s"]
        if gap is None:
            if gap_s is None:
                raise SynthlocError(
                    "config key shards.positive_min_gap_s: null (the evaluation's revisit gap) but no gap was given"
                )
            gap = gap_s
        return cls(
            threshold=float(threshold),
            eval_positive=float(eval_positive),
            ignore_band=bool(shards["ignore_band"]),
            positive_min_gap_s=float(gap),
            hard_share=float(shards["hard_negative_share"]),
            hard_max_distance_m=float(shards["hard_max_distance_m"]),
            hard_max_angle_deg=float(shards["hard_max_angle_deg"]),
            max_pairs=shards["max_pairs_per_trajectory"],
        )


@dataclass
class PairSample:
    """The chosen pairs of one trajectory (indices into its i < j pairs) and what they are."""

    keep: np.ndarray  # sorted indices into the all-pairs arrays
    hard: np.ndarray  # bool per kept pair: drawn as a hard negative
    counts: dict = field(default_factory=dict)


def pair_geometry(i: np.ndarray, j: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance between the camera centres (m), angle between the optical axes (deg)) of pairs (i, j) of
    camera-to-world poses (N, 4, 4), camera z forward."""
    poses = np.asarray(poses, dtype=np.float64)
    c, z = poses[:, :3, 3], poses[:, :3, 2]
    dist = np.linalg.norm(c[i] - c[j], axis=1)
    cos = np.einsum("ij,ij->i", z[i], z[j]) / (np.linalg.norm(z[i], axis=1) * np.linalg.norm(z[j], axis=1))
    return dist, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _draw(pool: np.ndarray, n: int, generator: np.random.Generator) -> np.ndarray:
    """n indices of `pool` without replacement (all of it when n >= its size)."""
    return pool if n >= len(pool) else generator.choice(pool, size=n, replace=False)


def sample_pairs(
    i: np.ndarray,
    j: np.ndarray,
    o: np.ndarray,
    s: Sampling,
    generator: np.random.Generator,
    timestamps: np.ndarray | None = None,
    poses: np.ndarray | None = None,
) -> PairSample:
    """Balanced positives and negatives of one trajectory's pairs (i < j, overlap o), drawn as `s` says.

    n = min(eligible positives, eligible negatives, max_pairs // 2) of each; round(hard_share * n) of the
    negatives are hard (fewer when the trajectory has fewer close low-overlap pairs). Returns the sorted indices of
    the chosen pairs, which of them are hard, and the counts for the summary.
    """
    if s.needs_cameras and (timestamps is None or poses is None):
        raise SynthlocError("shards: a positive time gap or hard negatives need each trajectory's timestamps and poses")
    pos = o > s.threshold
    eligible_pos = pos.copy()
    if s.positive_min_gap_s > 0:
        t = np.asarray(timestamps, dtype=np.float64)
        eligible_pos &= np.abs(t[j] - t[i]) > s.positive_min_gap_s + TIME_EPS
    band = ~pos & (o >= s.eval_positive)
    eligible_neg = ~pos & ~(band & s.ignore_band)
    n = int(min(eligible_pos.sum(), eligible_neg.sum()))
    if s.max_pairs is not None:
        n = min(n, int(s.max_pairs) // 2)
    hard_pool = np.zeros(len(o), dtype=bool)
    if s.hard_share > 0:
        dist, ang = pair_geometry(i, j, poses)
        hard_pool = (o < s.eval_positive) & (dist <= s.hard_max_distance_m) & (ang <= s.hard_max_angle_deg)
    n_hard = min(int(np.floor(s.hard_share * n + 0.5)), int(hard_pool.sum()))
    take_pos = _draw(np.flatnonzero(eligible_pos), n, generator)
    take_hard = _draw(np.flatnonzero(hard_pool), n_hard, generator)
    rest = eligible_neg.copy()
    rest[take_hard] = False
    take_neg = _draw(np.flatnonzero(rest), n - n_hard, generator)
    keep = np.concatenate([take_pos, take_hard, take_neg])
    hard = np.zeros(len(o), dtype=bool)
    hard[take_hard] = True
    order = np.argsort(keep, kind="stable")
    keep = keep[order]
    counts = {
        "close_positives_left_out": int(pos.sum() - eligible_pos.sum()),
        "band_pairs": int(band.sum()),
        "band_left_out": int(band.sum()) if s.ignore_band else 0,
        "hard_pool": int(hard_pool.sum()),
    }
    return PairSample(keep, hard[keep], counts)


def distribution(i: np.ndarray, j: np.ndarray, o: np.ndarray, label: np.ndarray, hard: np.ndarray, s: Sampling) -> dict:
    """Shares summary.csv records for a set of chosen pairs: positives by frame lag, negatives by O band, the
    hard negatives' share (NaN where there is nothing to share)."""
    lag = np.abs(np.asarray(j, np.int64) - np.asarray(i, np.int64))
    p, q = label == 1, label == 0
    npos, nneg = int(p.sum()), int(q.sum())

    def share(mask: np.ndarray, of: np.ndarray, n: int) -> float:
        return float((mask & of).sum() / n) if n else float("nan")

    out = {}
    for lo, hi in LAG_BINS:
        name = f"pos_lag_{lo}_{hi}" if hi is not None else f"pos_lag_over_{lo - 1}"
        out[name] = share((lag >= lo) & ((lag <= hi) if hi is not None else True), p, npos)
    out[f"neg_O_below_{EASY_O:g}"] = share(o < EASY_O, q, nneg)
    out[f"neg_O_{EASY_O:g}_{s.eval_positive:g}"] = share((o >= EASY_O) & (o < s.eval_positive), q, nneg)
    out[f"neg_O_{s.eval_positive:g}_{s.threshold:g}"] = share(o >= s.eval_positive, q, nneg)
    out["hard_share"] = share(hard, q, nneg)
    return out


def plot_sample(all_o: dict, all_pos_lags: np.ndarray, chosen: dict, s: Sampling, path) -> None:
    """Two panels: O of every pair per split, with the training pairs drawn (positives, random and hard
    negatives) stacked on it and T, the evaluation's positive overlap and a left-out band marked; and the frame lag
    of every training pair with O > T against that of the chosen positives (a time gap shows as missing lags).

    all_o: split -> all pairs' O. all_pos_lags: frame lags of all training pairs with O > T.
    chosen: split -> (O, label, hard, lag) of the chosen pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    bins = np.linspace(0, 1, 41)
    for split, v in all_o.items():
        if len(v):
            ax.hist(v, bins=bins, histtype="step", lw=1.2, label=f"all {split} pairs ({len(v)})")
    if "train" in chosen and len(chosen["train"][0]):
        o, y, h, _ = chosen["train"]
        parts = [(o[y == 1], "train positives"), (o[(y == 0) & ~h], "random negatives"), (o[h], "hard negatives")]
        ax.hist([p for p, _ in parts], bins=bins, stacked=True, alpha=0.6, label=[lbl for _, lbl in parts])
    ax.axvline(s.threshold, color="k", ls="--", lw=1, label=f"T = {s.threshold:g}")
    ax.axvline(s.eval_positive, color="grey", ls=":", lw=1, label=f"evaluation positive {s.eval_positive:g}")
    if s.ignore_band:
        ax.axvspan(s.eval_positive, s.threshold, color="grey", alpha=0.15, label="left out (ignore_band)")
    ax.set_yscale("log")
    ax.set_xlabel("3D overlap O of a frame pair")
    ax.set_ylabel("pairs")
    ax.set_title("Overlap: all pairs and the training pairs")
    ax.legend(fontsize=7)
    top = max(
        [int(all_pos_lags.max()) if len(all_pos_lags) else 1] + [int(c[3].max()) for c in chosen.values() if len(c[3])]
    )
    lag_bins = np.arange(1, top + 2) - 0.5
    if len(all_pos_lags):
        bx.hist(all_pos_lags, bins=lag_bins, histtype="step", lw=1, color="grey", label="all train pairs with O > T")
    for split, (_, y, _, lag) in chosen.items():
        if (y == 1).any():
            bx.hist(lag[y == 1], bins=lag_bins, histtype="step", lw=1.2, label=f"{split} positives")
    bx.set_xlabel("frame lag |i - j| of a positive pair")
    bx.set_ylabel("pairs")
    bx.set_title(f"Positives by frame lag (minimum gap {s.positive_min_gap_s:.2f} s)")
    bx.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def balanced_indices(labels: np.ndarray, generator: np.random.Generator, max_pairs: int | None = None) -> np.ndarray:
    """Indices of a balanced, seeded sample of `labels`: n positives and n negatives, n = min(#pos, #neg),
    capped at max_pairs // 2 each. Returned sorted, so the sample depends only on the generator's seed."""
    pos = np.flatnonzero(labels == 1)
    neg = np.flatnonzero(labels == 0)
    n = min(len(pos), len(neg))
    if max_pairs is not None:
        n = min(n, int(max_pairs) // 2)
    take_p = generator.choice(pos, size=n, replace=False) if n < len(pos) else pos
    take_n = generator.choice(neg, size=n, replace=False) if n < len(neg) else neg
    return np.sort(np.concatenate([take_p, take_n]))
