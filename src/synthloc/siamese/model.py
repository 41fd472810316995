"""The Siamese network and its loss: one AlexNet branch for both images of a pair, Hadsell et al.'s loss.

`pair_forward` runs the first and second images of every pair through the one `branch` module, so the two
"towers" share weights by construction. `contrastive_loss` is ``1/(2N) sum [y d^2 + (1 - y) max(0, m - d)^2]`` on
the Euclidean distance d of the embeddings (y = 1: a positive pair); `contrastive_loss_from_distances` is the same
formula in numpy, for validation. `init_weights` is the He-normal initialisation training starts from.

This module is what outlives a training run: descriptors and tests rebuild the branch from `arch_args`, and every
frame reaches it through `normalise` (uint8 HHA/RGB -> (x - 128) / 64, roughly [-2, 2]; missing HHA pixels, 0,
become -2). torch is imported inside the functions, so the workflow can read `MODALITY_OF_NET` while it parses
without loading torch.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .settings import Settings

NORM_MEAN = 128.0
NORM_SCALE = 64.0
MODALITY_OF_NET = {"depth": "hha", "rgb": "rgb"}


def contrastive_loss(e1, e2, y, margin: float = 1.0):
    """Hadsell et al.'s contrastive loss, 1/(2N) sum [y d^2 + (1 - y) max(0, margin - d)^2].

    y = 1 marks a positive (similar) pair. d is the Euclidean distance of the embeddings; the positive term uses
    d^2 directly and the hinge uses sqrt(d^2 + 1e-12), so the gradient is finite when d = 0.
    """
    import torch

    y = y.to(e1.dtype)
    d2 = (e1 - e2).pow(2).sum(dim=1)
    d = torch.sqrt(d2 + 1e-12)
    per_pair = y * d2 + (1 - y) * torch.clamp(margin - d, min=0).pow(2)
    return per_pair.sum() / (2 * e1.shape[0])


def contrastive_loss_from_distances(d: np.ndarray, y: np.ndarray, margin: float) -> float:
    """The contrastive loss of given pair distances (numpy, for validation)."""
    d = np.asarray(d, np.float64)
    y = np.asarray(y, np.float64)
    return float((y * d**2 + (1 - y) * np.maximum(margin - d, 0) ** 2).sum() / (2 * max(len(d), 1)))


def normalise(x, channels_last: bool = False):
    """uint8 N x S x S x 3 frames (a torch tensor on any device) -> float N x 3 x S x S, (x - 128) / 64.

    NCHW-contiguous by default; with `channels_last` the NHWC buffer is kept (the strides of torch's
    channels_last format), which is what a branch in that format wants: no copy either way."""
    y = (x.permute(0, 3, 1, 2).float() - NORM_MEAN) / NORM_SCALE
    return y if channels_last else y.contiguous()


BACKBONES = ("alexnet", "efficientnet_lite0")


def arch_args(cfg: Settings) -> dict:
    """The branch's constructor arguments from the `siamese` settings (recorded in model.pt's meta, so that
    `build_branch` rebuilds the right network without the training configuration)."""
    if cfg.backbone == "efficientnet_lite0":
        return {
            "backbone": "efficientnet_lite0",
            "in_channels": 3,
            "embedding_dim": int(cfg.embedding_dim),
            "input_size": int(cfg.input_size),
        }
    return {
        "backbone": "alexnet",
        "in_channels": 3,
        "width": float(cfg.width),
        "embedding_dim": int(cfg.embedding_dim),
        "num_classes": None,
        "lrn": bool(cfg.lrn),
        "dropout": float(cfg.dropout),
        "input_size": int(cfg.input_size),
    }


def build_branch(args: dict):
    """The branch shared by both sides of the Siamese net: AlexNet, or EfficientNet-Lite0 when
    `args["backbone"]` says so (a model.pt written before the key existed is an AlexNet)."""
    args = dict(args)
    backbone = args.pop("backbone", "alexnet")
    if backbone == "efficientnet_lite0":
        from .effnet_branch import EfficientNetBranch

        return EfficientNetBranch((NORM_MEAN, NORM_SCALE), **args)
    if backbone != "alexnet":
        raise ValueError(f"unknown Siamese backbone {backbone!r} (expected one of {', '.join(BACKBONES)})")
    from ..nets.alexnet import AlexNet

    return AlexNet(**args)


def embedding_metric(loss: str) -> str:
    """How a net's embeddings are compared, from the loss it trained with: the contrastive loss pulls raw
    embeddings within the Euclidean margin ("euclidean"); the ranking losses (triplet, multi-similarity) rank
    L2-normalised embeddings ("cosine": Euclidean distance of the unit vectors, sqrt(2 - 2 cos))."""
    return "euclidean" if loss == "contrastive" else "cosine"


def init_weights(model) -> None:
    """He-normal weights for the ReLU layers, zero biases, and a small normal for the linear embedding
    (std 1/sqrt(fan_in * embedding_dim)): initial embedding distances are then of the order of the margin
    instead of ~10x it, which keeps the first SGD steps from diverging.

    Uses torch's global generator: seed it first (torch.manual_seed) for reproducible weights.
    """
    import torch
    from torch import nn

    for name, m in model.named_modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            if name in ("embed", "fc8"):
                nn.init.normal_(m.weight, 0.0, 1.0 / math.sqrt(m.weight.shape[1] * m.weight.shape[0]))
            else:
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            if m.bias is not None:
                with torch.no_grad():
                    m.bias.zero_()


def pair_forward(branch, a, b):
    """Embeddings of the first and second images of each pair (a, b: float N x 3 x S x S).

    Both halves go through the one `branch` module in a single batch: the Siamese weight sharing is structural
    (there is no second copy to keep in sync), and one batch of 2N images is faster than two of N.
    """
    import torch

    e = branch(torch.cat([a, b], dim=0))
    return e[: a.shape[0]], e[a.shape[0] :]


def autocast(device, policy=None):
    """The context of the forward passes (training, validation, descriptors): `policy.autocast()` when a
    `synthloc.precision.Policy` is given, else the default before the policy existed (float16 autocast on a GPU,
    nothing on the CPU)."""
    import contextlib

    import torch

    if policy is not None:
        return policy.autocast()
    if device.type == "cuda":
        return torch.autocast("cuda", dtype=torch.float16)
    return contextlib.nullcontext()
