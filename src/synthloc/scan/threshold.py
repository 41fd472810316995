"""The "not relocalised" threshold, chosen on the mapping frames only, never on queries.

Leave-block-out (`leave_block_out`): the mapping frames are cut into `threshold_folds` blocks of consecutive
frames; each block's frames are relocalised (`candidates.locate`) against the map fused from the other blocks
alone, with the other blocks as the retrieval database, so a frame never meets its own depth or its neighbours
in time (which would fit too well). A block then often looks at parts of the room the other blocks saw little
of, as a query from a new pass does: the folds give both right and wrong relocalisations, and the threshold
separates them. A frame is right when it lies within `threshold_translation` (m) and `threshold_rotation` (deg)
of its own (given) pose.

`choose_threshold`: the lowest confidence c such that, of the frames with confidence >= c, at least
`threshold_precision` are right (frames tied at c are accepted together). When no c reaches it, the threshold is
infinite: every query is refused, and the log says so (the map cannot tell right from wrong).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..utils import SynthlocError

log = logging.getLogger(__name__)


@dataclass
class Threshold:
    """The chosen threshold and the mapping frames' evidence: per frame confidence, errors (m, deg), rightness."""

    value: float
    confidence: np.ndarray
    t_err: np.ndarray
    r_err: np.ndarray
    right: np.ndarray

    def summary(self) -> dict:
        """What the threshold rests on: frames, share right, share accepted, precision of the accepted."""
        acc = self.confidence >= self.value
        return {
            "threshold": float(self.value),
            "n_frames": int(len(self.confidence)),
            "share_right": float(self.right.mean()) if len(self.right) else float("nan"),
            "share_accepted": float(acc.mean()) if len(acc) else float("nan"),
            "precision_accepted": float(self.right[acc].mean()) if acc.any() else float("nan"),
        }


def choose_threshold(confidence: np.ndarray, right: np.ndarray, precision: float) -> float:
    """The lowest confidence c with share(right | confidence >= c) >= precision; inf when none reaches it."""
    c = np.asarray(confidence, np.float64)
    r = np.asarray(right, bool)
    if c.shape != r.shape or c.ndim != 1:
        raise ValueError(f"choose_threshold: confidence {c.shape} and right {r.shape} must be equal 1-d shapes")
    if not len(c):
        return float("inf")
    values = np.unique(c)  # ascending
    # frames accepted at threshold v: confidence >= v; counts via a descending cumulative sum over the sorted values
    order = np.argsort(c)
    cs, rs = c[order], r[order]
    start = np.searchsorted(cs, values, side="left")
    n_acc = len(c) - start
    n_right = np.cumsum(rs[::-1])[::-1][start]
    ok = n_right >= precision * n_acc
    return float(values[np.argmax(ok)]) if ok.any() else float("inf")


def leave_block_out(seq, idx, block: dict, threads: int = 1, depths=None) -> Threshold:
    """Relocalise every mapping frame `idx` of `seq` against the map of the other blocks; choose the threshold.

    `block`: the completed `scan` config block; `depths`: the frames' depth images already read (idx order).
    """
    from .candidates import locate
    from .evaluate import pose_errors
    from .scanmap import build_map

    idx = np.asarray(idx, np.int64)
    folds = int(block["threshold_folds"])
    if len(idx) < 2 * folds:
        raise SynthlocError(
            f"scan: {len(idx)} mapping frames are too few for config key scan.threshold_folds = {folds} "
            f"(need at least 2 frames a block)"
        )
    depths = [seq.depth(int(i)) for i in idx] if depths is None else list(depths)
    conf = np.zeros(len(idx))
    T_est = np.zeros((len(idx), 4, 4))
    for f, held in enumerate(np.array_split(np.arange(len(idx)), folds)):
        rest = np.setdiff1d(np.arange(len(idx)), held)
        m = build_map(seq, idx[rest], block, threads, depths=[depths[k] for k in rest])
        for k in held:
            r, _ = locate(m, depths[k], seq.intrinsics, block)
            conf[k], T_est[k] = r.confidence, r.T_wc
        log.info("threshold fold %d/%d: %d frames relocalised against %d", f + 1, folds, len(held), len(rest))
    t_err, r_err = pose_errors(T_est, seq.poses[idx])
    right = (t_err <= float(block["threshold_translation"])) & (r_err <= float(block["threshold_rotation"]))
    value = choose_threshold(conf, right, float(block["threshold_precision"]))
    th = Threshold(value, conf, t_err, r_err, right)
    if not np.isfinite(value):
        log.warning(
            "scan threshold: no confidence makes %.0f %% of the accepted mapping frames right (%d of %d right): "
            "every query will be refused",
            100 * float(block["threshold_precision"]),
            int(right.sum()),
            len(right),
        )
    else:
        log.info("scan threshold %.3f: %s", value, th.summary())
    return th
