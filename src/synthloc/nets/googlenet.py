"""GoogLeNet (Inception v1, Szegedy et al. 2015) with PoseNet's pose regressors (Kendall et al. 2015), in plain torch.

The trunk follows Caffe's `bvlc_googlenet` layer for layer (7x7/2 conv1, 3x3 conv2 with its 1x1 reduction, nine
inception modules 3a-5b with true 5x5 branches, ceil-mode pooling, LRN after conv1 and conv2) so that weights
converted from Caffe load one to one. PoseNet's changes: the three softmax classifiers become pose regressors
that output a position (3) and a quaternion (4, scalar last here: qx, qy, qz, qw):

- auxiliary heads after 4a and 4d: average pool 5 stride 3, 1x1 conv 128 + ReLU, fc 1024 + ReLU, dropout 0.7;
- final head after 5b: global average pool (7x7 at 224 px, adapts to any size), fc 2048 + ReLU, dropout 0.5.

CPU switches (see ../../../shared/design/bench-notes.md): `width` scales every convolution's channels (1.0 is the
paper's network) and `lrn=False` drops local response normalisation, which costs about half of a CPU step.

Initial weights (`load_googlenet_weights`) are read by `weights_io`, which runs no code from the file unless
`allow_pickle` (config `posenet.allow_pickle`, unsafe); `check_file` checks a file's layers and shapes from its
headers alone, cheaply enough for DAG time.
"""

from __future__ import annotations

import logging
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..utils import SynthlocError
from . import weights_io
from .weights_io import TensorInfo

log = logging.getLogger("synthloc.googlenet")

# (name, 1x1, 3x3 reduce, 3x3, 5x5 reduce, 5x5, pool proj) of bvlc_googlenet
INCEPTION = (
    ("3a", 64, 96, 128, 16, 32, 32),
    ("3b", 128, 128, 192, 32, 96, 64),
    ("4a", 192, 96, 208, 16, 48, 64),
    ("4b", 160, 112, 224, 24, 64, 64),
    ("4c", 128, 128, 256, 24, 64, 64),
    ("4d", 112, 144, 288, 32, 64, 64),
    ("4e", 256, 160, 320, 32, 128, 128),
    ("5a", 256, 160, 320, 32, 128, 128),
    ("5b", 384, 192, 384, 48, 128, 128),
)
BRANCHES = ("b1", "b2_reduce", "b2", "b3_reduce", "b3", "b4")
CAFFE_BRANCHES = ("1x1", "3x3_reduce", "3x3", "5x5_reduce", "5x5", "pool_proj")
HEAD_WEIGHTS = (0.3, 0.3, 1.0)  # aux1, aux2, final (PoseNet / GoogLeNet)
ALLOW_PICKLE_KEY = "posenet.allow_pickle"
_INIT = "config key posenet.init_weights"
_ARRAY = (np.ndarray, torch.Tensor, TensorInfo)


def scaled(c: int, width: float) -> int:
    """A channel count scaled by the width factor (at least 4)."""
    return max(4, int(round(c * width)))


class Inception(nn.Module):
    """One inception module: 1x1 | 1x1 -> 3x3 | 1x1 -> 5x5 | 3x3 max pool -> 1x1, concatenated."""

    def __init__(self, c_in: int, c1: int, c3r: int, c3: int, c5r: int, c5: int, cp: int):
        super().__init__()
        self.b1 = nn.Conv2d(c_in, c1, 1)
        self.b2_reduce = nn.Conv2d(c_in, c3r, 1)
        self.b2 = nn.Conv2d(c3r, c3, 3, padding=1)
        self.b3_reduce = nn.Conv2d(c_in, c5r, 1)
        self.b3 = nn.Conv2d(c5r, c5, 5, padding=2)
        self.b4 = nn.Conv2d(c_in, cp, 1)
        self.out_channels = c1 + c3 + c5 + cp

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y1 = F.relu(self.b1(x), inplace=True)
        y2 = F.relu(self.b2(F.relu(self.b2_reduce(x), inplace=True)), inplace=True)
        y3 = F.relu(self.b3(F.relu(self.b3_reduce(x), inplace=True)), inplace=True)
        y4 = F.relu(self.b4(F.max_pool2d(x, 3, 1, 1, ceil_mode=True)), inplace=True)
        return torch.cat([y1, y2, y3, y4], 1)


class PoseHead(nn.Module):
    """A pose regressor: [pool, 1x1 conv] -> fc + ReLU -> dropout -> xyz (3) and quaternion (4)."""

    def __init__(self, c_in: int, fc: int, dropout: float, conv: int | None = None, grid: int = 1):
        super().__init__()
        self.grid = grid
        self.conv = nn.Conv2d(c_in, conv, 1) if conv else None
        c = conv if conv else c_in
        self.fc = nn.Linear(c * grid * grid, fc)
        self.dropout = nn.Dropout(dropout)
        self.xyz = nn.Linear(fc, 3)
        self.q = nn.Linear(fc, 4)  # (qx, qy, qz, qw): scalar last, unlike Caffe PoseNet's wpqr

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.conv is not None:  # auxiliary head: avg pool 5 stride 3 where the map allows it
            x = F.avg_pool2d(x, 5, 3, ceil_mode=True) if min(x.shape[-2:]) >= 5 else F.adaptive_avg_pool2d(x, 1)
            if x.shape[-1] != self.grid or x.shape[-2] != self.grid:
                x = F.adaptive_avg_pool2d(x, self.grid)
            x = F.relu(self.conv(x), inplace=True)
        else:  # final head: global average pool
            x = F.adaptive_avg_pool2d(x, 1)
        x = self.dropout(F.relu(self.fc(torch.flatten(x, 1)), inplace=True))
        return self.xyz(x), self.q(x)


def feature_size(n: int) -> dict:
    """Spatial size of the feature maps for an n x n input: after conv1, pool1, pool2 (3a), pool3 (4a), pool4 (5a)."""
    c1 = (n + 2 * 3 - 7) // 2 + 1

    def pool(m: int) -> int:  # 3x3 stride 2, ceil mode (as Caffe and torch's ceil_mode compute it)
        if m < 3:
            return 0
        o = -(-(m - 3) // 2) + 1
        return o - 1 if (o - 1) * 2 >= m else o

    p1 = pool(c1)
    p2 = pool(p1)
    p3 = pool(p2)
    return {"conv1": c1, "3a": p2, "4a": p3, "5a": pool(p3)}


def aux_grid(n: int) -> int:
    """Grid of an auxiliary head's pooled map for an n x n input (4 at 224 px, as in GoogLeNet; 1 when small)."""
    m = feature_size(n)["4a"]
    return F.avg_pool2d(torch.zeros(1, 1, m, m, device="cpu"), 5, 3, ceil_mode=True).shape[-1] if m >= 5 else 1


class PoseNet(nn.Module):
    """GoogLeNet trunk with PoseNet's three pose regressors.

    Args:
        in_channels: 1 (single-channel depth) or 3 (triple, normals, jet, rgb).
        input_size: the square crop the network is trained on (fixes the auxiliary heads' fc input size).
        width: channel width factor (1.0 = GoogLeNet).
        lrn: local response normalisation after conv1 and conv2 (GoogLeNet has it; dropping it halves CPU time).
        dropout_aux, dropout_final: dropout before the regressors (PoseNet: 0.7 and 0.5).
        init: False skips `reset_parameters` (shape checks on the meta device, where normal_ is slow).

    `forward` returns a list of (xyz, q) per head: [aux1, aux2, final] in training mode, [final] in eval mode.
    The quaternion is returned unnormalised, as the loss uses it.
    """

    def __init__(
        self,
        in_channels: int = 3,
        input_size: int = 224,
        width: float = 1.0,
        lrn: bool = True,
        dropout_aux: float = 0.7,
        dropout_final: float = 0.5,
        init: bool = True,
    ):
        super().__init__()
        if in_channels not in (1, 3):
            raise SynthlocError(f"PoseNet: in_channels must be 1 or 3, got {in_channels}")
        if feature_size(input_size)["5a"] < 1:
            smallest = next(n for n in range(8, 512) if feature_size(n)["5a"] >= 1)
            raise SynthlocError(f"PoseNet: input size {input_size} px is too small (needs at least {smallest} px)")
        self.config = dict(
            in_channels=in_channels,
            input_size=input_size,
            width=width,
            lrn=lrn,
            dropout_aux=dropout_aux,
            dropout_final=dropout_final,
        )
        w = width
        self.conv1 = nn.Conv2d(in_channels, scaled(64, w), 7, stride=2, padding=3)
        self.conv2_reduce = nn.Conv2d(scaled(64, w), scaled(64, w), 1)
        self.conv2 = nn.Conv2d(scaled(64, w), scaled(192, w), 3, padding=1)
        self.lrn = nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75, k=1.0) if lrn else nn.Identity()
        c = scaled(192, w)
        for name, *chans in INCEPTION:
            m = Inception(c, *(scaled(k, w) for k in chans))
            setattr(self, f"inception_{name}", m)
            c = m.out_channels
            if name == "4a":
                c4a = c
            elif name == "4d":
                c4d = c
        g = aux_grid(input_size)
        self.aux1 = PoseHead(c4a, 1024, dropout_aux, conv=128, grid=g)
        self.aux2 = PoseHead(c4d, 1024, dropout_aux, conv=128, grid=g)
        self.final = PoseHead(c, 2048, dropout_final)
        if init:
            self.reset_parameters()

    def reset_parameters(self) -> None:
        """He initialisation (for training from scratch without batch norm), zero biases; small regressors."""
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)
        for head in (self.aux1, self.aux2, self.final):
            for lin in (head.xyz, head.q):
                nn.init.normal_(lin.weight, std=0.01)
                nn.init.zeros_(lin.bias)

    def init_pose_bias(self, xyz: np.ndarray, q: np.ndarray) -> None:
        """Start every regressor at a given pose (e.g. the training-set mean), a reparameterisation of the bias."""
        with torch.no_grad():
            for head in (self.aux1, self.aux2, self.final):
                head.xyz.bias.copy_(torch.as_tensor(np.asarray(xyz, dtype=np.float32)))
                head.q.bias.copy_(torch.as_tensor(np.asarray(q, dtype=np.float32)))

    def forward(self, x: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        x = self.lrn(F.max_pool2d(F.relu(self.conv1(x), inplace=True), 3, 2, ceil_mode=True))
        x = F.relu(self.conv2(F.relu(self.conv2_reduce(x), inplace=True)), inplace=True)
        x = F.max_pool2d(self.lrn(x), 3, 2, ceil_mode=True)
        x = self.inception_3b(self.inception_3a(x))
        x = self.inception_4a(F.max_pool2d(x, 3, 2, ceil_mode=True))
        heads = []
        if self.training:
            heads.append(self.aux1(x))
        x = self.inception_4d(self.inception_4c(self.inception_4b(x)))
        if self.training:
            heads.append(self.aux2(x))
        x = self.inception_4e(x)
        x = self.inception_5b(self.inception_5a(F.max_pool2d(x, 3, 2, ceil_mode=True)))
        heads.append(self.final(x))
        return heads


# -- loading GoogLeNet weights -------------------------------------------------------------------------------------


def layer_names() -> dict[str, str]:
    """This module's layer name -> Caffe bvlc_googlenet's layer name, for every layer that can take weights."""
    names = {
        "conv1": "conv1/7x7_s2",
        "conv2_reduce": "conv2/3x3_reduce",
        "conv2": "conv2/3x3",
        "aux1.conv": "loss1/conv",
        "aux1.fc": "loss1/fc",
        "aux2.conv": "loss2/conv",
        "aux2.fc": "loss2/fc",
    }
    for name, *_ in INCEPTION:
        for ours, caffe in zip(BRANCHES, CAFFE_BRANCHES):
            names[f"inception_{name}.{ours}"] = f"inception_{name}/{caffe}"
    return names


_WEIGHT_SUFFIXES = (".weight", "/weight", "_w", "/w", ".w", "/0", ".0", "_0")
_BIAS_SUFFIXES = (".bias", "/bias", "_b", "/b", ".b", "/1", ".1", "_1")


def _flatten(obj, prefix: str = "") -> dict[str, np.ndarray | torch.Tensor | TensorInfo]:
    """Nested dicts / lists of arrays -> {'a/b/0': array}."""
    out: dict[str, np.ndarray | torch.Tensor | TensorInfo] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}{k}/" if not isinstance(v, _ARRAY) else f"{prefix}{k}"))
    elif isinstance(obj, (list, tuple)) and obj and all(isinstance(v, _ARRAY) for v in obj):
        for i, v in enumerate(obj):
            out[f"{prefix}{i}"] = v
    elif isinstance(obj, _ARRAY):
        out[prefix.rstrip("/")] = obj
    return out


def _as_array(v) -> np.ndarray | TensorInfo:
    if isinstance(v, TensorInfo):
        return v
    return np.asarray(v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else v, dtype=np.float32)


def read_weights_file(
    path: str | Path, allow_pickle: bool = False, shapes_only: bool = False
) -> dict[str, np.ndarray | TensorInfo]:
    """Read a GoogLeNet weights file into {key: float32 array} (TensorInfo leaves with `shapes_only`: headers only).

    Accepted: a torch file (`.pt`, `.pth`, `.pth.tar`: a state_dict, possibly under 'state_dict' or 'model',
    possibly with 'module.' prefixes), numpy (`.npy` holding a pickled dict, `.npz`) or a `.pkl`, keyed by this
    module's layer names or Caffe's (`conv1/7x7_s2`, `inception_3a/1x1`, ...) with weight/bias as
    `.weight`/`.bias`, `_w`/`_b`, nested {'weight', 'bias'} dicts or [weight, bias] lists. No code from the file
    runs unless allow_pickle (unsafe; config posenet.allow_pickle) and the safe reader refused it.
    """
    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{_INIT}: {path} does not exist")
    kind = weights_io.container_of(path) or "torch"
    try:
        if shapes_only:
            obj = weights_io.read_shapes(path, kind, allow_pickle=allow_pickle, key=ALLOW_PICKLE_KEY)
        else:
            obj = weights_io.read_weights(path, kind, allow_pickle=allow_pickle, key=ALLOW_PICKLE_KEY)[0]
    except SynthlocError:
        raise
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad user file
        raise SynthlocError(f"{_INIT}: cannot read {path} ({type(e).__name__}: {e})") from None
    if isinstance(obj, dict):
        for key in ("state_dict", "model", "params"):
            if key in obj and isinstance(obj[key], dict):
                obj = obj[key]
                break
    flat = _flatten(obj)
    if not flat:
        raise SynthlocError(f"{_INIT}: {path} holds no arrays")
    return {re.sub(r"^(module\.)+", "", k): _as_array(v) for k, v in flat.items()}


def _match(key: str, names: list[str]) -> tuple[str, str] | None:
    """(layer, 'weight'|'bias') for a file key, by the longest layer name it starts with and a known suffix."""
    for n in sorted((n for n in names if key.startswith(n)), key=len, reverse=True):
        rest = key[len(n) :]
        if rest in _WEIGHT_SUFFIXES:
            return n, "weight"
        if rest in _BIAS_SUFFIXES:
            return n, "bias"
    return None


def _plan(model: PoseNet, arrays: dict, path) -> tuple[list[tuple[str, object, object, bool]], list[str], str]:
    """The (layer, weight, bias or None, sum over input channels) to copy into `model`, the skipped layers and the
    file's layout; raises for a file without every trunk layer or with one of the wrong shape. Shapes only: the
    arrays may be TensorInfo."""
    ours = layer_names()
    caffe_to_ours = {v: k for k, v in ours.items()}
    names = list(ours) + list(caffe_to_ours)
    found: dict[str, dict] = {}
    layouts = set()
    for key, arr in arrays.items():
        m = _match(key, names)
        if m is None:
            continue
        layer, kind = m
        layouts.add("caffe" if layer in caffe_to_ours else "synthloc")
        found.setdefault(caffe_to_ours.get(layer, layer), {})[kind] = arr
    trunk = [n for n in ours if not n.startswith("aux")]
    missing = [ours[n] for n in trunk if "weight" not in found.get(n, {})]
    if missing:
        raise SynthlocError(
            f"{_INIT}: {path} is not a GoogLeNet weights file: no weights "
            f"for {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"
        )
    modules = dict(model.named_modules())
    plan, skipped = [], []
    for name, params in found.items():
        mod = modules[name]
        w = params["weight"]
        shape = tuple(w.shape)
        summed = name == "conv1" and len(shape) == 4 and shape[1] == 3 and mod.weight.shape[1] == 1
        if summed:
            shape = (shape[0], 1, *shape[2:])
        if shape != tuple(mod.weight.shape):
            if name.endswith(".fc"):
                skipped.append(f"{name} (file {tuple(w.shape)}, model {tuple(mod.weight.shape)})")
                continue
            raise SynthlocError(
                f"{_INIT}: {path}: layer {ours[name]} has shape {tuple(w.shape)}, the network needs "
                f"{tuple(mod.weight.shape)} (width {model.config['width']}, "
                f"{model.config['in_channels']} input channels)"
            )
        b = params.get("bias")
        if b is not None and tuple(b.shape) != tuple(mod.bias.shape):
            raise SynthlocError(
                f"{_INIT}: {path}: bias of {ours[name]} has shape {tuple(b.shape)}, needs {tuple(mod.bias.shape)}"
            )
        plan.append((name, w, b, summed))
    return plan, skipped, "+".join(sorted(layouts))


def load_googlenet_weights(model: PoseNet, path: str | Path, allow_pickle: bool = False) -> dict:
    """Copy GoogLeNet trunk (and auxiliary conv/fc) weights from a file into `model`; the pose regressors stay new.

    conv1: a 3-channel model takes the file's conv1 as it is; a 1-channel model takes it summed over the input
    channels (a grey image fed to all three input channels gives the same response). Any other shape mismatch of a
    trunk layer is an error naming the layer; auxiliary fc layers whose size depends on the input size (not 224
    px) are skipped and listed. allow_pickle: see `read_weights_file`. Returns {'layout', 'loaded', 'skipped'}.
    """
    plan, skipped, layout = _plan(model, read_weights_file(path, allow_pickle), path)
    modules = dict(model.named_modules())
    with torch.no_grad():
        for name, w, b, summed in plan:
            if summed:
                w = w.sum(axis=1, keepdims=True)
            modules[name].weight.copy_(torch.from_numpy(np.ascontiguousarray(w)))
            if b is not None:
                modules[name].bias.copy_(torch.from_numpy(b))
    loaded = sorted(entry[0] for entry in plan)
    log.info("init weights %s (%s layout): loaded %d layers, skipped %s", path, layout, len(loaded), skipped or "none")
    return {"layout": layout, "loaded": loaded, "skipped": skipped}


@lru_cache(maxsize=32)
def _check_cached(
    path: Path, file_key: tuple, width: float, channels: tuple[int, ...], input_size: int, allow_pickle: bool
) -> None:
    arrays = read_weights_file(path, allow_pickle, shapes_only=True)
    for c in channels:
        with torch.device("meta"):
            model = PoseNet(c, input_size, width, init=False)
        _plan(model, arrays, path)


def check_file(
    path: str | Path,
    width: float = 1.0,
    in_channels: int | tuple[int, ...] = (1, 3),
    input_size: int = 224,
    allow_pickle: bool = False,
) -> None:
    """Check GoogLeNet init weights at DAG time, as `load_googlenet_weights` would into PoseNet(c, input_size,
    width) for each c of `in_channels`: readable without running code (unless allow_pickle), every trunk layer
    present and of the right shape, from the file's headers (no weights read for torch and npz files; a pickled
    dict is read through). Raises the SynthlocError loading would; cached by (path, size, mtime)."""
    if not Path(path).exists():
        raise SynthlocError(f"{_INIT}: {path} does not exist")
    channels = (in_channels,) if isinstance(in_channels, int) else tuple(sorted(set(in_channels)))
    _check_cached(Path(path), weights_io.file_key(path), float(width), channels, int(input_size), bool(allow_pickle))
