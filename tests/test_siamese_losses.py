"""Ranking losses (synthloc.siamese.losses): the batch's known labels, planted hardest / semi-hard negatives,
zero loss beyond the margin, and a tiny net that learns a planted separable problem with each loss."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch
from helpers.siamese import train_tiny

from synthloc import siamese
from synthloc.siamese.losses import NEGATIVE, POSITIVE, UNKNOWN, BatchLabels
from synthloc.siamese.validation import roc_auc


def _pairs():
    """A duck-typed PairSet: trajectories a/t00, a/t01 (one room), b/t00 (another room)."""
    return SimpleNamespace(
        trajectories=["a/t00", "a/t01", "b/t00"],
        traj_index=np.array([0, 0, 1, 2, 0], np.int32),
        i=np.array([0, 3, 0, 5, 1], np.int64),
        j=np.array([1, 2, 4, 6, 3], np.int64),  # row 1 is stored as (3, 2): the lookup is orientation-free
        label=np.array([1, 0, 1, 0, 0], np.float32),
    )


def test_batch_labels_use_only_known_pairs():
    bl = BatchLabels(_pairs(), cross_room=True)
    m = bl.matrix(np.array([0, 2, 3]))  # images: [a0:0, a1:0, b0:5, a0:1, a1:4, b0:6]
    assert m.shape == (6, 6) and (np.diag(m) == UNKNOWN).all()
    assert m[0, 3] == m[3, 0] == POSITIVE  # the batch's own pair (row 0)
    assert m[1, 4] == POSITIVE and m[2, 5] == NEGATIVE  # rows 2 and 3
    assert m[0, 1] == UNKNOWN and m[3, 4] == UNKNOWN  # same room, other trajectory: unknown
    assert (m[[0, 1, 3, 4]][:, [2, 5]] == NEGATIVE).all()  # room a against room b
    off = BatchLabels(_pairs(), cross_room=False).matrix(np.array([0, 2, 3]))
    assert off[0, 2] == UNKNOWN and off[0, 3] == POSITIVE
    # a pair of the table that is not a batch row: frames 1 and 3 of a/t00 (row 4) meet through rows 0 and 1
    m2 = bl.matrix(np.array([0, 1]))  # images: [a0:0, a0:3, a0:1, a0:2]
    assert m2[2, 1] == m2[1, 2] == NEGATIVE  # row 4, (1, 3)
    assert m2[1, 3] == NEGATIVE  # row 1, stored as (3, 2)
    assert m2[0, 1] == UNKNOWN  # (0, 3) is in no row


def _labels(n, pos, neg):
    lab = torch.full((n, n), UNKNOWN, dtype=torch.int8)
    for a, b in pos:
        lab[a, b] = lab[b, a] = POSITIVE
    for a, b in neg:
        lab[a, b] = lab[b, a] = NEGATIVE
    return lab


def test_mined_negatives_are_the_planted_hardest_and_semihard():
    # distances from anchor 0: positive 1 at 0.5; labelled negatives 2 (0.3), 3 (0.7), 4 (1.5); 5 (0.1) unknown
    d0 = torch.tensor([0.0, 0.5, 0.3, 0.7, 1.5, 0.1])
    d = torch.full((6, 6), 2.0)
    d[0], d[:, 0] = d0, d0
    lab = _labels(6, [(0, 1)], [(0, 2), (0, 3), (0, 4)])
    a, p, n = siamese.mine_triplets(d, lab, "hardest")
    row = (a == 0).nonzero().item()
    assert (a[row], p[row], n[row]) == (0, 1, 2)  # closest labelled negative, not the closer unknown 5
    a, p, n = siamese.mine_triplets(d, lab, "semihard")
    assert n[(a == 0).nonzero().item()] == 3  # closest negative beyond the positive (0.7 > 0.5)
    # positive 1 -> 0 as anchor: its only negative would be none (1 has no labelled negatives): left out
    assert 1 not in a.tolist()
    # no negative beyond the positive: semi-hard falls back to the farthest
    lab2 = _labels(6, [(0, 4)], [(0, 2), (0, 3)])
    a, p, n = siamese.mine_triplets(d, lab2, "semihard")
    assert n[(a == 0).nonzero().item()] == 3


def _two_clusters(gap):
    """Unit embeddings: images 0, 1 (place A) at angle 0 and 0.1; images 2, 3 (place B) at angle `gap`."""
    ang = torch.tensor([0.0, 0.1, gap, gap + 0.1])
    e = torch.stack([torch.cos(ang), torch.sin(ang)], 1).requires_grad_(True)
    lab = _labels(4, [(0, 1), (2, 3)], [(0, 2), (0, 3), (1, 2), (1, 3)])
    return e, lab


def test_losses_are_zero_beyond_the_margin_and_positive_within_it():
    e, lab = _two_clusters(np.pi / 2)  # d(A, B) >= sqrt(2 - 2 cos 1.47) ~ 1.35, d(pos) = 0.1
    assert siamese.triplet_loss(e, lab, margin=0.2).item() == 0.0
    assert siamese.multi_similarity_loss(e, lab, eps=0.1).item() == 0.0
    e, lab = _two_clusters(0.15)  # negatives as close as the positives
    t = siamese.triplet_loss(e, lab, margin=0.2, mining="hardest")
    ms = siamese.multi_similarity_loss(e, lab, eps=0.1)
    assert t.item() > 0 and ms.item() > 0
    t.backward()
    assert torch.isfinite(e.grad).all() and e.grad.abs().sum() > 0
    # no known label: loss 0 with a gradient path (no NaN)
    none = torch.full((4, 4), UNKNOWN, dtype=torch.int8)
    assert siamese.triplet_loss(e, none).item() == 0.0 and siamese.multi_similarity_loss(e, none).item() == 0.0


def test_multi_similarity_value_on_one_hand_computed_anchor():
    # 3 images on the unit circle; anchor 0's positive 1 (S = cos 0.5), negative 2 (S = cos 0.6): both mined
    ang = torch.tensor([0.0, 0.5, 0.6])
    e = torch.stack([torch.cos(ang), torch.sin(ang)], 1)
    lab = _labels(3, [(0, 1)], [(0, 2)])
    lab[1, 0] = lab[2, 0] = UNKNOWN  # one anchor only
    a, b, lam = 2.0, 50.0, 0.5
    sp, sn = np.cos(0.5), np.cos(0.6)
    want = np.log1p(np.exp(-a * (sp - lam))) / a + np.log1p(np.exp(b * (sn - lam))) / b
    got = siamese.multi_similarity_loss(e, lab, a, b, lam, 0.1).item()
    assert got == pytest.approx(want, rel=1e-5)


def _planted(per, seed, n_places=10, dim=16):
    """Images of `n_places` places: a weak place code in 4 dims (the same codes for every seed) under strong
    nuisance noise (sigma 2) in the other dims; `seed` draws the images' noise."""
    codes = np.random.default_rng(1).normal(0, 1.0, (n_places, 4))
    r = np.random.default_rng(seed)
    place = np.repeat(np.arange(n_places), per)
    x = np.concatenate([codes[place] + r.normal(0, 0.15, (len(place), 4)), r.normal(0, 2.0, (len(place), dim - 4))], 1)
    return torch.tensor(x, dtype=torch.float32), place


@pytest.fixture
def one_thread():
    """Tiny matrices: one torch thread is faster than several on a shared machine."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _auc(net, x, place, metric):
    with torch.no_grad():
        e = net(x).numpy()
    if metric == "cosine":
        e = e / np.linalg.norm(e, axis=1, keepdims=True)
    a, b = np.triu_indices(len(x), 1)
    return roc_auc(np.linalg.norm(e[a] - e[b], axis=1), place[a] == place[b])


def _balanced_pairs(place, n, r):
    """n pairs of distinct images, half of one place (positive), half of two places (negative)."""
    ia, ib = [], []
    while len(ia) < n:
        a, b = r.integers(len(place), size=2)
        if a != b and (place[a] == place[b]) == (len(ia) < n // 2):
            ia.append(a)
            ib.append(b)
    ia, ib = np.array(ia), np.array(ib)
    return ia, ib, (place[ia] == place[ib]).astype(np.float32)


@pytest.mark.parametrize("loss", ["contrastive", "triplet", "multi_similarity"])
def test_a_tiny_net_learns_planted_places_with_each_loss(loss, one_thread):
    torch.manual_seed(0)
    x, place = _planted(20, seed=1)
    xv, pv = _planted(8, seed=5)  # the same places, fresh noise: held-out images
    net = torch.nn.Sequential(torch.nn.Linear(16, 32), torch.nn.ReLU(), torch.nn.Linear(32, 8))
    metric = siamese.embedding_metric(loss)
    before = _auc(net, xv, pv, metric)
    cfg = siamese.Settings.from_config({"loss": loss}) if loss != "contrastive" else None
    opt = torch.optim.Adam(net.parameters(), lr=0.01)
    r = np.random.default_rng(2)
    for _ in range(150):
        ia, ib, y = _balanced_pairs(place, 16, r)
        e1, e2 = net(x[ia]), net(x[ib])
        if loss == "contrastive":
            loss_v = siamese.contrastive_loss(e1, e2, torch.tensor(y, dtype=torch.float32), 1.0)
        else:  # every image pair of the batch labelled by place, 30% of them hidden (never used)
            p = place[np.concatenate([ia, ib])]
            lab = torch.tensor(np.where(p[:, None] == p[None, :], POSITIVE, NEGATIVE), dtype=torch.int8)
            lab[torch.tensor(r.random(lab.shape) < 0.3)] = UNKNOWN
            lab.fill_diagonal_(UNKNOWN)
            loss_v = siamese.ranking_loss(cfg, e1, e2, lab)
        opt.zero_grad()
        loss_v.backward()
        opt.step()
    after = _auc(net, xv, pv, metric)
    assert before < 0.75, before  # the nuisance dims hide the places from the untrained net
    assert after > 0.9, (before, after)


# -- the trainer with each loss and backbone ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def pano(tmp_path_factory):
    from helpers.shards import panorama_shards

    return panorama_shards(tmp_path_factory.mktemp("pano"), n_train=3, n=40, size=48)


def _sets(pano):
    from synthloc.contracts.shards import PairSet

    return PairSet(pano["train_dir"], pano["frames"], 48), PairSet(pano["val_dir"], pano["frames"], 48)


def _state(path):
    return torch.load(path, map_location="cpu", weights_only=True)["state_dict"]


@pytest.mark.parametrize("loss", ["triplet", "multi_similarity"])
def test_training_with_a_ranking_loss_resumes_exactly(pano, tmp_path, loss):
    cfg = {"loss": loss, "dropout": 0.0}
    final = train_tiny(pano, tmp_path / "full", cfg)[0]
    branch, meta = siamese.load_model(tmp_path / "full" / "model.pt")
    assert meta["loss"] == loss and meta["metric"] == "cosine" and np.isfinite(final["val_auc"])
    log = pd.read_csv(tmp_path / "full" / "train_log.csv")
    assert (log["train_loss"].iloc[1:] > 0).all(), "the mined triplets / pairs must give a loss to train on"
    assert train_tiny(pano, tmp_path / "part", cfg, stop_after=5)[0] is None
    train_tiny(pano, tmp_path / "part", cfg)  # resumes at iteration 3: the labels of a batch depend on t only
    a, b = _state(tmp_path / "full" / "model.pt"), _state(tmp_path / "part" / "model.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    # another loss is another configuration: the checkpoints of this one are not resumed
    fp = {
        n: siamese.Trainer(
            "depth", siamese.Settings.from_config(dict(cfg, loss=n)), *_sets(pano), tmp_path / "x", 11, "cpu"
        ).fingerprint
        for n in ("contrastive", loss)
    }
    assert fp["contrastive"] != fp[loss]


def test_efficientnet_branch_trains_loads_and_keeps_imagenet_weights_in_init(pano, tmp_path):
    from synthloc.nets.efficientnet import load_efficientnet_lite0
    from synthloc.siamese.effnet_branch import EfficientNetBranch

    cfg = {"backbone": "efficientnet_lite0", "init": "imagenet", "iterations": 2, "batch_size": 4, "val_every": 2}
    train_tiny(pano, tmp_path / "e", cfg)
    branch, meta = siamese.load_model(tmp_path / "e" / "model.pt")
    init, init_meta = siamese.load_model(tmp_path / "e" / "init.pt")
    assert isinstance(branch, EfficientNetBranch) and meta["arch_args"]["backbone"] == "efficientnet_lite0"
    assert meta["init"] == "imagenet" and init_meta["untrained"] is True
    ref = load_efficientnet_lite0()[0].state_dict()
    got = init.backbone.state_dict()
    assert all(torch.equal(got[k], ref[k]) for k in got)  # the untrained baseline: ImageNet's weights
    trained = branch.backbone.state_dict()
    assert not torch.equal(trained["_conv_stem.weight"], ref["_conv_stem.weight"])  # fine-tuning moved them
    x = siamese.normalise(torch.zeros(2, 48, 48, 3, dtype=torch.uint8) + 128)
    assert branch(x).shape == (2, 16) and branch.features(x, "fc6").shape == (2, 1280)
    # the descriptor stage's path: the layer it names (AlexNet's fc6) is the pooled 1280-d features
    from synthloc.descriptors import siamese_features

    frames = np.random.default_rng(0).integers(0, 256, (3, 48, 48, 3), dtype=np.uint8)
    f = siamese_features(branch, frames, "fc6", torch.device("cpu"), batch=2)
    assert f.shape == (3, 1280) and f.dtype == np.float32 and np.isfinite(f).all()
    # (x - 128) / 64 becomes ImageNet's (x / 255 - mean) / std inside the branch
    u8 = torch.tensor([0.0, 128.0, 255.0]).view(1, 3, 1, 1)
    want = (u8 / 255 - torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)) / torch.tensor([0.229, 0.224, 0.225]).view(
        1, 3, 1, 1
    )
    assert torch.allclose(branch.imagenet_input((u8 - 128) / 64), want, atol=1e-6)


def test_imagenet_init_needs_the_efficientnet_backbone():
    from synthloc import config as slconfig

    with pytest.raises(Exception, match=r"siamese\.init: imagenet needs siamese\.backbone"):
        siamese.Settings.from_config({"init": "imagenet"})
    cfg = slconfig.load("config/config.yaml")
    cfg["siamese"]["init"] = "imagenet"
    with pytest.raises(Exception, match=r"siamese\.init"):
        slconfig.validate(cfg)
    cfg["siamese"]["backbone"] = "efficientnet_lite0"
    slconfig.validate(cfg)
