"""PoseNet branch: rotation errors, loss, schedule, frames and crops, training, predictions, baselines, summary.

Frames come from a tiny analytic box room (exact ray-plane depth, coloured walls) written as TUM folders
(tests/helpers/posenet.py), so the tests depend on no other stage.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from helpers import posenet as tiny_posenet
from helpers.posenet import TINY, circle_poses, encoded

from synthloc.contracts import posenet as posenet_files
from synthloc.geometry import poses_to_tum, rotation_error_deg
from synthloc.posenet import data, evaluation, training
from synthloc.utils import SynthlocError

one_thread = tiny_posenet.one_thread  # autouse: this module's tests run torch on one thread
room = tiny_posenet.room


# -- rotation errors ----------------------------------------------------------------------------------------------
def quat_z(deg):
    h = np.radians(deg) / 2
    return np.array([0.0, 0.0, np.sin(h), np.cos(h)])


def test_rotation_error_identity_sign_and_known_angles():
    q = np.array([0.1, -0.3, 0.2, 0.9])
    q /= np.linalg.norm(q)
    assert rotation_error_deg(q, q) == pytest.approx(0.0, abs=1e-5)
    assert rotation_error_deg(q, -q) == pytest.approx(0.0, abs=1e-5)
    assert rotation_error_deg(quat_z(0), quat_z(30)) == pytest.approx(30.0)
    assert rotation_error_deg(quat_z(10), quat_z(190)) == pytest.approx(180.0)
    assert rotation_error_deg(quat_z(0), 3.0 * quat_z(90)) == pytest.approx(90.0)  # q_hat normalised first
    t, r = evaluation.pose_errors(np.r_[0, 0, 0, quat_z(0)][None], np.r_[3, 4, 0, -quat_z(45)][None])
    assert t[0] == pytest.approx(5.0) and r[0] == pytest.approx(45.0)


def test_prediction_quaternions_are_unit_and_canonical():
    p = evaluation.as_prediction(np.zeros((2, 3)), np.array([[0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(np.linalg.norm(p[:, 3:], axis=1), 1.0)
    assert (p[:, 6] >= 0).all()
    np.testing.assert_allclose(p[0, 3:], [0, 0, -np.sqrt(0.5), np.sqrt(0.5)])


def test_error_summary_statistics():
    t = np.array([0.1, 0.2, 0.3, 1.0])
    r = np.array([1.0, 6.0, 2.0, 10.0])
    s = evaluation.error_summary(t, r)
    assert s["n_test"] == 4 and s["median_t_m"] == pytest.approx(0.25) and s["median_r_deg"] == pytest.approx(4.0)
    assert s["mean_t_m"] == pytest.approx(0.4) and s["p75_t_m"] == pytest.approx(np.percentile(t, 75))
    assert s["within_025m_5deg"] == pytest.approx(0.25)  # only (0.1 m, 1 deg); (0.3, 2) is too far


# -- loss and schedule ------------------------------------------------------------------------------------------
def test_loss_on_hand_made_inputs():
    xyz = torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    q = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    xh = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 3.0]])  # squared errors 1 and 4
    qh = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.0, 0.1, 0.0, 1.0]])  # 0 and 0.01
    loss, parts = training.posenet_loss([(xh, qh)], xyz, q, beta=300.0, weights=(1.0,))
    ex, eq = 5.0 / 4, 0.01 / 4  # 1/(2N) sum
    assert float(loss) == pytest.approx(ex + 300 * eq)
    np.testing.assert_allclose(parts.numpy(), [[ex, eq]], rtol=1e-6)
    heads = [(xyz + 1, q), (xyz, q + 0.1), (xh, qh)]
    loss3, parts3 = training.posenet_loss(heads, xyz, q, beta=300.0, weights=(0.3, 0.3, 1.0))
    expected = 0.3 * (3 * 2 / 4) + 0.3 * 300 * (4 * 0.01 * 2 / 4) + (ex + 300 * eq)
    assert float(loss3) == pytest.approx(expected, rel=1e-5)
    assert parts3.shape == (3, 2)
    # eval mode: only the final head, which takes the last weight
    loss1, _ = training.posenet_loss([(xh, qh)], xyz, q, beta=300.0, weights=(0.3, 0.3, 1.0))
    assert float(loss1) == pytest.approx(ex + 300 * eq)


def test_quaternion_loss_is_blind_to_the_sign_on_both_sides_of_the_flip():
    """Targets on both sides of qw = 0 (the seam a qw >= 0 convention makes): the loss is the same for q and -q,
    sample by sample, and equals the paper's Euclidean term where the prediction is on the target's side."""
    rng = np.random.default_rng(4)
    q = rng.normal(size=(16, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[:8, 3] = np.abs(q[:8, 3])
    q[8:, 3] = -np.abs(q[8:, 3])  # half the targets with qw < 0
    qh = q + 0.05 * rng.normal(size=q.shape)
    qt, qht = torch.tensor(q, dtype=torch.float32), torch.tensor(qh, dtype=torch.float32)
    flip = torch.tensor(rng.choice([-1.0, 1.0], size=(16, 1)), dtype=torch.float32)
    np.testing.assert_allclose(training.quat_loss(qht, qt), training.quat_loss(qht, flip * qt), rtol=1e-6)
    np.testing.assert_allclose(training.quat_loss(qht, qt), ((qh - q) ** 2).sum(1), rtol=1e-5)  # eq. 2 there
    np.testing.assert_allclose(training.quat_loss(qht, -qt), ((qh - q) ** 2).sum(1), rtol=1e-5)
    xyz = torch.zeros(16, 3)
    a, _ = training.posenet_loss([(xyz, qht)], xyz, qt, weights=(1.0,))
    b, _ = training.posenet_loss([(xyz, qht)], xyz, flip * qt, weights=(1.0,))
    assert float(a) == pytest.approx(float(b), rel=1e-6) and float(a) > 0


def test_quaternion_loss_is_continuous_across_the_seam():
    """A camera turning through 180 degrees about z: its qw >= 0 targets jump from q to -q at the seam. For a fixed
    prediction, the sign-invariant loss changes by a small step there, like everywhere else; the paper's plain
    Euclidean term jumps."""
    deg = np.linspace(150.0, 210.0, 121)  # 0.5 degree steps
    targets = np.stack([quat_z(d) for d in deg])
    targets = np.where(targets[:, 3:] < 0, -targets, targets)  # forced qw >= 0: the seam at 180 degrees
    assert (np.diff(np.sign(targets[:, 2])) != 0).sum() == 1
    pred = torch.tensor(np.tile(quat_z(175.0), (len(deg), 1)), dtype=torch.float32)
    qt = torch.tensor(targets, dtype=torch.float32)
    sign_free = training.quat_loss(pred, qt).numpy()
    plain = ((pred - qt) ** 2).sum(1).numpy()
    assert np.abs(np.diff(sign_free)).max() < 0.02  # a 0.5 degree step moves the loss by ~0.009 at most
    assert np.abs(np.diff(plain)).max() > 1.0  # the seam: the plain loss jumps by ~2


def test_continuous_quaternions_have_no_seam():
    q = np.stack([quat_z(d) for d in np.linspace(0, 720, 97)])  # two full turns: qw >= 0 forced flips the sign twice
    q = np.where(q[:, 3:] < 0, -q, q)
    c = data.continuous_quat(q)
    assert (np.einsum("ij,ij->i", c[1:], c[:-1]) > 0).all() and c[0, 3] >= 0
    assert rotation_error_deg(c, q).max() < 1e-4  # the same rotations
    assert (c[:, 3] < 0).any()  # the forced qw >= 0 is gone


def test_learning_rate_schedules():
    p = {"lr": 1e-5, "lr_schedule": "step", "lr_step_epochs": 80, "lr_gamma": 0.94, "epochs": 400}
    assert training.lr_at(0, p) == pytest.approx(1e-5)
    assert training.lr_at(79.9, p) == pytest.approx(1e-5)
    assert training.lr_at(80, p) == pytest.approx(0.94e-5)
    assert training.lr_at(250, p) == pytest.approx(1e-5 * 0.94**3)
    p.update(lr_schedule="cosine", epochs=10, lr=1.0)
    assert training.lr_at(0, p) == pytest.approx(1.0) and training.lr_at(5, p) == pytest.approx(0.5)
    assert training.lr_at(10, p) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(SynthlocError, match="lr_schedule"):
        training.lr_at(1, dict(p, lr_schedule="poly"))


def test_chordal_mean_and_mean_pose():
    q = np.stack([quat_z(20), quat_z(-20), quat_z(0)])
    np.testing.assert_allclose(np.abs(training.chordal_mean_quat(q)), [0, 0, 0, 1], atol=1e-9)
    y = np.concatenate(
        [np.array([[0, 0, 1], [2, 0, 1], [1, 3, 1]]), np.stack([quat_z(80), quat_z(100), -quat_z(90)])], 1
    )
    m = evaluation.mean_pose(y)
    np.testing.assert_allclose(m[:3], [1, 1, 1])
    assert rotation_error_deg(m[3:], quat_z(90)) == pytest.approx(0.0, abs=1e-6)  # -q counts as q


# -- frames, crops, batches --------------------------------------------------------------------------------------
def test_select_and_unique_stamps():
    assert data.select(10, None).tolist() == list(range(10))
    assert data.select(10, 4).tolist() == [0, 3, 6, 9]
    a, b = data.unique_stamps([np.array([0.0, 0.1]), np.array([0.0, 0.1])])
    assert a.tolist() == [0.0, 0.1] and b[0] > a[-1] and np.all(np.diff(np.r_[a, b]) > 0)


def test_frame_table_continuous_quaternions_and_cap(room):
    _, train, _ = room
    t = data.frame_table(train)
    assert len(t) == 48
    for _, part in t.groupby("folder"):
        q = part[["qx", "qy", "qz", "qw"]].to_numpy()
        assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()  # no sign seam within a trajectory
    assert np.all(np.diff(t["stamp"].to_numpy()) > 0)  # unique across the two folders (both start at 0)
    np.testing.assert_allclose(np.linalg.norm(t[["qx", "qy", "qz", "qw"]].to_numpy(), axis=1), 1, atol=1e-8)
    capped = data.frame_table(train, cap=10)
    assert len(capped) == 10 and set(capped["folder"]) == set(train)
    truth = poses_to_tum(circle_poses(24))
    np.testing.assert_allclose(t.iloc[:24][data.POSE_COLUMNS[:3]].to_numpy(), truth[:, :3], atol=1e-8)
    assert rotation_error_deg(t.iloc[:24][data.POSE_COLUMNS[3:]].to_numpy(), truth[:, 3:]).max() < 1e-4


@pytest.mark.parametrize("kind", ["single", "normals", "rgb"])
def test_encoded_frames_shapes(room, kind):
    npy, tsv = encoded(room, kind, "train")
    f = data.load_frames(npy, kind)
    assert f.shape == (48, 48, 64, data.channels(kind)) and f.dtype == np.uint8
    assert isinstance(f, np.memmap)
    assert len(data.read_table(tsv)) == 48
    assert f.std() > 5  # real content, not a blank


def test_dim_test_rgb_is_dark(room):
    npy, _ = encoded(room, "rgb", "test")
    npy_on, _ = encoded(room, "rgb", "train")
    assert data.load_frames(npy).mean() < 0.3 * data.load_frames(npy_on).mean()


def test_crop_batch_matches_slicing():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (5, 10, 12, 3), dtype=np.uint8)
    idx, oy, ox = np.array([4, 0, 2]), np.array([0, 3, 2]), np.array([5, 0, 1])
    out = data.crop_batch(frames, idx, oy, ox, 6)
    for k in range(3):
        np.testing.assert_array_equal(out[k], frames[idx[k], oy[k] : oy[k] + 6, ox[k] : ox[k] + 6])
    assert data.centre_offsets((10, 12), 6) == (2, 3)
    with pytest.raises(SynthlocError, match="crop"):
        data.centre_offsets((10, 12), 11)


def test_batches_are_seeded_full_and_counted():
    frames = np.zeros((10, 8, 8, 1), np.uint8)
    frames[:, 0, 0, 0] = np.arange(10)
    y = np.arange(70, dtype=np.float32).reshape(10, 7)
    b1 = list(data.Batches(frames, y, 4, 6, iterations=5, seed=3))
    b2 = list(data.Batches(frames, y, 4, 6, iterations=5, seed=3))
    assert len(b1) == 5 and all(x.shape == (4, 6, 6, 1) for x, _ in b1)
    for (x1, y1), (x2, y2) in zip(b1, b2):
        assert torch.equal(x1, x2) and torch.equal(y1, y2)
    first_epoch = np.concatenate([yb[:, 0].numpy() // 7 for _, yb in b1[:2]])
    assert len(set(first_epoch.tolist())) == 8  # a permutation: no frame twice within an epoch


def test_normalisation_modes():
    f = np.stack([np.full((4, 4), 10), np.full((4, 4), 20), np.full((4, 4), 30)], -1)[None].astype(np.uint8)
    n = data.normalisation(f, "dataset")
    assert n["order"] == [0, 1, 2] and n["mean"] == pytest.approx([10, 20, 30])
    c = data.normalisation(f, "caffe")
    assert c["order"] == [2, 1, 0] and c["mean"] == pytest.approx([104, 117, 123])
    x = data.to_input(f, c, "cpu")
    assert x.shape == (1, 3, 4, 4) and float(x[0, 0, 0, 0]) == pytest.approx(30 - 104)
    with pytest.raises(SynthlocError, match="input_norm"):
        data.normalisation(f, "imagenet")


# -- training, evaluation, summary --------------------------------------------------------------------------------
def test_short_training_run_loss_falls(room, tmp_path):
    npy, tsv = encoded(room, "jet", "train")
    p = dict(TINY, epochs=12, lr=2e-3)
    meta = training.train(
        "jet", npy, tsv, tmp_path / "model.pt", tmp_path / "log.csv", p, seed=1, scene="box", device="cpu"
    )
    log = pd.read_csv(tmp_path / "log.csv")  # one row an epoch
    assert len(log) == 12 and meta["iterations"] == 12 * 6
    first, last = log["loss"].iloc[:3].mean(), log["loss"].iloc[-3:].mean()
    assert last < 0.5 * first, (first, last)
    assert meta["net"]["in_channels"] == 3 and "train_s" not in meta
    assert json.loads((tmp_path / training.TRAIN_TIMING).read_text())["train_s"] > 0  # the side file beside model.pt


def test_same_seed_same_model_and_evaluation_outputs(room, tmp_path):
    npy, tsv = encoded(room, "single", "train")
    p = dict(TINY, epochs=2)
    for k in (1, 2):
        training.train(
            "single", npy, tsv, tmp_path / f"m{k}.pt", tmp_path / f"l{k}.csv", p, seed=5, scene="box", device="cpu"
        )
    s1 = torch.load(tmp_path / "m1.pt", weights_only=True)["state_dict"]
    s2 = torch.load(tmp_path / "m2.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(s1[k], s2[k]) for k in s1)  # deterministic on the CPU
    tnpy, ttsv = encoded(room, "single", "test")
    m = evaluation.evaluate(
        "single", tmp_path / "m1.pt", tnpy, ttsv, tmp_path / "pred.txt", tmp_path / "m.json", device="cpu"
    )
    saved = json.loads((tmp_path / "m.json").read_text())
    timing = json.loads((tmp_path / evaluation.TIMING).read_text())
    assert saved["n_test"] == 12 and timing["infer_ms"] > 0 and timing["train_s"] > 0
    assert m["median_t_m"] == pytest.approx(saved["median_t_m"])
    with pytest.raises(SynthlocError, match="trained on input"):
        evaluation.evaluate("jet", tmp_path / "m1.pt", tnpy, ttsv, tmp_path / "p2.txt", tmp_path / "m2.json")


def test_predictions_load_in_evo_with_the_right_poses(tmp_path):
    from evo.tools import file_interface

    stamps = np.array([0.0, 0.1, 1.5])
    pred = np.array(
        [[1.0, 2.0, 3.0, *quat_z(30)], [0.5, -1.0, 1.2, 0.1, 0.2, 0.3, 0.927], [0.0, 0.0, 0.0, *quat_z(-170)]]
    )
    pred = evaluation.as_prediction(pred[:, :3], pred[:, 3:])
    posenet_files.write_poses(tmp_path / "predictions.txt", stamps, pred, "test")
    traj = file_interface.read_tum_trajectory_file(str(tmp_path / "predictions.txt"))
    np.testing.assert_allclose(traj.timestamps, stamps)
    np.testing.assert_allclose(traj.positions_xyz, pred[:, :3], atol=1e-9)
    q_evo = traj.orientations_quat_wxyz[:, [1, 2, 3, 0]]  # evo stores w first
    assert rotation_error_deg(q_evo, pred[:, 3:]).max() < 1e-4


def test_nearest_neighbour_finds_the_closest_depth_thumbnails():
    rng = np.random.default_rng(1)
    depths = rng.uniform(0.5, 6, (6, 24, 32)).astype(np.float32)
    desc = np.stack([evaluation.depth_thumbnail(d, (8, 6)) for d in depths])
    assert desc.shape == (6, 48)
    np.testing.assert_allclose(desc[0], depths[0].reshape(6, 4, 8, 4).mean(axis=(1, 3)).ravel(), rtol=1e-5)
    far = depths.copy()
    far[:, 0, 0] = 50.0  # clipped to 10 m
    assert evaluation.depth_thumbnail(far[0], (8, 6)).max() <= 10.0
    query = np.stack([evaluation.depth_thumbnail(depths[k] + 0.01, (8, 6)) for k in (4, 1)])
    assert evaluation.nearest_neighbour(desc, query).tolist() == [4, 1]
