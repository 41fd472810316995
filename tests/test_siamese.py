"""Siamese training (synthloc.siamese): loss, metrics, sampling, a short learning run, resume and checkpoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from helpers.shards import panorama_shards
from helpers.siamese import TINY, train_tiny

from synthloc import siamese
from synthloc.utils import SynthlocError


@pytest.fixture(scope="module")
def pano(tmp_path_factory):
    return panorama_shards(tmp_path_factory.mktemp("pano"), n_train=3, n=40, size=48)


def _state(path):
    return torch.load(path, map_location="cpu", weights_only=False)["state_dict"]


# -- loss and metrics -----------------------------------------------------------------------------------------
def test_contrastive_loss_on_hand_computed_pairs():
    e1 = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    e2 = torch.tensor([[3.0, 4.0], [0.3, 0.4], [3.0, 4.0], [1.0, 1.0]])
    y = torch.tensor([1.0, 0.0, 0.0, 0.0])
    # d = 5, 0.5, 5, 0: positive 5^2 = 25; negatives max(0, 1 - d)^2 = 0.25, 0, 1 -> (25 + 0.25 + 0 + 1) / (2 * 4)
    loss = siamese.contrastive_loss(e1, e2, y, margin=1.0)
    assert loss.item() == pytest.approx(26.25 / 8, rel=1e-6)
    assert siamese.contrastive_loss(e1, e2, y, margin=2.0).item() == pytest.approx((25 + 2.25 + 0 + 4) / 8, rel=1e-6)
    # identical embeddings of a negative pair: finite gradient
    a = torch.zeros(1, 3, requires_grad=True)
    siamese.contrastive_loss(a, torch.zeros(1, 3), torch.tensor([0.0])).backward()
    assert torch.isfinite(a.grad).all()
    d = np.array([5.0, 0.5, 5.0, 0.0])
    assert siamese.contrastive_loss_from_distances(d, y.numpy(), 1.0) == pytest.approx(26.25 / 8)


def test_threshold_and_auc():
    from sklearn.metrics import roc_auc_score

    r = np.random.default_rng(0)
    y = r.integers(0, 2, 300)
    d = r.normal(1.0 - 0.5 * y, 0.4)
    assert siamese.roc_auc(d, y) == pytest.approx(roc_auc_score(y, -d))
    thr = siamese.best_threshold(d, y)
    best = max(((d <= t) == (y == 1)).mean() for t in np.unique(d))
    assert ((d <= thr) == (y == 1)).mean() == pytest.approx(best)
    assert siamese.best_threshold(np.array([0.1, 0.2, 0.9, 1.0]), np.array([1, 1, 0, 0])) == pytest.approx(0.55)


def test_iteration_batches_depend_only_on_the_iteration():
    full = [b.copy() for b in siamese.IterationBatches(50, 16, 3, 0, 10)]
    tail = [b.copy() for b in siamese.IterationBatches(50, 16, 3, 6, 10)]
    assert all(np.array_equal(a, b) for a, b in zip(full[6:], tail))
    first_epoch = np.concatenate(full)[:50]
    assert sorted(first_epoch.tolist()) == list(range(50))  # every pair once per epoch
    assert not np.array_equal(full[0], next(iter(siamese.IterationBatches(50, 16, 4, 0, 1))))


def test_net_config_gives_the_rgb_net_its_own_iterations():
    cfg = dict(TINY, iterations=100, rgb_iterations=40)
    assert siamese.net_config(cfg, "depth")["iterations"] == 100
    assert siamese.net_config(cfg, "rgb")["iterations"] == 40
    assert siamese.net_config(dict(cfg, rgb_iterations=None), "rgb")["iterations"] == 100


def test_siamese_seed_overrides_the_top_level_seed_for_the_nets_alone():
    """`siamese.seed` (a seed-to-seed study) trains the nets from another seed; null keeps the top-level one, and
    the key stays out of the net's params so that a null seed leaves every earlier run's params unchanged."""
    assert siamese.siamese_seed({"seed": 2016, "siamese": {"seed": None}}) == 2016
    assert siamese.siamese_seed({"seed": 2016, "siamese": {}}) == 2016
    assert siamese.siamese_seed({"seed": 2016, "siamese": {"seed": 7}}) == 7
    assert "seed" not in siamese.net_config({"iterations": 10, "seed": 7}, "depth")


def test_normalise_layout_and_scale():
    x = torch.full((2, 4, 4, 3), 192, dtype=torch.uint8)
    x[..., 1] = 0
    y = siamese.normalise(x)
    assert y.shape == (2, 3, 4, 4) and y.is_contiguous()
    assert torch.all(y[:, 0] == 1.0) and torch.all(y[:, 1] == -2.0)


# -- training ------------------------------------------------------------------------------------------------
def test_short_training_run_learns_and_writes_outputs(pano, tmp_path):
    final, out = train_tiny(
        pano, tmp_path / "run", {"iterations": 24, "val_every": 8, "checkpoint_every": 8, "warmup": 5}
    )
    log = pd.read_csv(out / "train_log.csv")
    assert list(log.columns) == list(siamese.LOG_COLUMNS)
    assert log["iteration"].tolist() == [0, 8, 16, 24]  # row 0: the untrained net
    assert np.isnan(log["train_loss"].iloc[0])
    assert log["train_loss"].iloc[-1] < log["train_loss"].iloc[1]
    assert log["val_auc"].iloc[-1] > 0.6, log
    assert final["val_auc"] == pytest.approx(log["val_auc"].iloc[-1])
    assert (out / "loss.png").read_bytes()[:4] == b"\x89PNG"
    branch, meta = siamese.load_model(out / "model.pt")
    assert meta["modality"] == "hha" and meta["input_size"] == 48 and meta["iterations"] == 24
    assert meta["arch_args"]["width"] == 0.125 and meta["final"]["val_auc"] == final["val_auc"]
    # the untrained net's validation beside the trained one: row 0 of the log, init.pt's own `final`
    assert meta["untrained_val"]["iteration"] == 0 and meta["untrained_val"]["val_auc"] == pytest.approx(
        log["val_auc"].iloc[0]
    )
    _, init_meta = siamese.load_model(out / "init.pt")
    assert init_meta["untrained"] is True and init_meta["final"]["val_auc"] == meta["untrained_val"]["val_auc"]
    assert not branch.training
    ck = siamese.checkpoints(out / "ckpt")
    assert [it for it, _ in ck] == [16, 24]  # keep_checkpoints = 2


def test_resume_after_kill_equals_uninterrupted(pano, tmp_path):
    _, full = train_tiny(pano, tmp_path / "full")
    # "kill" after 5 iterations: the newest checkpoint is iteration 3, iterations 4-5 are lost
    res, part = train_tiny(pano, tmp_path / "part", stop_after=5)
    assert res is None and not (part / "model.pt").exists()
    assert [it for it, _ in siamese.checkpoints(part / "ckpt")] == [3]
    # rerun (with a DataLoader worker this time: the batches do not depend on it)
    train_tiny(pano, part, workers=1)
    a, b = _state(full / "model.pt"), _state(part / "model.pt")
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    la, lb = pd.read_csv(full / "train_log.csv"), pd.read_csv(part / "train_log.csv")
    cols = ["iteration", "train_loss", "val_loss", "val_accuracy", "val_auc"]
    pd.testing.assert_frame_equal(la[cols], lb[cols])


def test_timings_of_an_older_checkpoint_move_out_of_the_log_rows():
    rows = [{"iteration": 0, "val_auc": 0.5, "elapsed_s": 0.0, "images_per_s": float("nan")}]
    rows.append({"iteration": 4, "val_auc": 0.7, "elapsed_s": 2.5, "images_per_s": 80.0})
    s = siamese.TrainState(iteration=4, rows=rows)
    s.split_timings()
    assert s.rows == [{"iteration": 0, "val_auc": 0.5}, {"iteration": 4, "val_auc": 0.7}]
    assert s.timing == [
        {"iteration": 0, "elapsed_s": 0.0, "images_per_s": None},
        {"iteration": 4, "elapsed_s": 2.5, "images_per_s": 80.0},
    ]


def test_corrupt_checkpoint_is_refused_with_a_clear_error(pano, tmp_path):
    train_tiny(pano, tmp_path / "r", stop_after=3)
    ((it, path),) = siamese.checkpoints(tmp_path / "r" / "ckpt")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(SynthlocError, match=rf"{path}: checkpoint is corrupt"):
        train_tiny(pano, tmp_path / "r")
    path.write_bytes(bytes(raw[: len(raw) // 3]))  # truncated
    with pytest.raises(SynthlocError, match="corrupt"):
        siamese.load_checkpoint(path)
    path.write_bytes(b"garbage")
    with pytest.raises(SynthlocError, match="not a synthloc checkpoint"):
        siamese.load_checkpoint(path)


def test_checkpoints_of_another_configuration_are_discarded(pano, tmp_path):
    train_tiny(pano, tmp_path / "r", stop_after=3)
    # same iteration count, another rate: resuming would train nothing more; discarding retrains 3 iterations
    new = {"lr": 0.005, "warmup": 0, "lr_steps": [], "iterations": 3}
    train_tiny(pano, tmp_path / "r", new)
    assert [it for it, _ in siamese.checkpoints(tmp_path / "r" / "ckpt")] == [3]
    log = pd.read_csv(tmp_path / "r" / "train_log.csv")
    assert log["iteration"].tolist() == [0, 3] and log["lr"].iloc[-1] == pytest.approx(0.005)


def test_checkpoints_of_other_frames_are_discarded(pano, tmp_path):
    """Same pairs and settings, other frame bytes (e.g. renders with the depth noise switched off): the finished
    run's checkpoint belongs to the old frames, so training starts over instead of resuming at the end."""
    train_tiny(pano, tmp_path / "r", {"iterations": 3})
    first = torch.load(tmp_path / "r" / "model.pt", weights_only=False)["state_dict"]
    frames = {}
    for t, p in pano["frames"].items():
        q = tmp_path / "other" / Path(p).name
        q.parent.mkdir(exist_ok=True)
        np.save(q, 255 - np.load(p))
        frames[t] = q
    train_tiny(dict(pano, frames=frames), tmp_path / "r", {"iterations": 3})
    second = torch.load(tmp_path / "r" / "model.pt", weights_only=False)["state_dict"]
    assert any(not torch.equal(first[k], second[k]) for k in first), "resumed a net trained on other frames"
    assert pd.read_csv(tmp_path / "r" / "train_log.csv")["iteration"].tolist() == [0, 3]


def test_divergence_is_reported_with_the_config_key(pano, tmp_path):
    with pytest.raises(SynthlocError, match="siamese.lr"):
        train_tiny(pano, tmp_path / "r", {"lr": 1e4, "warmup": 0, "iterations": 6, "augment": False})


def test_load_model_errors(tmp_path):
    with pytest.raises(SynthlocError, match="not found"):
        siamese.load_model(tmp_path / "none.pt")
    torch.save({"state_dict": {}}, tmp_path / "x.pt")
    with pytest.raises(SynthlocError, match="not a synthloc Siamese model"):
        siamese.load_model(tmp_path / "x.pt")
