"""The depth net fine-tuned on a scan's renders (synthloc.scan.finetune): it starts from the given net's weights
(a planted near-zero learning rate leaves them where they were), trains on balanced pairs of renders labelled by
3D overlap, validates on the real mapping frames, and writes a model the depth_net descriptor reads; planted overlap
matrices give balanced pairs or a one-line error; a colour net is refused."""

import json

import numpy as np
import pytest
import torch
from helpers.descriptors import SIZE, tiny_model
from helpers.scan import BLOCK, ROOM_A, Frames, K, two_passes

from synthloc import siamese
from synthloc.scan.finetune import balanced_pairs, finetune
from synthloc.scan.retrieval import describe_block
from synthloc.scan.scanmap import fuse_mesh
from synthloc.schema import complete
from synthloc.utils import SynthlocError


def depth_net(path, seed: int = 3):
    """A seeded tiny depth branch in model.pt's format with the siamese settings a fine-tune continues from."""
    cfg = siamese.Settings.from_config(
        {"width": 0.125, "embedding_dim": 8, "lrn": True, "dropout": 0.5, "input_size": SIZE}
    )
    args = siamese.arch_args(cfg)
    torch.manual_seed(seed)
    branch = siamese.build_branch(args)
    siamese.init_weights(branch)
    meta = {"arch_args": args, "modality": "hha", "input_size": SIZE, "siamese": cfg.as_dict(), "final": {}}
    siamese.save_model(path, branch, meta)
    return path


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    frames = Frames(ROOM_A, two_passes())
    depths = [frames.depth(i) for i in range(len(frames))]
    stats: dict = {}
    V, F = fuse_mesh(depths, K, frames.poses, BLOCK, stats)
    return tmp_path_factory.mktemp("ft"), (V, F), frames, depths, stats["free_space"]


def run(scan, name, times=None, **ft):
    root, (V, F), frames, depths, free = scan
    base = depth_net(root / f"{name}-base.pt")
    ft = {"views_per_frame": 3, "stride": 1, "noise": False, "iterations": 6, "pairs": 200, "batch_size": 8, **ft}
    b = complete({**BLOCK, "finetune": ft}, "scan")
    info = finetune(str(base), V, F, K, frames.poses, depths, free, b, root / name, mtimes=times)
    return base, root / name, info


def weights(path):
    return siamese.load_model(path)[0].state_dict()


def test_the_fine_tune_starts_from_the_given_net_and_moves_it(scan):
    base, out, info = run(scan, "still", lr=1e-12)
    w0, w1 = weights(base), weights(out / "model.pt")
    assert all(torch.allclose(w0[k].float(), w1[k].float(), atol=1e-6) for k in w0)  # started from it, not a draw
    _, out2, info2 = run(scan, "moved", scan[2].timestamps, lr=0.01)
    w2 = weights(out2 / "model.pt")
    assert max(float((w0[k].float() - w2[k].float()).abs().max()) for k in w0) > 1e-4  # training moved it
    for i in (info, info2):
        assert i["iterations"] == 6 and i["views"] == 3 * len(scan[2]) and i["train_pairs"] == 200
        assert 0 <= i["val_auc_base"] <= 1 and 0 <= i["val_auc_finetuned"] <= 1
    assert info["val_auc_base"] == info2["val_auc_base"]  # the same real pairs judge the same given net
    saved = json.loads((out2 / "finetune.json").read_text())
    n = len(scan[2])
    assert saved["val_frames"] == n and saved["val_pairs"] == n * (n - 1) // 2 and not (out2 / "work").exists()
    # with the frames' timestamps: both nets' AUC with intervals and the paired gain (a given net beside no init.pt)
    iv = saved["val_auc_intervals"]
    assert set(iv) == {"given", "finetuned"} and info["val_auc_intervals"] is None
    assert iv["given"]["low"] <= iv["given"]["auc"] <= iv["given"]["high"]
    g = iv["finetuned"]["minus_given"]
    assert g["low"] <= g["diff"] <= g["high"] and abs(g["diff"] - (iv["finetuned"]["auc"] - iv["given"]["auc"])) < 1e-9
    # the depth_net descriptor reads the fine-tuned file
    d = describe_block(scan[3][0], K, {**BLOCK, "descriptor": "depth_net", "net": str(out2 / "model.pt")})
    assert d.shape == (siamese.load_model(out2 / "model.pt")[0].features(torch.zeros(1, 3, SIZE, SIZE), "fc6").numel(),)


def test_balanced_pairs_on_planted_overlaps():
    O = np.array([[1, 0.9, 0.1, 0.0], [0.9, 1, 0.8, 0.2], [0.1, 0.8, 1, 0.05], [0.0, 0.2, 0.05, 1]], np.float32)
    t = balanced_pairs(O, 0.75, 40, 0, "scan/x")
    assert len(t) == 40 and t["label"].sum() == 20
    assert (t.loc[t.label == 1, "O"] >= 0.75).all() and (t.loc[t.label == 0, "O"] < 0.75).all() and (t.i < t.j).all()
    with pytest.raises(SynthlocError, match=r"scan finetune: the scan/x frames give 0 pairs with overlap >= 0\.95"):
        balanced_pairs(O, 0.95, 10, 0, "scan/x")


def test_a_colour_net_is_refused(scan, tmp_path):
    root, (V, F), frames, depths, free = scan
    rgb = tiny_model(tmp_path / "rgb.pt", "rgb", seed=1)
    with pytest.raises(SynthlocError, match=r"rgb\.pt \(scan finetune --net\): a net trained on 'rgb'"):
        finetune(str(rgb), V, F, K, frames.poses, depths, free, complete(BLOCK, "scan"), tmp_path / "o")
    assert not (tmp_path / "o").exists()
