"""The "not relocalised" threshold, chosen on the mapping frames only, never on queries.

Leave-block-out (`leave_block_out`): the mapping frames are cut into `threshold_folds` blocks of consecutive
frames; each block's frames are relocalised (`candidates.locate`) against the map fused from the other blocks
alone, with the other blocks as the retrieval database, so a frame never meets its own depth or its neighbours
in time (which would fit too well). A frame is right when it lies within `threshold_translation` (m) and
`threshold_rotation` (deg) of its own (given) pose.

Impostors (`threshold_impostors`): the folds alone relocalise nearly every mapping frame right (48-50 of the
default scan's 50), so a threshold chosen on them rests on the one or two wrong answers there are, and a later
pass or another room, which retrieval gets wrong far more often, is accepted at confidences no mapping frame
showed wrong. So each held-out frame is relocalised a second time, against the same fold's map, with every
database frame whose camera centre lies within `threshold_impostor_radius` (m) of its own withheld: the chain
as it runs when retrieval finds only other places, the failure a threshold exists to catch. Each such answer is
labelled by its own error like any other (ICP now and then still pulls one in: then it is right).

`choose_threshold`: the lowest confidence c such that, of the folds' frames with confidence >= c, at least
`threshold_precision` are right (frames tied at c are accepted together). `false_accept_floor`: the lowest
confidence that accepts at most `threshold_false_accept` of the wrong relocalisations (the folds' and the
impostors'). The threshold is the larger of the two. When the precision cannot be reached, the threshold is
infinite: every query is refused, and the log says so (the map cannot tell right from wrong).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..utils import SynthlocError

log = logging.getLogger(__name__)


@dataclass
class Threshold:
    """The chosen threshold and the mapping frames' evidence: per frame confidence, errors (m, deg), rightness;
    the same for the impostor relocalisations (empty when off); the two rules' values."""

    value: float
    confidence: np.ndarray
    t_err: np.ndarray
    r_err: np.ndarray
    right: np.ndarray
    impostor_confidence: np.ndarray = field(default_factory=lambda: np.zeros(0))
    impostor_right: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    by_precision: float = float("nan")
    by_false_accept: float = float("-inf")

    def summary(self) -> dict:
        """What the threshold rests on: frames, share right, share accepted, precision of the accepted; the
        impostors, the share of all wrong relocalisations accepted, and which rule set the value."""
        acc = self.confidence >= self.value
        wrong = np.concatenate([self.confidence[~self.right], self.impostor_confidence[~self.impostor_right]])
        return {
            "threshold": float(self.value),
            "n_frames": int(len(self.confidence)),
            "share_right": float(self.right.mean()) if len(self.right) else float("nan"),
            "share_accepted": float(acc.mean()) if len(acc) else float("nan"),
            "precision_accepted": float(self.right[acc].mean()) if acc.any() else float("nan"),
            "n_impostors": int(len(self.impostor_confidence)),
            "impostors_right": int(self.impostor_right.sum()),
            "n_wrong": int(len(wrong)),
            "wrong_accepted": float((wrong >= self.value).mean()) if len(wrong) else float("nan"),
            "by_precision": _finite(self.by_precision),
            "by_false_accept": _finite(self.by_false_accept),
            "set_by": "false_accept" if self.by_false_accept > self.by_precision else "precision",
        }


def _finite(v: float):
    """A float for JSON, None where it is not finite (strict JSON has no inf)."""
    return float(v) if np.isfinite(v) else None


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


def false_accept_floor(wrong_confidence: np.ndarray, share: float) -> float:
    """The lowest threshold c (accepting confidence >= c) under which at most `share` of the wrong answers'
    confidences are accepted; -inf when there are none (no evidence against any threshold)."""
    w = np.sort(np.asarray(wrong_confidence, np.float64))[::-1]  # descending
    if not len(w):
        return float("-inf")
    allowed = int(np.floor(share * len(w) + 1e-9))  # wrong answers that may pass
    if allowed >= len(w):
        return float("-inf")
    return float(np.nextafter(w[allowed], np.inf))  # just above the first wrong answer that must be refused


def leave_block_out(seq, idx, block: dict, threads: int = 1, depths=None) -> Threshold:
    """Relocalise every mapping frame `idx` of `seq` against the map of the other blocks; choose the threshold.

    `block`: the completed `scan` config block; `depths`: the frames' depth images already read (idx order).
    """
    from .candidates import locate
    from .retrieval import frame_colours
    from .scanmap import build_map

    idx = np.asarray(idx, np.int64)
    folds = int(block["threshold_folds"])
    if len(idx) < 2 * folds:
        raise SynthlocError(
            f"scan: {len(idx)} mapping frames are too few for config key scan.threshold_folds = {folds} "
            f"(need at least 2 frames a block)"
        )
    depths = [seq.depth(int(i)) for i in idx] if depths is None else list(depths)
    colours = frame_colours(seq, idx, block, f"mapping frames of {getattr(seq, 'name', 'the scan')}")
    impostors = bool(block["threshold_impostors"])
    radius = float(block["threshold_impostor_radius"])
    conf, T_est = np.zeros(len(idx)), np.zeros((len(idx), 4, 4))
    conf_i, T_imp, has_imp = np.zeros(len(idx)), np.zeros((len(idx), 4, 4)), np.zeros(len(idx), bool)
    for f, held in enumerate(np.array_split(np.arange(len(idx)), folds)):
        rest = np.setdiff1d(np.arange(len(idx)), held)
        m = build_map(seq, idx[rest], block, threads, depths=[depths[k] for k in rest])
        centres = m.database.poses[:, :3, 3]
        for k in held:
            c = colours[k] if colours else None
            r, _ = locate(m, depths[k], seq.intrinsics, block, colour=c)
            conf[k], T_est[k] = r.confidence, r.T_wc
            near = np.linalg.norm(centres - seq.poses[idx[k]][:3, 3], axis=1) < radius
            if impostors and not near.all():
                r, _ = locate(m, depths[k], seq.intrinsics, block, exclude=near, colour=c)
                conf_i[k], T_imp[k], has_imp[k] = r.confidence, r.T_wc, True
        log.info("threshold fold %d/%d: %d frames relocalised against %d", f + 1, folds, len(held), len(rest))
    t_err, r_err = _errors(T_est, seq.poses[idx])
    right = _within(t_err, r_err, block)
    right_i = _right(T_imp[has_imp], seq.poses[idx][has_imp], block)
    conf_i = conf_i[has_imp]
    by_precision = choose_threshold(conf, right, float(block["threshold_precision"]))
    by_fa = false_accept_floor(np.concatenate([conf[~right], conf_i[~right_i]]), float(block["threshold_false_accept"]))
    value = max(by_precision, by_fa)
    th = Threshold(value, conf, t_err, r_err, right, conf_i, right_i, by_precision, by_fa)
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


def _errors(T_est: np.ndarray, T_true: np.ndarray):
    from .evaluate import pose_errors

    return pose_errors(T_est, T_true)


def _within(t_err: np.ndarray, r_err: np.ndarray, block: dict) -> np.ndarray:
    """Right: within `threshold_translation` (m) and `threshold_rotation` (deg)."""
    return (t_err <= float(block["threshold_translation"])) & (r_err <= float(block["threshold_rotation"]))


def _right(T_est: np.ndarray, T_true: np.ndarray, block: dict) -> np.ndarray:
    """Whether each estimated pose is right against its given pose (an empty set gives an empty mask)."""
    return _within(*_errors(T_est, T_true), block) if len(T_est) else np.zeros(0, bool)
