"""The scan's learned retrieval descriptor (issue 23, part 3): the Siamese depth net's fc6 on a frame's HHA.

Planted answers: each of room A's frames retrieves itself first from a database of all of them, the full chain with
the net's retrieval relocalises queries between the mapping views, the workflow feeds the scan its own depth net
only when the descriptor asks for it, and a wrong or missing net file is one line naming scan.net."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.descriptors import tiny_model
from helpers.scan import BLOCK, ROOM_A, Frames, K, two_passes, views

from synthloc.scan.candidates import locate
from synthloc.scan.evaluate import pose_errors
from synthloc.scan.retrieval import database_from_frames, describe_block, top_k
from synthloc.scan.scanmap import build_map
from synthloc.utils import SynthlocError


@pytest.fixture(scope="module")
def net_block(tmp_path_factory):
    path = tiny_model(tmp_path_factory.mktemp("net") / "model.pt", "hha", seed=3)
    return {**BLOCK, "descriptor": "depth_net", "net": str(path)}


def test_each_frame_retrieves_itself_by_the_net(net_block):
    """Unit-norm, reproducible fc6 vectors; a frame's own descriptor ranks it first among all of room A's."""
    frames = Frames(ROOM_A, two_passes())
    depths = [frames.depth(i) for i in range(len(frames))]
    db = database_from_frames(depths, K, frames.poses, frames.timestamps, net_block)
    assert db.descriptors.shape[0] == len(frames) and db.descriptors.dtype == np.float32
    assert np.allclose(np.linalg.norm(db.descriptors, axis=1), 1, atol=1e-5)
    again = describe_block(depths[3], K, net_block)
    assert np.array_equal(again, db.descriptors[3])
    first = [int(top_k(db, db.descriptors[i], 1, "depth_net")[0]) for i in range(len(db))]
    assert first == list(range(len(db)))


def test_the_chain_relocalises_with_the_net(net_block):
    """Queries between room A's mapping views, retrieved by the net and refined by ICP, land within 5 cm / 5 deg."""
    frames = Frames(ROOM_A, two_passes())
    scan_map = build_map(frames, np.arange(len(frames)), net_block)
    poses = views(0.12, 0.5, 1.27)
    q = Frames(ROOM_A, poses)
    T = np.stack([locate(scan_map, q.depth(i), K, net_block)[0].T_wc for i in range(len(q))])
    t, r = pose_errors(T, poses)
    assert ((t < 0.05) & (r < 5)).mean() >= 5 / 6, (t, r)


def test_a_missing_or_wrong_net_is_one_line(tmp_path, net_block):
    depth = Frames(ROOM_A, two_passes()[:1]).depth(0)
    with pytest.raises(SynthlocError, match=r"config key scan\.net: the depth_net descriptor needs"):
        describe_block(depth, K, {**net_block, "net": None})
    rgb = tiny_model(tmp_path / "rgb.pt", "rgb", seed=1)
    with pytest.raises(SynthlocError, match=r"rgb\.pt \(config key scan\.net\): .*'rgb' frames"):
        describe_block(depth, K, {**net_block, "net": str(rgb)})
    hostile = tmp_path / "hostile.pt"  # a pickle whose loading would run a shell command
    hostile.write_bytes(b"cos\nsystem\n(S'touch " + str(tmp_path / "pwned").encode() + b"'\ntR.")
    with pytest.raises(SynthlocError, match="hostile.pt"):
        describe_block(depth, K, {**net_block, "net": str(hostile)})
    assert not (tmp_path / "pwned").exists()
    with pytest.raises(SynthlocError, match="nothing.pt: Siamese model not found"):
        describe_block(depth, K, {**net_block, "net": str(tmp_path / "nothing.pt")})


@pytest.mark.parametrize("descriptor", ["depth_net", "depth_masked"])
def test_the_workflow_feeds_the_scan_its_depth_net_only_when_asked(tmp_path, descriptor):
    """`scan` plans train_siamese (the run's own depth net, the net's input) with depth_net, and without it not."""
    import yaml
    from conftest import ROOT, snakemake_with

    cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    cfg["scan"] = {**(cfg.get("scan") or {}), "descriptor": descriptor}
    p = snakemake_with(tmp_path, cfg, "-n", "--cores", "1", "scan")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    planned = "rule train_siamese:" in p.stdout and "models/siamese/depth/model.pt" in p.stdout
    assert planned == (descriptor == "depth_net"), p.stdout[-3000:]


def test_the_workflow_fine_tunes_the_depth_net_on_the_scan_when_asked(tmp_path):
    """With scan.finetune.enabled the depth_net descriptor runs the scan's own fine-tuned net: finetune_scan_net
    (from the run's depth net) is planned before relocalise_scan, which reads its folder."""
    import yaml
    from conftest import ROOT, snakemake_with

    cfg = yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())
    cfg["scan"] = {**(cfg.get("scan") or {}), "descriptor": "depth_net", "finetune": {"enabled": True}}
    p = snakemake_with(tmp_path, cfg, "-n", "--cores", "1", "scan")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "rule finetune_scan_net:" in p.stdout and "rule train_siamese:" in p.stdout, p.stdout[-3000:]
    assert "scans/kitchen/net" in p.stdout
