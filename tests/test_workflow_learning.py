"""Depth-learning stages of the smoke run: frames, balanced shards, Siamese training and descriptors."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from conftest import ROOT

from synthloc import config as slconfig
from synthloc import shards, siamese
from synthloc.contracts import frames as frames_file
from synthloc.contracts import shards as shard_files
from synthloc.plan import Plan

pytestmark = pytest.mark.workflow


@pytest.fixture(scope="module")
def plan():
    return Plan(slconfig.load(ROOT / "config" / "smoke.yaml"))


def test_shards_are_balanced_and_respect_the_roles(smoke_results, plan):
    T = plan.config["siamese"]["positive_overlap"]
    summary = pd.read_csv(smoke_results / "shards" / "summary.csv")
    assert (summary["positives"] == summary["negatives"]).all() and (summary["pairs"] > 0).all()
    for split, role in (("train", "siamese_train"), ("val", "siamese_val")):
        df = shard_files.read_split(smoke_results / "shards" / "pairs" / split)
        assert set(df["trajectory"]) == {k.id for k in plan.sequences(role)}
        assert ((df["O"] > T) == (df["label"] == 1)).all()
        for tid, g in df.groupby("trajectory"):
            O = np.load(smoke_results / "overlap" / tid / "overlap.npy")
            np.testing.assert_array_equal(g["O"].to_numpy(), O[g["i"], g["j"]].astype(np.float32))
    assert (smoke_results / "shards" / "overlap_hist.png").read_bytes()[:4] == b"\x89PNG"
    # positives more than the evaluation's revisit gap apart; hard negatives below the evaluation's positive overlap
    gap = json.loads((smoke_results / "eval" / "revisit_gap.json").read_text())["gap_s"]
    low = plan.config["eval"]["positive_overlap"]
    for split in ("train", "val"):
        df = shard_files.read_split(smoke_results / "shards" / "pairs" / split)
        for tid, g in df.groupby("trajectory"):
            t, _ = shards.read_cameras(smoke_results / "render" / tid / "on")
            pos = g[g["label"] == 1]
            assert (np.abs(t[pos["j"]] - t[pos["i"]]) > gap).all()
        assert (df.loc[df["hard"] == 1, "O"] < low).all() and (split == "val" or df["hard"].sum() > 0)
    assert list(summary.loc[summary["trajectory"] == "all", "split"]) == ["train", "val"]


def test_frames_are_one_uint8_array_per_sequence(smoke_results, plan):
    size = plan.config["siamese"]["input_size"]
    for key in plan.sequences("siamese_train", "siamese_val") + plan.eval_sequences():
        for modality in ("hha", "rgb"):
            arr = np.load(smoke_results / "shards" / "frames" / key.id / f"{modality}.npy", mmap_mode="r")
            info = json.loads((smoke_results / "shards" / "frames" / key.id / f"{modality}.json").read_text())
            n = np.load(smoke_results / "overlap" / key.id / "overlap.npy", mmap_mode="r").shape[0]
            assert arr.dtype == np.uint8 and arr.shape == (n, size, size, 3) and info["frames"] == n
            if modality == "hha" and key.synthetic:
                assert info["gravity"].startswith("pose")
            assert arr[:, :, :, 0].max() > 0  # not blank


def test_siamese_nets_learn(smoke_run, smoke_results):
    for net, modality in (("depth", "hha"), ("rgb", "rgb")):
        d = smoke_results / "models" / "siamese" / net
        log = pd.read_csv(d / "train_log.csv")
        assert list(log.columns) == list(siamese.LOG_COLUMNS) and len(log) >= 3 and log["iteration"].iloc[0] == 0
        loss = log["train_loss"].dropna()
        assert loss.iloc[-1] < loss.iloc[0], log
        _, meta = siamese.load_model(d / "model.pt")
        assert meta["modality"] == modality and meta["input_size"] == 64
        assert meta["final"]["val_auc"] == pytest.approx(log["val_auc"].iloc[-1])
        assert (d / "loss.png").read_bytes()[:4] == b"\x89PNG"
        timing = json.loads((d / siamese.TIMING_FILE).read_text())  # the wall-clock times, out of model.pt
        assert timing["train_seconds"] > 0 and len(timing["log"]) == len(log) and "train_seconds" not in meta
        assert siamese.checkpoints(d / "ckpt"), "checkpoints are kept (not a declared output)"
        assert (smoke_run / "logs" / "train_siamese" / f"{net}.log").read_text().count("val ROC-AUC") >= 2
    # training must add to the seeded initialisation (init.pt, iteration 0's row), not merely beat chance. On the
    # smoke's one 30-frame training trajectory the validation ROC-AUC after 40 iterations goes either way with the
    # seed (measured 0.69 -> 0.60, 0.71 -> 0.83, 0.74 -> 0.81 for seeds 7-9; the paper's sampling too), so the gain
    # is asserted where it is robust: on the pairs the net trained on (untrained 0.66-0.72, trained >= 0.93)
    from synthloc.siamese.validation import pair_distances, roc_auc

    d = smoke_results / "models" / "siamese" / "depth"
    log = pd.read_csv(d / "train_log.csv")
    ids = [k.id for k in Plan(slconfig.load(ROOT / "config" / "smoke.yaml")).siamese_train()]
    pairs = shard_files.PairSet(
        smoke_results / "shards" / "pairs" / "train",
        frames_file.frames_paths(smoke_results / "shards" / "frames", ids, "hha"),
    )
    rows = np.arange(len(pairs))
    auc = {}
    for name in ("init.pt", "model.pt"):
        branch, meta = siamese.load_model(d / name)
        auc[name] = roc_auc(pair_distances(branch, pairs, rows, torch.device("cpu")), pairs.label)
    assert auc["model.pt"] >= auc["init.pt"] + 0.1, auc
    assert meta["untrained_val"]["val_auc"] == pytest.approx(log["val_auc"].iloc[0])  # reported beside the trained one
    assert log["val_auc"].iloc[-1] > 0.5, log["val_auc"].tolist()


def test_validation_table_has_intervals_and_reaches_the_report(smoke_run, smoke_results, plan):
    """validate_siamese's validation.csv: both nets' validation ROC-AUC with intervals, the paired gain, the same
    numbers the study instrument computes; the report's Siamese section prints them."""
    from synthloc import validate_siamese as study_val

    val_ids = [k.id for k in plan.siamese_val()]
    report = (smoke_results / "report.md").read_text()
    for net in ("depth", "rgb"):
        t = pd.read_csv(smoke_results / "models" / "siamese" / net / "validation.csv")
        assert list(t.columns) == list(study_val.VALIDATION_COLUMNS) and sorted(t["trajectory"].unique()) == val_ids
        assert sorted(t["state"]) == ["trained"] * len(val_ids) + ["untrained"] * len(val_ids)
        assert t["auc"].between(0, 1).all()
        tr = t[t["state"] == "trained"].iloc[0]
        if np.isfinite(tr["low"]):
            assert tr["low"] <= tr["auc"] <= tr["high"] and tr["tmu_low"] <= tr["trained_minus_untrained"]
            assert f"{tr['auc']:.3f} [{tr['low']:.3f}, {tr['high']:.3f}]" in report
        else:  # the smoke's 30-frame validation trajectory has fewer than eval.min_blocks blocks: no interval
            assert np.isnan(tr["tmu_low"]) and f"{tr['auc']:.3f} (no interval: too few blocks)" in report
    (v,) = study_val.validation_distances(smoke_run, "depth")  # the study's own recomputation: the same AUC
    d = pd.read_csv(smoke_results / "models" / "siamese" / "depth" / "validation.csv").set_index("state")
    from synthloc.siamese.validation import roc_auc

    assert roc_auc(v.distance["trained"], v.label) == pytest.approx(d.loc["trained", "auc"], abs=1e-9)
    assert "trained - untrained" in report


def test_descriptors_for_every_evaluated_sequence(smoke_run, smoke_results, plan):
    keys = plan.eval_sequences()
    assert keys
    for key in keys:
        d = smoke_results / "descriptors" / key.id
        frames = pd.read_csv(d / "frames.csv")
        n = np.load(smoke_results / "shards" / "frames" / key.id / "hha.npy", mmap_mode="r").shape[0]
        assert len(frames) == n and frames["index"].tolist() == list(range(n))
        for m in ("depth", "intensity", "thumbnail"):
            x = np.load(d / f"{m}.npy")
            assert x.dtype == np.float32 and x.shape[0] == n and np.isfinite(x).all()
        assert np.allclose(np.linalg.norm(np.load(d / "depth.npy"), axis=1), 1, atol=1e-4)
        assert np.load(d / "thumbnail.npy").shape[1] == 32 * 24
        imagenet = np.load(d / "intensity_imagenet.npy")  # smoke.yaml: descriptors.imagenet: true
        assert imagenet.shape == (n, 1280) and np.allclose(np.linalg.norm(imagenet, axis=1), 1, atol=1e-4)
        meta = yaml.safe_load((d / "meta.yaml").read_text())
        assert meta["methods"]["intensity_imagenet"]["network"] == "EfficientNet-Lite0 (ImageNet)"
        assert meta["intensity_network"] == "Siamese RGB (synthetic)"
        assert meta["layer"] == "fc6" and meta["l2_normalise"] is True and meta["departures"]
        log = (smoke_run / "logs" / "extract_descriptors" / f"{key.id}.log").read_text()
        assert "intensity network: Siamese RGB (synthetic)" in log


def test_descriptors_follow_the_model(smoke_results, plan):
    """depth.npy is fc6 of the trained depth net on the HHA frames (L2-normalised)."""
    key = plan.eval_sequences()[0]
    branch, _ = siamese.load_model(smoke_results / "models" / "siamese" / "depth" / "model.pt")
    frames = np.load(smoke_results / "shards" / "frames" / key.id / "hha.npy")[:4]
    with torch.no_grad():
        f = branch.features(siamese.normalise(torch.from_numpy(frames)), "fc6").numpy()
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    np.testing.assert_allclose(np.load(smoke_results / "descriptors" / key.id / "depth.npy")[:4], f, atol=1e-5)
