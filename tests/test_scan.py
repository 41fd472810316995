"""Bring your scan (synthloc.scan): ICP recovers a planted offset in a synthetic box room, a perfect guess stays put,
a query from another room is refused by the threshold chosen on the mapping frames, the block-bootstrap medians
and the threshold rule on planted values, the CLI end to end (evo reads its predictions), and bad input in one
line naming the file."""

import numpy as np
import pytest
from helpers.scan import BLOCK, ROOM_A, Frames, K, cli, offset, room_mesh, scan_options, two_passes, views, write_folder

from synthloc.geometry import Intrinsics, look_at
from synthloc.render import Renderer
from synthloc.scan.candidates import locate
from synthloc.scan.evaluate import pose_errors, weighted_median
from synthloc.scan.refine import ICPSettings, MapTarget, query_points, refine
from synthloc.scan.scanmap import build_map
from synthloc.scan.threshold import choose_threshold, false_accept_floor, leave_block_out
from synthloc.utils import SynthlocError

# room B: another shape than room A (helpers.scan), other furniture (same floor height)
ROOM_B = room_mesh([3.5, 5.0, 2.8], [((1.5, 4.2, 0.3), (2.0, 0.8, 0.6), 0), ((0.4, 1.0, 1.2), (0.6, 1.6, 2.4), 0)])


@pytest.fixture(scope="module")
def target_a() -> MapTarget:
    return MapTarget.from_mesh(*ROOM_A, ICPSettings.from_block(BLOCK), seed=0)


@pytest.fixture(scope="module")
def scene_a():
    """Room A's mapping frames, their threshold (leave-block-out) and the map of all of them."""
    frames = Frames(ROOM_A, two_passes())
    th = leave_block_out(frames, np.arange(len(frames)), BLOCK)
    return frames, th, build_map(frames, np.arange(len(frames)), BLOCK)


@pytest.mark.parametrize("start", [(0.10, 5.0), (0.0, 0.0)], ids=["planted_offset", "perfect_guess"])
def test_icp_recovers_the_pose(target_a, start):
    """From 10 cm / 5 deg off (and from the true pose itself) the refined pose of views into the room's corners
    is within 1 cm / 0.5 deg of the planted one, with nearly all points inliers."""
    corners = np.array([[0.2, 0.2, 0.4], [4.8, 0.2, 0.4], [4.8, 3.8, 0.4], [0.2, 3.8, 0.4]])
    for k, T_true in enumerate(look_at(np.array([2.4, 1.8, 1.3]) + 0.1 * np.arange(4)[:, None], corners)):
        depth = Renderer(*ROOM_A, K, colour=False).depth(T_true)
        T0 = offset(T_true, *start, seed=k)
        fit = refine(target_a, query_points(depth, K, target_a.settings), T0)
        t, r = pose_errors(fit.T_wc[None], T_true[None])
        t0, _ = pose_errors(T0[None], T_true[None])
        assert t[0] < 0.01 and r[0] < 0.5, (k, t0[0], t[0], r[0])
        assert fit.inlier_fraction > 0.9 and (fit.iterations > 0 or start == (0.0, 0.0))


def test_another_room_is_refused(scene_a):
    """Queries in room A between the mapping views are accepted and right; queries rendered in room B, relocalised
    against A's map, get confidences below the threshold that A's mapping frames chose."""
    frames, th, scan_map = scene_a
    assert np.isfinite(th.value) and 0 < th.value <= 1
    poses = views(0.12, 0.5, 1.27)
    a, b = Frames(ROOM_A, poses), Frames(ROOM_B, poses)
    right = [locate(scan_map, a.depth(i), K, BLOCK)[0] for i in range(len(a))]
    wrong = [locate(scan_map, b.depth(i), K, BLOCK)[0] for i in range(len(b))]
    t, r = pose_errors(np.stack([x.T_wc for x in right]), poses)
    conf_a = np.array([x.confidence for x in right])
    conf_b = np.array([x.confidence for x in wrong])
    assert ((conf_a >= th.value) & (t < 0.05) & (r < 5)).mean() >= 5 / 6, (conf_a, t, r, th.value)
    assert (conf_b < th.value).all(), (conf_b, th.value)


def test_choose_threshold_on_planted_confidences():
    """The lowest confidence whose accepted set is >= 95 % right; none reachable gives inf (all refused)."""
    conf = np.array([0.1, 0.2, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9])
    right = np.array([0, 1, 0, 1, 1, 1, 1, 1], bool)
    assert choose_threshold(conf, right, 0.95) == 0.5
    assert choose_threshold(conf, right, 0.8) == 0.2  # 6 of 7 right from 0.2 up (5 of 6 from 0.3 up: also)
    assert choose_threshold(conf, np.zeros(8, bool), 0.95) == np.inf
    assert choose_threshold(np.array([0.4, 0.4, 0.9]), np.array([1, 0, 1], bool), 0.95) == 0.9  # ties go together


def test_false_accept_floor_on_planted_confidences():
    """The lowest threshold that accepts at most the given share of planted wrong answers; none: -inf."""
    wrong = np.array([0.9, 0.1, 0.5, 0.3, 0.7, 0.2, 0.6, 0.4, 0.8, 0.35])
    assert 0.9 < false_accept_floor(wrong, 0.05) < 0.9 + 1e-12  # 10 wrong: none may pass, just above the largest
    c = false_accept_floor(wrong, 0.2)  # 2 of 10 may pass: 0.9 and 0.8; 0.7 must not
    assert 0.7 < c <= 0.8 and ((wrong >= c).sum(), (wrong >= 0.7).sum()) == (2, 3)
    assert false_accept_floor(np.zeros(0), 0.05) == -np.inf and false_accept_floor(wrong, 1.0) == -np.inf


def test_impostors_bring_wrong_answers_to_the_threshold(scene_a):
    """Room A's mapping frames relocalised with their own neighbourhood withheld come back mostly wrong, and the
    threshold accepts no more than threshold_false_accept of the wrong answers; without impostors the threshold is
    the precision rule's alone and rests on the folds' few wrong frames."""
    frames, th, _ = scene_a
    s = th.summary()
    assert s["n_impostors"] == len(frames) and s["n_impostors"] - s["impostors_right"] >= len(frames) // 2, s
    assert th.value >= th.by_false_accept and th.value >= th.by_precision
    wrong = np.concatenate([th.confidence[~th.right], th.impostor_confidence[~th.impostor_right]])
    assert (wrong >= th.value).mean() <= BLOCK["threshold_false_accept"] + 1e-9, (np.sort(wrong), th.value)
    off = leave_block_out(frames, np.arange(len(frames)), {**BLOCK, "threshold_impostors": False})
    assert off.summary()["n_impostors"] == 0 and off.value == off.by_precision <= th.value


def test_weighted_median_is_the_median_of_the_repeated_frames():
    """Under integer multiplicities the weighted median is np.median of the frames repeated that often."""
    rng = np.random.default_rng(3)
    x = rng.random(9)
    W = rng.integers(0, 4, size=(20, 9))
    W[:, 0] += 1
    got = weighted_median(x, W)
    want = [np.median(np.repeat(x, w)) for w in W]
    assert np.allclose(got, want)
    assert weighted_median(x, np.ones((1, 9)))[0] == np.median(x)


def test_depth_of_the_wrong_size_is_one_line_naming_the_frame():
    with pytest.raises(SynthlocError, match=r"query frame 7\.png: depth is 40x30, camera is 80x60") as e:
        query_points(np.ones((30, 40), np.float32), K, ICPSettings.from_block(BLOCK), where="query frame 7.png")
    assert "\n" not in str(e.value)


# -- the CLI on TUM folders ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def folders(tmp_path_factory, scene_a):
    frames = scene_a[0]
    root = tmp_path_factory.mktemp("scan")
    queries = Frames(ROOM_A, np.concatenate([views(0.12, 0.5, 1.27), views(-0.12, 0.5, 1.27)[:1]]))
    return write_folder(root / "map", frames), write_folder(root / "query", queries), queries, root


def test_scan_cli_end_to_end(folders, tmp_path, capsys):
    """predictions.txt has one row per query (evo reads it), in the mapping frame; the CSV lists every query with
    a status; with ground truth the summary has refined and coarse medians with intervals."""
    import json

    import pandas as pd
    from evo.tools import file_interface

    map_dir, query_dir, queries, _ = folders
    assert cli("scan", map_dir, query_dir, "--out", tmp_path / "o", *scan_options()) == 0
    assert "of 8 queries relocalised" in capsys.readouterr().out
    est = file_interface.read_tum_trajectory_file(str(tmp_path / "o" / "predictions.txt"))
    assert est.num_poses == 8 and np.allclose(est.timestamps, queries.timestamps)
    assert np.abs(est.positions_xyz - queries.poses[:, :3, 3]).max() < 0.05
    base = file_interface.read_tum_trajectory_file(str(tmp_path / "o" / "baseline_nearest_icp.txt"))
    assert base.num_poses == 8 and np.allclose(base.timestamps, queries.timestamps)
    table = pd.read_csv(tmp_path / "o" / "predictions.csv")
    assert len(table) == 8 and set(table["status"]) <= {"relocalised", "not relocalised"}
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    med = summary["evaluation"]["refined"]["median_t_m"]
    assert med["point"] < 0.02 and med["low"] <= med["point"] <= med["high"]
    assert summary["evaluation"]["coarse"]["median_t_m"]["point"] > med["point"]
    diff = summary["evaluation"]["refined_minus_coarse"]["median_t_m"]
    assert diff["diff"] < 0 and diff["low"] <= diff["high"]
    assert {"threshold_s", "relocalise_s", "map_fuse_s"} <= set(summary["timing_s"])


def test_scan_cli_without_ground_truth_writes_predictions_only(folders, tmp_path):
    map_dir, _, queries, root = folders
    q = write_folder(root / "query_nogt", queries, poses=False)
    assert cli("scan", map_dir, q, "--out", tmp_path / "o", *scan_options()) == 0
    assert (tmp_path / "o" / "predictions.txt").is_file() and not (tmp_path / "o" / "confidence_curve.csv").exists()
    # the baseline without ground truth: its poses and confidences, no errors and no paired difference
    import json

    import pandas as pd

    assert (tmp_path / "o" / "baseline_nearest_icp.txt").is_file()
    cols = set(pd.read_csv(tmp_path / "o" / "predictions.csv"))
    assert "nearest_icp_confidence" in cols and "nearest_icp_t_err_m" not in cols
    base = json.loads((tmp_path / "o" / "summary.json").read_text())["baselines"]["nearest_icp"]
    assert 0 <= base["median_confidence"] <= 1 and "full_chain_minus_baseline" not in base


@pytest.mark.parametrize("bad", ["no_depth", "wrong_size", "wrong_unit"])
def test_scan_cli_bad_query_folder_is_one_line(folders, tmp_path, capsys, bad):
    """A query folder without depth.txt, whose camera.yaml does not match its depth size, or whose depth scale puts
    its depth in kilometres (the import's plausibility check), fails in one line naming the folder or the depth
    file, and writes nothing."""
    map_dir, _, queries, root = folders
    if bad == "no_depth":
        q = tmp_path / "q"
        q.mkdir()
        (q / "camera.yaml").write_text("width: 80\nheight: 60\nfx: 60\nfy: 60\ncx: 39.5\ncy: 29.5\n")
        want = f"{q}: query folder has no depth.txt"
    elif bad == "wrong_size":
        q = write_folder(tmp_path / "q", queries, camera=Intrinsics(160, 120, 120.0, 120.0, 79.5, 59.5))
        want = "depth is 80x60, camera is 160x120"
    else:  # depth_scale 5 for PNGs at 5000 a metre: depth read 1000 times too far
        q = write_folder(tmp_path / "q", queries, scale=5.0)
        want = f"query folder {q}: median depth"
    assert cli("scan", map_dir, q, "--out", tmp_path / "o", *scan_options()) == 1
    err = capsys.readouterr().err.strip()
    assert want in err and len(err.splitlines()) == 1 and err.startswith("synthloc scan: error:")
    if bad == "wrong_size":
        assert str(q / "depth") in err
    assert not (tmp_path / "o").exists()
