"""Ranking losses with negatives mined in embedding space, within the batch, over labels that are known.

A batch is `batch_size` pair rows drawn from all training trajectories (`data.IterationBatches`), so it holds
2B images, each a (trajectory, frame). Beside its own B labelled pairs, which other image pairs have a known
label? `BatchLabels` answers without new inputs:

- two images of one trajectory whose pair (i, j) is in the split's pair table (the shards' labelled, balanced
  sample) carry that row's label (a vectorised sorted-key lookup; the batch's own pairs are among them);
- two images of different rooms (trajectory ids `scene/tNN` with different scenes) are negatives: they share no
  surface, so their 3D overlap is 0 (`siamese.cross_room_negatives`; real sequences `dataset/name` count the
  dataset as the room, so two sequences of one dataset stay unknown);
- every other pair (same trajectory but not in the table, e.g. the left-out overlap band; other trajectories of
  the same room; an image with itself) is unknown and never used.

The result is a 2B x 2B matrix: 1 positive, 0 negative, -1 unknown. The losses read only its known entries:

- `triplet_loss`: for every known positive (anchor a, positive p), the negative n among a's known negatives,
  either the hardest (closest to a) or FaceNet's semi-hard one (the closest farther than p, else the farthest),
  and the hinge max(0, d(a, p) - d(a, n) + margin) averaged over the triplets;
- `multi_similarity_loss` (Wang et al. 2019): on the cosine similarity S of the batch, each anchor keeps the
  negatives with S + eps above its least similar positive and the positives with S - eps below its most similar
  negative, and pays 1/alpha log(1 + sum exp(-alpha (S_p - lambda))) + 1/beta log(1 + sum exp(beta (S_n - lambda)));
  the mean over anchors with at least one known positive and one known negative.

Both work on L2-normalised embeddings (distance = sqrt(2 - 2 cos)), as the descriptor stage compares features
(`model.embedding_metric`); both are exactly 0 when every anchor's positives are closer than its negatives by
more than the margin (triplet) or epsilon (multi-similarity). torch is imported inside the functions.
"""

from __future__ import annotations

import numpy as np

from ..contracts.shards import PairSet

UNKNOWN, NEGATIVE, POSITIVE = -1, 0, 1
_FRAME_BITS = 21  # frame indices below 2 million


def room_of(trajectory: str) -> str:
    """The room of a trajectory id: the scene of `scene/tNN` (a real sequence's dataset)."""
    return trajectory.split("/", 1)[0]


class BatchLabels:
    """The known labels between all images of a batch of pair rows (see the module docstring)."""

    def __init__(self, pairs: PairSet, cross_room: bool = True):
        self.pairs, self.cross_room = pairs, bool(cross_room)
        lo, hi = np.minimum(pairs.i, pairs.j), np.maximum(pairs.i, pairs.j)
        keys = self._key(pairs.traj_index.astype(np.int64), lo, hi)
        order = np.argsort(keys, kind="stable")
        self.keys, self.values = keys[order], (pairs.label[order] > 0.5).astype(np.int8)
        rooms = [room_of(t) for t in pairs.trajectories]
        self.room = np.unique(rooms, return_inverse=True)[1].astype(np.int64)

    @staticmethod
    def _key(traj, lo, hi):
        return (np.asarray(traj, np.int64) << (2 * _FRAME_BITS)) | (np.asarray(lo, np.int64) << _FRAME_BITS) | hi

    def images(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(trajectory index, frame index) of the batch's 2B images: the first images of the rows, then the
        second ones (the order of `model.pair_forward`'s embeddings)."""
        rows = np.asarray(rows, np.int64)
        t = self.pairs.traj_index[rows].astype(np.int64)
        return np.concatenate([t, t]), np.concatenate([self.pairs.i[rows], self.pairs.j[rows]])

    def matrix(self, rows: np.ndarray) -> np.ndarray:
        """The 2B x 2B int8 label matrix of the batch of `rows`: 1 positive, 0 negative, -1 unknown."""
        t, f = self.images(rows)
        out = np.full((len(t), len(t)), UNKNOWN, np.int8)
        same_traj = t[:, None] == t[None, :]
        a, b = np.nonzero(same_traj & (f[:, None] != f[None, :]))
        keys = self._key(t[a], np.minimum(f[a], f[b]), np.maximum(f[a], f[b]))
        pos = np.clip(np.searchsorted(self.keys, keys), 0, max(len(self.keys) - 1, 0))
        hit = self.keys[pos] == keys if len(self.keys) else np.zeros(len(keys), bool)
        out[a[hit], b[hit]] = self.values[pos[hit]]
        if self.cross_room:
            r = self.room[t]
            out[r[:, None] != r[None, :]] = NEGATIVE
        return out


def _unit(e):
    import torch

    return torch.nn.functional.normalize(e.float(), dim=1, eps=1e-12)


def unit_distances(e):
    """Pairwise distances sqrt(2 - 2 cos) of the L2-normalised rows of e (M x M)."""
    import torch

    u = _unit(e)
    return torch.sqrt(torch.clamp(2.0 - 2.0 * (u @ u.T), min=1e-12))


def mine_triplets(d, labels, mining: str = "semihard"):
    """(anchor, positive, negative) index tensors: every known positive (a, p) with its mined negative among a's
    known negatives (`mining`: "hardest" = closest, "semihard" = closest farther than p, else the farthest);
    anchors without a known negative are left out. d: M x M distances; labels: M x M int8 tensor."""
    import torch

    a, p = torch.nonzero(labels == POSITIVE, as_tuple=True)
    neg = labels[a] == NEGATIVE  # T x M
    keep = neg.any(dim=1)
    a, p, neg = a[keep], p[keep], neg[keep]
    da = d[a].detach()  # the choice is not differentiated; the loss is, through d
    inf = torch.tensor(float("inf"), device=d.device, dtype=da.dtype)
    hardest = torch.where(neg, da, inf).argmin(dim=1)
    if mining == "hardest":
        return a, p, hardest
    if mining != "semihard":
        raise ValueError(f"unknown triplet mining {mining!r} (expected semihard or hardest)")
    beyond = neg & (da > d[a, p].detach()[:, None])
    semi = torch.where(beyond, da, inf).argmin(dim=1)
    farthest = torch.where(neg, da, -inf).argmax(dim=1)
    return a, p, torch.where(beyond.any(dim=1), semi, farthest)


def triplet_loss(e, labels, margin: float = 0.2, mining: str = "semihard"):
    """Mean hinge max(0, d(a, p) - d(a, n) + margin) over the mined triplets of the batch (0 when none)."""
    d = unit_distances(e)
    a, p, n = mine_triplets(d, labels, mining)
    if len(a) == 0:
        return d.sum() * 0.0
    import torch

    return torch.clamp(d[a, p] - d[a, n] + float(margin), min=0).mean()


def multi_similarity_loss(e, labels, alpha: float = 2.0, beta: float = 50.0, lam: float = 0.5, eps: float = 0.1):
    """Wang et al.'s multi-similarity loss with its pair mining, on the known labels only (module docstring)."""
    import torch

    u = _unit(e)
    s = u @ u.T
    pos, neg = labels == POSITIVE, labels == NEGATIVE
    anchors = pos.any(dim=1) & neg.any(dim=1)
    if not bool(anchors.any()):
        return s.sum() * 0.0
    s, pos, neg = s[anchors], pos[anchors], neg[anchors]
    big = torch.tensor(float("inf"), device=s.device, dtype=s.dtype)
    sd = s.detach()
    min_pos = torch.where(pos, sd, big).min(dim=1, keepdim=True).values
    max_neg = torch.where(neg, sd, -big).max(dim=1, keepdim=True).values
    neg_kept = neg & (sd + eps > min_pos)
    pos_kept = pos & (sd - eps < max_neg)
    zero = torch.zeros_like(s[:, :1])
    lp = torch.logsumexp(torch.cat([zero, torch.where(pos_kept, -alpha * (s - lam), -big)], dim=1), dim=1) / alpha
    ln = torch.logsumexp(torch.cat([zero, torch.where(neg_kept, beta * (s - lam), -big)], dim=1), dim=1) / beta
    return (lp + ln).mean()


def ranking_loss(cfg, e1, e2, labels):
    """The configured ranking loss (`siamese.loss` triplet or multi_similarity) of a batch's embeddings: the
    first images' then the second images' (`pair_forward`), `labels` their 2B x 2B known-label matrix."""
    import torch

    e = torch.cat([e1, e2], dim=0).float()
    if cfg.loss == "triplet":
        return triplet_loss(e, labels, float(cfg.triplet_margin), cfg.triplet_mining)
    if cfg.loss == "multi_similarity":
        return multi_similarity_loss(
            e, labels, float(cfg.ms_alpha), float(cfg.ms_beta), float(cfg.ms_lambda), float(cfg.ms_epsilon)
        )
    raise ValueError(f"siamese.loss {cfg.loss!r} is not a ranking loss")
