"""Issue 25, case 7: a finished run copied (`cp -a`) or moved to another folder plans nothing there.

Snakemake records every job's inputs and params in .snakemake/metadata; a path that changes with the run's folder
(`<project>/../shared/data/...`, `<project>/meshes/room.glb`) replans every job that reads it. Rules record paths
with `plan.rule_path`: relative to the working directory inside it, the real absolute path outside it.
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, SHARED_DATA, SNAKEMAKE, mesh_only_config, snakemake

from synthloc.plan import rule_path

pytestmark = pytest.mark.workflow

PROJECT_PARTS = ("Snakefile", "workflow", "config", "envs", "profiles", "pyproject.toml")


def cp_a(src: Path, dst: Path) -> None:
    """`cp -a`, as a user copies a run (times kept, links kept)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["cp", "-a", str(src), str(dst)], check=True)


def project_copy(where: Path) -> Path:
    """The project (Snakefile, rules, config) at where/proj, with where/shared -> the shared data, so that the
    default data_root `../shared/data` (relative to the project root) reaches the same data from there."""
    proj = where / "proj"
    proj.mkdir(parents=True)
    for part in PROJECT_PARTS:
        (shutil.copytree if (ROOT / part).is_dir() else shutil.copy2)(ROOT / part, proj / part)
    os.symlink(SHARED_DATA.parent, where / "shared")
    return proj


def run_in(proj: Path, cfg: Path, *args: str) -> subprocess.CompletedProcess:
    """The workflow of the project copy `proj`, run in its own folder (the default layout: results/ beside it)."""
    cmd = [SNAKEMAKE, "-s", str(proj / "Snakefile"), "--directory", str(proj)]
    cmd += ["--workflow-profile", "none", "--cores", "2", *args, "--configfile", str(cfg)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=dict(os.environ, PYTHONHASHSEED="0"))


def test_rule_path_is_relative_inside_the_run_and_real_outside(tmp_path):
    run = tmp_path / "run"
    (run / "meshes").mkdir(parents=True)
    assert rule_path(run / "meshes" / "room.glb", run) == os.path.join("meshes", "room.glb")
    assert rule_path(run / ".." / "run" / "meshes", run) == "meshes"
    os.symlink(SHARED_DATA.parent, tmp_path / "shared")
    assert rule_path(run / ".." / "shared" / "data" / "tum", run) == os.path.realpath(SHARED_DATA / "tum")
    os.symlink(tmp_path / "scratch", run / "results")  # results/ on another disk: kept as the rules spell it
    assert rule_path("results/render/a", run) == os.path.join("results", "render", "a")
    assert rule_path(None) is None


def test_a_copied_project_with_its_results_plans_nothing(tmp_path):
    """A run in its project folder (mesh and poses inside it, data under ../shared/data) copied beside itself."""
    first = project_copy(tmp_path / "a")
    shutil.copy2(SHARED_DATA / "meshes" / "habitat_simple_room.glb", first / "room.glb")
    cfg = mesh_only_config(first)  # writes first/poses.txt
    cfg["scenes"][0]["mesh"] = "room.glb"
    cfg["trajectory"]["files"] = {"mine/t00": "poses.txt"}
    entry = {"dataset": "icl", "name": "lr", "format": "icl_nuim", "path": "icl_nuim/living_room_5frames"}
    cfg.update(datasets=[dict(entry, stride=1, roles=["evaluation"])])
    (first / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    p = run_in(first, first / "cfg.yaml", "scenes", "datasets")
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Nothing to be done" in run_in(first, first / "cfg.yaml", "-n", "scenes", "datasets").stdout

    (tmp_path / "b").mkdir()
    os.symlink(SHARED_DATA.parent, tmp_path / "b" / "shared")
    cp_a(first, tmp_path / "b" / "proj")
    moved = tmp_path / "b" / "proj"
    p = run_in(moved, moved / "cfg.yaml", "-n", "scenes", "datasets")
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Nothing to be done" in p.stdout, p.stdout[-3000:]


def test_a_copied_smoke_run_plans_nothing(smoke_run, tmp_path):
    """The finished smoke run (`--directory workdir`) copied with cp -a to another folder: a dry run there."""
    moved = tmp_path / "elsewhere" / "run"
    cp_a(smoke_run, moved)
    p = snakemake(moved, "-n", "all", "--cores", "2", check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Nothing to be done" in p.stdout, p.stdout[-3000:]
