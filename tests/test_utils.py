"""Atomic outputs, stable seeds and source hashes."""

import os

import numpy as np
import pytest

from synthloc import utils


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    p = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with utils.atomic_write(p, "w") as fh:
            fh.write("half")
            raise RuntimeError("killed")
    assert not p.exists() and os.listdir(tmp_path) == []
    with utils.atomic_write(p, "w") as fh:
        fh.write("whole")
    assert p.read_text() == "whole"


def test_atomic_path_and_dir(tmp_path):
    with utils.atomic_path(tmp_path / "a.npy") as t:
        assert t.suffix == ".npy"
        np.save(t, np.arange(3))
    assert np.load(tmp_path / "a.npy").tolist() == [0, 1, 2]
    with pytest.raises(ValueError):
        with utils.atomic_dir(tmp_path / "d") as d:
            (d / "f").write_text("x")
            raise ValueError
    assert not (tmp_path / "d").exists()
    with utils.atomic_dir(tmp_path / "d") as d:
        (d / "f").write_text("x")
    assert (tmp_path / "d" / "f").read_text() == "x"
    assert sorted(os.listdir(tmp_path)) == ["a.npy", "d"]


def test_stable_seed():
    assert utils.stable_seed(1, "scene", "a") == utils.stable_seed(1, "scene", "a")
    assert utils.stable_seed(1, "scene", "a") != utils.stable_seed(1, "scene", "b")
    assert utils.stable_seed(0, "x") == 3152018757  # fixed: independent of PYTHONHASHSEED and machine
    assert utils.rng(3, "t").integers(1 << 30) == utils.rng(3, "t").integers(1 << 30)


def test_resolve_device_errors():
    assert str(utils.resolve_device("cpu")) == "cpu"
    with pytest.raises(utils.SynthlocError, match="device"):
        utils.resolve_device("tpu")


def test_atomic_outputs_get_normal_permissions(tmp_path):
    """mkstemp/mkdtemp make 0600/0700 files; results must be readable by others on a shared cluster."""
    mask = os.umask(0o022)
    try:
        with utils.atomic_write(tmp_path / "a.txt", "w") as fh:
            fh.write("x")
        with utils.atomic_path(tmp_path / "b.npy") as t:
            np.save(t, np.zeros(1))
        with utils.atomic_dir(tmp_path / "d") as d:
            (d / "f").write_text("x")
    finally:
        os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.npy").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
