"""Baselines of the evaluation: Depth-untrained (the Siamese net's init.pt), HHA-thumbnail and ORB-BoW
(synthloc.bow), on tiny generated data and real frames of the shared data."""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from helpers.descriptors import SIZE
from helpers.shards import panorama_shards
from helpers.siamese import TINY

from synthloc import bow, descriptors, siamese
from synthloc.contracts.shards import PairSet
from synthloc.geometry import Intrinsics, write_camera_yaml
from synthloc.io.images import read_rgb, write_depth_png, write_rgb_png
from synthloc.io.tum_folder import read_sequence, write_sequence_lists
from synthloc.plan import descriptor_inputs
from synthloc.utils import SynthlocError

KITCHEN = "7scenes/redkitchen/seq-01/frame-{:06d}.color.jpg"
ICL = "icl_nuim/office_kt0_every10/rgb"


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# -- Depth-untrained: init.pt -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pano(tmp_path_factory):
    return panorama_shards(tmp_path_factory.mktemp("pano"), n_train=3, n=40, size=48)


def _train(pano, out: Path, seed: int = 11, **kw):
    out.mkdir(parents=True, exist_ok=True)
    siamese.train(
        "depth",
        dict(TINY),
        pano["train_dir"],
        pano["val_dir"],
        pano["frames"],
        out / "model.pt",
        out / "train_log.csv",
        out / "loss.png",
        out / "ckpt",
        seed=seed,
        device="cpu",
        **kw,
    )
    return out


def _trainer(pano, out: Path, seed: int = 11) -> siamese.Trainer:
    cfg = siamese.Settings.from_config(dict(TINY))
    train_set = PairSet(pano["train_dir"], pano["frames"], 48)
    val_set = PairSet(pano["val_dir"], pano["frames"], 48)
    return siamese.Trainer("depth", cfg, train_set, val_set, out / "ckpt", seed, "cpu")


@pytest.fixture(scope="module")
def trained(pano, tmp_path_factory):
    """A tiny depth run that writes init.pt where the rule will put it (an explicit init_path)."""
    out = tmp_path_factory.mktemp("run")
    return _train(pano, out, init_path=out / "init.pt")


def _state(path):
    return torch.load(path, map_location="cpu", weights_only=False)["state_dict"]


def test_init_pt_holds_the_trainers_weights_before_the_first_step(pano, trained, tmp_path):
    branch, meta = siamese.load_model(trained / "init.pt")  # loads into the recorded architecture
    assert meta["untrained"] is True and meta["iterations"] == 0 and meta["modality"] == "hha"
    trained_meta = siamese.load_model(trained / "model.pt")[1]
    assert meta["arch_args"] == trained_meta["arch_args"] and meta["fingerprint"] == trained_meta["fingerprint"]
    assert "untrained" not in trained_meta and trained_meta["iterations"] == TINY["iterations"]
    log = pd.read_csv(trained / "train_log.csv")
    assert meta["final"]["iteration"] == 0 and meta["final"]["val_auc"] == pytest.approx(log["val_auc"].iloc[0])
    # a trainer of the same configuration, before its first step, holds exactly these weights
    t0 = _trainer(pano, tmp_path)
    init, start = _state(trained / "init.pt"), t0.branch.state_dict()
    assert init.keys() == start.keys() and all(torch.equal(init[k], start[k]) for k in init)
    final = _state(trained / "model.pt")
    assert any(not torch.equal(init[k], final[k]) for k in init)  # training moved the weights
    # another seed starts elsewhere
    other = _trainer(pano, tmp_path / "o", seed=12).branch.state_dict()
    assert any(not torch.equal(init[k], other[k]) for k in init)


def test_writing_init_pt_leaves_the_trained_weights_and_the_generator_alone(pano, trained, tmp_path):
    # the outputs of a run that never writes init.pt: model.pt is byte-identical
    t = _trainer(pano, tmp_path / "plain")
    assert t.run()
    siamese.save_model(tmp_path / "plain.pt", t.branch, t.meta())
    assert sha(tmp_path / "plain.pt") == sha(trained / "model.pt")
    # writing init.pt draws from a forked generator: the caller's state is unchanged; the bytes repeat
    state = torch.get_rng_state()
    t.write_init(tmp_path / "a.pt")
    assert torch.equal(state, torch.get_rng_state())
    t.write_init(tmp_path / "b.pt")
    assert sha(tmp_path / "a.pt") == sha(tmp_path / "b.pt") == sha(trained / "init.pt")


def test_init_pt_defaults_to_beside_model_pt(pano, tmp_path):
    out = _train(pano, tmp_path / "r")
    assert (out / siamese.INIT_FILE).exists() and siamese.INIT_FILE == "init.pt"


# -- HHA-thumbnail ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hha_image(shared_data):
    """The reference HHA image (480 x 640) of the shared data, RGB channel order as encode writes it."""
    return read_rgb(shared_data / "hha" / "hha.png")


def _as_frame(hha: np.ndarray, size: int = 227) -> np.ndarray:
    """A 4:3 HHA image as the frames file holds it (square, area-resized)."""
    return cv2.resize(hha, (size, size), interpolation=cv2.INTER_AREA)


def test_hha_thumbnail_is_zero_mean_unit_norm_and_sees_a_shift(hha_image):
    frame = _as_frame(hha_image)
    v = descriptors.hha_thumbnail(frame)
    assert v.shape == (16 * 12 * 3,) and v.dtype == np.float32
    assert abs(v.mean()) < 1e-6 and np.linalg.norm(v) == pytest.approx(1.0, abs=1e-5)
    assert descriptors.hha_thumbnail(frame.copy()).tobytes() == v.tobytes()  # identical frames: distance 0
    assert descriptors.hha_thumbnail(frame, (32, 24)).shape == (32 * 24 * 3,)
    assert not descriptors.hha_thumbnail(np.full_like(frame, 90)).any()  # constant: the zero vector

    # the camera pans: the view shifted by 40 and 160 px (of 640) moves the thumbnail, more for more
    def view(dx: int) -> np.ndarray:
        return descriptors.hha_thumbnail(_as_frame(hha_image[:, dx : dx + 480]))

    d_small, d_large = np.linalg.norm(view(0) - view(40)), np.linalg.norm(view(0) - view(160))
    assert 0 < d_small < d_large
    assert np.linalg.norm(view(0) - view(0)) == 0


def test_hha_and_grey_thumbnails_share_one_normalisation():
    r = np.random.default_rng(1)
    img = r.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    assert descriptors.thumbnail(img).tobytes() == descriptors.small_image(grey, (32, 24)).tobytes()
    assert descriptors.hha_thumbnail(img, (8, 6)).tobytes() == descriptors.small_image(img, (8, 6)).tobytes()


# -- ORB-BoW ---------------------------------------------------------------------------------------------------
def _kitchen(shared_data, i: int) -> np.ndarray:
    return read_rgb(shared_data / KITCHEN.format(i))


def _icl_files(shared_data) -> list[Path]:
    return sorted((shared_data / ICL).glob("*.png"), key=lambda p: int(p.stem))


@pytest.fixture(scope="module")
def vocab(shared_data) -> bow.Vocabulary:
    """64 words learnt on ICL-NUIM office frames (another dataset than the 7-Scenes frames it is tested on)."""
    return bow.train_vocabulary(_icl_files(shared_data)[::4], k=64, seed=0, max_descriptors=10000)


def test_the_vocabulary_records_what_it_was_learnt_from(vocab):
    m = vocab.meta
    assert vocab.k == m["k"] == 64 and vocab.centres.shape == (64, 256) and vocab.idf.shape == (64,)
    assert m["n_images"] == 38 and m["n_descriptors"] > 38 * 300 and m["n_descriptors_kmeans"] == 10000
    assert m["orb"]["n_features"] == 500 and m["seed"] == 0
    assert (vocab.idf >= 0).all() and vocab.idf.max() > 0
    assert ((vocab.centres >= 0) & (vocab.centres <= 1)).all()
    assert np.array_equal(vocab.centres, np.round(vocab.centres / bow.QUANTUM) * bow.QUANTUM)


def test_same_image_same_descriptor_and_near_views_are_nearer_than_other_places(vocab, shared_data):
    f0 = _kitchen(shared_data, 0)
    h, w = f0.shape[:2]
    rotated = cv2.warpAffine(f0, cv2.getRotationMatrix2D((w / 2, h / 2), 5, 1.1), (w, h), borderMode=cv2.BORDER_REFLECT)
    cropped = cv2.resize(f0[20:-20, 30:-30], (w, h), interpolation=cv2.INTER_AREA)
    tum = read_rgb(sorted((shared_data / "tum" / "fr3_cabinet_58keyframes" / "rgb").iterdir())[0])
    images = [f0, f0.copy(), rotated, cropped, _kitchen(shared_data, 10), _kitchen(shared_data, 500), tum]
    X = bow.bow_descriptors(images, vocab)
    assert X.shape == (7, 64) and X.dtype == np.float32
    assert np.allclose(np.linalg.norm(X, axis=1), 1, atol=1e-6) and (X >= 0).all()
    assert X[0].tobytes() == X[1].tobytes()
    d = np.linalg.norm(X - X[0], axis=1)
    near = d[[2, 3, 4]]  # rotated 5 degrees and zoomed, cropped, 10 frames on
    far = d[[5, 6]]  # the kitchen 500 frames on, a TUM office cabinet
    assert near.max() < far.min(), d
    assert d[5] < d[6], d  # the same kitchen is nearer than another dataset
    # distances rank as the cosine: d^2 = 2 - 2 cos
    np.testing.assert_allclose(d**2, 2 - 2 * X @ X[0], atol=1e-5)


def test_words_do_not_depend_on_how_many_are_assigned_at_once(vocab, shared_data):
    desc = [bow.orb_features(_kitchen(shared_data, i)) for i in (0, 300)]
    together = vocab.words(np.concatenate(desc))
    apart = np.concatenate([vocab.words(d) for d in desc])
    assert np.array_equal(together, apart)
    one_by_one = np.array([vocab.words(desc[0][k : k + 1])[0] for k in range(len(desc[0]))])
    assert np.array_equal(one_by_one, together[: len(desc[0])])
    # and a word is the nearest centre to the bits
    bits = bow.unpack_bits(desc[0]).astype(np.float64)
    ref = np.argmin(((bits[:, None, :] - vocab.centres[None].astype(np.float64)) ** 2).sum(-1), axis=1)
    assert np.array_equal(ref, together[: len(desc[0])])


def test_an_image_without_features_gives_the_zero_row(vocab):
    blank = np.full((480, 640, 3), 128, np.uint8)
    assert len(bow.orb_features(blank)) == 0
    X = bow.bow_descriptors([blank, np.zeros((480, 640), np.uint8)], vocab)
    assert X.shape == (2, 64) and not X.any()
    assert not vocab.tfidf(np.zeros((0, 32), np.uint8)).any()


def test_vocabulary_training_is_deterministic_and_seeded(shared_data, tmp_path):
    files = _icl_files(shared_data)[::15]
    a = bow.train_vocabulary(files, k=16, seed=3, max_descriptors=3000)
    b = bow.train_vocabulary(files, k=16, seed=3, max_descriptors=3000)
    a.save(tmp_path / "a.npz")
    b.save(tmp_path / "b.npz")
    assert sha(tmp_path / "a.npz") == sha(tmp_path / "b.npz")
    c = bow.train_vocabulary(files, k=16, seed=4, max_descriptors=3000)
    assert not np.array_equal(a.centres, c.centres)


def test_the_vocabulary_file_loads_without_pickle(vocab, tmp_path):
    vocab.save(tmp_path / "v.npz")
    with np.load(tmp_path / "v.npz", allow_pickle=False) as z:
        assert set(z.files) == {"format", "centres", "idf", "meta"}
        assert z["centres"].dtype == np.float32 and z["meta"].dtype.kind == "U"
    with zipfile.ZipFile(tmp_path / "v.npz") as zf:  # fixed member times: bytes depend on the content only
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    back = bow.Vocabulary.load(tmp_path / "v.npz")
    assert np.array_equal(back.centres, vocab.centres) and np.array_equal(back.idf, vocab.idf)
    assert back.meta == vocab.meta and back.orb == vocab.orb
    np.savez(tmp_path / "other.npz", centres=vocab.centres)
    with pytest.raises(SynthlocError, match="not an ORB-BoW vocabulary"):
        bow.Vocabulary.load(tmp_path / "other.npz")
    with pytest.raises(SynthlocError, match="run the train_bow rule"):
        bow.Vocabulary.load(tmp_path / "missing.npz")


def test_too_few_descriptors_for_the_words_is_a_clear_error(shared_data):
    with pytest.raises(SynthlocError, match="baselines.bow_words"):
        bow.train_vocabulary([_kitchen(shared_data, 0)], k=5000)


def _real_tum_folder(root: Path, files: list[Path]) -> Path:
    """A TUM folder holding real 640 x 480 colour frames (and flat stand-in depth)."""
    t = 1.0 + np.arange(len(files)) / 30.0
    dn, rn = [], []
    for k, f in enumerate(files):
        dn.append(f"depth/{t[k]:.6f}.png")
        rn.append(f"rgb/{t[k]:.6f}.png")
        write_depth_png(root / dn[-1], np.full((480, 640), 2.0, np.float32))
        write_rgb_png(root / rn[-1], read_rgb(f))
    write_sequence_lists(root, t, dn, rn, np.repeat(np.eye(4)[None], len(files), axis=0))
    write_camera_yaml(root / "camera.yaml", Intrinsics(640, 480, 481.2, 480.0, 319.5, 239.5))
    return root


def test_train_bow_job_reads_the_training_folders_at_full_resolution(shared_data, tmp_path):
    files = _icl_files(shared_data)
    a = _real_tum_folder(tmp_path / "a", files[0:60:10])
    b = _real_tum_folder(tmp_path / "b", files[60:120:10])
    meta = bow.train_bow_job([a, b], tmp_path / "v.npz", k=32, seed=1, n_features=300, max_descriptors=2000)
    assert meta["n_images"] == 12 and meta["sources"] == {str(a): 6, str(b): 6}
    assert meta["orb"]["n_features"] == 300 and meta["n_descriptors"] > 12 * 200  # 640 x 480: hundreds each
    v = bow.Vocabulary.load(tmp_path / "v.npz")
    assert v.k == 32 and v.orb["n_features"] == 300
    seq = read_sequence(a)
    assert seq.rgb(0).shape == (480, 640, 3)
    again = bow.train_bow_job([a, b], tmp_path / "w.npz", k=32, seed=1, n_features=300, max_descriptors=2000)
    assert again == meta and sha(tmp_path / "v.npz") == sha(tmp_path / "w.npz")
    with pytest.raises(SynthlocError, match="no training trajectories"):
        bow.train_bow_job([], tmp_path / "x.npz")


# -- extract: the baselines beside the paper's descriptors -------------------------------------------------------
def _extract(s, out: Path, **kw):
    out.mkdir(parents=True, exist_ok=True)
    files = {m: out / f"{m}.npy" for m in kw.pop("methods", descriptors.ALL_METHODS)}
    if "intensity_imagenet" in files:  # Intensity-ImageNet: the wheel's EfficientNet-Lite0 weights
        from synthloc.nets.efficientnet import weights_path

        kw.setdefault("imagenet_weights", weights_path())
    meta = descriptors.extract(
        "tiny/seq",
        s["seq"],
        s["hha"],
        kw.pop("depth_model", s["depth_model"]),
        files,
        out / "frames.csv",
        out / "meta.yaml",
        layer="fc6",
        batch_size=2,
        device="cpu",
        rgb_frames=s["rgb"],
        rgb_model=s["rgb_model"],
        **kw,
    )
    return meta, files


@pytest.fixture(scope="module")
def vocab_file(vocab, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("vocab") / "vocabulary.npz"
    vocab.save(path)
    return path


def test_extract_writes_the_baselines(seq_setup, trained, vocab_file, tmp_path):
    assert TINY["input_size"] == SIZE  # the tiny run's nets read the tiny sequence's frames
    meta, files = _extract(
        seq_setup,
        tmp_path / "a",
        depth_model=trained / "model.pt",
        untrained_model=trained / "init.pt",
        bow_vocabulary=vocab_file,
        hha_thumbnail_size=(8, 6),
    )
    X = {m: np.load(p) for m, p in files.items()}
    assert all(x.dtype == np.float32 and x.shape[0] == 5 for x in X.values())
    # Depth-untrained: fc6 of init.pt on the HHA frames, L2-normalised as depth is
    branch, _ = siamese.load_model(trained / "init.pt")
    with torch.no_grad():
        ref = branch.features(siamese.normalise(torch.from_numpy(np.load(seq_setup["hha"]))), "fc6").numpy()
    # extraction runs in the precision the model was trained with (bf16 on a bf16 CPU): fp32 reference to 1e-5
    # in fp32, to bf16's ~3 significant digits otherwise
    bf16 = siamese.load_model(trained / "model.pt")[1]["precision"]["precision"] == "bf16"
    np.testing.assert_allclose(X["depth_untrained"], descriptors.l2_normalise(ref), atol=3e-3 if bf16 else 1e-5)
    assert X["depth_untrained"].shape == X["depth"].shape and not np.allclose(X["depth_untrained"], X["depth"])
    # HHA-thumbnail: every row zero-mean, unit-norm, from the frames file
    h = X["hha_thumbnail"]
    assert h.shape == (5, 8 * 6 * 3) and np.allclose(h.mean(axis=1), 0, atol=1e-6)
    assert np.allclose(np.linalg.norm(h, axis=1), 1, atol=1e-5)
    np.testing.assert_array_equal(h[2], descriptors.hha_thumbnail(np.load(seq_setup["hha"])[2], (8, 6)))
    # ORB-BoW: unit rows, or zero rows for frames without features (the 80 x 60 noise frames have few)
    b = X["orb_bow"]
    norms = np.linalg.norm(b, axis=1)
    assert b.shape == (5, 64) and np.all(np.isclose(norms, 1, atol=1e-5) | (norms == 0))
    m = yaml.safe_load((tmp_path / "a" / "meta.yaml").read_text())
    assert list(m["methods"]) == list(descriptors.ALL_METHODS)
    assert m["methods"]["depth_untrained"]["untrained"] is True and m["methods"]["depth_untrained"]["iterations"] == 0
    assert m["methods"]["depth_untrained"]["sha256"] == descriptors.file_sha256(trained / "init.pt")
    assert m["methods"]["hha_thumbnail"]["size"] == [8, 6] and m["methods"]["hha_thumbnail"]["dim"] == 144
    assert m["methods"]["orb_bow"]["words"] == 64 and m["methods"]["orb_bow"]["dim"] == 64
    assert m["methods"]["orb_bow"]["frames_without_features"] == int((norms == 0).sum())
    # byte-reproducible like the others
    _, again = _extract(
        seq_setup,
        tmp_path / "b",
        depth_model=trained / "model.pt",
        untrained_model=trained / "init.pt",
        bow_vocabulary=vocab_file,
        hha_thumbnail_size=(8, 6),
    )
    assert all(files[k].read_bytes() == again[k].read_bytes() for k in files)


def test_extract_without_baseline_inputs_writes_the_hha_thumbnail_beside_depth(seq_setup, tmp_path):
    meta, files = _extract(seq_setup, tmp_path, methods=descriptors.METHODS)
    assert set(meta["methods"]) == {"depth", "intensity", "thumbnail", "hha_thumbnail"}
    assert np.load(tmp_path / "hha_thumbnail.npy").shape == (5, 16 * 12 * 3)
    assert not (tmp_path / "orb_bow.npy").exists() and not (tmp_path / "depth_untrained.npy").exists()


def test_extract_refuses_mismatched_baseline_inputs(seq_setup, pano, trained, tmp_path):
    with pytest.raises(SynthlocError, match="orb_bow but no bow_vocabulary"):
        _extract(seq_setup, tmp_path / "a", depth_model=trained / "model.pt", untrained_model=trained / "init.pt")
    with pytest.raises(SynthlocError, match="not an untrained Siamese model"):
        _extract(
            seq_setup,
            tmp_path / "b",
            methods=descriptors.METHODS + ("depth_untrained",),
            depth_model=trained / "model.pt",
            untrained_model=trained / "model.pt",
        )
    other = _train(pano, tmp_path / "other", seed=12)
    with pytest.raises(SynthlocError, match="another training run"):
        _extract(
            seq_setup,
            tmp_path / "c",
            methods=descriptors.METHODS + ("depth_untrained",),
            depth_model=trained / "model.pt",
            untrained_model=other / "init.pt",
        )


def test_rule_inputs_name_the_baseline_files():
    d = descriptor_inputs("a/b", "s", "results", baselines=True)
    assert d["untrained_model"] == "results/models/siamese/depth/init.pt"
    assert d["bow_vocabulary"] == "results/models/bow/vocabulary.npz"
    assert "untrained_model" not in descriptor_inputs("a/b", "s", "results")


def test_atomic_npz_writes_fixed_bytes_and_refuses_pickles(tmp_path):
    from synthloc.utils import atomic_npz

    arrays = {"a": np.arange(5, dtype=np.float32), "s": np.array("text")}
    atomic_npz(arrays, tmp_path / "x.npz")
    atomic_npz(arrays, tmp_path / "y.npz")
    assert sha(tmp_path / "x.npz") == sha(tmp_path / "y.npz")
    with np.load(tmp_path / "x.npz", allow_pickle=False) as z:
        assert np.array_equal(z["a"], arrays["a"]) and str(z["s"]) == "text"
    with pytest.raises(ValueError):
        atomic_npz({"o": np.array([{"a": 1}], dtype=object)}, tmp_path / "o.npz")
    assert not (tmp_path / "o.npz").exists()
