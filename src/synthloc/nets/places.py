"""Loading user-supplied Places-CNN AlexNet weights, in whichever container and naming they arrive.

The paper's intensity descriptor is fc6 of a Places205 AlexNet. Its weights cannot be downloaded here, so the
loader accepts the forms they circulate in (`shared/design/places-weights.md`):

- torchvision layout: CSAIL's `alexnet_places365.pth.tar`, a legacy (pre-zip) `torch.save` file written by
  Python 2.7 (its pickle needs latin-1 decoding), a dict {epoch, arch, state_dict, best_prec1} whose keys are
  `features.module.{0,3,6,8,10}.*` and `classifier.{1,4,6}.*`; a plain state_dict with or without `module.`;
- Caffe layout (CaffeNet: grouped conv2/4/5, LRN, 227 px): a dict of numpy arrays keyed by layer name, each
  either {'weights'/'weight'/'w': W, 'biases'/'bias'/'b': b} or a [W, b] pair, or flat names such as
  `conv1_w` / `conv1_b`, `conv1_weights`, `conv1.weight`, `conv1/weights`; old Caffe 4-D blobs (biases
  (1, 1, 1, n), fc weights (1, 1, out, in)) are squeezed;

in `.pth` / `.pth.tar` / `.pt` (torch, zip or legacy), `.npz`, `.npy` (a pickled dict) or `.pkl` containers.
Every tensor's shape is checked against the layout; a file that does not fit is refused with a SynthlocError
naming the file and the offending key and shape; `check_file` makes the same checks from the file's headers
alone (`weights_io.read_shapes`, networks built on the meta device), cheaply enough for DAG time. The model's
`features(x, "fc6")` is the descriptor whichever layout it is, and `preprocess` builds each layout's own input
(torchvision: 224 px, ImageNet mean and std; Caffe: BGR 0..255 minus the Places205 mean image, 227 px).

Files are read by `weights_io`, which runs no code from them: a pickle naming anything beyond numpy arrays,
OrderedDict, builtin containers and torch's tensor-rebuild helpers is refused unless `allow_pickle` (config
`intensity.allow_pickle`; unsafe, for a file you trust) is set.
"""

from __future__ import annotations

import logging
import re
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch

from ..utils import SynthlocError
from . import weights_io
from .alexnet import CAFFE_CHANNELS, TORCHVISION_CHANNELS, AlexNet, TorchvisionAlexNet
from .weights_io import TensorInfo

log = logging.getLogger("synthloc.places")

CAFFE_LAYERS = ("conv1", "conv2", "conv3", "conv4", "conv5", "fc6", "fc7", "fc8")
TORCHVISION_MODULES = (
    "features.0",
    "features.3",
    "features.6",
    "features.8",
    "features.10",  # conv1..conv5
    "classifier.1",
    "classifier.4",
    "classifier.6",
)  # fc6, fc7, fc8
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
RESIZE = 256
CROP = {"torchvision": 224, "caffe": 227}
_WEIGHT_NAMES = ("weights", "weight", "w", "W", "0")
_BIAS_NAMES = ("biases", "bias", "b", "1")
_FLAT = re.compile(r"^(conv[1-5]|fc[678])[_./:](weights?|bias(?:es)?|w|b|W|0|1)$")
ALLOW_PICKLE_KEY = "intensity.allow_pickle"


# ----------------------------------------------------------------------------------------------- containers


def _container(path: Path) -> str:
    if not path.is_file():
        raise SynthlocError(f"{path}: Places weights file not found")
    kind = weights_io.container_of(path)
    if kind is None:
        raise SynthlocError(f"{path}: unknown weights container (expected .pth/.pth.tar/.pt, .npz, .npy or .pkl)")
    return kind


def read_container(path: str | Path, allow_pickle: bool = False, shapes_only: bool = False) -> tuple[object, str]:
    """The object stored in a weights file and the container's name (torch-legacy, torch-zip, npz, npy, pickle).

    Runs no code from the file unless `allow_pickle` (see `weights_io`); `shapes_only` reads headers only and gives
    TensorInfo leaves (the container name is then the kind: torch, npz, npy, pickle).
    """
    path = Path(path)
    kind = _container(path)
    try:
        if shapes_only:
            return weights_io.read_shapes(path, kind, allow_pickle=allow_pickle, key=ALLOW_PICKLE_KEY), kind
        return weights_io.read_weights(path, kind, allow_pickle=allow_pickle, key=ALLOW_PICKLE_KEY)
    except SynthlocError:
        raise
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad file for the user
        raise SynthlocError(f"{path}: cannot read Places weights ({type(e).__name__}: {e})") from None


def _to_numpy(x, path: Path, key: str) -> np.ndarray | TensorInfo:
    if isinstance(x, TensorInfo):
        if not x.numeric:
            raise SynthlocError(f"{path}: key {key!r} is not a numeric array ({x.dtype})")
        return x
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu()
        return (x.float() if x.is_floating_point() else x).numpy()  # bfloat16 has no numpy type
    try:
        a = np.asarray(x)
    except Exception:  # noqa: BLE001
        a = None
    if a is None or a.dtype == object or not np.issubdtype(a.dtype, np.number):
        raise SynthlocError(f"{path}: key {key!r} is not a numeric array ({type(x).__name__})")
    return a


# ------------------------------------------------------------------------------------------------- layouts


def _unwrap(obj, path: Path) -> tuple[dict, dict]:
    """The parameter dict inside a checkpoint and the checkpoint's other fields (epoch, arch, ...)."""
    meta = {}
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        meta = {k: obj[k] for k in ("epoch", "arch", "best_prec1") if k in obj}
        obj = obj["state_dict"]
    if not isinstance(obj, dict):
        raise SynthlocError(
            f"{path}: expected a dict of weights (or a checkpoint with 'state_dict'), found {type(obj).__name__}"
        )
    return dict(obj), meta


def _torchvision_params(sd: dict, path: Path) -> tuple[dict, str] | None:
    """{'features.0.weight': array, ...} from a torchvision-style state_dict, or None if it is not one."""
    out, naming = {}, "torchvision"
    for k, v in sd.items():
        k2 = k
        if k2.startswith("module."):
            k2, naming = k2[len("module.") :], "torchvision (module.)"
        if k2.startswith("features.module."):
            k2, naming = "features." + k2[len("features.module.") :], "torchvision (features.module.)"
        out[k2] = v
    if not any(k.startswith(("features.", "classifier.")) for k in out):
        return None
    params = {}
    for k, v in out.items():
        mod, _, kind = k.rpartition(".")
        if mod not in TORCHVISION_MODULES or kind not in ("weight", "bias"):
            raise SynthlocError(
                f"{path}: unexpected key {k!r} for a torchvision AlexNet (expected "
                f"features.{{0,3,6,8,10}} and classifier.{{1,4,6}} weights and biases)"
            )
        params[k] = _to_numpy(v, path, k)
    return params, naming


def _split_layer(name: str, v, path: Path) -> dict:
    """{'w': weights, 'b': biases} of one Caffe layer entry: a {weights, biases} dict or a [weights, biases] pair."""
    if isinstance(v, dict):
        parts = {str(k): x for k, x in v.items()}
        extra = set(parts) - set(_WEIGHT_NAMES) - set(_BIAS_NAMES)
        if extra:
            raise SynthlocError(f"{path}: layer {name!r} has unexpected entries {sorted(extra)}")
        return {
            "w": next((parts[n] for n in _WEIGHT_NAMES if n in parts), None),
            "b": next((parts[n] for n in _BIAS_NAMES if n in parts), None),
        }
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return {"w": v[0], "b": v[1]}
    raise SynthlocError(
        f"{path}: layer {name!r} should be {{'weights': .., 'biases': ..}} or [weights, biases], "
        f"found {type(v).__name__}"
    )


def _is_empty(v) -> bool:
    """Converters keep empty entries for parameter-free layers (relu, pool, prob)."""
    if isinstance(v, (np.ndarray, TensorInfo)):
        return v.size == 0
    if isinstance(v, torch.Tensor):
        return v.numel() == 0
    return isinstance(v, (list, tuple, dict)) and len(v) == 0


def _caffe_params(sd: dict, path: Path) -> tuple[dict, str, list[str]] | None:
    """{'conv1': (W, b), ...} from a Caffe-style dict (nested or flat names), or None if it is not one."""
    layers: dict[str, dict] = {}
    ignored, unknown, nested, flat = [], [], [], []
    for k, v in sd.items():
        key = str(k)
        m = _FLAT.match(key)
        if key in CAFFE_LAYERS and not _is_empty(v):
            layers[key] = _split_layer(key, v, path)
            nested.append(key)
        elif m:
            part = "b" if m.group(2) in _BIAS_NAMES else "w"
            layers.setdefault(m.group(1), {})[part] = v
            flat.append(key)
        elif _is_empty(v):
            ignored.append(key)
        else:
            unknown.append(key)
    if not layers:
        return None
    if unknown:
        raise SynthlocError(
            f"{path}: unexpected key {unknown[0]!r} among Caffe layers (expected "
            f"{', '.join(CAFFE_LAYERS)} with weights and biases)"
        )
    if nested and flat:
        raise SynthlocError(f"{path}: mixes nested layer entries ({nested[0]!r}) and flat names ({flat[0]!r})")
    naming = "caffe (layer: weights/biases)" if nested else f"caffe (flat names, e.g. {flat[0]})"
    params = {}
    for name, parts in layers.items():
        for part in ("w", "b"):
            if parts.get(part) is None:
                what = "weights" if part == "w" else "biases"
                raise SynthlocError(f"{path}: layer {name!r} has no {what}")
        params[name] = (_to_numpy(parts["w"], path, f"{name} weights"), _to_numpy(parts["b"], path, f"{name} biases"))
    return params, naming, ignored


def _fit(arr: np.ndarray | TensorInfo, shape: tuple, path: Path, key: str) -> np.ndarray | None:
    """`arr` as float32 of `shape`; old Caffe blobs' leading singleton axes are dropped. Refuses anything else,
    and non-finite values. A TensorInfo (headers only) is checked for its shape alone (None)."""
    if _squeezed_shape(arr, len(shape)) != tuple(shape):
        raise SynthlocError(
            f"{path}: {key} has shape {list(arr.shape)}, expected {list(shape)} for this AlexNet layout"
        )
    if isinstance(arr, TensorInfo):
        return None
    a = np.ascontiguousarray(arr.reshape(shape), dtype=np.float32)
    if not np.isfinite(a).all():
        raise SynthlocError(f"{path}: {key} holds non-finite values (a corrupt or wrongly converted file)")
    return a


def _squeezed_shape(a: np.ndarray | TensorInfo, ndim: int) -> tuple:
    shape = tuple(a.shape)
    while len(shape) > ndim and shape[0] == 1:
        shape = shape[1:]
    return shape


def _shape_of(params: dict, key: str, ndim: int, path: Path) -> tuple:
    if key not in params:
        raise SynthlocError(f"{path}: missing key {key!r} for this AlexNet layout")
    shape = _squeezed_shape(params[key], ndim)
    if len(shape) != ndim:
        raise SynthlocError(f"{path}: {key} has shape {list(params[key].shape)}, expected a {ndim}-D array")
    return shape


def _widths(params: dict, conv_keys: list[str], fc6_key: str, fc8_key: str, path: Path) -> dict:
    """Channel counts a file describes (conv1..conv5 outputs, conv1 input, fc width, classes); checked by _load."""
    convs = [_shape_of(params, k, 4, path) for k in conv_keys]
    fc6 = _shape_of(params, fc6_key, 2, path)
    fc8 = _shape_of(params, fc8_key, 2, path) if fc8_key in params else None
    return {
        "channels": tuple(int(c[0]) for c in convs),
        "in_channels": int(convs[0][1]),
        "fc_width": int(fc6[0]),
        "num_classes": None if fc8 is None else int(fc8[0]),
    }


def _build_torchvision(params: dict, path: Path, device: str) -> TorchvisionAlexNet:
    convs = [f"features.{i}.weight" for i in (0, 3, 6, 8, 10)]
    w = _widths(params, convs, "classifier.1.weight", "classifier.6.weight", path)
    with torch.device(device):
        model = TorchvisionAlexNet(**w)
    _load(model, params, path)
    return model


def _build_caffe(params: dict, path: Path, device: str) -> AlexNet:
    missing = [n for n in CAFFE_LAYERS[:-1] if n not in params]
    if missing:
        raise SynthlocError(f"{path}: Caffe-style weights lack layer(s) {', '.join(missing)}")
    flat = {}
    for name, (w, b) in params.items():
        flat[f"{name}.weight"], flat[f"{name}.bias"] = w, b
    w = _widths(flat, [f"conv{i}.weight" for i in range(1, 6)], "fc6.weight", "fc8.weight", path)
    odd = [i for i, c in enumerate(w["channels"], 1) if c % 2]
    if odd:
        raise SynthlocError(
            f"{path}: conv{odd[0]} has {w['channels'][odd[0] - 1]} output channels; the CaffeNet "
            f"layout (conv2/4/5 in two groups) needs an even count"
        )
    with torch.device(device):
        model = AlexNet(embedding_dim=None, lrn=True, input_size=227, **w)
    _load(model, flat, path)
    return model


def _load(model: torch.nn.Module, params: dict, path: Path) -> None:
    """Copy `params` into `model` after checking every key and shape against it (TensorInfo ones: check only)."""
    expected = model.state_dict()
    missing = [k for k in expected if k not in params]
    extra = [k for k in params if k not in expected]
    if extra:
        raise SynthlocError(
            f"{path}: key {extra[0]!r} has no place in this AlexNet layout (expected {', '.join(expected)})"
        )
    if missing:
        raise SynthlocError(f"{path}: missing key {missing[0]!r} for this AlexNet layout")
    sd = {k: _fit(params[k], tuple(expected[k].shape), path, k) for k in expected}
    if all(v is not None for v in sd.values()):
        model.load_state_dict({k: torch.from_numpy(v) for k, v in sd.items()})


def from_state(
    obj, source: str | Path = "<memory>", layout: str = "auto", container: str = "memory", device: str = "cpu"
) -> tuple[torch.nn.Module, dict]:
    """The network (eval mode) and info for a loaded checkpoint object; see `load_places_alexnet`.

    device "meta" with an object of TensorInfo leaves (`read_container(shapes_only=True)`) checks keys and
    shapes without any weights: the model comes back on the meta device, empty."""
    if layout not in ("auto", "caffe", "torchvision"):
        raise SynthlocError(f"config key intensity.layout: expected auto, caffe or torchvision, got {layout!r}")
    path = Path(source)
    sd, meta = _unwrap(obj, path)
    ignored: list[str] = []
    tv = _torchvision_params(sd, path)
    if tv is not None:
        found, (params, naming) = "torchvision", tv
    else:
        cf = _caffe_params(sd, path)
        if cf is None:
            keys = ", ".join(map(str, list(sd)[:8]))
            raise SynthlocError(f"{path}: neither a torchvision nor a Caffe-style AlexNet (keys: {keys})")
        found, (params, naming, ignored) = "caffe", cf
    if layout != "auto" and layout != found:
        raise SynthlocError(f"{path}: holds {found}-layout weights but intensity.layout is {layout!r}")
    model = (_build_torchvision if found == "torchvision" else _build_caffe)(params, path, device)
    model.eval()
    reference = TORCHVISION_CHANNELS if found == "torchvision" else CAFFE_CHANNELS
    widths = dict(model.widths)
    standard = tuple(widths[f"conv{i}"] for i in range(1, 6)) == reference and widths["fc"] == 4096
    info = {
        "path": str(path),
        "container": container,
        "layout": found,
        "naming": naming,
        "num_classes": model.num_classes,
        "input_size": CROP[found],
        "widths": widths,
        "standard_widths": standard,
        "arch": str(meta.get("arch")) if "arch" in meta else None,
        "epoch": int(meta["epoch"]) if "epoch" in meta else None,
        "ignored_keys": ignored,
    }
    return model, info


def load_places_alexnet(
    path: str | Path, device: str | torch.device = "cpu", layout: str = "auto", allow_pickle: bool = False
) -> tuple[torch.nn.Module, dict]:
    """Load Places AlexNet weights from `path` into the matching network, in eval mode on `device`.

    layout: "auto" (detect), "caffe" or "torchvision" (refuse a file of the other layout). The network's
    widths are read from the file (the real Places nets have the standard ones; `info["standard_widths"]`
    says whether they do) and every tensor is checked against them. Returns (model, info): info names the
    file, container, layout, key naming, classes, input size, widths, the checkpoint's arch/epoch when present
    and any ignored (parameter-free) entries. The same is logged. allow_pickle: unpickle fully a file the safe
    reader refuses (unsafe: runs code from the file; config intensity.allow_pickle).
    """
    path = Path(path)
    obj, container = read_container(path, allow_pickle)
    model, info = from_state(obj, path, layout, container)
    model.to(device)
    log.info(
        "Places weights %s: %s layout (%s), %s container, %s classes, input %d px%s",
        path,
        info["layout"],
        info["naming"],
        container,
        info["num_classes"],
        info["input_size"],
        "" if info["standard_widths"] else f", non-standard widths {info['widths']}",
    )
    return model, info


@lru_cache(maxsize=32)
def _check_cached(path: Path, file_key: tuple, layout: str, allow_pickle: bool) -> None:
    obj, kind = read_container(path, allow_pickle, shapes_only=True)
    from_state(obj, path, layout, kind, device="meta")


def check_file(path: str | Path, layout: str = "auto", allow_pickle: bool = False) -> None:
    """Check a Places weights file at DAG time: readable without running code (unless allow_pickle), an AlexNet of
    `layout` with every key and shape fitting, from its headers (no weights read for torch and npz files; a pickled
    dict is read through). Raises the SynthlocError loading would; cached by (path, size, mtime)."""
    _container(Path(path))
    _check_cached(Path(path), weights_io.file_key(path), layout, bool(allow_pickle))


# --------------------------------------------------------------------------------------------- preprocessing


def load_mean(mean: str | Path | np.ndarray) -> np.ndarray:
    """The Caffe mean image (3, 256, 256) BGR float32, from an array or a .npy file."""
    src = mean
    if not isinstance(mean, np.ndarray):
        p = Path(mean)
        if not p.is_file():
            raise SynthlocError(f"{p}: Places mean image not found")
        try:
            mean = np.load(p, allow_pickle=False)
        except Exception as e:  # noqa: BLE001
            raise SynthlocError(f"{p}: cannot read the mean image ({e})") from None
        if not isinstance(mean, np.ndarray):  # a zip archive (.npz, a torch file) loads as an NpzFile
            mean.close()
            raise SynthlocError(f"{p}: not a .npy array (a zip archive); expected the mean image as .npy")
    m = np.asarray(mean, dtype=np.float32)
    while m.ndim > 3 and m.shape[0] == 1:
        m = m[0]
    if m.shape != (3, RESIZE, RESIZE):
        raise SynthlocError(
            f"{src if not isinstance(src, np.ndarray) else 'mean image'}: shape {list(m.shape)},"
            f" expected [3, {RESIZE}, {RESIZE}] (BGR)"
        )
    return m


def _resize(img: np.ndarray, size: int) -> np.ndarray:
    interp = cv2.INTER_AREA if min(img.shape[:2]) > size else cv2.INTER_LINEAR
    return cv2.resize(img, (size, size), interpolation=interp)


def preprocess(rgb: np.ndarray, layout: str, mean: str | Path | np.ndarray | None = None) -> torch.Tensor:
    """Network input (N, 3, S, S) float32 for uint8 RGB image(s) (N, H, W, 3) or (H, W, 3).

    torchvision: resize to 256 x 256, centre crop 224, scale to 0..1, ImageNet mean / std (CSAIL's demo).
    caffe: resize to 256 x 256, RGB -> BGR, 0..255 minus the mean image (`mean`: the Places205 mean, a path or
    a (3, 256, 256) BGR array; required), centre crop 227 (Caffe's test-time crop, offset 14).
    """
    x = np.asarray(rgb)
    if x.ndim == 3:
        x = x[None]
    if x.ndim != 4 or x.shape[-1] != 3:
        raise SynthlocError(f"preprocess expects RGB images (N, H, W, 3), got shape {list(np.shape(rgb))}")
    if layout not in CROP:
        raise SynthlocError(f"unknown Places layout {layout!r}; expected caffe or torchvision")
    crop = CROP[layout]
    off = (RESIZE - crop) // 2
    batch = np.stack([_resize(im, RESIZE) for im in x]).astype(np.float32)  # N, 256, 256, 3 RGB
    if layout == "torchvision":
        batch = (batch / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
        out = batch[:, off : off + crop, off : off + crop].transpose(0, 3, 1, 2)
    else:
        if mean is None:
            raise SynthlocError("Caffe-layout Places weights need the Places205 mean image (config key intensity.mean)")
        m = load_mean(mean)
        bgr = batch[..., ::-1].transpose(0, 3, 1, 2) - m[None]
        out = bgr[:, :, off : off + crop, off : off + crop]
    return torch.from_numpy(np.ascontiguousarray(out, dtype=np.float32))
