"""Training checkpoints: self-verifying files, and the fingerprint that ties them to one configuration.

A checkpoint (`ckpt/iter_NNNNNNN.pt`, not a declared workflow output) is the `torch.save`d payload behind a magic
line and the payload's SHA-256, written atomically (temporary file + rename): a damaged file is refused with a
clear error, never half-loaded. It holds tensors and plain Python values only (`plain`) and is read with
`torch.load(weights_only=True)`, so a planted file cannot run code: a pickle that asks for anything else is refused
naming the file. The trainer stores a `fingerprint` of the net, seed, device, training settings and
the `pairs_digest` of its pair sets in every checkpoint, and discards checkpoints whose fingerprint differs: a
checkpoint from another configuration is never resumed.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from pathlib import Path

import numpy as np

from ..contracts.shards import PairSet
from ..utils import SynthlocError, atomic_write

CKPT_MAGIC = b"SYNTHLOC-CKPT-1\n"


def plain(obj):
    """`obj` with numpy scalars and arrays made Python numbers and lists, tuples made lists, recursively: what
    `torch.load(weights_only=True)` reads back without unpickling any class (tensors are left as they are)."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """torch.save `payload` behind a magic line and its SHA-256, atomically (temporary file + rename)."""
    import torch

    buf = io.BytesIO()
    torch.save(payload, buf)
    data = buf.getvalue()
    with atomic_write(path, "wb") as fh:
        fh.write(CKPT_MAGIC)
        fh.write(hashlib.sha256(data).digest())
        fh.write(data)


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by `save_checkpoint`, refusing (SynthlocError) one that is damaged."""
    import torch

    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise SynthlocError(f"{path}: cannot read checkpoint ({e})") from None
    n = len(CKPT_MAGIC)
    if raw[:n] != CKPT_MAGIC or len(raw) < n + 32:
        raise SynthlocError(
            f"{path}: not a synthloc checkpoint (bad header); delete it to resume from an earlier "
            f"checkpoint or start over"
        )
    digest, data = raw[n : n + 32], raw[n + 32 :]
    if hashlib.sha256(data).digest() != digest:
        raise SynthlocError(
            f"{path}: checkpoint is corrupt (SHA-256 of its {len(data)} payload bytes does not "
            f"match; truncated or damaged); refusing to load it: delete it to resume from an "
            f"earlier checkpoint or start over"
        )
    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # the hash matched, so not damage: a payload that is not tensors and plain values
        raise SynthlocError(
            f"{path}: checkpoint holds more than tensors and plain values ({_first_line(e)}); refusing to "
            f"unpickle it (a planted file, or one from an older synthloc): delete it to start this training over"
        ) from None


def _first_line(e: Exception) -> str:
    """torch's weights-only refusal as one line: the global it refused, else the message's first line."""
    text = str(e)
    m = re.search(r"Unsupported global: GLOBAL (\S+)", text)
    if m:
        return f"it asks for {m.group(1)}"
    return (text.strip().splitlines() or [type(e).__name__])[0][:200]


def checkpoints(ckpt_dir: str | Path) -> list[tuple[int, Path]]:
    """(iteration, path) of the checkpoints in `ckpt_dir`, oldest first."""
    out = []
    for p in Path(ckpt_dir).glob("iter_*.pt"):
        try:
            out.append((int(p.stem.split("_")[1]), p))
        except (IndexError, ValueError):
            continue
    return sorted(out)


def fingerprint(parts: dict) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def pairs_digest(*sets: PairSet) -> str:
    """SHA-256 of the pair tables and of the bytes of their frame files: a checkpoint belongs to exactly these
    pairs of exactly these frames (renders made with other settings, e.g. depth noise switched off, give the same
    pair table but other frames, and must not resume a net trained on the old ones)."""
    h = hashlib.sha256()
    for s in sets:
        h.update("|".join(s.trajectories).encode())
        for a in (s.traj_index, s.i, s.j, s.label):
            h.update(np.ascontiguousarray(a).tobytes())
        paths = getattr(s, "paths", {})
        for t in s.trajectories:
            if t in paths:
                with open(paths[t], "rb") as fh:
                    for chunk in iter(lambda fh=fh: fh.read(1 << 22), b""):
                        h.update(chunk)
    return h.hexdigest()[:16]
