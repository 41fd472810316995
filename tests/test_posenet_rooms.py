"""PoseNet in several rooms (posenet.rooms): a procedural living room beside the fused 7-Scenes redkitchen (the
default run had both until the scan replaced the kitchen room), trained on renders of planned paths and tested on
the real depth of the frames the fusion held out; the free space widened around the FUSED frames' cameras only."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers.configs import DEPTH, default_config

from synthloc import config as slconfig
from synthloc.fusion import stage
from synthloc.plan import Plan
from synthloc.utils import SynthlocError

ROOT = Path(__file__).resolve().parents[1]


def plan_of(cfg: dict) -> Plan:
    return Plan(slconfig.validate(cfg), ROOT)


def test_a_run_with_the_living_room_and_the_real_kitchen():
    plan = plan_of(default_config())
    rooms = plan.posenet_rooms("res")
    assert list(rooms) == ["living_00", "redkitchen_fused"] and plan.posenet_scenes == list(rooms)
    assert rooms["living_00"] == {
        "train": [f"res/render/living_00/t0{k}/on" for k in range(4)],
        "tests": {"interpolation": ["res/render/living_00/t04/dim"], "extrapolation": [
            "res/render/living_00/pn_extrapolation/dim"]},
    }  # fmt: skip
    kitchen = rooms["redkitchen_fused"]
    assert kitchen == {
        "train": [f"res/render/redkitchen_fused/t0{k}/on" for k in range(3)],
        "tests": {"real": ["res/fusion/redkitchen_fused/test"]},
    }
    # the held-out real frames are never a training folder, and the kitchen's training poses are planned (no
    # trajectory.files entry could smuggle a test pose in)
    assert not set(kitchen["tests"]["real"]) & set(kitchen["train"])
    assert not any(k.startswith("redkitchen_fused/") for k in plan.user_poses())
    assert plan.posenet_room_inputs("redkitchen_fused") == DEPTH
    assert plan.posenet_room_inputs("living_00") == [*DEPTH, "rgb"]
    assert plan.posenet_inputs() == [*DEPTH, "rgb"]
    # only the living room plans extrapolation poses, each away from its own training poses only
    assert plan.posenet_training_poses("res", "redkitchen_fused") == [
        f"res/trajectories/redkitchen_fused/t0{k}/groundtruth.txt" for k in range(3)
    ]
    assert all("living_00" in p for p in plan.posenet_training_poses("res", "living_00"))
    assert plan.posenet_trajectory("redkitchen_fused", "t00") and plan.trajectory_volume("redkitchen_fused", "t00")
    assert plan.posenet_world_frame("redkitchen_fused", "real", "res") is None  # posed in the fused frame already


def test_the_kitchen_renders_with_the_real_depth_camera():
    plan = plan_of(default_config())
    cam = plan.render_camera("redkitchen_fused")
    assert (cam["fx"], cam["fy"], cam["cx"], cam["cy"], cam["width"], cam["height"]) == (585, 585, 320, 240, 640, 480)
    assert plan.render_camera("living_00") == plan.config["camera"] and plan.config["camera"]["fx"] == 525
    cfg = default_config()
    del cfg["fusion"][0]["camera"]
    assert plan_of(cfg).render_camera("redkitchen_fused")["fx"] == 525  # without it: the config camera


def test_smoke_keeps_one_room():
    smoke = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    merged = {**default_config(), **smoke, "posenet": {**default_config()["posenet"], **smoke["posenet"]}}
    plan = plan_of(merged)  # the smoke overlay on the default config, as --configfile merges the posenet block
    assert list(plan.posenet_rooms("res")) == ["smoke_room"]


def test_old_single_room_configs_stay_valid():
    cfg = default_config()
    cfg["posenet"].pop("rooms")
    cfg["posenet"]["scene"] = "living_00"
    cfg["roles"]["posenet_train"] = [t for t in cfg["roles"]["posenet_train"] if t.startswith("living_00")]
    cfg["fusion"][0]["trajectories"] = 0
    plan = plan_of(cfg)
    assert list(plan.posenet_rooms("res")) == ["living_00"] and plan.posenet_scene == "living_00"


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda c: c["posenet"].update(scene="living_00"), r"^config key posenet\.scene: give .* not both"),
        (lambda c: c["posenet"]["rooms"][1].update(inputs=[*DEPTH, "rgb"]),
         r"^config key posenet\.rooms\[1\]\.inputs: room 'redkitchen_fused' is tested on real held-out frames"),
        (lambda c: c["posenet"]["rooms"][0].update(test_sets=[{"name": "real", "source": "held_out"}]),
         r"^config key posenet\.rooms\[0\]\.test_sets\[0\] \(real\): source held_out needs a fused"),
        (lambda c: c["posenet"]["rooms"][1].update(scene="nowhere"),
         r"^config key posenet\.rooms\[1\]: 'nowhere' is not a scene"),
        (lambda c: c["posenet"]["rooms"].append({"scene": "living_00"}), r"^config key posenet\.rooms\[2\]: .* twice"),
        (lambda c: c["posenet"]["rooms"].pop(1), r"^config key roles\.posenet_train: redkitchen_fused/t00 is not in"),
        (lambda c: c["posenet"]["rooms"].append({"scene": "living_01"}),
         r"^config key posenet\.rooms\[2\]: room 'living_01' has no roles\.posenet_train"),
    ],
)  # fmt: skip
def test_room_errors_are_one_line_naming_the_key(change, match):
    cfg = default_config()
    change(cfg)
    with pytest.raises(SynthlocError, match=match) as e:
        plan_of(cfg).posenet_rooms("res")
    assert "\n" not in str(e.value)


def test_without_posenet_roles_the_room_list_is_not_checked():
    """A mesh-only overlay keeps config.yaml's posenet.rooms (Snakemake merges mappings key by key) but has none of
    its scenes: PoseNet is then off, not an error."""
    cfg = default_config()
    cfg["roles"] = {r: [] for r in cfg["roles"]}
    cfg["scenes"] = [{"name": "mine", "type": "office", "trajectories": 1}]
    cfg["fusion"] = []
    plan = plan_of(cfg)
    assert plan.posenet_rooms("res") == {} and not plan.posenet_enabled()


# -- free space around the fused cameras ---------------------------------------------------------------------------
def test_free_radius_frees_cells_around_the_given_cameras_only():
    """A planted volume: nothing observed free but one 3-cell column; the cells within 0.3 m of the one camera
    given become free, those round another (held-out) camera position do not; a surface still blocks."""
    voxel, shape = 0.05, (60, 40, 20)  # x 3 m, y 2 m, z 1 m
    states = np.zeros(shape, np.uint8)
    states[5:8, 5, :] = stage.FREE
    origin = np.zeros(3)
    cam, held_out = np.array([[1.0, 1.0]]), np.array([2.5, 1.0])
    wall = np.array([[0.9, 1.1, 0.5], [1.1, 1.1, 0.5], [1.0, 1.11, 0.5]])  # a sliver across 5 cells of the disc
    fs = stage.free_space_from_tsdf(states, origin, voxel, wall, np.array([[0, 1, 2]]), 0.0, [0.2, 0.8], (0.2, 2.0),
                                    cameras_xy=cam, free_radius=0.3)  # fmt: skip
    lo = origin[:2] - voxel / 2
    ii, jj = np.nonzero(fs.free)
    centres = lo + (np.stack([jj, ii], 1) + 0.5) * voxel
    assert np.all(np.linalg.norm(centres - cam[0], axis=1) <= 0.3 + 1e-9)  # the disc (the largest free region)
    n_disc = int(((np.linalg.norm(lo + (np.stack(np.meshgrid(np.arange(60), np.arange(40)), -1) + 0.5) * voxel
                                  - cam[0], axis=-1)) <= 0.3).sum())  # fmt: skip
    assert n_disc - len(ii) == 5  # all of it but the cells the surface crosses
    assert not fs.is_free(held_out[None])[0] and fs.is_free(cam)[0] and not fs.is_free(np.array([[1.0, 1.1]]))[0]
    zero = stage.free_space_from_tsdf(states, origin, voxel, np.zeros((0, 3)), np.zeros((0, 3), int), 0.0,
                                      [0.2, 0.8], (0.2, 2.0), cameras_xy=cam, free_radius=0.0)  # fmt: skip
    assert zero.free.sum() == 3  # radius 0: the observed-free column only


def test_fusion_frees_space_round_the_fused_cameras_never_the_held_out_ones(shared_data, tmp_path, monkeypatch):
    """The 7-Scenes sample at the default config's radius: the stage hands the free-space step exactly the fused
    frames' camera centres (k = 0, 20, ...; none of the held-out k = 10, 30, ...), every newly free cell lies within
    the radius of one, and the radius is recorded in scene.yaml."""
    from synthloc.io.datasets import read_dataset
    from synthloc.scenes.free_space import FreeSpace

    entry = {"name": "k", "format": "7scenes", "path": "7scenes/redkitchen", "every": 20, "test_offset": 10}
    src, R = shared_data / "7scenes" / "redkitchen", 0.3
    seen = []
    original = stage.free_space_from_tsdf

    def spy(*args, **kw):
        seen.append(kw.get("cameras_xy"))
        return original(*args, **kw)

    monkeypatch.setattr(stage, "free_space_from_tsdf", spy)

    def fuse(r, out):
        out.mkdir()
        files = [out / f for f in ("mesh.ply", "scene.yaml", "free_space.png", "observed.npy", "test")]
        meta = stage.fuse_scene("k", {**entry, "free_radius_at_cameras": r}, src, *files)
        return meta, FreeSpace.from_meta(meta["free_space"], out / "free_space.png").free

    m0, f0 = fuse(0.0, tmp_path / "a")
    m1, f1 = fuse(R, tmp_path / "b")
    assert m1["fusion"]["free_radius_at_cameras"] == R and m0["fusion"]["free_radius_at_cameras"] == 0.0
    seq = read_dataset("7scenes", src)
    k = stage.frame_numbers(seq)
    T = np.asarray(m1["mesh_to_world"])
    fused_xy, held_xy = (T @ seq.poses[k % 20 == 0])[:, :2, 3], (T @ seq.poses[k % 20 == 10])[:, :2, 3]
    assert len(fused_xy) == len(held_xy) == 50
    np.testing.assert_allclose(seen[-1], fused_xy, atol=1e-9)
    assert np.linalg.norm(seen[-1][:, None] - held_xy[None], axis=-1).min() > 1e-6  # no held-out camera passed
    new = f1 & ~f0
    assert new.sum() > 100 and f1[f0].all()  # widened, never narrowed
    res, lo = m1["free_space"]["resolution"], np.asarray(m1["free_space"]["origin"])
    ii, jj = np.nonzero(new)
    centres = lo + (np.stack([jj, ii], 1) + 0.5) * res
    assert np.linalg.norm(centres[:, None] - fused_xy[None], axis=-1).min(axis=1).max() <= R + 1e-6
