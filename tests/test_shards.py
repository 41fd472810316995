"""Frame arrays and balanced pair shards (synthloc.shards) on tiny generated data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers.shards import PAIRS_PER_SHARD, PAPER_BUILD, panorama_shards, paper_sampling, tum_folder

from synthloc import encode_frames, pair_sampling, shards
from synthloc.contracts import overlap as overlap_file
from synthloc.contracts import shards as shard_files
from synthloc.utils import SynthlocError, rng


# -- pairs --------------------------------------------------------------------------------------------------
def _overlap(n: int, seed: int) -> np.ndarray:
    r = np.random.default_rng(seed)
    O = r.uniform(0, 1, (n, n)).astype(np.float32)
    O = np.triu(O, 1)
    O = O + O.T
    np.fill_diagonal(O, 1)
    return O


def test_all_pairs_labels_strictly_above_threshold():
    O = np.array([[1, 0.75, 0.8], [0.75, 1, 0.1], [0.8, 0.1, 1]], np.float32)
    i, j, o, y = shards.all_pairs(O, 0.75)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1), (0, 2), (1, 2)]
    assert y.tolist() == [0, 1, 0]  # O = T exactly is negative (O > T)
    assert o.dtype == np.float32 and i.dtype == np.int32


def test_balanced_sampling_counts_and_cap():
    y = np.array([1] * 30 + [0] * 200, np.int8)
    k = pair_sampling.balanced_indices(y, rng(1, "x"))
    assert len(k) == 60 and y[k].sum() == 30 and len(np.unique(k)) == 60
    assert (y[k] == 1).sum() == 30  # every positive kept
    k = pair_sampling.balanced_indices(y, rng(1, "x"), max_pairs=20)
    assert len(k) == 20 and y[k].sum() == 10
    # more positives than negatives: all negatives, as many positives
    k = pair_sampling.balanced_indices(1 - y, rng(1, "x"))
    assert len(k) == 60 and (1 - y)[k].sum() == 30
    # seeded: same seed -> same sample, different seed -> different sample
    a = pair_sampling.balanced_indices(y, rng(1, "x"))
    assert np.array_equal(a, pair_sampling.balanced_indices(y, rng(1, "x")))
    assert not np.array_equal(a, pair_sampling.balanced_indices(y, rng(2, "x")))


def test_build_shards_role_split_summary_and_parquet(tmp_path):
    over = {}
    for name, seed in [("a/t00", 1), ("a/t01", 2), ("b/t00", 3)]:
        p = tmp_path / "overlap" / name / "overlap.npy"
        p.parent.mkdir(parents=True)
        np.save(p, _overlap(30, seed))
        over[name] = p
    dirs = {"train": tmp_path / "train", "val": tmp_path / "val"}
    summary = shards.build_shards(
        {"train": {k: over[k] for k in ("a/t00", "a/t01")}, "val": {"b/t00": over["b/t00"]}},
        dirs,
        tmp_path / "summary.csv",
        tmp_path / "hist.png",
        sampling=paper_sampling(),
        seed=5,
        pairs_per_shard=100,
    )
    tr, va = shard_files.read_split(dirs["train"]), shard_files.read_split(dirs["val"])
    assert set(tr["trajectory"]) == {"a/t00", "a/t01"} and set(va["trajectory"]) == {"b/t00"}
    assert list(tr.columns) == ["trajectory", "i", "j", "O", "label", "hard"] and tr["hard"].sum() == 0
    assert len(list(dirs["train"].glob("part-*.parquet"))) == int(np.ceil(len(tr) / 100)) > 1
    assert ((tr["O"] > 0.75) == (tr["label"] == 1)).all() and (tr["i"] < tr["j"]).all()
    csv = pd.read_csv(tmp_path / "summary.csv")
    totals = csv[csv["trajectory"] == "all"].set_index("split")
    assert totals.loc["train", "pairs"] == len(tr) and totals.loc["val", "pairs"] == len(va)
    csv = csv[csv["trajectory"] != "all"]
    for _, row in csv.iterrows():
        O = np.load(over[row["trajectory"]])
        npos = int((O[np.triu_indices(30, 1)] > 0.75).sum())
        assert row["all_pairs"] == 435 and row["all_positives"] == npos
        assert row["positives"] == row["negatives"] == min(npos, 435 - npos)
        part = tr if row["split"] == "train" else va
        assert (part["trajectory"] == row["trajectory"]).sum() == row["pairs"]
    assert summary["pairs"].sum() == 2 * (len(tr) + len(va))  # trajectories and the splits' `all` rows
    assert (tmp_path / "hist.png").read_bytes()[:4] == b"\x89PNG"
    index = json.loads((dirs["train"] / "index.json").read_text())
    assert index["pairs"] == len(tr)
    # rerun: identical shards (seeded)
    shards.build_shards(
        {"train": {k: over[k] for k in ("a/t00", "a/t01")}, "val": {"b/t00": over["b/t00"]}},
        {"train": tmp_path / "train2", "val": tmp_path / "val2"},
        tmp_path / "s2.csv",
        tmp_path / "h2.png",
        sampling=paper_sampling(),
        seed=5,
        pairs_per_shard=100,
    )
    pd.testing.assert_frame_equal(tr, shard_files.read_split(tmp_path / "train2"))


# -- hard negatives, the positive time gap and the band, on a planted trajectory ------------------------------
def planted_trajectory(n: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(O, timestamps, poses) of n frames at 3 Hz whose overlap depends on the frame lag only: O = 0.9 within 2
    frames and at lag 10 (a revisit, 3.3 s later), 0.5 (the band) at lags 3-4, 0.2 at lags 5-6, 0.05 beyond.
    Camera k stands at x = 0.2 k m and looks 10 k degrees round the vertical, so a pair of lag L is 0.2 L m and
    10 L degrees apart: within 1.1 m and 55 degrees exactly at lags <= 5."""
    k = np.arange(n)
    lag = np.abs(k[:, None] - k[None, :])
    O = np.select([lag <= 2, lag == 10, lag <= 4, lag <= 6], [0.9, 0.9, 0.5, 0.2], 0.05).astype(np.float32)
    a = np.radians(10.0 * k)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 0], poses[:, 0, 2], poses[:, 2, 0], poses[:, 2, 2] = np.cos(a), np.sin(a), -np.sin(a), np.cos(a)
    poses[:, 0, 3] = 0.2 * k
    return O, k / 3.0, poses


def _sample(s, seed=0):
    from synthloc.pair_sampling import sample_pairs

    O, t, poses = planted_trajectory()
    i, j, o, _ = shards.all_pairs(O, s.threshold)
    ps = sample_pairs(i, j, o, s, rng(seed, "t"), t, poses)
    k = ps.keep
    return i[k], j[k], o[k], (o[k] > s.threshold).astype(int), ps


def test_hard_negatives_come_only_from_close_low_overlap_pairs_in_the_configured_share():
    from synthloc.pair_sampling import pair_geometry

    O, t, poses = planted_trajectory()
    d, ang = pair_geometry(np.array([0, 0]), np.array([5, 6]), poses)
    np.testing.assert_allclose(d, [1.0, 1.2]) and np.testing.assert_allclose(ang, [50.0, 60.0])
    s = paper_sampling(positive_min_gap_s=2.0, hard_share=0.5, hard_max_distance_m=1.1, hard_max_angle_deg=55.0)
    i, j, o, y, ps = _sample(s)
    # positives: only the 10 revisits (lag 10, 3.3 s > 2 s); the 37 pairs within 2 frames are left out
    assert y.sum() == 10 and set((j - i)[y == 1]) == {10}
    assert ps.counts["close_positives_left_out"] == 19 + 18
    # the pool: O < 0.3 within 1.1 m and 55 degrees = the 15 pairs of lag 5 (the closer band pairs never count)
    assert ps.counts["hard_pool"] == 15 and ps.counts["band_pairs"] == 17 + 16
    assert ps.hard.sum() == 5 and set((j - i)[ps.hard]) == {5} and (o[ps.hard] < 0.3).all()
    assert (y[ps.hard] == 0).all() and (y == 0).sum() == 10  # balanced: 5 hard + 5 random negatives
    # a short pool gives all it has: gap 0 -> 47 positives, 47 negatives of which all 15 pool pairs are hard
    i, j, o, y, ps = _sample(paper_sampling(hard_share=1.0, hard_max_distance_m=1.1, hard_max_angle_deg=55.0))
    assert y.sum() == 47 and (y == 0).sum() == 47 and ps.hard.sum() == 15 and set((j - i)[ps.hard]) == {5}
    # seeded: same seed same pairs, another seed other pairs
    a = _sample(s, seed=1)[4].keep
    assert np.array_equal(a, _sample(s, seed=1)[4].keep) and not np.array_equal(a, _sample(s, seed=2)[4].keep)


def test_ignore_band_leaves_no_training_pair_between_the_evaluation_positive_and_T():

    _, _, o, y, ps = _sample(paper_sampling(ignore_band=True))
    assert not ((o >= 0.3) & (o <= 0.75)).any() and ps.counts["band_left_out"] == 33
    assert y.sum() == (y == 0).sum() == 47
    _, _, o, _, ps = _sample(paper_sampling())  # the paper: the band is negative
    assert ((o >= 0.3) & (o <= 0.75)).sum() > 0 and ps.counts["band_left_out"] == 0


def test_positives_respect_the_minimum_gap_in_the_evaluations_seconds():
    from synthloc import protocols

    O, t, _ = planted_trajectory()
    for gap in (0.5, 1.0, 3.0, 10.0 / 3):  # a gap of exactly 10 frames keeps none (pairs more than the gap apart)
        i, j, o, y, _ = _sample(paper_sampling(positive_min_gap_s=gap))
        assert np.all(protocols.pair_mask("revisit", i[y == 1], j[y == 1], t, gap))
        want = int(
            (protocols.pair_mask("revisit", *np.triu_indices(20, 1), t, gap) & (O[np.triu_indices(20, 1)] > 0.75)).sum()
        )
        assert y.sum() == want
    assert want == 0


def test_sampling_needs_the_cameras_and_checks_its_keys():
    from synthloc.pair_sampling import sample_pairs

    O, _, _ = planted_trajectory()
    i, j, o, _ = shards.all_pairs(O, 0.75)
    with pytest.raises(SynthlocError, match="timestamps and poses"):
        sample_pairs(i, j, o, paper_sampling(hard_share=0.5), rng(0, "x"))
    with pytest.raises(SynthlocError, match="shards.hard_negative_share"):
        paper_sampling(hard_share=1.5)
    with pytest.raises(SynthlocError, match="eval.positive_overlap"):
        paper_sampling(threshold=0.2, ignore_band=True)


def test_build_shards_records_the_distributions_of_both_splits(tmp_path):

    O, t, poses = planted_trajectory()
    over, cams = {}, {}
    for name in ("a/t00", "b/t00"):
        p = tmp_path / name / "overlap.npy"
        p.parent.mkdir(parents=True)
        np.save(p, O)
        over[name], cams[name] = p, (t, poses)
    s = paper_sampling(positive_min_gap_s=2.0, hard_share=0.5, hard_max_distance_m=1.1, hard_max_angle_deg=55.0)
    dirs = {"train": tmp_path / "train", "val": tmp_path / "val"}
    summary = shards.build_shards(
        {"train": {"a/t00": over["a/t00"]}, "val": {"b/t00": over["b/t00"]}},
        dirs,
        tmp_path / "summary.csv",
        tmp_path / "hist.png",
        seed=1,
        pairs_per_shard=PAIRS_PER_SHARD,
        sampling=s,
        cameras={"train": {"a/t00": cams["a/t00"]}, "val": {"b/t00": cams["b/t00"]}},
    )
    csv = pd.read_csv(tmp_path / "summary.csv")
    assert len(csv) == 4 and list(csv["trajectory"]) == ["a/t00", "all", "b/t00", "all"]
    for split in ("train", "val"):  # validation pairs are drawn like training pairs
        r = csv[(csv["split"] == split) & (csv["trajectory"] == "all")].iloc[0]
        assert (r["positives"], r["negatives"], r["hard_negatives"], r["hard_share"]) == (10, 10, 5, 0.5)
        assert r["pos_lag_4_10"] == 1.0 and r["pos_lag_1_3"] == 0.0 and r["close_positives_left_out"] == 37
        df = shard_files.read_split(dirs[split])
        neg = df[df["label"] == 0]
        assert r["neg_O_below_0.1"] == pytest.approx((neg["O"] < 0.1).mean())
        assert r["neg_O_0.3_0.75"] == pytest.approx((neg["O"] >= 0.3).mean())
        assert df["hard"].sum() == 5 and (df.loc[df["hard"] == 1, "O"] < 0.3).all()
    assert len(summary) == 4 and (tmp_path / "hist.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(SynthlocError, match="timestamps and poses"):
        shards.build_shards(
            {"train": over, "val": {}},
            dirs,
            tmp_path / "s.csv",
            tmp_path / "h.png",
            sampling=s,
            seed=1,
            pairs_per_shard=9,
        )


def test_cameras_come_from_the_tum_folder_and_must_match_the_overlap(tmp_path):

    folder = tum_folder(tmp_path / "seq", n=4)
    t, poses = shards.read_cameras(folder)
    assert len(t) == 4 and np.allclose(poses[1, 0, 3] - poses[0, 0, 3], 0.05)
    s = paper_sampling(hard_share=0.5)
    p = tmp_path / "o.npy"
    np.save(p, _overlap(5, 0))
    with pytest.raises(SynthlocError, match="5 frames, but the trajectory's cameras have 4"):
        shards.trajectory_pairs("x/t00", "train", p, s, 0, folder)
    np.save(p, _overlap(4, 0))
    tp, _ = shards.trajectory_pairs("x/t00", "train", p, s, 0, folder)
    assert tp.frames == 4


def test_build_shards_refuses_a_trajectory_in_both_splits(tmp_path):
    p = tmp_path / "o.npy"
    np.save(p, _overlap(10, 0))
    with pytest.raises(SynthlocError, match="both the training and validation"):
        shards.build_shards(
            {"train": {"a/t00": p}, "val": {"a/t00": p}},
            {"train": tmp_path / "tr", "val": tmp_path / "va"},
            tmp_path / "s.csv",
            tmp_path / "h.png",
            **PAPER_BUILD,
            seed=0,
        )


def test_bad_overlap_matrix_names_the_file(tmp_path):
    p = tmp_path / "o.npy"
    np.save(p, np.zeros((3, 4), np.float32))
    with pytest.raises(SynthlocError, match=str(p)):
        overlap_file.read(p)


# -- frames and the pair set -----------------------------------------------------------------------------------
def test_pairset_memory_maps_frames_and_gathers_the_right_pixels(tmp_path):
    s = panorama_shards(tmp_path, n_train=2, n=20, size=48)
    ps = shard_files.PairSet(s["train_dir"], s["frames"], 48)
    assert all(isinstance(f, np.memmap) for f in ps.frames)
    assert {Path(f.filename).resolve() for f in ps.frames} == {s["frames"][t].resolve() for t in ps.trajectories}
    # no per-pair (or per-frame) copies are held: besides the maps, only index arrays
    held = sum(v.nbytes for v in vars(ps).values() if isinstance(v, np.ndarray))
    assert held < 40 * len(ps)
    rows = np.array([0, 5, len(ps) - 1])
    a, b, y = ps.fetch(rows)
    for k, r in enumerate(rows):
        full = np.load(s["frames"][ps.trajectories[ps.traj_index[r]]])
        assert np.array_equal(a[k], full[ps.i[r]]) and np.array_equal(b[k], full[ps.j[r]])
        assert y[k] == ps.label[r]
    # pickling (DataLoader workers) does not carry frame data
    import pickle

    assert len(pickle.dumps(ps)) < 40 * len(ps) + 20000


def test_dataloader_workers_read_the_memory_map(tmp_path):
    from torch.utils.data import DataLoader

    s = panorama_shards(tmp_path, n_train=1, n=16, size=48)
    ps = shard_files.PairSet(s["train_dir"], s["frames"], 48)
    batches = [np.arange(0, 8), np.arange(8, 16)]
    got = list(DataLoader(shard_files.PairBatches(ps), batch_size=None, sampler=batches, num_workers=1))
    for rows, (a, b, y) in zip(batches, got):
        ea, eb, ey = ps.fetch(rows)
        assert np.array_equal(a.numpy(), ea) and np.array_equal(b.numpy(), eb) and np.array_equal(y.numpy(), ey)


def test_shard_naming_a_missing_frames_file_or_frame_is_a_clear_error(tmp_path):
    s = panorama_shards(tmp_path, n_train=1, n=16, size=48)
    f = s["frames"]["pano0/t00"]
    np.save(f, np.load(f)[:10])  # now frames 10..15 do not exist
    with pytest.raises(SynthlocError, match=rf"{f}.*frames 0\.\.9"):
        shard_files.PairSet(s["train_dir"], s["frames"], 48)
    f.unlink()
    with pytest.raises(SynthlocError, match=rf"{f}: frames file not found"):
        shard_files.PairSet(s["train_dir"], s["frames"], 48)
    with pytest.raises(SynthlocError, match="pano0/t00"):
        shard_files.PairSet(s["train_dir"], {}, 48)
    with pytest.raises(SynthlocError, match="expects 64 px"):
        shard_files.PairSet(s["val_dir"], s["frames"], 64)


def test_encode_sequence_hha_and_rgb(tmp_path):
    from synthloc.encodings import hha
    from synthloc.io.tum_folder import read_sequence

    folder = tum_folder(tmp_path / "seq", n=3)
    seq = read_sequence(folder)
    out = tmp_path / "hha.npy"
    info = encode_frames.encode_sequence(seq, out, "hha", 32, threads=2, info_path=tmp_path / "hha.json")
    arr = np.load(out, mmap_mode="r")
    assert arr.shape == (3, 32, 32, 3) and arr.dtype == np.uint8
    expect = encode_frames.resize_square(hha(seq.depth(1), seq.intrinsics, gravity_cam=seq.gravity_camera(1)), 32)
    assert np.array_equal(arr[1], expect)
    assert json.loads((tmp_path / "hha.json").read_text())["gravity"].startswith("pose")
    assert info["frames"] == 3
    # one thread gives the same bytes
    encode_frames.encode_sequence(seq, tmp_path / "hha1.npy", "hha", 32, threads=1)
    assert (tmp_path / "hha1.npy").read_bytes() == out.read_bytes()
    encode_frames.encode_sequence(seq, tmp_path / "rgb.npy", "rgb", 32, threads=2)
    assert np.array_equal(np.load(tmp_path / "rgb.npy")[2], encode_frames.resize_square(seq.rgb(2), 32))
    # without gravity the HHA estimates it, and says so
    seq2 = read_sequence(tum_folder(tmp_path / "seq2", n=2, gravity=False))
    info = encode_frames.encode_sequence(seq2, tmp_path / "h2.npy", "hha", 32, info_path=tmp_path / "h2.json")
    assert info["gravity"] == "estimated"
    with pytest.raises(SynthlocError, match="modality"):
        encode_frames.encode_sequence(seq, tmp_path / "x.npy", "depth", 32)
    # from the folder, as the rule calls it
    info = encode_frames.encode_frames(folder, tmp_path / "f.npy", "hha", 32, info_path=tmp_path / "f.json")
    assert info["sequence"] == str(folder) and (tmp_path / "f.npy").read_bytes() == out.read_bytes()
