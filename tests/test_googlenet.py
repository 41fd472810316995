"""GoogLeNet-PoseNet: layer layout, output shapes at 224 px and the smoke size, switches, and weight loading."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from synthloc.nets import googlenet
from synthloc.nets.googlenet import PoseNet, load_googlenet_weights
from synthloc.utils import SynthlocError


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def shapes(heads):
    return [(tuple(x.shape), tuple(q.shape)) for x, q in heads]


def test_googlenet_layout_matches_inception_v1():
    m = PoseNet(3, 224)
    assert sum(1 for n, _ in m.named_children() if n.startswith("inception_")) == 9
    assert m.inception_3a.out_channels == 256 and m.inception_4a.out_channels == 512
    assert m.inception_4d.out_channels == 528 and m.inception_5b.out_channels == 1024
    assert m.inception_3a.b3.kernel_size == (5, 5)  # Caffe's true 5x5 branch
    assert m.aux1.conv.out_channels == 128 and m.aux1.fc.in_features == 128 * 4 * 4  # avg pool 5/3 of 14x14
    assert m.aux1.fc.out_features == 1024 and m.final.fc.out_features == 2048
    assert isinstance(m.lrn, torch.nn.LocalResponseNorm)


def test_output_shapes_at_224_train_and_eval():
    m = PoseNet(3, 224)
    x = torch.randn(2, 3, 224, 224)
    m.train()
    assert shapes(m(x)) == [((2, 3), (2, 4))] * 3  # aux1, aux2, final
    m.eval()
    with torch.no_grad():
        assert shapes(m(x)) == [((2, 3), (2, 4))]


@pytest.mark.parametrize("size,channels", [(56, 1), (56, 3), (112, 3), (48, 1)])
def test_output_shapes_at_small_sizes(size, channels):
    m = PoseNet(channels, size, width=0.25, lrn=False).to(memory_format=torch.channels_last)
    x = torch.randn(3, channels, size, size).contiguous(memory_format=torch.channels_last)
    m.train()
    heads = m(x)
    assert shapes(heads) == [((3, 3), (3, 4))] * 3
    sum(h[0].sum() + h[1].sum() for h in heads).backward()  # gradients reach the first layer
    assert m.conv1.weight.grad is not None and float(m.conv1.weight.grad.abs().sum()) > 0


def test_feature_sizes_and_too_small_input():
    assert googlenet.feature_size(224) == {"conv1": 112, "3a": 28, "4a": 14, "5a": 7}
    assert googlenet.aux_grid(224) == 4 and googlenet.aux_grid(56) == 1
    with pytest.raises(SynthlocError, match="too small"):
        PoseNet(3, 40)
    with pytest.raises(SynthlocError, match="in_channels"):
        PoseNet(2, 224)


def test_width_and_lrn_switches():
    small = PoseNet(3, 56, width=0.5, lrn=False)
    assert small.conv1.out_channels == 32 and small.inception_5b.out_channels == 512
    assert isinstance(small.lrn, torch.nn.Identity)
    n_full = sum(p.numel() for n, p in PoseNet(3, 56).named_parameters() if "inception" in n)
    n_half = sum(p.numel() for n, p in small.named_parameters() if "inception" in n)
    assert 0.2 < n_half / n_full < 0.3  # convolution weights scale with width squared


def test_pose_bias_starts_every_head_at_a_pose():
    m = PoseNet(3, 56, width=0.25)
    m.init_pose_bias(np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    for head in (m.aux1, m.aux2, m.final):
        torch.testing.assert_close(head.xyz.bias, torch.tensor([1.0, 2.0, 3.0]))
        torch.testing.assert_close(head.q.bias, torch.tensor([0.0, 0.0, 0.0, 1.0]))


# -- weights files ------------------------------------------------------------------------------------------------
def caffe_dict(model: PoseNet, style: str = "nested") -> dict:
    """The trunk and auxiliary weights of `model` under Caffe bvlc_googlenet layer names."""
    modules = dict(model.named_modules())
    out = {}
    for ours, caffe in googlenet.layer_names().items():
        w = modules[ours].weight.detach().numpy().copy()
        b = modules[ours].bias.detach().numpy().copy()
        if style == "nested":
            out[caffe] = {"weight": w, "bias": b}
        elif style == "list":
            out[caffe] = [w, b]
        else:
            out[f"{caffe}_w"], out[f"{caffe}_b"] = w, b
    out["loss3/classifier"] = {"weight": np.zeros((1000, 1024), np.float32), "bias": np.zeros(1000, np.float32)}
    return out


@pytest.fixture(scope="module")
def source():
    torch.manual_seed(0)
    return PoseNet(3, 224)


def test_caffe_weights_load_into_three_and_one_channel_models(source, tmp_path):
    path = tmp_path / "googlenet.npy"
    np.save(path, caffe_dict(source), allow_pickle=True)
    rgb = PoseNet(3, 224)
    info = load_googlenet_weights(rgb, path)
    assert info["layout"] == "caffe" and not info["skipped"] and len(info["loaded"]) == len(googlenet.layer_names())
    torch.testing.assert_close(rgb.conv1.weight, source.conv1.weight)
    torch.testing.assert_close(rgb.inception_4e.b3.weight, source.inception_4e.b3.weight)
    torch.testing.assert_close(rgb.aux2.fc.weight, source.aux2.fc.weight)
    grey = PoseNet(1, 224)
    load_googlenet_weights(grey, path)
    torch.testing.assert_close(grey.conv1.weight, source.conv1.weight.sum(dim=1, keepdim=True))
    torch.testing.assert_close(grey.conv1.bias, source.conv1.bias)
    torch.testing.assert_close(grey.inception_3a.b1.weight, source.inception_3a.b1.weight)
    # the regressors stay new
    assert not torch.equal(grey.final.xyz.weight, source.final.xyz.weight)
    # a grey image through the summed conv1 answers as the 3-channel conv1 does to the image in every channel
    g = torch.rand(1, 1, 32, 32)
    torch.testing.assert_close(grey.conv1(g), source.conv1(g.repeat(1, 3, 1, 1)), rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("style,suffix", [("flat", ".npz"), ("list", ".pt")])
def test_other_layouts_and_formats(source, tmp_path, style, suffix):
    d = caffe_dict(source, style)
    path = tmp_path / f"w{suffix}"
    if suffix == ".npz":
        np.savez(path, **{k: v for k, v in d.items() if not isinstance(v, dict)})
    else:
        torch.save(
            {
                "state_dict": {
                    k: [torch.from_numpy(a) for a in v] if isinstance(v, list) else v
                    for k, v in d.items()
                    if not isinstance(v, dict)
                }
            },
            path,
        )
    m = PoseNet(3, 224)
    load_googlenet_weights(m, path)
    torch.testing.assert_close(m.inception_5b.b4.weight, source.inception_5b.b4.weight)


def test_synthloc_state_dict_with_module_prefix_and_small_input(source, tmp_path):
    path = tmp_path / "ours.pth"
    torch.save({"model": {f"module.{k}": v for k, v in source.state_dict().items()}}, path)
    m = PoseNet(1, 112)  # aux fc input differs at 112 px: skipped, everything else loads
    info = load_googlenet_weights(m, path)
    assert info["layout"] == "synthloc"
    assert sorted(s.split()[0] for s in info["skipped"]) == ["aux1.fc", "aux2.fc"]
    torch.testing.assert_close(m.conv2.weight, source.conv2.weight)


def test_wrong_weights_are_refused(source, tmp_path):
    path = tmp_path / "g.npy"
    np.save(path, caffe_dict(source), allow_pickle=True)
    with pytest.raises(SynthlocError, match="inception_3a/1x1|conv2/3x3_reduce|has shape"):
        load_googlenet_weights(PoseNet(3, 224, width=0.5), path)
    partial = {k: v for k, v in caffe_dict(source).items() if not k.startswith("inception_5")}
    np.save(tmp_path / "p.npy", partial, allow_pickle=True)
    with pytest.raises(SynthlocError, match="not a GoogLeNet weights file.*inception_5a"):
        load_googlenet_weights(PoseNet(3, 224), tmp_path / "p.npy")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(SynthlocError, match="cannot read"):
        load_googlenet_weights(PoseNet(3, 224), tmp_path / "junk.pt")
    with pytest.raises(SynthlocError, match="does not exist"):
        load_googlenet_weights(PoseNet(3, 224), tmp_path / "missing.pt")


# -- DAG-time check from headers ------------------------------------------------------------------------------------
def test_check_file_from_headers(source, tmp_path, monkeypatch):
    flat = {k: v for k, v in caffe_dict(source, "flat").items() if not isinstance(v, dict)}
    npz = tmp_path / "g.npz"
    np.savez(npz, **flat)
    pt = tmp_path / "g.pt"
    torch.save({"model": {f"module.{k}": v for k, v in source.state_dict().items()}}, pt)
    npy = tmp_path / "g.npy"
    np.save(npy, caffe_dict(source), allow_pickle=True)
    for f in (npz, pt, npy):
        googlenet.check_file(f)  # 1- and 3-channel inputs, 224 px, width 1
    googlenet.check_file(pt, in_channels=1, input_size=112)  # aux fc skipped, as loading skips it
    with pytest.raises(
        SynthlocError,
        match=r"g\.npz: layer conv1/7x7_s2 has shape \(64, 3, 7, 7\), the network "
        r"needs \(32, 1, 7, 7\) \(width 0\.5, 1 input",
    ):
        googlenet.check_file(npz, width=0.5)
    flat["inception_4b/3x3_b"] = np.zeros(5, np.float32)
    np.savez(tmp_path / "bias.npz", **flat)
    with pytest.raises(SynthlocError, match=r"bias\.npz: bias of inception_4b/3x3 has shape \(5,\), needs \(224,\)"):
        googlenet.check_file(tmp_path / "bias.npz")
    np.savez(tmp_path / "partial.npz", **{k: v for k, v in flat.items() if not k.startswith("inception_5")})
    with pytest.raises(SynthlocError, match=r"partial\.npz is not a GoogLeNet weights file.*inception_5a"):
        googlenet.check_file(tmp_path / "partial.npz")
    with pytest.raises(SynthlocError, match="does not exist"):
        googlenet.check_file(tmp_path / "absent.pt")

    def broken(*args, **kwargs):
        raise AssertionError("the header check loaded the weights")

    googlenet.weights_io._SHAPES.clear()
    googlenet._check_cached.cache_clear()
    monkeypatch.setattr(torch, "load", broken)
    monkeypatch.setattr(np, "load", broken)
    for f in (npz, pt, npy):
        googlenet.check_file(f)
