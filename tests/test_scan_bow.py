"""The scan's ORB-BoW retrieval (`scan.descriptor: orb_bow`, synthloc.scan.retrieval): words learnt on the mapping
frames' colour (or read from a vocabulary file), each query retrieves the frame of its own texture; views, which
are depth only, and frames without colour are refused in one line naming the key."""

import numpy as np
import pytest

from synthloc.bow import train_vocabulary
from synthloc.scan.retrieval import check_descriptor, database_from_frames, describe_block, frame_colours, top_k
from synthloc.schema import complete
from synthloc.utils import SynthlocError

BOW = {"descriptor": "orb_bow", "bow_words": 200, "views": {"enabled": False}}


def texture(seed: int, shape=(240, 320)) -> np.ndarray:
    """A colour image of random filled rectangles and circles (corners for ORB), one texture a seed."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((*shape, 3), 128, np.uint8)
    for _ in range(40):
        c = tuple(int(x) for x in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, shape[1])), int(rng.integers(0, shape[0]))
        if rng.random() < 0.5:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(8, 60)), y + int(rng.integers(8, 60))), c, -1)
        else:
            cv2.circle(img, (x, y), int(rng.integers(5, 30)), c, -1)
    return img


def seen_again(img: np.ndarray, seed: int) -> np.ndarray:
    """The same place seen again: shifted a few pixels, a little brighter, with sensor noise."""
    rng = np.random.default_rng(seed)
    out = np.roll(img, (int(rng.integers(-6, 7)), int(rng.integers(-6, 7))), axis=(0, 1)).astype(np.float64)
    out = out * 1.1 + 8 + rng.normal(0, 4, out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def database():
    images = [texture(s) for s in range(8)]
    b = complete(BOW, "scan")
    poses = np.repeat(np.eye(4)[None], len(images), axis=0)
    depths = [np.ones((60, 80), np.float32)] * len(images)  # orb_bow reads the colour only
    return database_from_frames(depths, None, poses, np.arange(len(images), dtype=float), b, images), images, b


def test_each_query_retrieves_the_frame_of_its_own_texture(database):
    db, images, b = database
    assert db.vocabulary is not None and db.vocabulary.k == 200 and db.descriptors.shape == (8, 200)
    np.testing.assert_allclose(np.linalg.norm(db.descriptors, axis=1), 1.0, atol=1e-5)
    for i, img in enumerate(images):
        q = describe_block(np.ones((60, 80), np.float32), None, b, seen_again(img, 100 + i), db.vocabulary)
        assert top_k(db, q, 1, "orb_bow")[0] == i
    # a texture of no database frame is less like every frame than a frame's own second look is like it
    own = describe_block(None, None, b, seen_again(images[0], 7), db.vocabulary) @ db.descriptors[0]
    other = describe_block(None, None, b, texture(99), db.vocabulary) @ db.descriptors.T
    assert other.max() < own


def test_a_vocabulary_file_is_used_instead_of_learning_one(database, tmp_path):
    _, images, b = database
    vocab = train_vocabulary(images[:4], k=12, seed=3, meta={"sources": "planted"})
    vocab.save(tmp_path / "vocabulary.npz")
    bf = complete({**BOW, "bow_vocabulary": str(tmp_path / "vocabulary.npz")}, "scan")
    poses = np.repeat(np.eye(4)[None], 8, axis=0)
    db = database_from_frames([None] * 8, None, poses, np.arange(8.0), bf, images)
    assert db.vocabulary.k == 12 and db.vocabulary.meta["sources"] == "planted" and db.descriptors.shape == (8, 12)
    with pytest.raises(SynthlocError, match="ORB-BoW vocabulary not found"):
        database_from_frames([None], None, poses[:1], [0.0], dict(bf, bow_vocabulary=str(tmp_path / "no.npz")), images)


def test_views_and_frames_without_colour_are_refused_in_one_line():
    with pytest.raises(SynthlocError) as e:
        check_descriptor(complete({**BOW, "views": {"enabled": True}}, "scan"))
    assert "scan.views.enabled: false" in str(e.value) and "orb_bow" in str(e.value) and "\n" not in str(e.value)
    check_descriptor(complete({"views": {"enabled": True}}, "scan"))  # a depth descriptor takes views

    class Seq:
        rgb_paths = ["a.png", None, None]
        timestamps = np.array([0.0, 0.5, 1.0])

    b = complete(BOW, "scan")
    with pytest.raises(SynthlocError, match=r"query folder q: 2 frames have no colour image \(first at t = 0\.500 s\)"):
        frame_colours(Seq(), [0, 1, 2], b, "query folder q")
    assert frame_colours(Seq(), [0], b, "q") == ["a.png"]
    assert frame_colours(Seq(), [1], complete({}, "scan"), "q") is None  # a depth descriptor needs no colour


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory, shared_data):
    """13 mapping frames of the shared redkitchen seq-01 (every 40th of frames 0-480) and 3 queries a third of a
    second from mapping frames (frames 10, 210 and 410), as TUM folders with colour."""
    from synthloc.fusion.stage import frame_numbers, select
    from synthloc.io.datasets import import_sequence, read_dataset

    root = tmp_path_factory.mktemp("bow-kitchen")
    seq = read_dataset("7scenes", shared_data / "7scenes" / "redkitchen" / "seq-01")
    k = frame_numbers(seq)
    for name, keep in (("map", (k < 500) & (k % 40 == 0)), ("query", np.isin(k, [10, 210, 410]))):
        idx = np.flatnonzero(keep)
        import_sequence(
            select(seq, idx, seq.poses[idx], seq.gravity), root / name, 1, source="seq-01", format="7scenes"
        )
    return root


def test_the_scan_cli_relocalises_real_kitchen_frames_by_orb_bow(kitchen, tmp_path):
    """`synthloc scan --descriptor orb_bow` on real colour: every query is retrieved from its own neighbour's
    place and refined within 10 cm / 10 deg; the run has no views and no with-views comparison."""
    import json

    import pandas as pd

    from synthloc.cli import main

    opts = [
        "--descriptor",
        "orb_bow",
        "--bow-words",
        "100",
        "--views",
        "{enabled: false}",
        "--posenet",
        "{enabled: false}",
    ]
    opts += ["--candidates", "3", "--candidate-yaws", "[0]", "--refine-top", "2", "--threshold-folds", "2"]
    opts += ["--n-bootstrap", "20", "--threads", "1"]
    assert main(["scan", str(kitchen / "map"), str(kitchen / "query"), "--out", str(tmp_path / "o"), *opts]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["settings"]["descriptor"] == "orb_bow" and not s["views"]["enabled"] and s["views"]["n_views"] == 0
    assert set(s["baselines"]) == {"nearest_icp"}  # views cannot be described by colour: no with_views comparison
    p = pd.read_csv(tmp_path / "o" / "predictions.csv")
    assert len(p) == 3 and (p["t_m"] < 0.10).all() and (p["r_deg"] < 10).all(), p[["t_m", "r_deg"]]
