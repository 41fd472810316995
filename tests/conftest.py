"""Shared fixtures. The smoke workflow runs once per test session; every workflow assertion reads its outputs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()
SNAKEMAKE = str(Path(sys.executable).with_name("snakemake"))
pytest.register_assert_rewrite("helpers")  # the shared test helpers (tests/helpers/) report asserts as tests do


def snakemake(
    workdir: Path,
    *args: str,
    configfile: str | Path = ROOT / "config" / "smoke.yaml",
    timeout: int = 1800,
    check: bool = True,
) -> subprocess.CompletedProcess:
    """Run the workflow CLI on the project's Snakefile in `workdir` (no profile)."""
    cmd = [
        SNAKEMAKE,
        "-s",
        str(ROOT / "Snakefile"),
        "--directory",
        str(workdir),
        "--workflow-profile",
        "none",
        *args,
        "--configfile",
        str(configfile),
    ]
    env = dict(os.environ, PYTHONHASHSEED="0")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if check and p.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed ({p.returncode}):\n{p.stderr[-6000:]}")
    return p


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.exists():
        pytest.fail(f"the shared test data folder {SHARED_DATA} is missing")
    return SHARED_DATA


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """The working directory of one full smoke run (`all` on config/smoke.yaml).

    Set SYNTHLOC_SMOKE_DIR to reuse (and complete) a run in that folder while developing.
    """
    reuse = os.environ.get("SYNTHLOC_SMOKE_DIR")
    workdir = Path(reuse) if reuse else tmp_path_factory.mktemp("smoke")
    workdir.mkdir(parents=True, exist_ok=True)
    snakemake(workdir, "all", "--cores", str(max(2, os.cpu_count() or 2)))
    return workdir


@pytest.fixture(scope="session")
def smoke_results(smoke_run) -> Path:
    return smoke_run / "results"


def kill_at_fsync(write_call: str, imports: str, while_stalled=None) -> None:
    """Run `write_call` in a child process whose os.fsync stalls (the data written, the rename not yet
    done), call `while_stalled()` there, then kill the child: what a killed job leaves behind."""
    child = (
        f"import os, time\n{imports}\n"
        "def stall(fd):\n    print('written', flush=True); time.sleep(60)\n"
        f"os.fsync = stall\n{write_call}\n"
    )
    p = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "written"
        if while_stalled is not None:
            while_stalled()
        p.kill()
        p.wait(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()


def loop_sequence(n: int, seed: int, loops: float = 2.0, noise=(0.3, 0.2, 0.6)) -> dict:
    """Frames on a closed loop: overlap falls with angular distance; depth / intensity / thumbnail descriptors
    (16, 24, 12 dims) embed the angle plus Gaussian noise of the given sizes, L2-normalised."""
    g = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi * loops, n, endpoint=False)
    gap = np.abs(np.angle(np.exp(1j * (a[:, None] - a[None, :]))))
    O = np.clip(1 - gap / 1.2, 0, 1).astype(np.float32)

    def desc(sd, f):
        X = np.column_stack([np.cos(a), np.sin(a), g.normal(0, sd, (n, f - 2))])
        return (X / np.linalg.norm(X, axis=1, keepdims=True)).astype(np.float32)

    return {"depth": desc(noise[0], 16), "intensity": desc(noise[1], 24), "thumbnail": desc(noise[2], 12), "overlap": O}


def mesh_only_config(tmp_path: Path, mesh: Path | None = None, n_poses: int = 3) -> dict:
    """A config with one user mesh rendered along the user's own poses and every role list empty."""
    from synthloc.plan import ROLES

    poses = tmp_path / "poses.txt"
    poses.write_text("".join(f"{k / 30:.6f} {0.1 * k:.3f} 0.5 1.4 0 0 0 1\n" for k in range(n_poses)))
    return {
        "camera": {"width": 64, "height": 48, "fx": 52.5, "fy": 52.5, "cx": 31.5, "cy": 23.5},
        "scenes": [
            {
                "name": "mine",
                "mesh": str(mesh or SHARED_DATA / "meshes" / "habitat_simple_room.glb"),
                "up_axis": "z",
                "trajectories": 1,
            }
        ],
        "trajectory": {"files": {"mine/t00": str(poses)}},
        "roles": {r: [] for r in ROLES},
        "datasets": [],
        "fusion": [],
    }


def snakemake_with(tmp_path: Path, cfg: dict | Path, *args: str) -> subprocess.CompletedProcess:
    """The workflow on a config (a dict is written as YAML) in tmp_path/run, not raising on failure."""
    if isinstance(cfg, dict):
        import yaml

        f = tmp_path / "cfg.yaml"
        f.write_text(yaml.safe_dump(cfg))
        cfg = f
    return snakemake(tmp_path / "run", *args, configfile=cfg, timeout=600, check=False)


@pytest.fixture(scope="module")
def seq_setup(tmp_path_factory):
    """A tiny TUM folder (helpers.shards.tum_folder, 5 frames), its HHA and RGB frames and two untrained tiny
    branches (helpers.descriptors): what the descriptor and baseline tests extract from."""
    from helpers.descriptors import SIZE, tiny_model
    from helpers.shards import tum_folder

    from synthloc import encode_frames
    from synthloc.io.tum_folder import read_sequence

    root = tmp_path_factory.mktemp("desc")
    folder = tum_folder(root / "seq", n=5)
    seq = read_sequence(folder)
    encode_frames.encode_sequence(seq, root / "hha.npy", "hha", SIZE, info_path=root / "hha.json")
    encode_frames.encode_sequence(seq, root / "rgb.npy", "rgb", SIZE, info_path=root / "rgb.json")
    return {
        "root": root,
        "seq": folder,
        "hha": root / "hha.npy",
        "rgb": root / "rgb.npy",
        "depth_model": tiny_model(root / "depth.pt", "hha", 1),
        "rgb_model": tiny_model(root / "rgb.pt", "rgb", 2),
    }
