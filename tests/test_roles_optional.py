"""A run may leave role lists empty: a user mesh rendered along the user's poses needs no training, validation or
evaluation trajectories; a target whose roles are empty says which roles it needs."""

import subprocess

import pytest
from conftest import ROOT, SHARED_DATA, mesh_only_config, snakemake_with

from synthloc import config
from synthloc.plan import Plan
from synthloc.utils import SynthlocError

MESH = SHARED_DATA / "meshes" / "habitat_simple_room.glb"


def mesh_only(tmp_path) -> dict:
    """Every role list empty (an overlay on the embedded config must say [] for each list: Snakemake merges
    mappings key by key)."""
    return mesh_only_config(tmp_path, MESH, n_poses=5)


def test_a_mesh_alone_validates_and_plans_renders_only(tmp_path):
    plan = Plan(config.validate(mesh_only(tmp_path)), ROOT)
    assert plan.renders() == [("mine", "t00", "on")] and plan.unassigned == ["mine/t00"]
    assert not plan.siamese_enabled() and plan.siamese_nets() == [] and plan.overlap_sequences() == []
    assert plan.descriptor_sequences() == [] and not plan.joint_enabled() and plan.posenet_rooms() == {}
    assert "roles.siamese_train" in plan.missing_for("siamese") and plan.missing_for("render") is None


def test_siamese_roles_go_together(tmp_path):
    cfg = config.validate(mesh_only(tmp_path))
    cfg["scenes"][0]["trajectories"] = 2
    cfg["roles"] = {"siamese_train": ["mine/t00"], "siamese_val": [], "calibration": [], "evaluation": []}
    with pytest.raises(SynthlocError, match=r"roles\.siamese_val: empty while roles\.siamese_train"):
        Plan(cfg, ROOT)


def dry_run(tmp_path, target: str) -> subprocess.CompletedProcess:
    return snakemake_with(tmp_path, mesh_only(tmp_path), "-n", "--cores", "1", target)


@pytest.mark.parametrize("target", ["render", "all"])
def test_render_and_all_plan_a_mesh_alone(tmp_path, target):
    p = dry_run(tmp_path, target)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "render_sequence" in p.stdout and "train_siamese" not in p.stdout


def test_a_target_without_its_roles_says_which_it_needs(tmp_path):
    p = dry_run(tmp_path, "siamese")
    assert p.returncode != 0
    assert (
        "target 'siamese' has nothing to build: it needs roles.siamese_train, roles.siamese_val" in p.stdout + p.stderr
    )
