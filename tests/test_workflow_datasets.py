"""The smoke run's imported 7-Scenes redkitchen (stride 4 of the 100-frame sample) and its ground-truth overlap."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from synthloc.io.tum_folder import read_sequence

pytestmark = pytest.mark.workflow


@pytest.fixture(scope="module")
def imported(smoke_results):
    return smoke_results / "datasets" / "7scenes" / "redkitchen"


def test_imported_folder_reads_back(imported, shared_data):
    seq = read_sequence(imported)
    assert len(seq) == 25 and seq.dropped == 0
    K = seq.intrinsics
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (640, 480, 585.0, 585.0, 320.0, 240.0)
    assert seq.depth_scale == 5000.0
    assert np.allclose(seq.gravity, np.loadtxt(shared_data / "7scenes/redkitchen/gravity-direction.txt"), atol=1e-3)
    T = np.loadtxt(shared_data / "7scenes/redkitchen/seq-01/frame-000960.pose.txt")
    assert np.allclose(seq.poses[24], T, atol=1e-3)  # frame 24 of the import is 7-Scenes frame 960
    d = seq.depth(0)
    assert 0.3 < d[d > 0].min() and d.max() < 4.0
    meta = yaml.safe_load((imported / "import.yaml").read_text())
    assert (meta["format"], meta["frames_read"], meta["stride"], meta["frames_written"]) == ("7scenes", 100, 4, 25)
    assert meta["source_frames"][24] == "seq-01/frame-000960"
    assert meta["rgb_registered"] is False and meta["gravity_source"] == "dataset file"


def test_overlap_of_the_real_sequence(smoke_results):
    O = np.load(smoke_results / "overlap" / "7scenes" / "redkitchen" / "overlap.npy")
    assert O.shape == (25, 25) and O.dtype == np.float32
    assert np.allclose(O, O.T) and np.allclose(np.diag(O), 1)
    assert O[0, 1] > 0.75  # frames 0 and 40
    assert O[0, 24] > 0.3  # the loop: frames 0 and 960
    assert O[3, 12] < 0.3  # frames 120 and 480 see other parts of the kitchen
