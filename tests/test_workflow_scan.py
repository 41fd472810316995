"""The scan stage in the shared smoke run (issue 23): the kitchen's query frames relocalised in the scan of its
mapping frames, predictions that evo reads, one row per query (refused ones listed), capture feedback, figures and
the report's section."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from synthloc.io.poses import read_tum_poses

pytestmark = pytest.mark.workflow
PNG = b"\x89PNG\r\n\x1a\n"


def test_scan_outputs_and_report(smoke_results):
    from evo.tools import file_interface

    scan = smoke_results / "scans" / "kitchen"
    run = scan / "reloc"
    q_t, q_T = read_tum_poses(scan / "query" / "groundtruth.txt")
    m_t, m_T = read_tum_poses(scan / "map" / "groundtruth.txt")
    assert len(q_t) == 5 and len(m_t) == 13  # the smoke selection: k = 500, 600, ... 900 and 0, 40, ... 480
    assert not set(np.round(q_t, 6)) & set(np.round(m_t, 6))
    traj = file_interface.read_tum_trajectory_file(str(run / "predictions.txt"))
    assert traj.num_poses == 5 and np.allclose(traj.timestamps, q_t)  # every query, refused ones included
    tab = pd.read_csv(run / "predictions.csv")
    assert set(tab["status"]) <= {"relocalised", "not relocalised"} and len(tab) == 5
    assert {"confidence", "t_m", "coarse_t_m", "predicted_nearest_mapping_m", "nearest_mapping_m"} <= set(tab)
    s = json.loads((run / "summary.json").read_text())
    th = s["threshold"]["threshold"]
    assert ((tab["confidence"] >= th) == (tab["status"] == "relocalised")).all()
    assert s["threshold"]["n_frames"] == 13  # chosen on the mapping frames, never on the queries
    cap = json.loads((run / "capture.json").read_text())
    assert cap["mapping_frames"] == 13 and cap["mesh_faces"] > 1000 and 0 <= cap["refit_share"] <= 1
    assert cap["observed_free_m3"] > 1 and cap["mesh_boundary_m"] > 0
    for f in ("top.png", "cdf.png"):
        assert (scan / f).read_bytes()[:8] == PNG
    text = (smoke_results / "report.md").read_text()
    assert "Bring your scan" in text and "### Scan kitchen" in text and "scans/kitchen/top.png" in text
