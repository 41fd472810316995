"""Reading network weight files without running code from them, and reading only their tensor shapes.

Why: weights arrive as pickles (torch `.pth` / `.pt`, a `.npy` holding a pickled dict, `.pkl`) and unpickling
calls whatever callables the file names: a crafted `.pth` ran `os.system`. The Places and GoogLeNet loaders both
read through this module, which by default runs no code from the file:

- torch files: `torch.load(weights_only=True, encoding="latin1")`, torch's own restricted unpickler, which also
  reads legacy (pre-zip) and Python 2 files; where it refuses (numpy arrays inside, Python 2 byte strings longer
  than 255 bytes, which it has no opcode for) torch.load again with `RestrictedUnpickler` as the pickle module;
- `.npz`: `np.load(allow_pickle=False)`; a `.npy` of plain numbers likewise;
- a `.npy` holding a pickled dict, `.pkl` / `.pickle`: `RestrictedUnpickler` (latin-1, for Python 2 files).

`RestrictedUnpickler.find_class` admits numpy array reconstruction, `numpy.dtype`, `collections.OrderedDict`,
plain builtin containers, latin-1 byte strings (`_codecs.encode`) and, in torch files only, torch's tensor-rebuild
helpers. Any other global is refused with a SynthlocError naming the file and the global. Full unpickling happens
only with allow_pickle=True (config `intensity.allow_pickle` / `posenet.allow_pickle`) and only after the safe
reader refused: it is unsafe, as it runs whatever code the file holds.

`read_shapes` gives the same structure with `TensorInfo` (shape, dtype) leaves for checks at DAG time, reading
headers only: a torch zip's `data.pkl` (storages are never opened), a legacy torch file's pickles before its
storages, each `.npz` member's `.npy` header, a `.npy` header. A pickled dict (`.npy`, `.pkl`) has its arrays
inline, so it is read through (restricted; arrays are not built). Results are cached by (path, size, mtime).
"""

from __future__ import annotations

import _compat_pickle
import io
import logging
import pickle
import types
import warnings
import zipfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..utils import SynthlocError

try:  # numpy >= 2 (1.26 has the alias too, for reading numpy 2 pickles)
    from numpy._core import multiarray as _multiarray
    from numpy._core import numeric as _numeric
except ImportError:  # pragma: no cover - older numpy
    from numpy.core import multiarray as _multiarray
    from numpy.core import numeric as _numeric

log = logging.getLogger("synthloc.weights")

CONTAINERS = {
    ".npz": "npz",
    ".npy": "npy",
    ".pkl": "pickle",
    ".pickle": "pickle",
    ".pt": "torch",
    ".pth": "torch",
    ".tar": "torch",
    ".ckpt": "torch",
    ".bin": "torch",
}
_LEGACY_MAGIC = 0x1950A86A20F9469CFC6C  # torch's legacy (pre-zip) format


def container_of(path: str | Path) -> str | None:
    """'npz', 'npy', 'pickle' or 'torch' by the file name's ending, or None for an unknown one."""
    name = Path(path).name.lower()
    return next((kind for ext, kind in CONTAINERS.items() if name.endswith(ext)), None)


class RefusedGlobal(SynthlocError):
    """A weights file names a global the safe reader does not admit (it would run code)."""

    def __init__(self, path, name: str, key: str | None):
        remedy = f"set {key}: true only for a file you trust" if key else "synthloc writes no such file; not loaded"
        super().__init__(
            f"{path}: refuses to load global {name}: weight files are loaded without running code; {remedy}"
        )
        self.name = name


def _latin1_bytes(obj, encoding="utf-8", errors="strict"):
    """`_codecs.encode` as protocol-2 pickles of bytes use it (str -> bytes by latin-1), and for nothing else."""
    if not isinstance(obj, str) or encoding not in ("latin1", "latin-1") or errors != "strict":
        raise pickle.UnpicklingError("_codecs.encode is admitted only for latin-1 byte strings")
    return obj.encode("latin-1")


SAFE_GLOBALS: dict[str, object] = {
    **{
        f"{m}.{n}": getattr(mod, n)
        for m, mod in (("numpy.core.multiarray", _multiarray), ("numpy._core.multiarray", _multiarray))
        for n in ("_reconstruct", "scalar")
    },
    "numpy.core.numeric._frombuffer": _numeric._frombuffer,  # protocol 5 pickles of arrays
    "numpy._core.numeric._frombuffer": _numeric._frombuffer,
    "numpy.ndarray": np.ndarray,
    "numpy.dtype": np.dtype,
    "collections.OrderedDict": OrderedDict,
    "_codecs.encode": _latin1_bytes,
    **{f"builtins.{t.__name__}": t for t in (set, frozenset, bytearray, complex)},
}
TORCH_GLOBALS: dict[str, object] = {
    f"torch._utils.{n}": getattr(torch._utils, n)
    for n in ("_rebuild_tensor", "_rebuild_tensor_v2", "_rebuild_parameter")
}


def _python3_name(module: str, name: str) -> str:
    """module.name of a global, Python 2 names (`__builtin__`, `copy_reg`) mapped as pickle maps them."""
    if (module, name) in _compat_pickle.NAME_MAPPING:
        module, name = _compat_pickle.NAME_MAPPING[(module, name)]
    return f"{_compat_pickle.IMPORT_MAPPING.get(module, module)}.{name}"


class RestrictedUnpickler(pickle.Unpickler):
    """A pickle.Unpickler that resolves only the globals of `allowed`; anything else is a RefusedGlobal."""

    source = "<weights>"
    key = "allow_pickle"
    allowed: dict[str, object] = SAFE_GLOBALS

    def find_class(self, module, name):
        full = _python3_name(module, name)
        if full in self.allowed:
            return self.allowed[full]
        raise RefusedGlobal(self.source, full, self.key)


def _unpickler(path, key: str, with_torch: bool = False) -> type:
    """A RestrictedUnpickler naming `path` and the config `key` in its refusals; torch's helpers `with_torch`."""
    allowed = {**SAFE_GLOBALS, **TORCH_GLOBALS} if with_torch else SAFE_GLOBALS
    return type("RestrictedUnpickler", (RestrictedUnpickler,), {"source": str(path), "key": key, "allowed": allowed})


def _pickle_module(path, key: str) -> types.ModuleType:
    """A stand-in for the pickle module that torch.load unpickles with (its Unpickler is restricted)."""
    mod = types.ModuleType("synthloc_restricted_pickle")
    mod.Unpickler = _unpickler(path, key, with_torch=True)
    mod.load = lambda fh, **kw: mod.Unpickler(fh, **kw).load()
    return mod


def _unwrap_0d(obj):
    """np.save of a dict stores a 0-d object array: the dict."""
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.shape == ():
        return obj.item()
    return obj


def _npy_header(fh) -> tuple[tuple, np.dtype]:
    version = np.lib.format.read_magic(fh)
    reader = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}.get(version)
    if reader is None:
        raise ValueError(f"unsupported .npy format version {version}")
    shape, _, dtype = reader(fh)
    return tuple(shape), dtype


def _is_torchscript(path) -> bool:
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as z:
        return any(n.rpartition("/")[2] == "constants.pkl" for n in z.namelist())


def _warn_full(path, key: str, what: str) -> None:
    log.warning(
        "%s: holds %s, outside the safe reader's allow-list; unpickling it fully because %s is true: "
        "this runs any code the file holds",
        path,
        what,
        key,
    )


def _torch_read(path: Path, allow_pickle: bool, key: str):
    try:
        with warnings.catch_warnings():  # torch warns that encoding needs weights_only=False; its safe loader uses it
            warnings.filterwarnings("ignore", message="pickle_load_args only works")
            return torch.load(path, map_location="cpu", weights_only=True, encoding="latin1")
    except pickle.UnpicklingError as e:  # numpy arrays, long Python 2 byte strings, or a refused global
        why = [ln for ln in str(e).splitlines() if "WeightsUnpickler error" in ln] or [str(e)]
        log.debug(
            "%s: torch's weights-only loader refused it (%s); trying the restricted unpickler",
            path,
            why[0].strip()[:200],
        )
    if _is_torchscript(path):
        raise SynthlocError(f"{path}: a TorchScript archive (a program), not a weights file")
    try:
        return torch.load(
            path, map_location="cpu", weights_only=False, pickle_module=_pickle_module(path, key), encoding="latin1"
        )
    except RefusedGlobal as e:
        if not allow_pickle:
            raise
        _warn_full(path, key, f"global {e.name}")
    return torch.load(path, map_location="cpu", weights_only=False, encoding="latin1")


def _pickle_read(path: Path, kind: str, key: str):
    """A .npy (plain numbers, or a pickled object) or .pkl, restricted."""
    with open(path, "rb") as fh:
        if kind == "npy":
            _, dtype = _npy_header(fh)
            if not dtype.hasobject:
                fh.seek(0)
                return np.load(fh, allow_pickle=False)
        return _unwrap_0d(_unpickler(path, key)(fh, encoding="latin1").load())


def read_weights(
    path: str | Path, kind: str, *, allow_pickle: bool = False, key: str = "allow_pickle"
) -> tuple[object, str]:
    """The object a weights file holds and its container (npz, npy, pickle, torch-zip, torch-legacy).

    kind: 'npz', 'npy', 'pickle' or 'torch' (`container_of`). Runs no code from the file unless allow_pickle
    and the safe reader refused it; `key` is the config key named in the refusal. Refusals raise RefusedGlobal;
    other read failures raise what the reader raised (callers wrap them).
    """
    path = Path(path)
    if kind == "npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}, "npz"
        except ValueError as e:
            if "allow_pickle" not in str(e):
                raise
            if not allow_pickle:
                raise SynthlocError(
                    f"{path}: holds pickled object arrays, which would run code when loaded; set "
                    f"{key}: true only for a file you trust"
                ) from None
        _warn_full(path, key, "pickled object arrays")
        with np.load(path, allow_pickle=True, encoding="latin1") as z:
            return {k: z[k] for k in z.files}, "npz"
    if kind == "torch":
        return _torch_read(path, allow_pickle, key), "torch-zip" if zipfile.is_zipfile(path) else "torch-legacy"
    if kind not in ("npy", "pickle"):
        raise SynthlocError(f"{path}: unknown weights container kind {kind!r}")
    try:
        return _pickle_read(path, kind, key), kind
    except RefusedGlobal as e:
        if not allow_pickle:
            raise
        _warn_full(path, key, f"global {e.name}")
    if kind == "npy":
        return _unwrap_0d(np.load(path, allow_pickle=True, encoding="latin1")), kind
    with open(path, "rb") as fh:
        return pickle.load(fh, encoding="latin1"), kind


def load_torch_file(path: str | Path, what: str):
    """The object of a torch file that synthloc wrote (a model.pt, init.pt): read as `read_weights` reads a
    torch file, so no code from the file runs, with every failure one line naming the file and `what` it should be.

    Why: these files are handed to the CLIs (`--depth-model`, `--model`) and could come from anywhere; a plain
    `torch.load` would run whatever a pickle names. synthloc's own files hold tensors, dicts, lists, strings and
    numbers only, which torch's weights-only loader reads; a file holding anything else is not one of them.
    """
    path = Path(path)
    if not path.is_file():
        raise SynthlocError(f"{path}: {what} not found")
    try:
        return _torch_read(path, False, None)
    except SynthlocError as e:
        raise SynthlocError(f"{e} (expected a {what})") from None
    except Exception as e:  # noqa: BLE001 - torch and pickle raise many kinds for a file that is not theirs
        first = (str(e).strip().splitlines() or [""])[0][:200]
        raise SynthlocError(f"{path}: not a {what}: unreadable as a torch file ({type(e).__name__}: {first})") from None


# ------------------------------------------------------------------------------------------------ shapes only


@dataclass(frozen=True)
class TensorInfo:
    """A tensor's shape and dtype, as a file's headers give them (its data unread)."""

    shape: tuple[int, ...]
    dtype: str
    numeric: bool = True

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))


def _numpy_info(shape, dtype) -> TensorInfo:
    dtype = np.dtype(dtype)
    return TensorInfo(tuple(int(s) for s in shape), str(dtype), bool(np.issubdtype(dtype, np.number)))


class _NeedFullRead(Exception):
    """The header reader met something it does not model: read the file (safely) instead."""


class _ArrayStub:
    """Stands in for an unpickled ndarray: records shape and dtype; keeps an object array's items."""

    def __init__(self, *_):
        self.info, self.items = None, None

    def __setstate__(self, state):
        shape, dtype, _, raw = state[-4:]
        self.info = _numpy_info(shape, dtype)
        if np.dtype(dtype).hasobject:
            self.items = list(raw)


class _StorageStub:
    def __init__(self, dtype):
        self.dtype = dtype


def _tensor_stub(storage, offset, size, *_, **__) -> TensorInfo:
    return TensorInfo(tuple(int(s) for s in size), str(storage.dtype))


SHAPE_STUBS: dict[str, object] = {
    **{f"numpy.{m}.multiarray._reconstruct": _ArrayStub for m in ("core", "_core")},
    **{
        f"numpy.{m}.numeric._frombuffer": (lambda buf, dtype, shape, order="C": _numpy_info(shape, dtype))
        for m in ("core", "_core")
    },
    "torch._utils._rebuild_tensor": _tensor_stub,
    "torch._utils._rebuild_tensor_v2": _tensor_stub,
    "torch._utils._rebuild_parameter": lambda data, *_: data,
}


class _ShapeUnpickler(pickle.Unpickler):
    """Unpickles a weights pickle with arrays and tensors replaced by stubs; storages are never read. Any global
    beyond the stubs and SAFE_GLOBALS stops it (_NeedFullRead): `read_weights` then decides, refusing or not."""

    def find_class(self, module, name):
        full = _python3_name(module, name)
        if full in SHAPE_STUBS:
            return SHAPE_STUBS[full]
        if module == "torch" and name.endswith("Storage"):
            try:
                return torch.serialization.StorageType(name)
            except (KeyError, AttributeError):
                raise _NeedFullRead(full) from None
        if full in SAFE_GLOBALS:
            return SAFE_GLOBALS[full]
        raise _NeedFullRead(full)

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and pid and pid[0] == "storage" and hasattr(pid[1], "dtype")):
            raise _NeedFullRead(f"persistent id {pid!r:.60}")
        return _StorageStub(pid[1].dtype)


def _finish(obj):
    """A loaded (or stub) structure with TensorInfo leaves; 0-d object arrays are replaced by their item."""
    if isinstance(obj, _ArrayStub):
        if obj.items is not None and obj.info.shape == ():
            return _finish(obj.items[0])
        return obj.info
    if isinstance(obj, np.ndarray):
        return _finish(obj.item()) if obj.dtype == object and obj.shape == () else _numpy_info(obj.shape, obj.dtype)
    if isinstance(obj, torch.Tensor):
        return TensorInfo(tuple(obj.shape), str(obj.dtype))
    if isinstance(obj, dict):
        return type(obj)((k, _finish(v)) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return type(obj)(_finish(v) for v in obj)
    return obj


def _torch_shapes(path: Path):
    unpickler = _ShapeUnpickler
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if any(n.rpartition("/")[2] == "constants.pkl" for n in names):
                raise _NeedFullRead("TorchScript")
            pkl = [n for n in names if n.rpartition("/")[2] == "data.pkl" and n.count("/") <= 1]
            if len(pkl) != 1:
                raise _NeedFullRead("no data.pkl")
            data = z.read(pkl[0])
        return unpickler(io.BytesIO(data), encoding="latin1").load()
    with open(path, "rb") as fh:  # legacy: magic, protocol, sys info, the object, then the storages (unread)
        if unpickler(fh, encoding="latin1").load() != _LEGACY_MAGIC:
            raise _NeedFullRead("not torch's legacy format")
        unpickler(fh, encoding="latin1").load()
        unpickler(fh, encoding="latin1").load()
        return unpickler(fh, encoding="latin1").load()


def _npz_shapes(path: Path) -> dict:
    out = {}
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            if not info.filename.endswith(".npy"):
                raise _NeedFullRead(info.filename)
            with z.open(info) as f:
                shape, dtype = _npy_header(f)
            if dtype.hasobject:
                raise _NeedFullRead(info.filename)
            out[info.filename[:-4]] = _numpy_info(shape, dtype)
    return out


def _read_shapes(path: Path, kind: str, allow_pickle: bool, key: str):
    try:
        if kind == "npz":
            return _npz_shapes(path)
        if kind == "torch":
            return _finish(_torch_shapes(path))
        if kind in ("npy", "pickle"):
            with open(path, "rb") as fh:
                if kind == "npy":
                    shape, dtype = _npy_header(fh)
                    if not dtype.hasobject:
                        return _numpy_info(shape, dtype)
                return _finish(_ShapeUnpickler(fh, encoding="latin1").load())
    except SynthlocError:
        raise
    except Exception as e:  # noqa: BLE001 - what the header reader does not model (_NeedFullRead) or parse
        log.debug("%s: header read stopped (%s: %s); reading the file", path, type(e).__name__, e)
    return _finish(read_weights(path, kind, allow_pickle=allow_pickle, key=key)[0])


_SHAPES: dict[tuple, object] = {}


def file_key(path: str | Path) -> tuple[str, int, int]:
    """(resolved path, size, mtime in ns): what a cached result of a file depends on."""
    p = Path(path).resolve()
    st = p.stat()
    return str(p), st.st_size, st.st_mtime_ns


def read_shapes(path: str | Path, kind: str, *, allow_pickle: bool = False, key: str = "allow_pickle"):
    """The structure `read_weights` would return, with TensorInfo leaves, reading only headers where the
    container has them (see the module docstring). Cached by (path, size, mtime); treat the result as read-only.
    Raises as `read_weights` does (RefusedGlobal for a file that would run code)."""
    ck = (*file_key(path), kind, bool(allow_pickle))
    if ck not in _SHAPES:
        _SHAPES[ck] = _read_shapes(Path(path), kind, bool(allow_pickle), key)
    return _SHAPES[ck]
