"""The scan's baseline, ICP from the nearest mapping pose by descriptor (issue 23 part 4): for a query turned 40 deg
from the mapping view it stands at, the chain's turned candidates recover it and the top-1 retrieved pose refined
alone does not, so the paired difference (chain minus baseline) in share within 5 cm / 5 deg comes out positive
with its interval above 0; where the nearest pose is already right both give the same pose; the CLI writes the
baseline's TUM file (evo reads it), its CSV columns and the summary's `baselines` block, and `--no-baselines`
leaves them out."""

import json

import numpy as np
import pandas as pd
import pytest
from helpers.scan import BLOCK, ROOM_A, Frames, K, cli, offset, scan_options, two_passes, write_folder

from synthloc.scan.candidates import locate, nearest_icp, turned
from synthloc.scan.evaluate import evaluate, pose_errors
from synthloc.scan.scanmap import build_map


def turned_queries() -> np.ndarray:
    """Mapping poses turned by +-40 deg about their camera's vertical, kept where every mapping frame is at least
    30 deg away in rotation (a box room's other views can come close to a turned one)."""
    mapping = two_passes()
    q = turned(mapping, [40, -40])
    far = [pose_errors(np.repeat(T[None], len(mapping), 0), mapping)[1].min() >= 30 for T in q]
    return q[np.asarray(far)]


@pytest.fixture(scope="module")
def map_a():
    frames = Frames(ROOM_A, two_passes())
    return frames, build_map(frames, np.arange(len(frames)), BLOCK)


def test_where_the_nearest_pose_is_right_both_agree(map_a):
    """Queries 2 cm / 2 deg from a mapping frame: retrieval's top-1 views the same block, and ICP from it alone
    lands where the full chain does (within 5 mm / 0.3 deg), both within 1 cm / 0.5 deg of the truth; the paired
    difference in share is 0."""
    frames, scan_map = map_a
    truth = np.stack([offset(T, 0.02, 2.0, seed=k) for k, T in enumerate(frames.poses)])
    q = Frames(ROOM_A, truth)
    chain, base = [], []
    for i in range(len(q)):
        r, idx = locate(scan_map, q.depth(i), K, BLOCK)
        assert idx[0] % 7 == i % 7  # that frame or the other pass's view of the same block
        chain.append(r.T_wc)
        base.append(nearest_icp(scan_map, q.depth(i), K, idx[0]))
    Tc, Tb = np.stack(chain), np.stack([f.T_wc for f in base])
    t, r = pose_errors(Tc, Tb)
    assert t.max() < 0.005 and r.max() < 0.3, (t, r)
    t, r = pose_errors(Tb, truth)
    assert t.max() < 0.01 and r.max() < 0.5, (t, r)
    conf = np.array([f.inlier_fraction for f in base])
    ev = evaluate(q.timestamps, Tc, Tc, truth, conf, 0.5, BLOCK, {"nearest_icp": (Tb, conf)})
    d = ev["baselines"]["nearest_icp"]["full_chain_minus_baseline"]["within_5cm_5deg"]
    assert d["diff"] == 0 and d["low"] == 0 and d["high"] == 0
    assert ev["baselines"]["nearest_icp"]["verdict"] == "not shown either way"


@pytest.fixture(scope="module")
def turned_folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("scan_baseline")
    queries = Frames(ROOM_A, turned_queries())
    return write_folder(root / "map", Frames(ROOM_A, two_passes())), write_folder(root / "query", queries), queries


def test_turned_queries_beat_the_nearest_pose_baseline(turned_folders, tmp_path):
    """Queries turned 40 deg: the chain (every mapping frame a candidate, turned by the default yaws) recovers
    them, ICP from the top-1 retrieved pose does not; the summary's paired difference in share within 5 cm / 5 deg
    is positive with its interval above 0 (verdict `full chain better`), in median translation error negative;
    evo reads baseline_nearest_icp.txt; the CSV has the baseline's columns; its ICP has a wall time of its own; the
    report's scan section shows the baseline's row and says the chain beats it."""
    from evo.tools import file_interface

    map_dir, query_dir, queries = turned_folders
    n = len(queries)
    assert n >= 10
    out = tmp_path / "o"
    assert cli("scan", map_dir, query_dir, "--out", out, *scan_options(), "--candidates", "14") == 0
    base = file_interface.read_tum_trajectory_file(str(out / "baseline_nearest_icp.txt"))
    assert base.num_poses == n and np.allclose(base.timestamps, queries.timestamps)
    tab = pd.read_csv(out / "predictions.csv")
    cols = {"nearest_icp_t_err_m", "nearest_icp_r_err_deg", "nearest_icp_confidence", "nearest_icp_mapping_timestamp"}
    assert cols <= set(tab)
    chain_right = (tab["t_m"] <= 0.05) & (tab["r_deg"] <= 5)
    base_right = (tab["nearest_icp_t_err_m"] <= 0.05) & (tab["nearest_icp_r_err_deg"] <= 5)
    assert chain_right.mean() >= 0.9 and base_right.mean() <= 0.1, (chain_right.mean(), base_right.mean())
    s = json.loads((out / "summary.json").read_text())
    b = s["baselines"]["nearest_icp"]
    assert b["poses"] == "baseline_nearest_icp.txt" and b["n_queries"] == n
    share = b["full_chain_minus_baseline"]["within_5cm_5deg"]
    assert share["diff"] > 0.8 and share["low"] > 0 and share["high"] >= share["low"]
    assert b["full_chain_minus_baseline"]["median_t_m"]["diff"] < -0.1
    assert b["verdict"] == "full chain better"
    assert b["measures"]["within_5cm_5deg"]["point"] == pytest.approx(base_right.mean())
    assert "baselines" not in s["evaluation"]
    assert s["timing_s"]["baseline_nearest_icp_s"] > 0 and "baseline_nearest_icp_per_query_s" in s["timing_s"]
    # the report's scan section: the baseline's row and the paired difference, saying plainly who wins
    from synthloc.report.common import Doc, Inputs
    from synthloc.report.scan import section_scans

    doc = Doc(tmp_path / "report.md")
    section_scans(doc, Inputs(scans=["planted"], scan_runs=[str(out)]), {"scan": BLOCK})
    text = "\n".join(doc.lines)
    assert "| baseline: ICP from the top-1 retrieved mapping pose alone |" in text
    assert "Full chain minus baseline: ICP from the top-1 retrieved mapping pose alone" in text
    assert "the full chain beats it (the interval lies above 0)" in text
    th = s["threshold"]  # the threshold's evidence: the folds' frames and their impostors, the rule that set it
    assert th["n_impostors"] > 0 and f"and {th['n_impostors']} impostor relocalisations" in text
    assert f"set by the {th['set_by'].replace('_', '-')} rule" in text
    # the CDF figure draws the baseline beside refined and coarse
    from synthloc.scan.figures import plot_scan

    plot_scan(out, tmp_path / "top.png", tmp_path / "cdf.png")
    assert (tmp_path / "cdf.png").stat().st_size > 0


def test_no_baselines_writes_none(turned_folders, tmp_path):
    """`--no-baselines` (scan.baselines: false): no baseline file, columns, summary block or timing."""
    map_dir, query_dir, _ = turned_folders
    out = tmp_path / "o"
    assert cli("scan", map_dir, query_dir, "--out", out, *scan_options(), "--no-baselines") == 0
    assert not (out / "baseline_nearest_icp.txt").exists()
    assert not any(c.startswith("nearest_icp_") for c in pd.read_csv(out / "predictions.csv"))
    s = json.loads((out / "summary.json").read_text())
    assert "baselines" not in s and "baseline_nearest_icp_s" not in s["timing_s"]
