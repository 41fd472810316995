"""A rerun of the learning stages with the same seed writes byte-identical artefacts on the CPU.

Wall-clock timings live in side files (`timing.json`, `train_timing.json`, `timing.csv`) beside the artefacts, so
that model.pt (and its meta), train_log.csv, metrics.json, table2.csv and the predictions compare equal byte for
byte, and so do the descriptors' meta.yaml, which records the model files' SHA-256.
"""

from __future__ import annotations

import filecmp
import json

import pandas as pd
import pytest
from helpers import posenet as tiny_posenet
from helpers.shards import panorama_shards
from helpers.siamese import train_tiny

from synthloc import posenet

room = tiny_posenet.room  # the PoseNet tests' box-room fixture, with their one-thread setting
one_thread = tiny_posenet.one_thread


@pytest.fixture(scope="module")
def pano(tmp_path_factory):
    return panorama_shards(tmp_path_factory.mktemp("pano"), n_train=3, n=40, size=48)


def same(a, b) -> bool:
    return filecmp.cmp(a, b, shallow=False)


def test_siamese_rerun_is_byte_identical_and_timings_are_beside_it(pano, tmp_path):
    _, a = train_tiny(pano, tmp_path / "a")
    _, b = train_tiny(pano, tmp_path / "b")
    for f in ("model.pt", "train_log.csv", "loss.png"):
        assert same(a / f, b / f), f
    log = pd.read_csv(a / "train_log.csv")
    assert not {"elapsed_s", "images_per_s"} & set(log.columns)
    timing = json.loads((a / "timing.json").read_text())
    assert timing["net"] == "depth" and timing["iterations"] == 8
    assert timing["train_seconds"] > 0 and timing["images_per_s"] > 0
    assert [r["iteration"] for r in timing["log"]] == log["iteration"].tolist()
    assert timing["log"][0]["images_per_s"] is None and timing["log"][-1]["elapsed_s"] > 0


def test_posenet_rerun_is_byte_identical_and_timings_are_beside_it(room, tmp_path):
    kinds = ["single", "jet"]
    for run in ("a", "b"):
        for kind in kinds:
            npy, tsv = tiny_posenet.encoded(room, kind, "train")
            tnpy, ttsv = tiny_posenet.encoded(room, kind, "test")
            d = tmp_path / run / kind
            p = dict(tiny_posenet.TINY, epochs=1)
            posenet.train(kind, npy, tsv, d / "model.pt", d / "train_log.csv", p, seed=3, scene="box", device="cpu")
            posenet.evaluate(kind, d / "model.pt", tnpy, ttsv, d / "predictions.txt", d / "metrics.json", "cpu")
        r = tmp_path / run
        sd = r / "sets" / "test"
        posenet.score_set(
            kinds,
            [str(r / k / "metrics.json") for k in kinds],
            [str(r / k / "predictions.txt") for k in kinds],
            room[0] / "frames/train_single.tsv",
            room[0] / "frames/test_single.tsv",
            test_set="test",
            gt_out=sd / "groundtruth.txt",
            baseline_dir=sd / "baselines",
            table_out=sd / "table.csv",
            errors_out=sd / "errors.tsv",
            timing_out=sd / "timing.csv",
            nn_size=(16, 12),
            scene="box",
            seed=3,
            block_s=0.1,
            n_boot=100,
        )
        posenet.summarise(
            ["test"],
            [str(sd / "table.csv")],
            [str(sd / "timing.csv")],
            [str(sd / "errors.tsv")],
            [str(sd / "groundtruth.txt")],
            [str(sd / "baselines/nearest_neighbour.txt")],
            kinds,
            [[str(r / k / "predictions.txt") for k in kinds]],
            room[0] / "frames/train_single.tsv",
            r / "table2.csv",
            r / "timing.csv",
            r / "cdf.png",
            r / "fig5.png",
            scene="box",
        )
    a, b = tmp_path / "a", tmp_path / "b"
    files = [f"{k}/{f}" for k in kinds for f in ("model.pt", "train_log.csv", "metrics.json", "predictions.txt")]
    files += ["table2.csv", "sets/test/groundtruth.txt", "sets/test/errors.tsv", "sets/test/table.csv"]
    files += ["sets/test/baselines/nearest_neighbour.txt", "sets/test/baselines/mean_pose.txt", "cdf.png", "fig5.png"]
    for f in files:
        assert same(a / f, b / f), f
    assert pd.read_csv(a / "table2.csv")["median_t_m_ci_low"].notna().all()  # the bootstrap is seeded too
    metrics = json.loads((a / "single/metrics.json").read_text())
    assert not {"train_s", "infer_ms", "infer_ms_batched", "timed_frames", "images_per_s_train"} & set(metrics)
    assert "elapsed_s" not in pd.read_csv(a / "single/train_log.csv").columns
    assert not {"train_s", "infer_ms"} & set(pd.read_csv(a / "table2.csv").columns)
    train_timing = json.loads((a / "single/train_timing.json").read_text())
    assert train_timing["train_s"] > 0 and train_timing["images_per_s"] > 0
    assert len(train_timing["log"]) == len(pd.read_csv(a / "single/train_log.csv"))
    timing = json.loads((a / "single/timing.json").read_text())
    for k in ("train_s", "images_per_s", "infer_ms", "infer_ms_batched"):
        assert timing[k] > 0, k
    assert timing["timed_frames"] == 12
    t = pd.read_csv(a / "timing.csv")
    assert list(t.columns) == ["test_set", "method", "input", "train_s", "infer_ms"]
    assert t["method"].tolist() == ["PoseNet", "PoseNet", "nearest_neighbour", "mean_pose"]
    assert t["input"].tolist() == ["single", "jet", "depth", "none"]
    assert t["train_s"].iloc[0] == pytest.approx(timing["train_s"], rel=1e-5) and (t["infer_ms"][:3] > 0).all()


def test_posenet_evaluation_without_training_timings_records_none(room, tmp_path, caplog):
    npy, tsv = tiny_posenet.encoded(room, "single", "train")
    tnpy, ttsv = tiny_posenet.encoded(room, "single", "test")
    p = dict(tiny_posenet.TINY, epochs=1)
    posenet.train("single", npy, tsv, tmp_path / "model.pt", tmp_path / "log.csv", p, seed=3, scene="box", device="cpu")
    (tmp_path / "train_timing.json").unlink()  # a model from before the side files
    posenet.evaluate("single", tmp_path / "model.pt", tnpy, ttsv, tmp_path / "p.txt", tmp_path / "m.json", "cpu")
    assert "train_timing.json missing" in caplog.text
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["train_s"] is None and timing["infer_ms"] > 0
