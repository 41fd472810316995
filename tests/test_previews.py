"""The report's preview figures and the plain depth-folder reader: planted answers, and wrong inputs caught."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import loop_sequence

from synthloc import distance_figures, previews
from synthloc.geometry import Intrinsics
from synthloc.io.depth_folder import read_depth_folder
from synthloc.io.images import write_depth_png
from synthloc.utils import SynthlocError

PNG = b"\x89PNG\r\n\x1a\n"


def test_distance_sheet_ranks_an_informative_descriptor_above_a_random_one(tmp_path):
    loop = loop_sequence(50, seed=1, noise=(0.05, 0.3, 0.6))
    np.save(tmp_path / "O.npy", loop["overlap"])
    np.save(tmp_path / "good.npy", loop["depth"])
    np.save(tmp_path / "noise.npy", np.random.default_rng(2).normal(size=(50, 8)).astype(np.float32))
    files = {"Good": tmp_path / "good.npy", "Noise": tmp_path / "noise.npy"}
    rho = distance_figures.distance_sheet(tmp_path / "O.npy", files, tmp_path / "d.png", "loop")
    assert rho["Good"] > 0.8 and abs(rho["Noise"]) < 0.2
    assert (tmp_path / "d.png").read_bytes()[:8] == PNG
    again = tmp_path / "again.png"
    distance_figures.distance_sheet(tmp_path / "O.npy", files, again, "loop")
    assert again.read_bytes() == (tmp_path / "d.png").read_bytes()  # the same inputs, the same bytes
    np.save(tmp_path / "short.npy", loop["depth"][:-1])
    with pytest.raises(SynthlocError, match="49 descriptor rows"):
        distance_figures.distance_sheet(tmp_path / "O.npy", {"Short": tmp_path / "short.npy"}, tmp_path / "x.png")


def test_spearman_and_frame_picks():
    a = np.arange(10.0)
    assert distance_figures.spearman(a, a**3) == pytest.approx(1.0)
    assert distance_figures.spearman(a, -a) == pytest.approx(-1.0)
    assert np.isnan(distance_figures.spearman(a, np.ones(10)))
    assert previews.frame_picks(30, 4).tolist() == [0, 10, 19, 29]
    assert previews.frame_picks(2, 4).tolist() == [0, 1]


def test_depth_colour_blacks_out_missing_depth():
    d = np.array([[0.0, 1.0], [np.nan, 6.0]])
    rgb = previews.depth_colour(d)
    assert rgb.dtype == np.uint8 and (rgb[0, 0] == 0).all() and (rgb[1, 0] == 0).all() and rgb[0, 1].any()


def test_read_depth_folder_scales_and_checks(tmp_path):
    d = np.full((12, 16), 2.0)
    d[0, 0] = 0.0
    for k in range(3):
        write_depth_png(tmp_path / f"{k}.png", d + k, 5000.0)
    (tmp_path / "notes.txt").write_text("not a frame")
    cam = {"fx": 20.0, "fy": 20.0, "cx": 7.5, "cy": 5.5}
    seq = read_depth_folder(tmp_path, cam, pattern="*.png")
    assert len(seq) == 3 and seq.intrinsics == Intrinsics(16, 12, 20.0, 20.0, 7.5, 5.5)
    assert seq.depth(2)[5, 5] == pytest.approx(4.0) and seq.depth(0)[0, 0] == 0 and seq.gravity is None
    seq = read_depth_folder(tmp_path, cam, depth_scale=1000.0, gravity=[0, 2, 0])
    assert seq.depth(0)[5, 5] == pytest.approx(10.0) and np.allclose(seq.gravity_camera(1), [0, 1, 0])
    with pytest.raises(SynthlocError, match="no camera.yaml"):
        read_depth_folder(tmp_path)
    with pytest.raises(SynthlocError, match="no depth images matching"):
        read_depth_folder(tmp_path, cam, pattern="*.jpg")
    with pytest.raises(SynthlocError, match="gravity"):
        read_depth_folder(tmp_path, cam, gravity=[0, 0, 0])
