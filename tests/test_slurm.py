"""The cluster path: the workflow through snakemake-executor-plugin-slurm on a real one-node SLURM.

Start the cluster first (`.ci/run` does): `tests/cluster/slurm-local.sh up`. These tests are skipped, saying why,
only when SLURM's clients are absent or no cluster answers; with SYNTHLOC_REQUIRE_SLURM=1 (set by `.ci/run`)
they fail instead, so CI cannot skip them silently.

Every run uses profiles/slurm/config.yaml itself, adapted to the one small node only where a real cluster and
this test machine must differ (see `slurm_profile`): job status from squeue (no accounting database here), a short
first status check, threads and memory capped to the node, no retries.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from synthloc import manifest as mf

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))
PROFILE = ROOT / "profiles" / "slurm" / "config.yaml"
STATE = Path(os.environ.get("SLURM_LOCAL_DIR", "/tmp/synthloc-slurm"))
# The stages whose artefacts must be byte-identical between a local and a SLURM run.
# One sequence of each kind, not the whole geometry half (25 jobs, 6 min through SLURM at ~15 s a job): the synthetic
# chain of one trajectory (scene, plan, render, overlap) and one real dataset (import, overlap). Every geometry rule
# goes through SLURM once; the other trajectories run the same rules on other wildcards.
GEOMETRY_TARGETS = ["results/overlap/smoke_room/t00/overlap.npy", "results/overlap/7scenes/redkitchen/overlap.npy"]
GEOMETRY_GLOBS = [
    "scenes/*",
    "trajectories/smoke_room/t00/*",
    "render/smoke_room/t00/*",
    "datasets/*",
    "overlap/smoke_room/t00/*",
    "overlap/7scenes/redkitchen/*",
]
# under those folders but built by other stages than GEOMETRY_TARGETS: the report's contact sheets beside each
# sequence, and PoseNet's extrapolation test poses (trajectory and render)
NOT_GEOMETRY_STAGES = ["*_preview.png", "render/*/pn_extrapolation/*", "trajectories/*/pn_extrapolation/*"]

pytestmark = pytest.mark.slurm


def _slurm_env() -> dict[str, str]:
    env = dict(os.environ, PYTHONHASHSEED="0")
    if "SLURM_CONF" not in env and (STATE / "slurm.conf").exists():
        env["SLURM_CONF"] = str(STATE / "slurm.conf")
    return env


def _unavailable(reason: str):
    if os.environ.get("SYNTHLOC_REQUIRE_SLURM") == "1":
        pytest.fail(f"SYNTHLOC_REQUIRE_SLURM=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def cluster() -> dict:
    """The running test cluster: its node's CPUs and memory (MB). Skips (or fails, see above) without one."""
    if shutil.which("sinfo") is None:
        _unavailable("SLURM clients (sinfo) are not installed: run tests/cluster/slurm-local.sh up")
    p = subprocess.run(
        ["sinfo", "-h", "-N", "-o", "%T %c %m"], capture_output=True, text=True, env=_slurm_env(), timeout=30
    )
    state = p.stdout.split()
    if p.returncode != 0 or not state or not state[0].rstrip("*~#").startswith(("idle", "mixed", "alloc")):
        _unavailable(
            f"no SLURM cluster is up (sinfo: {(p.stdout + p.stderr).strip()[:200]!r}): "
            "run tests/cluster/slurm-local.sh up"
        )
    return {"cpus": int(state[1]), "mem_mb": int(state[2])}


@pytest.fixture(scope="module")
def slurm_profile(cluster, tmp_path_factory) -> Path:
    """profiles/slurm adapted to the one-node test cluster, written to a temporary profile folder."""
    prof = yaml.safe_load(PROFILE.read_text())
    cap = cluster["mem_mb"] // 4
    for res in prof.get("set-resources", {}).values():
        if "mem_mb" in res:
            res["mem_mb"] = min(int(res["mem_mb"]), cap)
    prof.update(
        {
            "slurm-status-command": "squeue",  # sacct needs slurmdbd, which the test cluster lacks
            "slurm-init-seconds-before-status-checks": 2,  # the default waits 40 s before the first check
            "seconds-between-status-checks": 2,  # the default, 10 s, notices a finished job up to 10 s late
            "cores": cluster["cpus"],
            "max-threads": cluster["cpus"],
            "retries": 0,
            "latency-wait": 5,
        }
    )
    folder = tmp_path_factory.mktemp("slurm-profile")
    (folder / "config.yaml").write_text(yaml.safe_dump(prof, sort_keys=False))
    return folder


def run_slurm(
    workdir: Path,
    profile: Path,
    *args: str,
    snakefile: Path | None = None,
    limit_s: int = 900,
    configfile: Path | None = ROOT / "config" / "smoke.yaml",
) -> tuple[subprocess.CompletedProcess, float]:
    """Run Snakemake through the SLURM executor under `timeout -s INT` (after SIGTERM it may wait forever)."""
    cmd = [
        "timeout",
        "-s",
        "INT",
        "-k",
        "60",
        str(limit_s),
        SNAKEMAKE,
        "-s",
        str(snakefile or ROOT / "Snakefile"),
        "--directory",
        str(workdir),
        "--workflow-profile",
        "none",
        "--profile",
        str(profile),
        *args,
    ]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=_slurm_env(), timeout=limit_s + 120)
    return p, time.perf_counter() - t0


def _report_time(what: str, seconds: float) -> None:
    print(f"[slurm timing] {what}: {seconds:.1f} s", file=sys.__stderr__)


TINY = r"""
rule all:
    input: "cpu.txt", "gpu_siamese.txt", "gpu_posenet.txt", "boom.txt"

rule cpu_job:
    output: "cpu.txt"
    resources: mem_mb=100, runtime=2
    shell: "echo partition=$SLURM_JOB_PARTITION gpus=${{SLURM_GPUS_ON_NODE:-0}} job=$SLURM_JOB_ID > {output}"

rule train_siamese:
    output: "gpu_siamese.txt"
    resources: mem_mb=100, runtime=2
    shell: "echo partition=$SLURM_JOB_PARTITION gpus=${{SLURM_GPUS_ON_NODE:-0}} job=$SLURM_JOB_ID > {output}"

rule train_posenet:
    output: "gpu_posenet.txt"
    resources: mem_mb=100, runtime=2
    shell: "echo partition=$SLURM_JOB_PARTITION gpus=${{SLURM_GPUS_ON_NODE:-0}} job=$SLURM_JOB_ID > {output}"

rule boom:
    output: "boom.txt"
    resources: mem_mb=100, runtime=2
    shell: "echo this job fails on purpose >&2; exit 1"
"""


@pytest.fixture(scope="module")
def tiny_run(cluster, slurm_profile, tmp_path_factory):
    """A four-job workflow through SLURM: a CPU job, the two GPU rule names of the profile, one failing job."""
    wd = tmp_path_factory.mktemp("slurm-tiny")
    (wd / "Snakefile").write_text(TINY)
    p, seconds = run_slurm(wd, slurm_profile, snakefile=wd / "Snakefile", configfile=None, limit_s=300)
    _report_time("tiny workflow (4 jobs, one failing)", seconds)
    return wd, p


def _fields(path: Path) -> dict[str, str]:
    return dict(kv.split("=", 1) for kv in path.read_text().split())


def test_failing_job_reported_failed(tiny_run):
    wd, p = tiny_run
    assert p.returncode not in (0, 124, 137), f"expected a failure, not {p.returncode}:\n{p.stderr[-3000:]}"
    assert "Error in rule boom" in p.stderr
    assert "SLURM-job" in p.stderr and "FAILED" in p.stderr, p.stderr[-3000:]
    assert not (wd / "boom.txt").exists()
    # keep-going (profile): the independent jobs still ran and finished.
    assert (wd / "cpu.txt").exists(), p.stderr[-3000:]


def test_profile_sends_training_rules_to_gpu_partition(tiny_run):
    wd, p = tiny_run
    cpu = _fields(wd / "cpu.txt")
    assert cpu["partition"] == "cpu" and cpu["gpus"] == "0" and cpu["job"].isdigit()
    for name in ("gpu_siamese.txt", "gpu_posenet.txt"):
        gpu = _fields(wd / name)
        assert gpu["partition"] == "gpu" and gpu["gpus"] == "1", (name, gpu)
    jobs = {_fields(wd / n)["job"] for n in ("cpu.txt", "gpu_siamese.txt", "gpu_posenet.txt")}
    assert len(jobs) == 3  # three separate SLURM jobs


@pytest.mark.workflow
def test_geometry_identical_to_local_run(cluster, slurm_profile, smoke_run, tmp_path):
    """The geometry stages of the smoke workflow through SLURM (one trajectory's chain, one real dataset) equal the
    local run byte for byte."""
    wd = tmp_path / "slurm-smoke"
    p, seconds = run_slurm(wd, slurm_profile, *GEOMETRY_TARGETS, limit_s=1500)
    _report_time("smoke geometry (one trajectory, one dataset) through SLURM", seconds)
    assert p.returncode == 0, f"snakemake --executor slurm failed ({p.returncode}):\n{p.stderr[-6000:]}"
    # The jobs really went through SLURM: every geometry job rule was submitted with sbatch.
    submitted = re.findall(r"submitted with SLURM jobid \d+ \(log: \S*/slurm_logs/rule_(\w+)/", p.stderr)
    expected = {"make_scene", "plan_trajectory", "render_sequence", "compute_overlap", "import_dataset"}
    assert expected <= set(submitted), p.stderr[-3000:]

    local = mf.write_manifest(smoke_run / "results", tmp_path / "local.tsv", threads=cluster["cpus"])
    remote = mf.write_manifest(wd / "results", tmp_path / "slurm.tsv", threads=cluster["cpus"])
    local_geometry = [path for path in local if mf.matches(path, GEOMETRY_GLOBS)]
    for kind in ("scenes/", "trajectories/", "render/", "datasets/", "overlap/smoke_room/", "overlap/7scenes/"):
        assert any(path.startswith(kind) for path in local_geometry), kind
    diffs = mf.compare_manifests(local, remote, only=GEOMETRY_GLOBS, exclude=NOT_GEOMETRY_STAGES)
    assert not diffs, "local and SLURM geometry differ:\n" + "\n".join(map(str, diffs[:50]))
