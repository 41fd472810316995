"""The workflow as a whole: the smoke run, reruns, lint and the default config's DAG."""

from __future__ import annotations

import pytest
from conftest import ROOT, snakemake

pytestmark = pytest.mark.workflow


def test_smoke_run_builds_every_stage(smoke_results):
    for stage in [
        "scenes",
        "trajectories",
        "render",
        "overlap",
        "shards",
        "models/siamese",
        "descriptors",
        "joint",
        "eval",
        "posenet",
    ]:
        assert (smoke_results / stage).is_dir(), f"stage output {stage}/ missing"
    assert (smoke_results / "report.md").stat().st_size > 0


def test_second_run_does_nothing(smoke_run):
    p = snakemake(smoke_run, "all", "-n", "--cores", "2")
    assert "Nothing to be done" in p.stdout + p.stderr


def test_forced_rerun_of_one_stage_is_byte_identical_and_stops_there(smoke_run, smoke_results):
    files = sorted((smoke_results / "overlap").rglob("overlap.npy"))
    assert files
    before = {f: f.read_bytes() for f in files}
    p = snakemake(smoke_run, "overlap", "--cores", "2", "--forcerun", "compute_overlap")
    assert "compute_overlap" in p.stdout + p.stderr
    assert {f: f.read_bytes() for f in files} == before
    # identical outputs do not invalidate what depends on them
    p = snakemake(smoke_run, "all", "-n", "--cores", "2")
    assert "Nothing to be done" in p.stdout + p.stderr


def test_lint_is_clean(tmp_path):
    p = snakemake(tmp_path, "--lint", configfile=ROOT / "config" / "config.yaml", check=False)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-4000:]


def test_default_config_dag(tmp_path):
    p = snakemake(tmp_path, "all", "-n", "--cores", "2", configfile=ROOT / "config" / "config.yaml")
    out = p.stdout
    for rule in [
        "make_scene",
        "plan_trajectory",
        "render_sequence",
        "compute_overlap",
        "build_shards",
        "train_siamese",
        "extract_descriptors",
        "fit_joint_model",
        "evaluate_place_recognition",
        "train_posenet",
        "evaluate_posenet",
        "write_report",
    ]:
        assert rule in out, f"rule {rule} missing from the default DAG"


def test_bad_config_fails_cleanly(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config" / "smoke.yaml").read_text().replace("eps: 0.075", "") + "\noverlap: {eps: -1}\n")
    p = snakemake(tmp_path, "all", "-n", configfile=bad, check=False)
    assert p.returncode != 0
    out = p.stdout + p.stderr
    assert "overlap" in out and "eps" in out
