"""synthloc.manifest: deterministic manifests, differences named, atomic writes, the CLI."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import pytest

from synthloc import manifest as mf
from synthloc.utils import SynthlocError


@pytest.fixture
def tree(tmp_path):
    """A small results folder: nested files, an empty file, a hidden file, a binary file."""
    root = tmp_path / "results"
    (root / "render" / "s" / "t00" / "on" / "depth").mkdir(parents=True)
    (root / "render" / "s" / "t00" / "on" / "depth" / "000.png").write_bytes(bytes(range(256)) * 3)
    (root / "render" / "s" / "t00" / "on" / "rgb.txt").write_text("# rgb\n0.0 rgb/000.png\n")
    (root / "scenes" / "s").mkdir(parents=True)
    (root / "scenes" / "s" / "mesh.ply").write_bytes(b"ply\n" + b"\x00" * 1000)
    (root / "scenes" / "s" / ".snakemake_timestamp").write_bytes(b"")
    (root / "report.md").write_text("# report\n")
    return root


def test_rows_sizes_and_hashes(tree, tmp_path):
    out = tmp_path / "m.tsv"
    entries = mf.write_manifest(tree, out)
    lines = out.read_text().splitlines()
    assert lines[0] == "path\tbytes\tsha256"
    rows = [line.split("\t") for line in lines[1:]]
    paths = [r[0] for r in rows]
    assert paths == sorted(paths)
    assert set(paths) == {
        "render/s/t00/on/depth/000.png",
        "render/s/t00/on/rgb.txt",
        "report.md",
        "scenes/s/.snakemake_timestamp",
        "scenes/s/mesh.ply",
    }
    for rel, size, digest in rows:
        data = (tree / rel).read_bytes()
        assert int(size) == len(data)
        assert digest == hashlib.sha256(data).hexdigest()
    assert mf.read_manifest(out) == entries


def test_deterministic_across_copies_and_threads(tree, tmp_path):
    """The same tree gives the same bytes: independent of creation order, location and hashing threads."""
    other = tmp_path / "copy"
    # Recreate in reverse order so directory listing order differs.
    for rel in reversed(mf.list_files(tree)):
        (other / rel).parent.mkdir(parents=True, exist_ok=True)
        (other / rel).write_bytes((tree / rel).read_bytes())
    a, b = tmp_path / "a.tsv", tmp_path / "b.tsv"
    mf.write_manifest(tree, a, threads=1)
    mf.write_manifest(other, b, threads=4)
    assert a.read_bytes() == b.read_bytes()
    assert mf.compare_manifests(a, b) == []


def test_detects_changed_missing_extra(tree, tmp_path):
    a = tmp_path / "a.tsv"
    mf.write_manifest(tree, a)
    (tree / "report.md").write_text("# report, edited\n")  # changed, other size
    png = tree / "render/s/t00/on/depth/000.png"
    data = bytearray(png.read_bytes())
    data[10] ^= 1
    png.write_bytes(bytes(data))  # changed, same size
    (tree / "scenes/s/mesh.ply").unlink()  # missing from B
    (tree / "eval").mkdir()
    (tree / "eval/fscores.csv").write_text("a,b\n")  # extra in B
    b = tmp_path / "b.tsv"
    mf.write_manifest(tree, b)
    diffs = mf.compare_manifests(a, b)
    got = {(d.kind, d.path) for d in diffs}
    assert got == {
        ("changed", "report.md"),
        ("changed", "render/s/t00/on/depth/000.png"),
        ("missing", "scenes/s/mesh.ply"),
        ("extra", "eval/fscores.csv"),
    }
    text = {d.path: str(d) for d in diffs}
    assert "bytes 9 -> 17" in text["report.md"]
    assert "bytes" not in text["render/s/t00/on/depth/000.png"] and "sha256" in text["render/s/t00/on/depth/000.png"]
    assert text["scenes/s/mesh.ply"].startswith("missing: scenes/s/mesh.ply")
    assert text["eval/fscores.csv"].startswith("extra: eval/fscores.csv")
    # Subsets: only the render tree, or everything but it.
    assert {d.path for d in mf.compare_manifests(a, b, only=["render/*"])} == {"render/s/t00/on/depth/000.png"}
    assert {d.path for d in mf.compare_manifests(a, b, exclude=["render/*", "report.md"])} == {
        "scenes/s/mesh.ply",
        "eval/fscores.csv",
    }


def test_excludes_itself_and_patterns(tree):
    out = tree / "manifest.tsv"
    out.write_text("stale\n")  # an older manifest in the folder is not listed either
    entries = mf.write_manifest(tree, out, exclude=["render/*"])
    assert "manifest.tsv" not in entries
    assert not any(p.startswith("render/") for p in entries)
    assert mf.read_manifest(out) == entries
    # Written again with the manifest present: identical.
    before = out.read_bytes()
    mf.write_manifest(tree, out, exclude=["render/*"])
    assert out.read_bytes() == before


def test_atomic_on_failure(tree, tmp_path, monkeypatch):
    """A failure while hashing leaves the previous manifest untouched and no temporary behind."""
    out = tmp_path / "m.tsv"
    mf.write_manifest(tree, out)
    before = out.read_bytes()
    (tree / "new.bin").write_bytes(b"x")

    def boom(path):
        raise OSError("disk went away")

    monkeypatch.setattr(mf, "sha256_file", boom)
    with pytest.raises(OSError):
        mf.write_manifest(tree, out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.tsv", "results"]


def test_atomic_on_interrupted_write(tree, tmp_path, monkeypatch):
    """A failure while writing the text leaves no partial file under the final name."""
    out = tmp_path / "fresh.tsv"

    def bad_format(entries):
        raise KeyboardInterrupt

    monkeypatch.setattr(mf, "format_manifest", bad_format)
    with pytest.raises(KeyboardInterrupt):
        mf.write_manifest(tree, out)
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize(
    "text, where",
    [
        ("", "line 1"),
        ("path\tsize\tsha256\n", "line 1"),
        ("path\tbytes\tsha256\na\t1\n", "line 2"),
        ("path\tbytes\tsha256\na\tx\t" + "0" * 64 + "\n", "line 2"),
        ("path\tbytes\tsha256\na\t1\t" + "0" * 63 + "\n", "line 2"),
        ("path\tbytes\tsha256\na\t1\t" + "0" * 64 + "\na\t1\t" + "0" * 64 + "\n", "line 3"),
    ],
)
def test_malformed_manifest_named(tmp_path, text, where):
    p = tmp_path / "bad.tsv"
    p.write_text(text)
    with pytest.raises(SynthlocError, match=rf"bad\.tsv, {where}"):
        mf.read_manifest(p)


def test_missing_results_folder(tmp_path):
    with pytest.raises(SynthlocError, match="does not exist"):
        mf.write_manifest(tmp_path / "nope", tmp_path / "m.tsv")


def _cli(*args):
    env = dict(os.environ)
    return subprocess.run(
        [sys.executable, "-m", "synthloc.manifest", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )


def test_cli_write_and_compare(tree, tmp_path):
    a, b = tmp_path / "a.tsv", tmp_path / "b.tsv"
    p = _cli("write", tree, a)
    assert p.returncode == 0, p.stderr
    assert "5 files" in p.stdout
    assert _cli("write", tree, b).returncode == 0
    p = _cli("compare", a, b)
    assert p.returncode == 0 and "agree (5 files)" in p.stderr
    (tree / "scenes/s/mesh.ply").write_bytes(b"other")
    assert _cli("write", tree, b).returncode == 0
    p = _cli("compare", a, b)
    assert p.returncode == 1
    assert "changed: scenes/s/mesh.ply" in p.stdout
    assert "1 differences (0 missing, 0 extra, 1 changed)" in p.stderr
    p = _cli("compare", a, b, "--only", "render/*")
    assert p.returncode == 0 and "agree (2 files)" in p.stderr
    p = _cli("compare", a, tmp_path / "absent.tsv")
    assert p.returncode == 2 and "absent.tsv" in p.stderr
