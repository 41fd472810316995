"""Ground-truth overlap: the definition of O, exact vs fast, the workflow step's outputs and their bytes."""

import numpy as np
import pytest
from helpers.render import K, box_room, render_scene, tree_bytes, write_scene

from synthloc import overlap, overlap_accuracy, render
from synthloc.geometry import Intrinsics, backproject, look_at, transform
from synthloc.io import tum_folder
from synthloc.schema import complete
from synthloc.utils import SynthlocError

OVERLAP = complete({}, "overlap")  # the schema's settings


def _grid(n, spacing, offset=(0.0, 0.0, 0.0)):
    a = np.arange(n) * spacing
    g = np.stack(np.meshgrid(a, a, indexing="ij"), -1).reshape(-1, 2)
    return np.column_stack([g, np.zeros(len(g))]) + offset


def test_definition_min_of_the_two_counts_over_the_larger_set():
    A = _grid(10, 0.01)  # 100 points, 9 cm square
    B = _grid(5, 0.01)  # 25 points inside A's square
    far = _grid(4, 0.01, (10.0, 0, 0))
    for method in ("exact", "fast"):
        O = overlap.overlap_from_points([A, B, far, np.zeros((0, 3))], eps=0.075, method=method)
        assert O.dtype == np.float32 and O.shape == (4, 4)
        assert np.array_equal(O, O.T)
        assert np.all(np.diag(O) == 1.0)
        # c_AB = points of A within 7.5 cm of B (most), c_BA = 25: O = min / max(|A|, |B|) = 25 / 100
        assert O[0, 1] == pytest.approx(0.25)
        assert O[0, 2] == 0 and O[1, 2] == 0
        assert np.all(O[3, :3] == 0)  # a frame with no points overlaps nothing


def test_exact_uses_a_strict_distance():
    eps = 0.075
    a = np.array([[0.0, 0.0, 0.0]])
    assert overlap.counts_exact([a, a + [eps, 0, 0]], eps)[0, 1] == 0
    assert overlap.counts_exact([a, a + [eps * 0.999, 0, 0]], eps)[0, 1] == 1


def test_counts_exact_by_brute_force():
    rng = np.random.default_rng(0)
    pts = [rng.uniform(0, 0.5, (rng.integers(0, 60), 3)) for _ in range(6)]
    c = overlap.counts_exact(pts, 0.075)
    for i in range(6):
        for j in range(6):
            if len(pts[i]) and len(pts[j]):
                d = np.linalg.norm(pts[i][:, None] - pts[j][None], axis=2)
                assert c[i, j] == int((d.min(axis=1) < 0.075).sum())
            else:
                assert c[i, j] == 0


def test_neighbourhood_sizes():
    inner, boundary = overlap.neighbourhood(0.5)
    assert len(inner) == 27 and len(boundary) == 6
    assert np.all(np.abs(boundary).sum(axis=1) == 2) and np.all(np.abs(boundary).max(axis=1) == 2)
    inner, boundary = overlap.neighbourhood(1 / 3)
    assert len(inner) == 93 and len(boundary) == 30
    assert len(overlap.neighbourhood(0.4)[1]) == 0


def _room_points(n=14, stride=2):
    """Frames of a furnished box room along a circle, noise-free."""
    import trimesh

    V, F, C = box_room()
    block = trimesh.creation.box(extents=(0.8, 0.5, 0.9))
    block.apply_translation((0.8, 0.3, 0.45))
    V = np.concatenate([V, block.vertices])
    F = np.concatenate([F, block.faces + len(box_room()[0])])
    Kc = Intrinsics(160, 120, 120.0, 120.0, 79.5, 59.5)
    r = render.Renderer(V, F, Kc, colour=False)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = np.stack([0.9 * np.cos(a), 0.6 * np.sin(a), np.full(n, 1.4)], 1)
    tgt = np.stack([1.9 * np.cos(a + 0.6), 1.4 * np.sin(a + 0.6), np.full(n, 0.8)], 1)
    T = look_at(pos, tgt)
    return [transform(t, backproject(r.depth(t), Kc, stride=stride)[0]) for t in T], T


def test_exact_and_fast_agree_on_a_room():
    pts, _ = _room_points()
    Oe = overlap.overlap_from_points(pts, method="exact")
    Of = overlap.overlap_from_points(pts, method="fast")
    iu = np.triu_indices(len(pts), 1)
    assert np.array_equal(Of, Of.T) and np.all(np.diag(Of) == 1)
    assert np.abs(Oe - Of)[iu].mean() < 0.01
    assert np.abs(Oe - Of).max() < 0.05
    for t in (0.3, 0.75):
        assert ((Oe[iu] >= t) == (Of[iu] >= t)).mean() >= 0.95
    assert (Oe[iu] > 0.3).any() and (Oe[iu] < 0.05).any()  # the test covers both kinds of pairs


def test_views_of_opposite_walls_do_not_overlap():
    V, F, C = box_room()
    r = render.Renderer(V, F, K, colour=False)
    T = look_at(np.array([[0.0, 0, 1.2], [0.0, 0, 1.2]]), np.array([[1.0, 0, 1.2], [-1.0, 0, 1.2]]))
    pts = [transform(t, backproject(r.depth(t), K)[0]) for t in T]
    for method in ("exact", "fast"):
        O = overlap.overlap_from_points(pts, method=method)
        assert O[0, 1] == 0.0 and O[1, 0] == 0.0


def test_bad_arguments():
    with pytest.raises(SynthlocError, match="overlap.method"):
        overlap.overlap_from_points([np.zeros((1, 3))], method="quick")
    with pytest.raises(SynthlocError, match="voxel_fraction"):
        overlap.overlap_from_points([np.zeros((1, 3))], voxel_fraction=2.0)


def test_compute_overlap_outputs_use_clean_depth_and_rerun_identically(tmp_path):
    import pyarrow.parquet as pq

    write_scene(tmp_path)
    noisy = render_scene(tmp_path, tmp_path / "noisy" / "on", config={"noise": {"enabled": True}})
    clean = render_scene(tmp_path, tmp_path / "clean" / "on")
    outs = []
    for k, folder in enumerate((noisy, clean, noisy)):
        d = tmp_path / f"o{k}"
        O = overlap.compute_overlap(
            folder, d / "overlap.npy", d / "pairs.parquet", d / "overlap.png", **{**OVERLAP, "stride": 2}, threads=2
        )
        outs.append(d)
        assert np.array_equal(np.load(d / "overlap.npy"), O)
    # noise on: overlap comes from depth_gt/, identical to the clean render's
    assert np.array_equal(np.load(outs[0] / "overlap.npy"), np.load(outs[1] / "overlap.npy"))
    assert tree_bytes(outs[0]) == tree_bytes(outs[2])
    O = np.load(outs[0] / "overlap.npy")
    n = len(O)
    t = pq.read_table(outs[0] / "pairs.parquet").to_pandas()
    assert list(t.columns) == ["i", "j", "O"] and len(t) == n * (n - 1) // 2
    assert np.all(t.i < t.j)
    assert np.allclose(t.O, O[t.i, t.j])
    assert (outs[0] / "overlap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    seq = overlap.read_for_overlap(noisy)
    assert seq.meta["depth_dir"] == "depth_gt"
    # the same from the public API on the sequence
    assert np.array_equal(overlap.sequence_overlap(seq, stride=2), O)


def test_real_tum_keyframes_overlap(shared_data):
    seq = tum_folder.read_sequence(
        shared_data / "tum" / "fr3_cabinet_58keyframes", camera=Intrinsics(640, 480, 535.4, 539.2, 320.1, 247.6)
    )
    seq = seq.subsample(4)
    O = overlap.sequence_overlap(seq, stride=8)
    assert O.shape == (len(seq), len(seq))
    assert O[0, 1] > 0.2  # neighbouring keyframes overlap
    assert O[0, -1] > 0.2  # the loop closes
    assert np.median(O[np.triu_indices(len(seq), 1)]) < O[0, 1]


def test_the_run_measures_the_fast_overlap_against_the_exact_one(tmp_path, shared_data):
    import pandas as pd

    from synthloc.io import datasets

    seq = datasets.read_dataset("icl_nuim", shared_data / "icl_nuim" / "living_room_5frames")
    datasets.import_sequence(seq, tmp_path / "seq", source="icl")
    row = overlap_accuracy.accuracy_job(tmp_path / "seq", tmp_path / "acc.csv", n_frames=5, stride=8)
    t = pd.read_csv(tmp_path / "acc.csv")
    assert t.iloc[0]["frames"] == 5 and t.iloc[0]["pairs"] == 10
    assert 0 <= row["mean_abs_diff"] < 0.05 and row["agree_at_0.3"] >= 0.9
