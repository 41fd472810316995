"""Frame arrays and balanced pair shards (synthloc.shards) on tiny generated data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from synthloc import shards
from synthloc.geometry import Intrinsics, write_camera_yaml
from synthloc.io.images import write_depth_png, write_rgb_png
from synthloc.io.tum_folder import write_gravity, write_sequence_lists
from synthloc.utils import SynthlocError, rng


# -- tiny data shared by the learning tests (imported by test_siamese / test_descriptors) ---------------------
def panorama_trajectory(
    root: Path, tid: str, n: int = 40, size: int = 48, seed: int = 0, modality: str = "hha"
) -> tuple[Path, Path]:
    """A camera panning along a random smooth panorama: frames (uint8 n x size x size x 3) and an overlap
    matrix O_ij = max(0, 1 - |x_i - x_j| / size) (x = crop offset), as the frames and overlap stages write them.
    The task is learnable (overlapping crops share texture), so training on it must make progress."""
    import cv2

    r = np.random.default_rng(seed)
    width = size * 4
    pano = r.integers(0, 256, (size // 4, width // 4, 3)).astype(np.uint8)
    pano = cv2.GaussianBlur(cv2.resize(pano, (width, size), interpolation=cv2.INTER_CUBIC), (0, 0), 1.5)
    x = np.linspace(0, width - size, n).astype(int)
    frames = np.stack([pano[:, xi : xi + size] for xi in x])
    O = np.clip(1 - np.abs(x[:, None] - x[None, :]) / size, 0, 1).astype(np.float32)
    fpath = root / "frames" / tid / f"{modality}.npy"
    opath = root / "overlap" / tid / "overlap.npy"
    fpath.parent.mkdir(parents=True, exist_ok=True)
    opath.parent.mkdir(parents=True, exist_ok=True)
    np.save(fpath, frames)
    np.save(opath, O)
    return fpath, opath


def panorama_shards(root: Path, n_train: int = 3, n: int = 40, size: int = 48) -> dict:
    """Train/val pair shards over panorama trajectories; returns the paths a Siamese run needs."""
    train = {f"pano{k}/t00": panorama_trajectory(root, f"pano{k}/t00", n, size, seed=k)[1] for k in range(n_train)}
    val = {"panoval/t00": panorama_trajectory(root, "panoval/t00", n, size, seed=100)[1]}
    dirs = {"train": root / "pairs" / "train", "val": root / "pairs" / "val"}
    shards.build_shards({"train": train, "val": val}, dirs, root / "summary.csv", root / "hist.png", 0.75, seed=3)
    frames = shards.frames_paths(root / "frames", list(train) + list(val), "hha")
    return {"train_dir": dirs["train"], "val_dir": dirs["val"], "frames": frames}


def tum_folder(root: Path, n: int = 4, w: int = 80, h: int = 60, gravity: bool = True, seed: int = 0) -> Path:
    """A tiny TUM RGB-D folder: a tilted plane in front of the camera plus a box, random colour images."""
    root.mkdir(parents=True, exist_ok=True)
    K = Intrinsics(w, h, 0.8 * w, 0.8 * w, (w - 1) / 2, (h - 1) / 2)
    r = np.random.default_rng(seed)
    t = 1.0 + np.arange(n) / 30.0
    dn, rn, poses = [], [], []
    vv, uu = np.mgrid[0:h, 0:w]
    for k in range(n):
        depth = 1.5 + 0.01 * vv + 0.1 * k
        depth[h // 3 : h // 2, w // 3 : w // 2] -= 0.4
        depth[0, 0] = 0.0
        d_name, r_name = f"depth/{t[k]:.6f}.png", f"rgb/{t[k]:.6f}.png"
        write_depth_png(root / d_name, depth)
        write_rgb_png(root / r_name, r.integers(0, 256, (h, w, 3), dtype=np.uint8))
        T = np.eye(4)
        T[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)  # camera looking along world +y
        T[0, 3] = 0.05 * k
        T[2, 3] = 1.3
        dn.append(d_name)
        rn.append(r_name)
        poses.append(T)
    write_sequence_lists(root, t, dn, rn, np.stack(poses))
    write_camera_yaml(root / "camera.yaml", K)
    if gravity:
        write_gravity(root / "gravity.txt")
    return root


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
    k = shards.balanced_indices(y, rng(1, "x"))
    assert len(k) == 60 and y[k].sum() == 30 and len(np.unique(k)) == 60
    assert (y[k] == 1).sum() == 30  # every positive kept
    k = shards.balanced_indices(y, rng(1, "x"), max_pairs=20)
    assert len(k) == 20 and y[k].sum() == 10
    # more positives than negatives: all negatives, as many positives
    k = shards.balanced_indices(1 - y, rng(1, "x"))
    assert len(k) == 60 and (1 - y)[k].sum() == 30
    # seeded: same seed -> same sample, different seed -> different sample
    a = shards.balanced_indices(y, rng(1, "x"))
    assert np.array_equal(a, shards.balanced_indices(y, rng(1, "x")))
    assert not np.array_equal(a, shards.balanced_indices(y, rng(2, "x")))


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
        0.75,
        seed=5,
        pairs_per_shard=100,
    )
    tr, va = shards.read_split(dirs["train"]), shards.read_split(dirs["val"])
    assert set(tr["trajectory"]) == {"a/t00", "a/t01"} and set(va["trajectory"]) == {"b/t00"}
    assert list(tr.columns) == ["trajectory", "i", "j", "O", "label"]
    assert len(list(dirs["train"].glob("part-*.parquet"))) == int(np.ceil(len(tr) / 100)) > 1
    assert ((tr["O"] > 0.75) == (tr["label"] == 1)).all() and (tr["i"] < tr["j"]).all()
    csv = pd.read_csv(tmp_path / "summary.csv")
    for _, row in csv.iterrows():
        O = np.load(over[row["trajectory"]])
        npos = int((O[np.triu_indices(30, 1)] > 0.75).sum())
        assert row["all_pairs"] == 435 and row["all_positives"] == npos
        assert row["positives"] == row["negatives"] == min(npos, 435 - npos)
        part = tr if row["split"] == "train" else va
        assert (part["trajectory"] == row["trajectory"]).sum() == row["pairs"]
    assert summary["pairs"].sum() == len(tr) + len(va)
    assert (tmp_path / "hist.png").read_bytes()[:4] == b"\x89PNG"
    index = json.loads((dirs["train"] / "index.json").read_text())
    assert index["pairs"] == len(tr)
    # rerun: identical shards (seeded)
    shards.build_shards(
        {"train": {k: over[k] for k in ("a/t00", "a/t01")}, "val": {"b/t00": over["b/t00"]}},
        {"train": tmp_path / "train2", "val": tmp_path / "val2"},
        tmp_path / "s2.csv",
        tmp_path / "h2.png",
        0.75,
        seed=5,
        pairs_per_shard=100,
    )
    pd.testing.assert_frame_equal(tr, shards.read_split(tmp_path / "train2"))


def test_build_shards_refuses_a_trajectory_in_both_splits(tmp_path):
    p = tmp_path / "o.npy"
    np.save(p, _overlap(10, 0))
    with pytest.raises(SynthlocError, match="both the training and validation"):
        shards.build_shards(
            {"train": {"a/t00": p}, "val": {"a/t00": p}},
            {"train": tmp_path / "tr", "val": tmp_path / "va"},
            tmp_path / "s.csv",
            tmp_path / "h.png",
        )


def test_bad_overlap_matrix_names_the_file(tmp_path):
    p = tmp_path / "o.npy"
    np.save(p, np.zeros((3, 4), np.float32))
    with pytest.raises(SynthlocError, match=str(p)):
        shards.read_overlap(p)


# -- frames and the pair set -----------------------------------------------------------------------------------
def test_pairset_memory_maps_frames_and_gathers_the_right_pixels(tmp_path):
    s = panorama_shards(tmp_path, n_train=2, n=20, size=48)
    ps = shards.PairSet(s["train_dir"], s["frames"], 48)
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
    ps = shards.PairSet(s["train_dir"], s["frames"], 48)
    batches = [np.arange(0, 8), np.arange(8, 16)]
    got = list(DataLoader(shards.PairBatches(ps), batch_size=None, sampler=batches, num_workers=1))
    for rows, (a, b, y) in zip(batches, got):
        ea, eb, ey = ps.fetch(rows)
        assert np.array_equal(a.numpy(), ea) and np.array_equal(b.numpy(), eb) and np.array_equal(y.numpy(), ey)


def test_shard_naming_a_missing_frames_file_or_frame_is_a_clear_error(tmp_path):
    s = panorama_shards(tmp_path, n_train=1, n=16, size=48)
    f = s["frames"]["pano0/t00"]
    np.save(f, np.load(f)[:10])  # now frames 10..15 do not exist
    with pytest.raises(SynthlocError, match=rf"{f}.*frames 0\.\.9"):
        shards.PairSet(s["train_dir"], s["frames"], 48)
    f.unlink()
    with pytest.raises(SynthlocError, match=rf"{f}: frames file not found"):
        shards.PairSet(s["train_dir"], s["frames"], 48)
    with pytest.raises(SynthlocError, match="pano0/t00"):
        shards.PairSet(s["train_dir"], {}, 48)
    with pytest.raises(SynthlocError, match="expects 64 px"):
        shards.PairSet(s["val_dir"], s["frames"], 64)


def test_encode_sequence_hha_and_rgb(tmp_path):
    from synthloc.encodings import hha
    from synthloc.io.tum_folder import read_sequence

    folder = tum_folder(tmp_path / "seq", n=3)
    seq = read_sequence(folder)
    out = tmp_path / "hha.npy"
    info = shards.encode_sequence(seq, out, "hha", 32, threads=2, info_path=tmp_path / "hha.json")
    arr = np.load(out, mmap_mode="r")
    assert arr.shape == (3, 32, 32, 3) and arr.dtype == np.uint8
    expect = shards.resize_square(hha(seq.depth(1), seq.intrinsics, gravity_cam=seq.gravity_camera(1)), 32)
    assert np.array_equal(arr[1], expect)
    assert json.loads((tmp_path / "hha.json").read_text())["gravity"].startswith("pose")
    assert info["frames"] == 3
    # one thread gives the same bytes
    shards.encode_sequence(seq, tmp_path / "hha1.npy", "hha", 32, threads=1)
    assert (tmp_path / "hha1.npy").read_bytes() == out.read_bytes()
    shards.encode_sequence(seq, tmp_path / "rgb.npy", "rgb", 32, threads=2)
    assert np.array_equal(np.load(tmp_path / "rgb.npy")[2], shards.resize_square(seq.rgb(2), 32))
    # without gravity the HHA estimates it, and says so
    seq2 = read_sequence(tum_folder(tmp_path / "seq2", n=2, gravity=False))
    info = shards.encode_sequence(seq2, tmp_path / "h2.npy", "hha", 32, info_path=tmp_path / "h2.json")
    assert info["gravity"] == "estimated"
    with pytest.raises(SynthlocError, match="modality"):
        shards.encode_sequence(seq, tmp_path / "x.npy", "depth", 32)
    # from the folder, as the rule calls it
    info = shards.encode_frames(folder, tmp_path / "f.npy", "hha", 32, info_path=tmp_path / "f.json")
    assert info["sequence"] == str(folder) and (tmp_path / "f.npy").read_bytes() == out.read_bytes()
