"""PoseNet Table II: block-bootstrap medians and paired differences, test sets, the summary files, the plan's rooms.

Frames come from the analytic box room of tests/helpers/posenet.py (`make_room`).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from helpers import posenet as tiny_posenet
from helpers.posenet import TINY, encoded

from synthloc import posenet
from synthloc.contracts import posenet as posenet_files
from synthloc.geometry import rotation_error_deg
from synthloc.posenet import data, evaluation, score, stats, summary
from synthloc.utils import SynthlocError

one_thread = tiny_posenet.one_thread  # autouse: torch on one thread for the tiny networks
room = tiny_posenet.room


# -- medians and paired differences --------------------------------------------------------------------------------
def test_weighted_medians_are_the_medians_of_the_resampled_frames():
    rng = np.random.default_rng(0)
    v = rng.normal(size=11)
    M = rng.integers(0, 4, size=(40, 11))
    M[0] = 0
    M[0, 3] = 2  # a replicate of one frame twice
    M[1] = 1  # the original sample
    got = stats.weighted_medians(v, M)
    want = [np.median(np.repeat(v, m)) for m in M]
    np.testing.assert_allclose(got, want)
    assert got[0] == v[3] and got[1] == np.median(v)
    with pytest.raises(ValueError, match="do not match"):
        stats.weighted_medians(v, M[:, :5])


def test_paired_differences_cancel_the_frames_shared_difficulty():
    """Planted: frames differ a lot in difficulty (base), method A is 0.05 better than B on every frame up to small
    noise. The two medians' intervals overlap; the paired median difference's interval is tight and below 0."""
    rng = np.random.default_rng(1)
    n = 120
    base = np.repeat(rng.uniform(0.1, 2.0, n // 6), 6)  # correlated in blocks of consecutive frames
    b = base + 0.005 * rng.normal(size=n)
    a = base - 0.05 + 0.005 * rng.normal(size=n)
    boot = stats.MedianBootstrap(np.arange(n) / 3.0, block_s=2.0, n_boot=500, seed=3)
    assert boot.block_frames == 6 and boot.reason == ""
    ma, mb = boot.median(a), boot.median(b)
    assert ma[1] <= ma[0] <= ma[2] and mb[1] <= mb[0] <= mb[2]
    assert ma[2] > mb[1]  # the medians' intervals overlap: unpaired, no difference shows
    d = boot.paired(a, b)
    assert d[0] == pytest.approx(-0.05, abs=0.01) and d[2] < 0 and d[2] - d[1] < 0.02
    assert boot.median(a) == ma  # the same draws every time


def test_a_set_too_short_for_blocks_has_no_interval_and_says_why():
    boot = stats.MedianBootstrap(np.arange(10) / 3.0, block_s=3.0, n_boot=100, seed=0)
    point, lo, hi = boot.median(np.arange(10.0))
    assert point == 4.5 and np.isnan(lo) and np.isnan(hi) and "blocks" in boot.reason


def test_train_distances_are_exact():
    train = np.array([[0.0, 0, 0], [2, 0, 0]])
    test = np.array([[0.5, 0, 0], [2, 0, 3], [1, 0, 0]])
    np.testing.assert_allclose(score.train_distances(train, test, chunk=2), [0.5, 3.0, 1.0])


# -- test sets in the frame table ----------------------------------------------------------------------------------
def test_mesh_frame_poses_go_into_the_scene_frame():
    """A y-up mesh in centimetres (mesh_to_world: x0.01, y up -> z up): a camera 150 cm up the mesh's y axis ends
    up 1.5 m above the floor, looking the same way the mesh's frame says, turned with it."""
    from synthloc.geometry import look_at
    from synthloc.io.mesh import mesh_to_world

    M = mesh_to_world(0.01, "y")
    T = look_at(np.array([[100.0, 150.0, 50.0]]), np.array([[300.0, 150.0, 50.0]]), up=np.array([0.0, 1.0, 0.0]))
    W = data.to_world(T, M)
    np.testing.assert_allclose(W[0, 2, 3], 1.5, atol=1e-9)  # height
    np.testing.assert_allclose(W[0, :3, :3] @ W[0, :3, :3].T, np.eye(3), atol=1e-9)  # still a rotation
    np.testing.assert_allclose(W[0, :3, 2], M[:3, :3] @ T[0, :3, 2] / 0.01, atol=1e-9)  # view direction turned


# -- the summary files ---------------------------------------------------------------------------------------------
def _model(room, kind, tmp_path):
    npy, tsv = encoded(room, kind, "train")
    d = tmp_path / kind
    posenet.train(
        kind, npy, tsv, d / "model.pt", d / "log.csv", dict(TINY, epochs=1), seed=1, scene="box", device="cpu"
    )
    return d / "model.pt"


def _score(room, tmp_path, kinds, sets):
    """Predict each test set with each input and score it: {test set: its score_set output paths}."""
    root = room[0]
    out = {}
    for s, (npy, tsv) in sets.items():
        preds, metrics = [], []
        for kind in kinds:
            d = tmp_path / kind / s
            evaluation.evaluate(
                kind, tmp_path / kind / "model.pt", npy[kind], tsv, d / "predictions.txt", d / "metrics.json", "cpu",
                test_set=s,
            )  # fmt: skip
            preds.append(str(d / "predictions.txt"))
            metrics.append(str(d / "metrics.json"))
        sd = tmp_path / "sets" / s
        paths = dict(
            gt_out=sd / "groundtruth.txt",
            baseline_dir=sd / "baselines",
            table_out=sd / "table.csv",
            errors_out=sd / "errors.tsv",
            timing_out=sd / "timing.csv",
        )
        score.score_set(
            kinds, metrics, preds, root / "frames/train_single.tsv", tsv, test_set=s, nn_size=(16, 12), scene="box",
            seed=2, block_s=0.1, n_boot=200, **paths,
        )  # fmt: skip
        out[s] = {**paths, "preds": preds}
    return out


@pytest.fixture(scope="module")
def scored(room, tmp_path_factory):
    """Two test sets of the box room: the dim test circle, and the training frames themselves (a planted answer:
    nearest neighbour finds every frame exactly, at distance 0 from training)."""
    tmp = tmp_path_factory.mktemp("scored")
    kinds = ["single", "rgb"]
    for kind in kinds:
        _model(room, kind, tmp)
    root, train, _ = room
    sets = {"interp": ({k: encoded(room, k, "test")[0] for k in kinds}, encoded(room, "single", "test")[1])}
    seen = {}
    for k in kinds:
        npy = root / "frames" / f"seen_{k}.npy"
        posenet.encode(train, k, TINY["resize"], None, npy, npy.with_suffix(".tsv"))
        seen[k] = npy
    sets["seen"] = (seen, root / "frames" / "seen_single.tsv")
    return tmp, kinds, _score(room, tmp, kinds, sets)


def test_table_rows_intervals_and_the_planted_lookup(scored):
    tmp, kinds, out = scored
    t = pd.read_csv(out["interp"]["table_out"])
    assert list(t.columns) == score.TABLE_COLUMNS
    assert t["method"].tolist() == ["PoseNet", "PoseNet", "nearest_neighbour", "mean_pose"]
    assert t["input"].tolist() == ["single", "rgb", "depth", "none"] and (t["n_test"] == 12).all()
    assert (t["median_train_dist_m"] > 0.01).all()  # the test circle lies between the training circles
    ok = t[["median_t_m_ci_low", "median_t_m_ci_high"]].notna().all(axis=1)
    assert ok.all() and (t["median_t_m_ci_low"] <= t["median_t_m"]).all()
    assert (t["median_t_m"] <= t["median_t_m_ci_high"]).all()
    nn = t[t["method"] == "nearest_neighbour"].iloc[0]
    assert np.isnan(nn["dt_vs_nn_m"]) and t.loc[t["method"] == "PoseNet", "dt_vs_nn_m"].notna().all()
    seen = pd.read_csv(out["seen"]["table_out"])
    nn = seen[seen["method"] == "nearest_neighbour"].iloc[0]
    assert nn["median_train_dist_m"] == 0 and nn["median_t_m"] == pytest.approx(0, abs=1e-6)
    assert nn["median_r_deg"] == pytest.approx(0, abs=1e-2) and nn["median_t_m_ci_high"] == pytest.approx(0, abs=1e-6)
    e = pd.read_csv(out["interp"]["errors_out"], sep="\t")
    assert list(e.columns) == score.ERROR_COLUMNS and len(e) == 4 * 12
    for (m, k), g in e.groupby(["method", "input"], sort=False):
        row = t[(t["method"] == m) & (t["input"] == k)].iloc[0]
        assert np.median(g["t_err_m"]) == pytest.approx(row["median_t_m"], rel=1e-4)


def test_every_predictions_file_is_read_by_evo(scored):
    from evo.tools import file_interface

    tmp, kinds, out = scored
    for s, o in out.items():
        gt = file_interface.read_tum_trajectory_file(str(o["gt_out"]))
        files = [*o["preds"], o["baseline_dir"] / "nearest_neighbour.txt", o["baseline_dir"] / "mean_pose.txt"]
        t = pd.read_csv(o["table_out"])
        for f, (m, k) in zip(files, zip(t["method"], t["input"])):
            pred = file_interface.read_tum_trajectory_file(str(f))
            np.testing.assert_allclose(pred.timestamps, gt.timestamps)
            err = np.linalg.norm(pred.positions_xyz - gt.positions_xyz, axis=1)
            r = rotation_error_deg(gt.orientations_quat_wxyz, pred.orientations_quat_wxyz)
            row = t[(t["method"] == m) & (t["input"] == k)].iloc[0]
            assert np.median(err) == pytest.approx(row["median_t_m"], abs=1e-5), (s, f)
            assert np.median(r) == pytest.approx(row["median_r_deg"], abs=1e-3), (s, f)


def test_room_summary_concatenates_the_sets_and_draws_the_figures(room, scored):
    tmp, kinds, out = scored
    sets = list(out)
    table = summary.summarise(
        sets,
        [str(out[s]["table_out"]) for s in sets],
        [str(out[s]["timing_out"]) for s in sets],
        [str(out[s]["errors_out"]) for s in sets],
        [str(out[s]["gt_out"]) for s in sets],
        [str(out[s]["baseline_dir"] / "nearest_neighbour.txt") for s in sets],
        kinds,
        [out[s]["preds"] for s in sets],
        room[0] / "frames/train_single.tsv",
        tmp / "table2.csv",
        tmp / "timing.csv",
        tmp / "cdf.png",
        tmp / "fig5.png",
        scene="box",
    )
    csv = pd.read_csv(tmp / "table2.csv")
    assert csv["test_set"].tolist() == ["interp"] * 4 + ["seen"] * 4 and len(table) == 8
    times = pd.read_csv(tmp / "timing.csv")
    assert list(times.columns) == score.TIMING_COLUMNS and len(times) == 8
    assert (times.loc[times["method"] == "PoseNet", "infer_ms"] > 0).all()
    assert (tmp / "cdf.png").stat().st_size > 10000 and (tmp / "fig5.png").stat().st_size > 10000


def test_score_set_refuses_predictions_of_other_frames_or_sets(room, scored, tmp_path):
    root = room[0]
    _, _, out = scored
    posenet_files.write_poses(tmp_path / "p.txt", np.arange(3.0), np.tile([0, 0, 0, 0, 0, 0, 1.0], (3, 1)), "x")
    (tmp_path / "m.json").write_text(json.dumps({"input": "single", "test_set": "interp"}))
    args = dict(
        test_set="interp", gt_out=tmp_path / "g.txt", baseline_dir=tmp_path / "b", table_out=tmp_path / "t.csv",
        errors_out=tmp_path / "e.tsv", timing_out=tmp_path / "tt.csv",
    )  # fmt: skip
    train, test = root / "frames/train_single.tsv", root / "frames/test_single.tsv"
    with pytest.raises(SynthlocError, match="do not match the test frames"):
        score.score_set(["single"], [str(tmp_path / "m.json")], [str(tmp_path / "p.txt")], train, test, **args)
    with pytest.raises(SynthlocError, match="on test set 'seen'"):
        score.score_set(
            ["single"],
            [str(tmp_path / "m.json")],
            out["interp"]["preds"][:1],
            train,
            test,
            **dict(args, test_set="seen"),
        )


# -- rooms and test sets of a config -------------------------------------------------------------------------------
def smoke_config(**extra):
    import yaml

    from synthloc import config as slconfig

    cfg = yaml.safe_load((slconfig.SCHEMA.parents[1] / "smoke.yaml").read_text())
    for k, v in extra.items():
        if k == "posenet":
            cfg["posenet"].update(v)
        else:
            cfg[k] = v
    return slconfig.validate(cfg)


def test_rooms_synthetic_and_real_with_their_test_sets():
    from synthloc.plan import Plan

    sets = [
        {"dataset": "kitchen", "name": "seq01", "format": "7scenes", "path": "a", "roles": ["posenet_train"]},
        {"dataset": "kitchen", "name": "seq02", "format": "7scenes", "path": "b", "roles": ["posenet_test"]},
        {"dataset": "tum", "name": "cab", "format": "tum", "path": "c", "roles": ["evaluation"]},
    ]
    plan = Plan(smoke_config(datasets=sets))
    rooms = plan.posenet_rooms("res")
    assert rooms == {
        "smoke_room": {
            "train": ["res/render/smoke_room/t04/on"],
            "tests": {
                "interpolation": ["res/render/smoke_room/t05/dim"],
                "extrapolation": ["res/render/smoke_room/pn_extrapolation/dim"],
            },
        },
        # a real room has no scene to plan extrapolation poses in: its posenet_test sequences only
        "kitchen": {
            "train": ["res/datasets/kitchen/seq01"],
            "tests": {"interpolation": ["res/datasets/kitchen/seq02"]},
        },
    }
    assert plan.posenet_world_frame("smoke_room", "interpolation", "res") is None
    assert plan.posenet_training_poses("res") == ["res/trajectories/smoke_room/t04/groundtruth.txt"]
    assert plan.posenet_trajectory("smoke_room", "pn_extrapolation") and plan.posenet_trajectory("smoke_room", "t05")
    assert not plan.posenet_trajectory("smoke_room", "t00")
    one_sided = Plan(smoke_config(datasets=sets[1:2]))
    with pytest.raises(SynthlocError, match="kitchen.*posenet_train"):
        one_sided.posenet_rooms("res")


def test_a_real_test_folder_plugs_into_the_synthetic_room_by_config():
    """The fused-mesh experiment: training renders of a scene, tested on a TUM folder of real frames (posed in the
    mesh file's frame, so the scene's mesh_to_world takes them into the room's)."""
    from synthloc.plan import Plan

    cfg = smoke_config(
        posenet={
            "test_sets": [
                {"name": "real", "source": "folder", "path": "/data/redkitchen_heldout"},
                {"name": "scan", "source": "folder", "path": "/data/scan", "frame": "mesh"},
                {"name": "extrapolation", "source": "extrapolation"},
            ]
        },
        roles={"posenet_train": ["smoke_room/t04"], "posenet_test": []},
    )
    plan = Plan(cfg)
    assert plan.posenet_rooms("res")["smoke_room"]["tests"] == {
        "real": ["/data/redkitchen_heldout"],
        "scan": ["/data/scan"],
        "extrapolation": ["res/render/smoke_room/pn_extrapolation/dim"],
    }
    assert plan.posenet_world_frame("smoke_room", "real", "res") is None  # posed in the room's frame already
    assert plan.posenet_world_frame("smoke_room", "scan", "res") == "res/scenes/smoke_room/scene.yaml"


def test_the_fused_scenes_held_out_frames_are_a_test_set():
    """posenet.scene fused from real frames (the fusion stage): trained on renders of paths planned in it, tested
    on the real frames it held out (results/fusion/<scene>/test, posed in its z-up frame) and on extrapolation."""
    from synthloc.plan import Plan

    fused = {"name": "kitchen", "format": "7scenes", "path": "7scenes/redkitchen", "every": 20, "offset": 0,
             "test_offset": 10, "trajectories": 2}  # fmt: skip
    cfg = smoke_config(
        fusion=[fused],
        posenet={
            "scene": "kitchen",
            "test_sets": [{"name": "real", "source": "held_out"}, {"name": "extrapolation", "source": "extrapolation"}],
            "inputs": ["single", "jet"],  # real held-out frames: depth inputs only
        },
        roles={**smoke_config()["roles"], "posenet_train": ["kitchen/t00", "kitchen/t01"], "posenet_test": []},
    )
    plan = Plan(cfg)
    assert plan.posenet_rooms("res")["kitchen"] == {
        "train": ["res/render/kitchen/t00/on", "res/render/kitchen/t01/on"],
        "tests": {"real": ["res/fusion/kitchen/test"], "extrapolation": ["res/render/kitchen/pn_extrapolation/dim"]},
    }
    assert plan.posenet_world_frame("kitchen", "real", "res") is None
    smoke = Plan(smoke_config(posenet={"test_sets": [{"name": "real", "source": "held_out"}]}))
    with pytest.raises(SynthlocError, match=r"held_out needs a fused posenet\.scene"):
        smoke.posenet_rooms("res")


@pytest.mark.parametrize(
    "test_sets, match",
    [
        ([{"name": "a", "source": "extrapolation"}, {"name": "a", "source": "posenet_test"}], "named twice"),
        ([{"name": "jet", "source": "extrapolation"}], "reserved"),
        ([{"name": "real", "source": "folder"}], "path"),
        ([{"name": "x", "source": "extrapolation", "path": "p"}], "path"),
        ([{"name": "x", "source": "extrapolation", "frame": "mesh"}], "frame"),
    ],
)
def test_bad_test_sets_name_the_key(test_sets, match):
    from synthloc.plan import Plan

    with pytest.raises(SynthlocError, match=rf"posenet\.test_sets.*{match}"):
        Plan(smoke_config(posenet={"test_sets": test_sets})).posenet_rooms("res")


def test_interpolation_without_posenet_test_trajectories_is_a_clear_error():
    from synthloc.plan import Plan

    plan = Plan(smoke_config(roles={"posenet_train": ["smoke_room/t04"], "posenet_test": []}))
    with pytest.raises(SynthlocError, match=r"test set 'interpolation' \(source posenet_test\) has no posenet_test"):
        plan.posenet_rooms("res")


def test_posenet_renders_get_their_own_depth_noise():
    from synthloc.plan import Plan

    plan = Plan(smoke_config())
    assert plan.render_settings("smoke_room", "t04", "on")["noise"]["enabled"] is True  # posenet.noise default
    assert plan.render_settings("smoke_room", "pn_extrapolation", "dim")["noise"]["enabled"] is True
    assert plan.render_settings("smoke_room", "t00", "on")["noise"]["enabled"] is True  # siamese.train_noise
    off = Plan(smoke_config(posenet={"noise": False}, siamese={"train_noise": False}))
    assert off.render_settings("smoke_room", "t05", "dim")["noise"]["enabled"] is False
    assert off.render_settings("smoke_room", "t00", "on")["noise"]["enabled"] is False
    assert "lighting_on" not in plan.render_settings("smoke_room", "t05", "dim")
