"""The EfficientNet-Lite0 Siamese branch on HHA (or RGB): ImageNet's network, fine-tuned or from scratch.

Gupta et al. (2014) fine-tuned ImageNet CNNs on HHA, which has three channels like RGB; `siamese.backbone:
efficientnet_lite0` does the same with the EfficientNet-Lite0 of `synthloc.nets.efficientnet`: its pooled
1280-d last convolutional features, then a linear `embed` of `embedding_dim` (the AlexNet branch's head). With
`siamese.init: imagenet` the backbone starts from the wheel's ImageNet weights (the embedding is drawn from the
seed as AlexNet's is); with `random` every convolution is He-normal, as for AlexNet.

Input: the branch takes what every Siamese branch takes, `model.normalise`'s (x - 128) / 64 of the uint8 frame,
and re-expresses it as the ImageNet net expects (x / 255 - ImageNet mean) / ImageNet std inside `forward`: one
affine map per channel, so the descriptor stage, validation and training feed both backbones the same tensor.

`features(x, layer)`: "embed" is the embedding; any other layer name the descriptor stage may ask for (its
`descriptors.layer` names AlexNet's conv5 / pool5 / fc6 / fc7) gives the pooled 1280-d features, the layer
before the embedding (what the Intensity-ImageNet descriptor uses). BatchNorm trains with the batch's
statistics (64 images a step at the default batch) and evaluates with its running ones (momentum 0.01, TF's).
"""

from __future__ import annotations

import torch
from torch import nn

from ..nets.efficientnet import HEAD, EfficientNetLite0

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class EfficientNetBranch(nn.Module):
    """EfficientNet-Lite0 features -> linear embedding (see the module docstring)."""

    def __init__(self, norm: tuple[float, float], embedding_dim: int, input_size: int, in_channels: int = 3):
        """norm: (mean, scale) of the input's (x - mean) / scale (`model.normalise`, which passes its own)."""
        super().__init__()
        if in_channels != 3:
            raise ValueError("EfficientNetBranch takes 3-channel inputs (HHA or RGB)")
        self.backbone = EfficientNetLite0(num_classes=None)
        self.embed = nn.Linear(HEAD, int(embedding_dim))
        self.input_size = int(input_size)
        mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
        # y = (x - m) / s  ->  (x / 255 - mean) / std  =  y * gain + shift
        m, sc = (float(v) for v in norm)
        self.register_buffer("gain", sc / 255.0 / std, persistent=False)
        self.register_buffer("shift", (m / 255.0 - mean) / std, persistent=False)

    def imagenet_input(self, x: torch.Tensor) -> torch.Tensor:
        """`model.normalise`'s (x - 128) / 64 as ImageNet normalisation (x / 255 - mean) / std."""
        return x * self.gain.to(x.dtype) + self.shift.to(x.dtype)

    def pooled(self, x: torch.Tensor) -> torch.Tensor:
        return self.backbone.features(self.imagenet_input(x))

    def features(self, x: torch.Tensor, layer: str = "pool") -> torch.Tensor:
        """The embedding for layer "embed", else the pooled 1280-d features (see the module docstring)."""
        f = self.pooled(x)
        return self.embed(f) if layer == "embed" else f

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.embed(self.pooled(x))


def load_imagenet(branch: EfficientNetBranch) -> None:
    """Copy the wheel's ImageNet weights (`load_efficientnet_lite0`, read without running code) into the
    backbone; the classifier `_fc` is not part of the branch."""
    from ..nets.efficientnet import load_efficientnet_lite0

    model, _ = load_efficientnet_lite0()
    sd = {k: v for k, v in model.state_dict().items() if not k.startswith("_fc.")}
    branch.backbone.load_state_dict(sd)
