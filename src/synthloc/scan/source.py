"""A `scans:` config entry's two halves as TUM folders: the mapping frames and the query frames, selected from
one real sequence (any format the readers take) or the query half from a sequence of its own.

A selection keeps the frames whose number k (the reader's frame number, e.g. 7-Scenes `frame-000500` -> 500; else
the frame's index) satisfies first <= k <= last and k = offset (mod every). The mapping half must have poses; the
query half may lack them (then the scan writes predictions and confidences, no errors). The two halves of one
sequence must not share a frame: a query that is also a mapping frame relocalises trivially.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plan_scan import shares_source, source_of
from ..utils import SynthlocError

HALVES = ("map", "query")


def select_frames(numbers: np.ndarray, sel: dict) -> np.ndarray:
    """Indices of the frames a selection keeps (see the module docstring)."""
    k = np.asarray(numbers, np.int64)
    first = -np.inf if sel.get("first") is None else sel["first"]
    last = np.inf if sel.get("last") is None else sel["last"]
    every, offset = int(sel["every"]), int(sel["offset"])
    return np.flatnonzero((k >= first) & (k <= last) & (k % every == offset % every))


def import_half(entry: dict, half: str, source: str | Path, out_dir, threads: int = 1, checks=None) -> dict:
    """Read the half's sequence at `source`, keep its selection and write it as the TUM folder `out_dir`."""
    from ..fusion.stage import frame_numbers, select
    from ..io.checks import Checks
    from ..io.datasets import import_sequence, read_dataset

    if half not in HALVES:
        raise SynthlocError(f"scan half {half!r}: expected one of {HALVES}")
    where = f"scans entry {entry['name']} ({half})"
    fmt, path, options = source_of(entry, half)
    source = Path(source)
    if not source.is_dir():
        raise SynthlocError(f"{where}: source folder {source} not found (path {path!r}, relative to data_root)")
    try:
        seq = read_dataset(fmt, source, **options)
    except SynthlocError as e:
        raise SynthlocError(f"{where}: {e}") from None
    numbers = frame_numbers(seq)
    idx = select_frames(numbers, entry[half])
    if half == "query" and shares_source(entry):
        clash = np.intersect1d(numbers[idx], numbers[select_frames(numbers, entry["map"])])
        if len(clash):
            raise SynthlocError(
                f"{where}: frames {', '.join(map(str, clash[:5]))}{' ...' if len(clash) > 5 else ''} are both "
                f"mapping and query frames (config keys scans[{entry['name']}].map and .query must not overlap)"
            )
    need = 2 if half == "map" else 1
    if len(idx) < need:
        raise SynthlocError(
            f"{where}: the selection {entry[half]} keeps {len(idx)} of the {len(seq)} frames (numbers "
            f"{int(numbers.min())}-{int(numbers.max())}); at least {need} needed"
        )
    if half == "map" and not np.isfinite(seq.poses[idx]).all():
        raise SynthlocError(f"{where}: some mapping frames have no pose (the map is fused from the poses)")
    sub = select(seq, idx, seq.poses[idx], seq.gravity)
    return import_sequence(
        sub,
        out_dir,
        1,
        source=str(path),
        format=fmt,
        notes=[f"scan {entry['name']}, {half} frames: {entry[half]}"],
        threads=threads,
        checks=Checks.from_config(checks),
        source_root=str(source),
        where=f"{where} ({path})",
    )


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule import_scan: the half `conf["half"]` of the `scans:` entry `entry`, read from `source`, as the TUM
    folder `folder`."""
    return import_half(
        dict(conf["entry"]), conf["half"], inputs.source, outputs.folder, threads=threads, checks=dict(conf["checks"])
    )
