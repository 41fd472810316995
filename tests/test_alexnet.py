"""AlexNet layouts: CaffeNet layer order and names, width scaling, descriptor layers, the fast exact LRN."""

from __future__ import annotations

import copy
import math

import pytest
import torch
from torch import nn

from synthloc.nets.alexnet import AlexNet, FastLRN, TorchvisionAlexNet, build, scaled_channels


@pytest.mark.parametrize("size, shape", [(5, (2, 96, 9, 9)), (3, (1, 7, 4, 5)), (4, (2, 10, 3, 3)), (1, (1, 3, 2, 2))])
def test_fast_lrn_equals_torch_float64(size, shape):
    torch.manual_seed(0)
    x = (torch.randn(*shape, dtype=torch.float64) * 20).requires_grad_(True)
    ref = nn.LocalResponseNorm(size, 1e-4, 0.75, 1.0)
    fast = FastLRN(size, 1e-4, 0.75, 1.0)
    y_ref, y = ref(x), fast(x)
    torch.testing.assert_close(y, y_ref, atol=1e-12, rtol=1e-12)
    g = torch.randn_like(y)
    (gr,) = torch.autograd.grad(y_ref, x, g)
    (gf,) = torch.autograd.grad(y, x, g)
    torch.testing.assert_close(gf, gr, atol=1e-12, rtol=1e-12)


def test_fast_lrn_float32_within_1e6_and_gradcheck():
    torch.manual_seed(1)
    x = torch.randn(4, 96, 13, 13)
    torch.testing.assert_close(FastLRN()(x), nn.LocalResponseNorm(5, 1e-4, 0.75, 1.0)(x), atol=1e-6, rtol=1e-6)
    # other alpha / beta / k take the general pow path
    torch.testing.assert_close(
        FastLRN(5, 1e-2, 0.6, 2.0)(x), nn.LocalResponseNorm(5, 1e-2, 0.6, 2.0)(x), atol=1e-6, rtol=1e-6
    )
    xd = (torch.randn(1, 6, 3, 3, dtype=torch.float64) * 30).requires_grad_(True)
    assert torch.autograd.gradcheck(FastLRN(5, 1e-2, 0.75, 1.0), (xd,))


def _pool_caffe(n: int) -> int:
    return math.ceil((n - 3) / 2) + 1


def test_caffenet_layers_and_names():
    net = AlexNet()
    sd = net.state_dict()
    assert list(dict.fromkeys(k.rsplit(".", 1)[0] for k in sd)) == [
        "conv1",
        "conv2",
        "conv3",
        "conv4",
        "conv5",
        "fc6",
        "fc7",
        "embed",
    ]
    assert sd["conv1.weight"].shape == (96, 3, 11, 11)
    assert sd["conv2.weight"].shape == (256, 48, 5, 5)  # group 2
    assert sd["conv3.weight"].shape == (384, 256, 3, 3)
    assert sd["conv4.weight"].shape == (384, 192, 3, 3)  # group 2
    assert sd["conv5.weight"].shape == (256, 192, 3, 3)  # group 2
    assert sd["fc6.weight"].shape == (4096, 9216) and sd["fc7.weight"].shape == (4096, 4096)
    assert sd["embed.weight"].shape == (128, 4096)
    assert net.pool5_size == 6 and sum(isinstance(m, FastLRN) for m in net.modules()) == 1
    x = torch.randn(2, 3, 227, 227)
    net.eval()
    assert net(x).shape == (2, 128)
    assert net.features(x, "conv5").shape == (2, 256, 13, 13)
    assert net.features(x, "pool5").shape == (2, 256, 6, 6)
    assert net.features(x, "fc7").shape == (2, 4096)


def test_classifier_head_and_no_lrn():
    net = AlexNet(num_classes=205, embedding_dim=None, lrn=False)
    assert "fc8.weight" in net.state_dict() and not hasattr(net, "embed")
    assert not any(isinstance(m, (FastLRN, nn.LocalResponseNorm)) for m in net.modules())
    assert net.eval()(torch.randn(1, 3, 227, 227)).shape == (1, 205)
    bare = AlexNet(embedding_dim=None, width=0.125, input_size=64)
    assert bare.eval()(torch.randn(1, 3, 64, 64)).shape == (1, scaled_channels(4096, 0.125))


@pytest.mark.parametrize("size", [64, 112, 128, 227])
def test_width_and_input_size(size):
    net = AlexNet(width=0.25, input_size=size, embedding_dim=16).eval()
    assert net.widths == {"conv1": 24, "conv2": 64, "conv3": 96, "conv4": 96, "conv5": 64, "fc": 1024}
    assert all(c % 2 == 0 for c in net.widths.values())
    s = _pool_caffe(_pool_caffe(_pool_caffe((size - 11) // 4 + 1)))  # Caffe rounds pooling up
    assert net.pool5_size == s
    x = torch.randn(3, 3, size, size)
    assert net.features(x, "pool5").shape == (3, 64, s, s)
    assert net.fc6.in_features == 64 * s * s
    assert net(x).shape == (3, 16)
    assert scaled_channels(96, 0.3) == 28 and scaled_channels(5, 0.01) == 2


def test_fc6_is_after_relu_before_dropout():
    torch.manual_seed(0)
    net = AlexNet(width=0.125, input_size=64).train()  # dropout active
    x = torch.randn(2, 3, 64, 64)
    a, b = net.features(x, "fc6"), net.features(x, "fc6")
    assert torch.equal(a, b) and (a >= 0).all()
    expect = torch.relu(net.fc6(torch.flatten(net.features(x, "pool5"), 1)))
    assert torch.equal(a, expect)
    with pytest.raises(ValueError, match="unknown AlexNet layer"):
        net.features(x, "fc8")


def test_torchvision_layout():
    net = TorchvisionAlexNet(num_classes=365).eval()
    keys = [k for k in net.state_dict()]
    assert keys == [f"features.{i}.{p}" for i in (0, 3, 6, 8, 10) for p in ("weight", "bias")] + [
        f"classifier.{i}.{p}" for i in (1, 4, 6) for p in ("weight", "bias")
    ]
    x = torch.randn(2, 3, 224, 224)
    conv = nn.Sequential.forward(net.features, x)  # the plain torchvision feature stack
    assert conv.shape == (2, 256, 6, 6)
    fc6 = net.classifier[2](net.classifier[1](torch.flatten(net.avgpool(conv), 1)))
    assert torch.equal(net.features(x, "fc6"), fc6)
    assert net(x).shape == (2, 365)
    twin = copy.deepcopy(net)  # the layer API survives a copy
    assert torch.equal(twin.features(x, "fc6"), fc6)
    assert twin.features.__dict__["_owner"] is twin
    assert isinstance(build("torchvision", num_classes=None), TorchvisionAlexNet)
    with pytest.raises(ValueError, match="layout"):
        build("vgg")
