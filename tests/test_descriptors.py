"""Per-frame descriptors (synthloc.descriptors) of a tiny TUM folder with small stand-in networks."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest
import torch
import yaml

from synthloc import descriptors, siamese
from synthloc.io.tum_folder import read_sequence
from synthloc.plan import descriptor_inputs
from synthloc.utils import SynthlocError


def _extract(s, out, **kw):
    out.mkdir(parents=True, exist_ok=True)
    files = {m: out / f"{m}.npy" for m in ("depth", "intensity", "thumbnail")}
    kw.setdefault("rgb_frames", s["rgb"])
    kw.setdefault("rgb_model", s["rgb_model"])
    meta = descriptors.extract(
        "tiny/seq",
        s["seq"],
        s["hha"],
        s["depth_model"],
        files,
        out / "frames.csv",
        out / "meta.yaml",
        layer="fc6",
        batch_size=2,
        device="cpu",
        **kw,
    )
    return meta, files


def test_rule_inputs_follow_the_intensity_choice():
    d = descriptor_inputs("a/b", "results/render/a/b/on", "results")
    assert d["hha"] == "results/shards/frames/a/b/hha.npy" and d["rgb_model"] == "results/models/siamese/rgb/model.pt"
    d = descriptor_inputs("a/b", "s", "results", "/w/places.pth", "/w/mean.npy")
    assert d["places"] == "/w/places.pth" and d["places_mean"] == "/w/mean.npy" and "rgb" not in d


def test_thumbnail_is_zero_mean_unit_norm():
    r = np.random.default_rng(0)
    v = descriptors.thumbnail(r.integers(0, 256, (48, 64, 3), dtype=np.uint8))
    assert v.shape == (32 * 24,) and v.dtype == np.float32
    assert abs(v.mean()) < 1e-6 and np.linalg.norm(v) == pytest.approx(1.0, abs=1e-5)
    assert not descriptors.thumbnail(np.full((48, 64, 3), 7, np.uint8)).any()
    # brightness and contrast changes do not change it
    img = r.integers(20, 100, (48, 64, 3))
    a = descriptors.thumbnail(img.astype(np.uint8))
    b = descriptors.thumbnail((img * 2 + 10).astype(np.uint8))
    assert float(a @ b) > 0.999  # both unit-norm: the cosine (uint8 rounding aside)


def test_l2_normalise_rows():
    x = descriptors.l2_normalise(np.array([[3.0, 4.0], [0.0, 0.0]]))
    assert np.allclose(x, [[0.6, 0.8], [0, 0]]) and x.dtype == np.float32


def test_extract_writes_descriptors_frames_and_meta(seq_setup, tmp_path):
    meta, files = _extract(seq_setup, tmp_path / "a")
    d, i, t = (np.load(files[m]) for m in ("depth", "intensity", "thumbnail"))
    assert d.dtype == i.dtype == t.dtype == np.float32
    assert d.shape == i.shape == (5, 512) and t.shape == (5, 768)  # fc6 of width 0.125 = 512
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-5)
    assert not np.allclose(d, i)  # different networks on different frames
    # depth = fc6 of the depth model on the HHA frames, L2-normalised
    branch, _ = siamese.load_model(seq_setup["depth_model"])
    with torch.no_grad():
        x = siamese.normalise(torch.from_numpy(np.load(seq_setup["hha"])))
        ref = branch.features(x, "fc6").numpy()
    np.testing.assert_allclose(d, descriptors.l2_normalise(ref), atol=1e-5)
    frames = pd.read_csv(tmp_path / "a" / "frames.csv")
    assert list(frames.columns) == ["index", "timestamp", "rgb", "depth"] and len(frames) == 5
    assert frames["depth"].iloc[0].startswith("depth/") and frames["rgb"].iloc[0].startswith("rgb/")
    m = yaml.safe_load((tmp_path / "a" / "meta.yaml").read_text())
    assert m["intensity_network"] == "Siamese RGB (synthetic)" == m["methods"]["intensity"]["network"]
    assert m["l2_normalise"] is True and "paper" in m["departures"][0]
    assert m["methods"]["depth"]["sha256"] == descriptors.file_sha256(seq_setup["depth_model"])
    assert m["layer"] == "fc6" and m["frames"] == 5


def test_descriptors_are_deterministic(seq_setup, tmp_path):
    _, a = _extract(seq_setup, tmp_path / "a")
    _, b = _extract(seq_setup, tmp_path / "b")
    for m in a:
        assert a[m].read_bytes() == b[m].read_bytes(), m


def test_raw_fc6_when_l2_is_off(seq_setup, tmp_path):
    meta, files = _extract(seq_setup, tmp_path / "a", l2=False)
    assert meta["departures"] == [] and not np.allclose(np.linalg.norm(np.load(files["depth"]), axis=1), 1)


def test_places_weights_give_the_places_intensity(seq_setup, tmp_path):
    from synthloc.nets.alexnet import TorchvisionAlexNet

    torch.manual_seed(0)
    net = TorchvisionAlexNet(num_classes=205, channels=(8, 8, 8, 8, 8), fc_width=16)
    torch.save(net.state_dict(), tmp_path / "places.pth")
    meta, files = _extract(
        seq_setup, tmp_path / "o", intensity_weights=tmp_path / "places.pth", rgb_frames=None, rgb_model=None
    )
    assert meta["intensity_network"] == "Places205 AlexNet"
    assert np.load(files["intensity"]).shape == (5, 16)


def test_frame_count_mismatch_and_wrong_modality_are_clear_errors(seq_setup, tmp_path):
    short = tmp_path / "short.npy"
    np.save(short, np.load(seq_setup["hha"])[:3])
    shutil.copy(seq_setup["hha"].with_suffix(".json"), short.with_suffix(".json"))
    s = dict(seq_setup, hha=short)
    with pytest.raises(SynthlocError, match=rf"{short}: holds 3 frames but the sequence .* has 5"):
        _extract(s, tmp_path / "x")
    s = dict(seq_setup, depth_model=seq_setup["rgb_model"])
    with pytest.raises(SynthlocError, match="trained on 'rgb' frames"):
        _extract(s, tmp_path / "y")
    with pytest.raises(SynthlocError, match="intensity.weights"):
        _extract(seq_setup, tmp_path / "z", intensity_weights=tmp_path / "missing.pth")


def test_imagenet_descriptor_is_the_pooled_efficientnet_features(seq_setup, tmp_path):
    """Intensity-ImageNet: the plain EfficientNet-Lite0's pooled features of the RGB frames, L2-normalised (the
    stage's folded, channels-last net gives the same), only when its weights are given."""
    from synthloc.nets import efficientnet

    weights = efficientnet.weights_path()
    out = tmp_path / "i"
    out.mkdir()
    files = {m: out / f"{m}.npy" for m in ("depth", "intensity", "thumbnail", "intensity_imagenet")}

    def run(**kw):
        return descriptors.extract(
            "tiny/seq",
            seq_setup["seq"],
            seq_setup["hha"],
            seq_setup["depth_model"],
            files,
            out / "frames.csv",
            out / "meta.yaml",
            batch_size=2,
            device="cpu",
            rgb_frames=seq_setup["rgb"],
            rgb_model=seq_setup["rgb_model"],
            **kw,
        )

    meta = run(imagenet_weights=weights)
    x = np.load(out / "intensity_imagenet.npy")
    assert x.shape == (5, 1280) and x.dtype == np.float32
    seq = read_sequence(seq_setup["seq"])
    model, _ = efficientnet.load_efficientnet_lite0()
    with torch.no_grad():
        ref = model.features(efficientnet.preprocess(np.stack([seq.rgb(i) for i in range(len(seq))]))).numpy()
    np.testing.assert_allclose(x, descriptors.l2_normalise(ref), atol=1e-5)
    m = meta["methods"]["intensity_imagenet"]
    assert m["network"] == efficientnet.NAME and m["dim"] == 1280 and m["sha256"] == descriptors.file_sha256(weights)
    assert meta["intensity_network"] == "Siamese RGB (synthetic)"  # the intensity term is unchanged
    with pytest.raises(SynthlocError, match="an output path for intensity_imagenet but no imagenet_weights"):
        run()
    d = descriptor_inputs("a/b", "s", "results", imagenet=True)
    assert d["imagenet_weights"] == str(weights)
    assert "imagenet_weights" not in descriptor_inputs("a/b", "s", "results")
