"""PoseNet trained on the scan's renders (issue 23, part 3): the PoseNet-alone baseline and PoseNet's pose as one
more candidate of the chain.

Planted answers: the training set is the mapping frames plus the views drawn around them; a perfect PoseNet (its
pose the true one) gives the baseline zero error, and as a candidate it rescues a query whose retrieval was made
to fail; the CLI trains a small one end to end and reports both comparisons beside the chain."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from helpers.scan import BLOCK, ROOM_A, Frames, K, cli, scan_options, two_passes, views, write_folder

from synthloc.scan.candidates import locate
from synthloc.scan.evaluate import pose_errors
from synthloc.scan.posenet import ScanPoseNet, alone, refine_candidate, training_frames
from synthloc.scan.scanmap import build_map
from synthloc.utils import SynthlocError

TRAIN = {"resize": [64, 48], "crop": 48, "width": 0.125, "lrn": False, "optimizer": "adam", "lr": 0.001}
PN = {"enabled": True, "views_per_frame": 2, "stride": 1, "train": {**TRAIN, "epochs": 2, "batch_size": 8}}


@pytest.fixture(scope="module")
def room():
    frames = Frames(ROOM_A, two_passes())
    depths = [frames.depth(i) for i in range(len(frames))]
    block = {**BLOCK, "posenet": PN}
    return frames, depths, build_map(frames, np.arange(len(frames)), block), block


def test_training_frames_are_the_mapping_frames_and_their_views(room):
    frames, depths, scan_map, block = room
    d, P, Kt, dropped = training_frames(scan_map, frames, depths, block)
    n = len(frames)
    assert len(d) == len(P) == n + 2 * n - dropped and dropped < n
    assert np.array_equal(P[:n], frames.poses) and all(x.shape == (K.height, K.width) for x in d) and Kt == K
    assert np.array_equal(d[0], depths[0])
    # the views are other poses: none is a mapping pose
    assert not any(np.allclose(v, m) for v in P[n:] for m in frames.poses)


def test_a_perfect_posenet_rescues_a_query_whose_retrieval_failed(room):
    """With every database frame looking within 120 deg of the query's direction withheld (the candidates' turns
    reach 60 deg) the chain lands elsewhere; the true pose as PoseNet's prediction is the baseline with zero error,
    and as a candidate it wins back the query."""
    frames, _, scan_map, block = room
    T_true = views(0.12, 0.5, 1.27)[:3]
    q = Frames(ROOM_A, T_true)
    rescued = 0
    for i, T in enumerate(T_true):
        d = q.depth(i)
        cos = scan_map.database.poses[:, :3, 2] @ T[:3, 2]  # the cameras' viewing directions
        chain, _ = locate(scan_map, d, K, block, exclude=cos > np.cos(np.radians(120)))
        base = alone(scan_map, d, K, T)
        assert np.array_equal(base.T_wc, T) and base.inlier_fraction > 0.9 and base.iterations == 0
        fit = refine_candidate(scan_map, d, K, T, chain, block)
        t, r = pose_errors(fit.T_wc[None], T[None])
        t0, _ = pose_errors(chain.T_wc[None], T[None])
        assert t[0] < 0.01 and r[0] < 0.5 and fit.inlier_fraction >= chain.fit.inlier_fraction
        rescued += bool(t0[0] > 0.1)
    assert rescued >= 1  # the withheld retrieval really failed somewhere: the candidate did the work


def test_a_wrong_posenet_candidate_never_replaces_a_better_chain_answer(room):
    """PoseNet's pose 2 m and 90 deg off: the chain's own (right) answer is kept."""
    frames, _, scan_map, block = room
    T = views(0.12, 0.5, 1.27)[0]
    d = Frames(ROOM_A, T[None]).depth(0)
    chain, _ = locate(scan_map, d, K, block)
    wrong = T.copy()
    wrong[:3, 3] += [2.0, 0.0, 0.0]
    wrong[:3, :3] = wrong[:3, :3] @ np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    fit = refine_candidate(scan_map, d, K, wrong, chain, block)
    assert fit is chain.fit


def test_the_scan_posenet_trains_and_predicts_poses(room):
    frames, depths, scan_map, block = room
    bad = {**block, "posenet": {**PN, "train": {**TRAIN, "crop": 28}}}
    with pytest.raises(SynthlocError, match=r"config key scan\.posenet\.train\.crop: got 28"):
        ScanPoseNet.train(scan_map, frames, depths, bad)
    net = ScanPoseNet.train(scan_map, frames, depths, block)
    assert net.meta["n_real"] == len(frames) and net.meta["n_views"] > 0 and net.meta["frame_size"] == [64, 48]
    T = net.predict(depths[:3], K)
    R = T[:, :3, :3]
    assert T.shape == (3, 4, 4) and np.isfinite(T).all() and np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-6)
    assert net.timing["train_s"] > 0


def test_cli_reports_posenet_alone_and_as_a_candidate(tmp_path):
    """`synthloc scan --posenet ...`: baseline_posenet.txt and baseline_with_posenet.txt (evo's TUM format), their
    columns, summary blocks with the paired difference, and the timings."""
    from evo.tools import file_interface

    frames = Frames(ROOM_A, two_passes())
    m = write_folder(tmp_path / "map", frames)
    queries = Frames(ROOM_A, views(0.12, 0.5, 1.27))
    qry = write_folder(tmp_path / "query", queries)
    opts = scan_options()
    opts[opts.index("--posenet") + 1] = json.dumps(PN)
    out = tmp_path / "out"
    assert cli("scan", m, qry, "--out", out, *opts) == 0
    s = json.loads((out / "summary.json").read_text())
    for name in ("posenet", "with_posenet"):
        b = s["baselines"][name]
        assert b["n_queries"] == len(queries.poses) and "full_chain_minus_baseline" in b and b["verdict"], b
        traj = file_interface.read_tum_trajectory_file(str(out / f"baseline_{name}.txt"))
        assert traj.num_poses == len(queries.poses)
    tab = pd.read_csv(out / "predictions.csv")
    assert {"posenet_confidence", "with_posenet_t_err_m", "posenet_t_err_m"} <= set(tab)
    # the alternative keeps the better fit: never a lower inlier fraction than the chain's
    assert (tab["with_posenet_confidence"] >= tab["inlier_fraction"] - 1e-9).all()
    assert s["timing_s"]["posenet_train_s"] > 0 and "baseline_with_posenet_s" in s["timing_s"]
