"""Synthetic database views of a scan (issue 23 part 2, synthloc.scan.views): the free space keeps cameras inside
the observed room and out of walls and furniture; views are seeded, free and near the frame they came from; a view
at an unperturbed pose is the mapping frame itself (its descriptor equal to the real frame's); views reach queries
turned away from every mapping frame that the real frames alone do not; and the CLI writes the real-frames-only
baseline beside the chain (and, with views off, the chain with views beside it)."""

import json

import numpy as np
import pandas as pd
import pytest
from helpers.scan import BLOCK, ROOM_A, Frames, K, cli, scan_options, two_passes, write_folder

from synthloc.geometry import Intrinsics
from synthloc.render import Renderer
from synthloc.scan.candidates import locate, turned
from synthloc.scan.evaluate import pose_errors
from synthloc.scan.retrieval import database_from_frames, masked_similarity, top_k
from synthloc.scan.scanmap import build_map, fuse_mesh
from synthloc.scan.views import ViewSettings, view_database, view_poses
from synthloc.schema import complete


def block(**views):
    """The scan block with views on and the masked thumbnail these tests were built on (the default is chosen by
    scan-tune and may change)."""
    return complete({**BLOCK, "descriptor": "depth_masked", "views": {"enabled": True, **views}}, "scan")


@pytest.fixture(scope="module")
def mapping():
    frames = Frames(ROOM_A, two_passes())
    stats = {}
    V, F = fuse_mesh(frames.depths, K, frames.poses, BLOCK, stats)
    return frames, (V, F), stats["free_space"]


def test_free_space_holds_the_cameras_and_not_the_walls(mapping):
    """Every mapping camera centre is free; a point outside the room, one inside a furniture block, one 3 cm from a
    wall and one far from any camera's view (above the ceiling) are not."""
    frames, _, free = mapping
    assert free.free_at(frames.poses[:, :3, 3]).all()
    not_free = np.array([[-1.0, 2.0, 1.3], [4.2, 3.2, 0.6], [2.2, 1.9, 2.47], [2.2, 1.9, 3.5], [np.nan, 0, 0]])
    assert not free.free_at(not_free).any()


def test_masked_similarity_ignores_holes_and_needs_overlap():
    """A frame and a copy with a third of it blanked (a view of a fused map where nobody looked) correlate exactly
    1 over the cells both see, where the plain thumbnail (holes as 0 m) drops well below; an inverted depth
    correlates -1 (scaled by its overlap); a copy blank but for a tenth of it scores -1 (too little overlap)."""
    from synthloc.scan.retrieval import describe

    rng = np.random.default_rng(0)
    d = (1.0 + rng.random((60, 80)).cumsum(axis=1) / 40).astype(np.float32)
    holed = d.copy()
    holed[:, :27] = 0
    tiny = np.zeros_like(d)
    tiny[:, 72:] = d[:, 72:]
    db = np.stack([describe(x, K, "depth_masked", [32, 24]) for x in (holed, 5.0 - d, tiny)])
    sim = masked_similarity(db, describe(d, K, "depth_masked", [32, 24]))
    assert sim[0] == pytest.approx(1.0, abs=1e-6)
    assert -1.0 <= sim[1] < -0.6 and sim[2] == -1.0
    plain = describe(holed, K, "depth_thumbnail", [32, 24]) @ describe(d, K, "depth_thumbnail", [32, 24])
    assert plain < 0.95, plain


def test_view_poses_are_seeded_free_and_near_their_frame(mapping):
    """per_frame views a mapping pose (minus the dropped ones), all in free space, the same on a second call,
    within 5 sigma of their frame's centre and turned at most yaw_range + a few tilt sigmas; with no perturbation
    every view is its frame's pose."""
    frames, _, free = mapping
    st = ViewSettings.from_block(block(per_frame=6))
    P, src, dropped = view_poses(frames.poses, free, st)
    assert len(P) + dropped == 6 * len(frames) and len(P) >= 4 * len(frames)
    assert free.free_at(P[:, :3, 3]).all()
    P2, src2, _ = view_poses(frames.poses, free, st)
    assert np.array_equal(P, P2) and np.array_equal(src, src2)
    t, r = pose_errors(P, frames.poses[src])
    assert t.max() < 5 * st.translation_sigma and r.max() < st.yaw_range + 5 * 1.5 * st.tilt_sigma
    assert t.std() > 0.05 and r.std() > 5  # they do move
    still = ViewSettings.from_block(block(translation_sigma=0.0, yaw_range=0.0, tilt_sigma=0.0))
    P0, src0, dropped0 = view_poses(frames.poses, free, still)
    assert dropped0 == 0 and np.array_equal(P0, frames.poses[src0])


def test_an_unperturbed_noiseless_view_is_the_mapping_frame(mapping):
    """A view at a mapping pose, rendered at full resolution without noise from the room's own mesh, has exactly
    the real frame's descriptor (same pose, camera and descriptor); from the fused mesh (holes where no frame
    looked), and with the Kinect noise at a 320 x 240 sensor, the frame most like it is still its own or the other
    pass's view of the same block."""
    frames, (V, F), free = mapping
    b = block(translation_sigma=0.0, yaw_range=0.0, tilt_sigma=0.0, stride=1, noise=False, per_frame=1)
    kind = b["descriptor"]
    real = database_from_frames(frames.depths, K, frames.poses, frames.timestamps, b)
    exact, stats = view_database(*ROOM_A, K, frames.poses, frames.timestamps, free, b)
    assert stats["n_views"] == len(frames) and (exact.source == "render").all()
    assert np.array_equal(exact.timestamps, frames.timestamps)
    np.testing.assert_allclose(exact.descriptors, real.descriptors, atol=1e-6)
    fused, _ = view_database(V, F, K, frames.poses, frames.timestamps, free, b)
    top = [top_k(real, d, 1, kind)[0] for d in fused.descriptors]
    assert (np.array(top) % 7 == np.arange(len(frames)) % 7).all(), top
    # noise at a sensor's resolution (the model's disparity steps and holes are in its pixels; 80 x 60 is too coarse)
    K4 = Intrinsics(320, 240, 240.0, 240.0, 159.5, 119.5)
    r4 = Renderer(*ROOM_A, K4, colour=False)
    real4 = database_from_frames([r4.depth(T) for T in frames.poses], K4, frames.poses, frames.timestamps, b)
    b_noisy = dict(b, views=dict(b["views"], noise=True))
    noisy, _ = view_database(*ROOM_A, K4, frames.poses, frames.timestamps, free, b_noisy)
    d = np.array([masked_similarity(real4.descriptors[i : i + 1], v)[0] for i, v in enumerate(noisy.descriptors)])
    assert 0.6 < d.min() and d.max() < 1.0 - 1e-6, d  # the noise moves a thumbnail ...
    top = [top_k(real4, v, 1, kind)[0] for v in noisy.descriptors]
    assert (np.array(top) % 7 == np.arange(len(frames)) % 7).all(), top  # ... but not to another block's view


def queries_turned_away() -> np.ndarray:
    """Mapping poses turned by +-35 deg about their camera's vertical, kept where every mapping frame is at least
    25 deg away in rotation."""
    mapping = two_passes()
    q = turned(mapping, [35, -35])
    far = [pose_errors(np.repeat(T[None], len(mapping), 0), mapping)[1].min() >= 25 for T in q]
    return q[np.asarray(far)]


def test_views_reach_queries_the_mapping_frames_do_not(mapping):
    """Without turned candidates (candidate_yaws [0]), queries turned 35 deg from every mapping frame are mostly
    lost over the real frames alone; with views turned up to 45 deg in the database most are found: the share
    within 5 cm / 5 deg rises by at least 30 points, and the winners are views."""
    frames, _, _ = mapping
    q = Frames(ROOM_A, queries_turned_away())
    assert len(q) >= 8
    b = block(per_frame=12, translation_sigma=0.05, yaw_range=45.0, tilt_sigma=2.0)
    b.update(candidate_yaws=[0.0], candidates=8, refine_top=3)
    with_views = build_map(frames, np.arange(len(frames)), b)
    real = with_views.real_only()
    assert (real.database.source == "real").all() and len(with_views.database) > len(real.database)

    def share(scan_map):
        T = np.stack([locate(scan_map, q.depth(i), K, b)[0].T_wc for i in range(len(q))])
        t, r = pose_errors(T, q.poses)
        return float(((t <= 0.05) & (r <= 5)).mean())

    s_views, s_real = share(with_views), share(real)
    assert s_views >= s_real + 0.3, (s_views, s_real)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("scan_views")
    queries = Frames(ROOM_A, queries_turned_away())
    return write_folder(root / "map", Frames(ROOM_A, two_passes())), write_folder(root / "query", queries)


def test_cli_writes_the_real_only_baseline(folders, tmp_path):
    """`synthloc scan` with views: the summary's `views` block counts them, `baselines.real_only` has its measures,
    the paired difference and a verdict; evo reads baseline_real_only.txt; predictions.csv names each query's
    winning candidate's source and has the baseline's columns. With views off the chain with views runs beside it."""
    from evo.tools import file_interface

    map_dir, query_dir = folders
    out = tmp_path / "o"
    opts = scan_options()
    opts[opts.index("--views") + 1] = "{enabled: true, per_frame: 3}"
    assert cli("scan", map_dir, query_dir, "--out", out, *opts) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["views"]["enabled"] and s["views"]["n_views"] > 0 and s["views"]["n_real"] == 14
    base = s["baselines"]["real_only"]
    assert base["verdict"] in ("full chain better", "baseline better", "not shown either way")
    assert "within_5cm_5deg" in base["full_chain_minus_baseline"]
    traj = file_interface.read_tum_trajectory_file(str(out / "baseline_real_only.txt"))
    assert traj.num_poses == len(pd.read_csv(out / "predictions.csv"))
    table = pd.read_csv(out / "predictions.csv")
    assert set(table["candidate_source"]) <= {"real", "render"} and "real_only_confidence" in table
    off = tmp_path / "off"
    assert cli("scan", map_dir, query_dir, "--out", off, *scan_options()) == 0
    s = json.loads((off / "summary.json").read_text())
    assert "real_only" not in s["baselines"] and not s["views"]["enabled"] and s["views"]["n_views"] == 0
    # without views the chain runs with them beside it: the same comparison, the other way round
    assert s["views"]["comparison"] == "with_views" and "within_5cm_5deg" in s["baselines"]["with_views"]["measures"]
    assert (off / "baseline_with_views.txt").is_file()
