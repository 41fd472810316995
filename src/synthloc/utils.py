"""Shared utilities: user-facing errors, atomic outputs, stable seeds, source hashes, logging, devices.

Every stage uses these so that failures read the same way, outputs never look finished when they are not, and
random choices depend only on the configured seed.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import logging
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

log = logging.getLogger("synthloc")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _publish(tmp: str | os.PathLike, is_dir: bool = False) -> None:
    """Give a temporary output the permissions a plainly created one would have (mkstemp makes it 0600)."""
    os.chmod(tmp, (0o777 if is_dir else 0o666) & ~_umask())


class SynthlocError(Exception):
    """An error caused by the user's input (a file, a config key): its message says what and where."""


def stable_seed(*parts: object) -> int:
    """A 32-bit seed derived from `parts` (ints, strings) by SHA-256: stable across runs and machines."""
    h = hashlib.sha256("\x1f".join(str(p) for p in parts).encode()).digest()
    return int.from_bytes(h[:4], "little")


def rng(*parts: object):
    """A numpy Generator seeded by `stable_seed(*parts)`."""
    import numpy as np

    return np.random.default_rng(stable_seed(*parts))


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator:
    """Open a temporary file next to `path`; rename it onto `path` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        _publish(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary file path next to `path` (for writers that want a filename, e.g. np.save, PNG, torch.save).

    The temporary keeps `path`'s suffix so that format-sniffing writers behave; it is renamed on success.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        _publish(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Build a directory output in a temporary sibling; move it onto `path` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        _publish(tmp, is_dir=True)
        if path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def check_writable(path: str | os.PathLike, replaced: bool = False) -> None:
    """Fail early, in one line, when the output folder `path` cannot be written (read-only, no space left).

    Why: a stage that computes for minutes and then finds its folder read-only ends in an OSError traceback and
    has wasted the work. The check writes (and removes) a 4 KiB probe where the outputs will go: in `path` when
    it exists, else in its nearest existing ancestor (where it will be created); with `replaced` (an output
    folder built beside `path` and moved onto it, `atomic_dir`) in its parent's. Nothing stays behind.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SynthlocError(f"{path}: exists and is not a folder; the outputs go into a folder")
    base = path.parent if replaced or not path.exists() else path
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise SynthlocError(f"{path}: cannot create it ({base} is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".synthloc-write-probe.", dir=base)
        try:
            os.write(fd, b"\0" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as e:
        raise SynthlocError(f"{path}: cannot write there ({base}: {e.strerror or e})") from None


def atomic_torch_save(obj, path: str | os.PathLike) -> None:
    """`torch.save` `obj` onto `path` atomically, the same bytes for the same object.

    torch names the zip archive's top folder after the file it writes to, so saving onto `atomic_path`'s
    temporary (a random name) would put that name into the file; saved to memory, the folder is `archive`
    (torch.load accepts any name), and the bytes depend only on the object.
    """
    import io

    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    with atomic_write(path, "wb") as fh:
        fh.write(buf.getbuffer())


def atomic_npz(arrays: dict, path: str | os.PathLike) -> None:
    """Write numpy arrays as an uncompressed `.npz` (what `np.load` reads, without pickle) atomically, the same
    bytes for the same arrays: `np.savez` stamps every member with the current time, this writes a fixed one.

    Object arrays are refused (a file that needs pickle to load is not written).
    """
    import zipfile

    import numpy as np

    with atomic_write(path, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(arr), allow_pickle=False)


def atomic_json(obj, path: str | os.PathLike) -> None:
    """Write `obj` as indented JSON (a trailing newline, NaN refused: use None), atomically."""
    import json

    with atomic_write(path, "w") as fh:
        json.dump(obj, fh, indent=2, allow_nan=False)
        fh.write("\n")


def setup_logging(log_path: str | os.PathLike | None = None, level: int = logging.INFO) -> None:
    """Send synthloc's logging (and warnings) to `log_path` (appending) and to stderr."""
    root = logging.getLogger()
    root.setLevel(level)
    for h in list(root.handlers):
        root.removeHandler(h)
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_path:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(log_path, mode="a"))
    for h in handlers:
        h.setFormatter(fmt)
        root.addHandler(h)
    logging.captureWarnings(True)


def progress(iterable=None, total=None, desc: str = "", **kw):
    """A tqdm progress bar written to stderr (which the entry scripts send to the rule's log)."""
    from tqdm import tqdm

    return tqdm(
        iterable, total=total, desc=desc, file=sys.stderr, mininterval=2.0, dynamic_ncols=False, ncols=100, **kw
    )


def resolve_device(name: str = "auto"):
    """`auto` -> CUDA when available, else CPU; `cpu` / `cuda` / `cuda:N` as given (error if CUDA is absent)."""
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise SynthlocError(f"config key device: '{name}' requested but CUDA is not available on this machine")
    if name != "cpu" and not name.startswith("cuda"):
        raise SynthlocError(f"config key device: expected auto, cpu or cuda[:N], got {name!r}")
    return torch.device(name)


def set_threads(n: int) -> None:
    """Use `n` threads in torch, OpenCV and BLAS-backed numpy code (when they are imported)."""
    n = max(1, int(n))
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
    if "torch" in sys.modules or importlib.util.find_spec("torch") is not None:
        import torch

        torch.set_num_threads(n)
        with contextlib.suppress(RuntimeError):
            torch.set_num_interop_threads(max(1, min(n, 2)))
    with contextlib.suppress(Exception):
        import cv2

        cv2.setNumThreads(n)


def read_yaml(path: str | os.PathLike, what: str = "file"):
    """Parse a YAML file; an unreadable or malformed one is a SynthlocError naming it."""
    import yaml

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read {what} ({e})") from None
