"""PoseNet outputs of the smoke workflow: Table II, predictions evo reads, and PoseNet beating the mean pose."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from synthloc.geometry import rotation_error_deg

pytestmark = pytest.mark.workflow

INPUTS = ["single", "triple", "normals", "jet", "rgb"]
COLUMNS = [
    "method",
    "input",
    "n_test",
    "median_t_m",
    "median_r_deg",
    "mean_t_m",
    "mean_r_deg",
    "p75_t_m",
    "p75_r_deg",
    "p95_t_m",
    "p95_r_deg",
    "within_025m_5deg",
]


@pytest.fixture(scope="module")
def room(smoke_results):
    return smoke_results / "posenet" / "smoke_room"


@pytest.fixture(scope="module")
def table(room):
    return pd.read_csv(room / "table2.csv")


def test_table2_rows_and_columns(table):
    assert list(table.columns) == COLUMNS
    assert table["method"].tolist() == ["PoseNet"] * 5 + ["nearest_neighbour", "mean_pose"]
    assert table["input"].tolist()[:5] == INPUTS
    assert (table["n_test"] == 30).all()  # the smoke test trajectory's kept frames
    assert table[COLUMNS[3:]].notna().all().all()


def test_timings_are_in_side_files(room, table):
    times = pd.read_csv(room / "timing.csv")  # Table II's times, out of table2.csv
    assert list(times.columns) == ["method", "input", "train_s", "infer_ms"]
    assert times[["method", "input"]].equals(table[["method", "input"]])
    assert (times["train_s"][:5] > 0).all() and (times["infer_ms"][:5] > 0).all()
    for kind in INPUTS:
        timing = json.loads((room / kind / "timing.json").read_text())
        assert timing["train_s"] > 0 and timing["infer_ms"] > 0 and timing["images_per_s"] > 0
        assert (room / kind / "train_timing.json").exists()


def test_posenet_beats_the_mean_pose_on_depth(table):
    mean = table[table["method"] == "mean_pose"].iloc[0]
    for kind in ["single", "triple", "normals", "jet"]:
        row = table[(table["method"] == "PoseNet") & (table["input"] == kind)].iloc[0]
        assert row["median_t_m"] < mean["median_t_m"], (kind, row["median_t_m"], mean["median_t_m"])
        assert row["median_r_deg"] < mean["median_r_deg"], (kind, row["median_r_deg"], mean["median_r_deg"])


def test_predictions_read_by_evo_match_metrics(room, table):
    from evo.tools import file_interface

    gt = file_interface.read_tum_trajectory_file(str(room / "groundtruth_test.txt"))
    assert gt.num_poses == 30
    for kind in INPUTS:
        pred = file_interface.read_tum_trajectory_file(str(room / kind / "predictions.txt"))
        np.testing.assert_allclose(pred.timestamps, gt.timestamps)
        t = np.linalg.norm(pred.positions_xyz - gt.positions_xyz, axis=1)
        r = rotation_error_deg(gt.orientations_quat_wxyz, pred.orientations_quat_wxyz)  # order-agnostic angle
        row = table[(table["method"] == "PoseNet") & (table["input"] == kind)].iloc[0]
        assert np.median(t) == pytest.approx(row["median_t_m"], abs=1e-5)
        assert np.median(r) == pytest.approx(row["median_r_deg"], abs=1e-3)
        metrics = json.loads((room / kind / "metrics.json").read_text())
        assert metrics["median_t_m"] == pytest.approx(row["median_t_m"], abs=1e-5)
        assert (room / kind / "model.pt").stat().st_size > 0


def test_figures_and_baselines_exist(room):
    for f in ("cdf.png", "fig5.png", "baselines/nearest_neighbour.txt", "baselines/mean_pose.txt"):
        assert (room / f).stat().st_size > 1000 or f.endswith(".txt")
    mean = np.loadtxt(room / "baselines" / "mean_pose.txt")
    assert mean.shape == (30, 8) and np.allclose(mean[:, 1:], mean[0, 1:])  # one constant pose
